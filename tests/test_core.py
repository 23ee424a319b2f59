"""The shared pieces of algos/: core (networks, soft update, replay buffer, AdaBound), config
(checks) and plumbing (checkpoints, signals, the training run)."""
import ast
import dataclasses
import importlib
import inspect
import os
import re
import signal

import gymnasium as gym
import numpy as np
import pytest
import torch

from algos.config import RATE, check_config, config_from_dict, param
from algos.core import (AdaBound, ReplayBuffer, grad_norm, make_optimizer, mlp, seed_everything,
                        soft_update, to_env_action)
from algos.disk import load_checkpoint, save_checkpoint
from algos.training_run import DeferredInterrupt, TrainingRun
from algos import ddpg, sac
from algos.ddpg import DDPGConfig
from algos.ppo import PPOConfig
from algos.sac import SACConfig
from tests.toy_env import PointToOrigin


def test_mlp_has_the_asked_layer_sizes():
    net = mlp([6, 500, 400, 8])
    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    assert [(layer.in_features, layer.out_features) for layer in linears] == [(6, 500), (500, 400), (400, 8)]


def test_soft_update_moves_the_target_a_fraction_tau_of_the_way():
    source, target = torch.nn.Linear(3, 2), torch.nn.Linear(3, 2)
    before = target.weight.detach().clone()
    soft_update(target, source, tau=0.1)
    np.testing.assert_allclose(target.weight.detach(), 0.9 * before + 0.1 * source.weight.detach(),
                               rtol=1e-6)


def test_actions_in_minus_one_one_map_onto_the_env_box():
    space = gym.spaces.Box(np.array([-2.0, 0.0], np.float32), np.array([2.0, 10.0], np.float32))
    np.testing.assert_allclose(to_env_action(np.array([-1.0, 1.0]), space), [-2.0, 10.0])
    np.testing.assert_allclose(to_env_action(np.array([0.0, 0.0]), space), [0.0, 5.0])
    # PPO's unbounded Gaussian sample: clipped to the box's edges, never beyond.
    np.testing.assert_allclose(to_env_action(np.array([-3.0, 1.7]), space), [-2.0, 10.0])


def test_replay_buffer_is_fifo_and_keeps_the_terminated_flag():
    buf = ReplayBuffer(1, 1, size=3)
    for i in range(5):
        buf.store([i], [0], r=i, o2=[i + 1], d=(i == 4))
    assert buf.n == 3
    assert sorted(buf.r.tolist()) == [2.0, 3.0, 4.0]          # the two oldest are gone
    assert buf.d[buf.r == 4].item() == 1.0


def test_replay_buffer_state_round_trip():
    buf, other = ReplayBuffer(2, 1, 4), ReplayBuffer(2, 1, 4)
    buf.store([1, 2], [0.5], 1.0, [3, 4], False)
    other.load_state_dict(buf.state_dict())
    rng = np.random.default_rng(0)
    assert other.n == 1 and torch.equal(other.sample(2, rng)["o"], buf.o[[0, 0]])


def test_adabound_first_step_is_adams():
    w1, w2 = torch.nn.Parameter(torch.tensor([1.0, -2.0])), torch.nn.Parameter(torch.tensor([1.0, -2.0]))
    for w, opt in ((w1, AdaBound([w1], lr=1e-3)), (w2, torch.optim.Adam([w2], lr=1e-3))):
        (w ** 2).sum().backward()
        opt.step()
    torch.testing.assert_close(w1, w2)


def test_adabound_turns_into_sgd_with_the_final_learning_rate():
    w = torch.nn.Parameter(torch.zeros(1))
    opt = AdaBound([w], lr=1e-3, final_lr=0.05, gamma=1.0)      # γ = 1: bounds close fast
    for _ in range(2000):
        opt.zero_grad()
        (3.0 * w).sum().backward()                             # constant gradient 3
        before = w.item()
        opt.step()
    assert before - w.item() == pytest.approx(0.05 * 3.0, rel=0.01)


def test_unknown_optimizer_raises():
    with pytest.raises(ValueError, match="optimizer"):
        make_optimizer("rmsprop", [torch.nn.Parameter(torch.zeros(1))], 1e-3)


def test_seeding_makes_torch_and_numpy_repeat():
    seed_everything(3)
    first = (torch.rand(2), np.random.rand(2))
    seed_everything(3)
    second = (torch.rand(2), np.random.rand(2))
    assert torch.equal(first[0], second[0]) and np.array_equal(first[1], second[1])


def test_checkpoint_round_trip_leaves_no_temporary_file(tmp_path):
    state = {"algo": "sac", "step": 7, "w": torch.arange(3.0)}
    save_checkpoint(tmp_path / "checkpoint.pt", state)
    save_checkpoint(tmp_path / "checkpoint.pt", {**state, "step": 8})     # replaced atomically
    loaded = load_checkpoint(tmp_path / "checkpoint.pt", "sac")
    assert loaded["step"] == 8 and torch.equal(loaded["w"], state["w"])
    assert os.listdir(tmp_path) == ["checkpoint.pt"]


class Arbitrary:
    """Any class: unpickling it would run code of the file's choosing."""


def test_a_checkpoint_with_pickled_objects_is_refused(tmp_path):
    torch.save({"algo": "sac", "payload": Arbitrary()}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="cannot load"):
        load_checkpoint(tmp_path / "bad.pt", "sac")


def test_a_truncated_checkpoint_is_refused(tmp_path):
    save_checkpoint(tmp_path / "c.pt", {"algo": "ddpg", "w": torch.zeros(1000)})
    data = (tmp_path / "c.pt").read_bytes()
    (tmp_path / "c.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="cannot load"):
        load_checkpoint(tmp_path / "c.pt", "ddpg")


def test_a_checkpoint_of_another_algorithm_or_none_at_all_is_refused(tmp_path):
    save_checkpoint(tmp_path / "c.pt", {"algo": "ppo"})
    with pytest.raises(ValueError, match="'ppo', not 'sac'"):
        load_checkpoint(tmp_path / "c.pt", "sac")
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "missing.pt", "sac")


@pytest.mark.parametrize("config, field, value", [
    (DDPGConfig, "lr_pi", 0.0), (DDPGConfig, "gamma", 1.5), (DDPGConfig, "batch_size", -1),
    (SACConfig, "inv_alpha", 0.0), (SACConfig, "tau", 2.0), (SACConfig, "optimizer", "nadam"),
    (PPOConfig, "clip_eps", 0.0), (PPOConfig, "lam", -0.1), (PPOConfig, "rollout_steps", 0),
])
def test_invalid_config_values_raise_naming_the_field(config, field, value):
    with pytest.raises(ValueError, match=field):
        config(**{field: value})


@pytest.mark.parametrize("config, kwargs", [(DDPGConfig, {"batch_size": 256, "buffer_size": 100}),
                                            (SACConfig, {"batch_size": 256, "buffer_size": 100}),
                                            (PPOConfig, {"minibatch_size": 512})])
def test_a_batch_larger_than_its_source_raises(config, kwargs):
    with pytest.raises(ValueError, match="must not exceed"):
        config(**kwargs)


def test_first_ctrl_c_is_deferred_and_the_second_interrupts():
    with DeferredInterrupt() as stop:
        signal.raise_signal(signal.SIGINT)
        assert stop.requested
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)


@pytest.mark.lab7
def test_every_run_validates_on_the_same_episodes_whatever_its_seed():
    # A fixed policy, two training seeds: the training episodes differ, the validation
    # episodes (seeds VALIDATION_SEED + k) do not, so their returns are the same.
    def returns(seed):
        run = TrainingRun("sac", PointToOrigin, SACConfig(seed=seed, total_steps=40,
                                                          eval_every=40, eval_episodes=2))
        run.reset_or_resume()
        ep_ret = 0.0
        with run:
            for t in range(40):
                _, r, terminated, truncated, _ = run.env.step(np.array([0.5, -0.5], np.float32))
                ep_ret += r
                if terminated or truncated:
                    run.episode_done(ep_ret)
                    run.env.reset()
                    ep_ret = 0.0
                if run.validation_due(t + 1):
                    run.validate(t + 1, lambda o: np.zeros(2), logged={})
                run.end_step(t + 1)
        rows = run.finish()
        return rows[0]["eval_return"], rows[0]["train_return"]

    (eval_0, train_0), (eval_1, train_1) = returns(0), returns(1)
    assert train_0 != train_1
    assert eval_0 == eval_1, (
        f"one fixed policy validated {eval_0:.3f} in the run of seed 0 and {eval_1:.3f} in the "
        "run of seed 1: the runs validate on different episodes. Validation episode k must be "
        "seed VALIDATION_SEED + k in every run, whatever the training seed, so that the band "
        "over seeds measures the training, not the luck of the validation starts")


def test_a_config_from_before_an_option_existed_reads_with_the_options_default():
    recorded = dataclasses.asdict(PPOConfig())
    del recorded["target_kl"]                             # an option added later: its default
    assert config_from_dict(PPOConfig, recorded).target_kl == 0.0
    del recorded["gamma"]                                 # a field every run has recorded
    with pytest.raises(ValueError, match=r"missing field\(s\) \['gamma'\]"):
        config_from_dict(PPOConfig, recorded)


def test_grad_norm_measures_and_changes_nothing_and_ppos_clip_is_a_step_of_its_own():
    from algos.ppo import gradient_step
    net = torch.nn.Linear(2, 1, bias=False)
    net.weight.grad = torch.tensor([[3.0, 4.0]])
    assert grad_norm(net) == pytest.approx(5.0)
    assert net.weight.grad.tolist() == [[3.0, 4.0]]              # a measurement only
    # One gradient step: the norm logged is the one before the clip.
    net.weight.data.zero_()
    opt = torch.optim.SGD(net.parameters(), lr=1.0)
    loss = (net(torch.tensor([[3.0, 4.0]])) - 1.0).sum() * -1.0   # d loss / d w = (−3, −4)
    assert gradient_step(opt, loss, net, max_norm=1.0) == pytest.approx(5.0)
    assert net.weight.grad.norm().item() == pytest.approx(1.0)          # clipped
    assert net.weight.data[0].tolist() == pytest.approx([0.6, 0.8])     # moved by norm 1
    loss = (net(torch.tensor([[3.0, 4.0]])) - 1.0).sum() * -1.0
    assert gradient_step(opt, loss, net, max_norm=0.0) == pytest.approx(5.0)   # 0: no clip
    assert net.weight.data[0].tolist() == pytest.approx([3.6, 4.8])     # moved by norm 5


@pytest.mark.parametrize("module, config", [
    pytest.param(ddpg, DDPGConfig, marks=pytest.mark.lab4, id="ddpg"),
    pytest.param(sac, SACConfig, marks=pytest.mark.lab5, id="sac")])
def test_a_time_limit_is_stored_as_not_terminated(monkeypatch, module, config):
    # Episodes of 5 steps, each ended by the time limit: in 5 steps the point cannot
    # leave the box, so none terminates. Record the `d` of every stored transition.
    flags = []

    class Recorded(module.ReplayBuffer):
        def store(self, o, a, r, o2, d):
            flags.append(bool(d))
            super().store(o, a, r, o2, d)

    monkeypatch.setattr(module, "ReplayBuffer", Recorded)
    module.train(lambda: PointToOrigin(max_steps=5),
                 config(total_steps=20, eval_every=20, eval_episodes=1, update_after=10,
                        batch_size=8, hidden=(8,)))
    assert len(flags) == 20 and not any(flags), (
        f"{sum(flags)} of {len(flags)} transitions were stored as terminated, but every "
        "episode here only ran into its 5-step time limit. A truncated episode was cut "
        "short, not ended: its target must still count γ·(value of s'). Store `terminated`, "
        "never `terminated or truncated`, or the critic learns that the world ends at "
        "every time limit")


@pytest.mark.parametrize("algo", ["ddpg", "sac", "ppo"])
def test_every_line_of_train_that_touches_the_run_is_marked_plumbing_but_validation(algo):
    # The loop a student reads is the algorithm, with its validation and the reset at an
    # episode's end in view; the run's machinery (log, checkpoints, signals, resume) must
    # show itself on the lines that use it.
    source = inspect.getsource(importlib.import_module(f"algos.{algo}").train)
    after_docstring = ast.parse(source).body[0].body[1].lineno
    body = [line.split("#")[0] for line in source.splitlines()[after_docstring - 1:]
            if "# plumbing" not in line]
    assert any("env.reset()" in line for line in body), f"algos/{algo}.py: no reset in view"
    assert any("run.validation_due(t + 1)" in line for line in body) and \
        any("run.validate(t + 1, agent.policy" in line for line in body), \
        f"algos/{algo}.py: validation is not in view"
    unmarked = [line.strip() for line in body if re.search(r"\brun\b", line)
                and not re.search(r"\brun\.(validation_due|validate)\(", line)]
    assert not unmarked, f"algos/{algo}.py train(): lines that use the run unmarked: {unmarked}"


def test_a_field_declares_its_range_and_check_config_holds_it_there():
    @dataclasses.dataclass
    class Toy:
        seed: int = param(0, "seed")
        lr: float = param(1e-3, "a learning rate", RATE)
        mode: str = param("a", "a or b", ("a", "b"))
        device: str = param("cpu", "torch device")

    check_config(Toy())
    for name, value, message in [("lr", 0.0, "Toy.lr must be positive, got 0.0"),
                                 ("lr", 2.0, "Toy.lr must lie in (0, 1], got 2.0"),
                                 ("mode", "c", "Toy.mode must be one of ['a', 'b'], got 'c'")]:
        with pytest.raises(ValueError, match=re.escape(message)):
            check_config(Toy(**{name: value}))
    with pytest.raises(ValueError, match="param check must be one of"):
        param(1, "a typo of a check is caught where the field is declared", "postive")
