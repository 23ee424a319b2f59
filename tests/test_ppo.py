"""PPO (paper 3.4, eq. 7): GAE by hand, the clip's vanishing gradient, learning, resume."""
import numpy as np
import pytest
import torch

from algos import ppo as ppo_module
from algos.core import Rollout
from algos.disk import CheckpointError
from algos.training_run import WALL_CLOCK
from algos.ppo import AUTHORS, PPO, PPOConfig, gae, lapan_log_prob, loss_pi, loss_v, train
from tests.toy_env import PointToOrigin


@pytest.mark.lab6
def test_gae_by_hand_with_a_termination_and_a_truncation():
    # Five steps: an episode that terminates at t = 1, one truncated at t = 3, and one
    # still running at t = 4 (the rollout ends there). γ = 0.5, λ = 0.5.
    r = np.array([1.0, 2.0, 0.0, 1.0, 3.0])
    v = np.array([0.5, 1.0, 0.0, 2.0, 1.0])
    v_next = np.array([1.0, 9.0, 2.0, 4.0, 2.0])          # V(s_{t+1}); 9 is never used
    terminated = np.array([0.0, 1.0, 0.0, 0.0, 0.0])
    ended = np.array([0.0, 1.0, 0.0, 1.0, 0.0])
    g, lam = 0.5, 0.5
    delta = [1 + g * 1 - 0.5,      # 1.0
             2 - 1.0,              # terminated: no bootstrap → 1.0
             0 + g * 2 - 0.0,      # 1.0
             1 + g * 4 - 2.0,      # truncated: bootstrap from the real last state → 1.0
             3 + g * 2 - 1.0]      # rollout end: bootstrap → 3.0
    a4 = delta[4]
    a3 = delta[3]                          # the episode ended: nothing flows back from t = 4
    a2 = delta[2] + g * lam * a3
    a1 = delta[1]
    a0 = delta[0] + g * lam * a1
    got = gae(r, v, v_next, terminated, ended, g, lam)
    assert np.allclose(got, [a0, a1, a2, a3, a4]), (
        f"Â = {got.tolist()}, by hand {[a0, a1, a2, a3, a4]}: "
        + gae_mistake(got, r, v, v_next, terminated, ended, g, lam))


def gae_mistake(got, r, v, v_next, terminated, ended, g, lam):
    """Which rule of GAE a wrong Â breaks: each mistake's advantages, matched to got."""
    def advantages(bootstrap, carry):         # δ bootstraps where bootstrap; Â carries where carry
        delta, adv, running = r + g * v_next * bootstrap - v, np.zeros_like(r), 0.0
        for t in reversed(range(len(r))):
            running = delta[t] + g * lam * carry[t] * running
            adv[t] = running
        return adv
    ones = np.ones_like(r)
    mistakes = {
        "δ bootstraps at t = 1, where the episode terminated: the world ended there, so "
        "V(s') must not count (the (1 − terminated) factor)": advantages(ones, 1 - ended),
        "δ does not bootstrap at t = 3, where the time limit cut the episode short: V of "
        "its real last observation, v_next[3] = 4.0, still counts (bootstrap on "
        "(1 − terminated), not (1 − ended))": advantages(1 - ended, 1 - ended),
        "Â flows back across an episode's end: t = 3 is credited with what the next "
        "episode earned from t = 4, and t = 1 with t = 2's (the (1 − ended) factor of the "
        "recursion)": advantages(1 - terminated, ones)}
    broken = [rule for rule, adv in mistakes.items() if np.allclose(got, adv)]
    return "; ".join(broken) if broken else (
        "none of the three rules alone explains it: δ must not bootstrap at a termination, "
        "must bootstrap at a truncation (from the real last observation), and Â must not "
        "flow across an episode's end")


def clip_gradient(ratio, adv, eps=0.2):
    logp = torch.log(torch.tensor([ratio])).requires_grad_(True)
    loss_pi(logp, torch.zeros(1), torch.tensor([adv]), eps).backward()
    return logp.grad.item()


@pytest.mark.parametrize("ratio, adv", [(1.5, 1.0), (0.5, -1.0)])
def test_clipped_objective_has_no_gradient_where_the_clip_is_active(ratio, adv):
    assert clip_gradient(ratio, adv) == 0.0


@pytest.mark.parametrize("ratio, adv", [(1.1, 1.0), (0.9, -1.0), (0.5, 1.0), (1.5, -1.0)])
def test_clipped_objective_keeps_its_gradient_elsewhere(ratio, adv):
    # Inside the clip range, and outside it on the side that undoes a bad step.
    assert clip_gradient(ratio, adv) == pytest.approx(-ratio * adv)


def test_clipped_objective_value_by_hand():
    logp = torch.log(torch.tensor([1.5, 0.5, 1.0]))
    adv = torch.tensor([1.0, -2.0, 3.0])
    # min(1.5·1, 1.2·1) = 1.2; min(0.5·(−2), 0.8·(−2)) = −1.6; min(3, 3) = 3 → −mean = −0.8667
    assert loss_pi(logp, torch.zeros(3), adv, 0.2).item() == pytest.approx(-(1.2 - 1.6 + 3) / 3)


def test_value_loss_is_the_mean_squared_error():
    assert loss_v(torch.tensor([1.0, 2.0]), torch.tensor([0.0, 4.0])).item() == pytest.approx(2.5)


@pytest.mark.lab6
def test_validation_plays_the_mean_action():
    agent = PPO(2, 1, PPOConfig(hidden=(8,)))
    o = np.array([0.3, -0.2], dtype=np.float32)
    mu = agent.pi.mu(torch.as_tensor(o)).detach().numpy()
    played = [agent.policy(o) for _ in range(3)]     # what validation and evaluate.py play
    assert all(a == pytest.approx(np.clip(mu, -1, 1)) for a in played), (
        f"agent.policy(o) played {np.round(np.ravel(played).astype(float), 3).tolist()} for one "
        f"o, not μ(s) = {np.round(mu.astype(float), 3).tolist()}: a validation that samples "
        "measures the exploring Gaussian, σ included, and two validations of one policy "
        "disagree")


def test_the_rollout_is_discarded_after_an_update():
    cfg = PPOConfig(rollout_steps=64, minibatch_size=32, epochs=2)
    agent, rollout = PPO(4, 2, cfg), Rollout(4, 2, 64)
    rng = np.random.default_rng(0)
    for _ in range(64):
        o = rng.normal(size=4)
        a, logp = agent.act(o)
        rollout.store(o, a, rng.normal(), rng.normal(size=4), False, False, logp)
    stats = agent.update(rollout, rng)
    assert rollout.n == 0 and not rollout.full()
    assert stats["kl"] >= 0.0


# With the paper's 30 epochs at lr_pi 1e-3, PPO is erratic on this task: two seeds in five
# fall back to -37 or worse by 6000 steps, and which ones depends on the CPU's rounding
# (docs/performance.md, "Numerics"). Ten epochs at 3e-4 learn steadily: the median final
# return of seeds 0-2 was -13.9 under every kernel setting tried (seeds 0-4: -5.6 to -34.5).
def test_ppo_learns_the_toy_task():
    finals = [train(PointToOrigin, PPOConfig(total_steps=6000, eval_every=1000, eval_episodes=5,
                                             epochs=10, lr_pi=3e-4, seed=seed))[-1]["eval_return"]
              for seed in (0, 1, 2)]
    assert np.median(finals) > -25.0, finals        # random policy: about -60, zero: -45


def test_same_seed_gives_identical_losses_and_returns():
    cfg = PPOConfig(total_steps=600, eval_every=300, epochs=3)
    strip = lambda rows: [{k: v for k, v in r.items() if k not in WALL_CLOCK} for r in rows]
    assert strip(train(PointToOrigin, cfg)) == strip(train(PointToOrigin, cfg))


def test_resume_keeps_the_partial_rollout(tmp_path):
    cfg = PPOConfig(total_steps=300, eval_every=300, epochs=2)            # 300 = 256 + 44
    train(PointToOrigin, cfg, run_dir=tmp_path)
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert state["step"] == 300 and state["rollout"]["n"] == 44
    rows = train(PointToOrigin, PPOConfig(total_steps=600, eval_every=300, epochs=2),
                 run_dir=tmp_path, resume=True)
    assert [r["step"] for r in rows] == [600]


def test_a_resume_continues_the_partial_episode_in_the_rollout(tmp_path):
    # 290 steps: one update at 256, then 34 transitions of an episode at its 20th step
    # (episodes last 30). The resume replays that episode, and the rollout goes on as in a
    # run that never stopped: transition 33 is no episode's end.
    train(PointToOrigin, PPOConfig(total_steps=290, eval_every=290, epochs=2), run_dir=tmp_path)
    train(PointToOrigin, PPOConfig(total_steps=300, eval_every=300, epochs=2), run_dir=tmp_path,
          resume=True)
    resumed = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["rollout"]
    (tmp_path / "whole").mkdir()
    train(PointToOrigin, PPOConfig(total_steps=300, eval_every=300, epochs=2),
          run_dir=tmp_path / "whole")
    whole = torch.load(tmp_path / "whole" / "checkpoint.pt", weights_only=True)["rollout"]
    assert resumed["n"] == whole["n"] == 44 and resumed["ended"][33] == 0.0
    assert all(torch.equal(resumed[k], whole[k]) for k in Rollout.KEYS)


def test_a_checkpoint_from_before_exact_resumes_is_refused_by_the_resume_itself(tmp_path):
    # No "episode" record: there is no episode to replay, so no exact resume; train()
    # refuses it (the command refuses it earlier, tests/test_run_folder.py).
    train(PointToOrigin, PPOConfig(total_steps=290, eval_every=290, epochs=2), run_dir=tmp_path)
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    for key in ("episode", "window", "action_space"):
        del state[key]
    torch.save(state, tmp_path / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="written before resumes were exact"):
        train(PointToOrigin, PPOConfig(total_steps=300, eval_every=300, epochs=2),
              run_dir=tmp_path, resume=True)


def one_update(**options):
    """PPO after one update on a 32-step rollout of the toy task, and the update's stats."""
    torch.manual_seed(0)
    cfg = PPOConfig(rollout_steps=32, minibatch_size=16, epochs=10, hidden=(16, 16), **options)
    env, rng = PointToOrigin(), np.random.default_rng(0)
    agent, rollout = PPO(4, 2, cfg), Rollout(4, 2, 32)
    o, _ = env.reset(seed=0)
    while not rollout.full():
        a, logp = agent.act(o)
        o2, r, terminated, truncated, _ = env.step(a)
        rollout.store(o, a, r, o2, terminated, terminated or truncated, logp)
        o = env.reset()[0] if terminated or truncated else o2
    before = torch.cat([p.detach().clone().ravel() for p in agent.pi.parameters()])
    stats = agent.update(rollout, rng)
    after = torch.cat([p.detach().ravel() for p in agent.pi.parameters()])
    return stats, (after - before).norm().item()


def test_target_kl_stops_the_epochs_early():
    full, _ = one_update()
    early, _ = one_update(target_kl=1e-5, lr_pi=1e-2)
    assert full["epochs"] == 10 and 1 <= early["epochs"] < 10


def test_max_grad_norm_bounds_every_step():
    # Plain SGD moves θ by lr · g per step: with g clipped to 1e-3, 10 epochs of 2
    # minibatches move the policy by at most 20 · 0.1 · 1e-3.
    stats, moved = one_update(optimizer="sgd", lr_pi=0.1, max_grad_norm=1e-3)
    assert stats["grad_pi"] > 1e-3                      # the norm before the clip
    assert moved <= 20 * 0.1 * 1e-3 * (1 + 1e-5)
    _, unclipped = one_update(optimizer="sgd", lr_pi=0.1)
    assert unclipped > 10 * moved


def test_the_diagnostics_of_an_update_are_what_they_say():
    stats, _ = one_update()
    assert stats["approx_kl"] >= 0 and 0 <= stats["clip_frac"] <= 1
    assert stats["explained_variance"] <= 1 and stats["grad_pi"] > 0 and stats["grad_v"] > 0


# --- The authors' PPO (AUTHORS: Lapan's book code) -----------------------------------------------
def test_lapan_log_prob_by_hand_per_dimension():
    mu, log_std = torch.tensor([[0.2, -0.1]]), torch.tensor([np.log(0.5), 0.0])
    a = torch.tensor([[0.7, 0.3]])
    # exp(log σ) is taken as the variance v: −(μ − a)²/(2v) − ½ log(2π v), per dimension.
    by_hand = [-(0.5 ** 2) / (2 * 0.5) - 0.5 * np.log(2 * np.pi * 0.5),
               -(0.4 ** 2) / 2 - 0.5 * np.log(2 * np.pi)]
    assert lapan_log_prob(mu, log_std, a)[0].tolist() == pytest.approx(by_hand)


def test_lapan_log_prob_quirk_agrees_with_the_sampled_gaussian_only_at_sigma_one():
    mu, a = torch.zeros(1, 1), torch.tensor([[0.3]])
    sampled_with = lambda s: torch.distributions.Normal(0.0, s).log_prob(a).squeeze()
    at_one = lapan_log_prob(mu, torch.zeros(1), a).squeeze()
    torch.testing.assert_close(at_one, sampled_with(1.0))
    # At σ = 0.5 the agent samples from N(0, 0.5²) but the helper scores N(0, 0.5): the
    # density of a variance of 0.5, a standard deviation of 0.71.
    half = lapan_log_prob(mu, torch.tensor([float(np.log(0.5))]), a).squeeze()
    torch.testing.assert_close(half, sampled_with(0.5 ** 0.5))
    assert abs(half - sampled_with(0.5)) > 0.1
    # The clamp acts on the variance, in the first term only.
    tiny = lapan_log_prob(mu, torch.tensor([-20.0]), a).squeeze()
    assert tiny.item() == pytest.approx(-0.09 / 2e-3 - 0.5 * (np.log(2 * np.pi) - 20.0))


def test_lapan_ratio_and_clip_are_per_dimension():
    # Two dimensions, ratios 1.5 and 0.5: clipped per dimension to 1.2 and 0.8 (adv > 0:
    # min(1.5, 1.2) = 1.2, min(0.5, 0.8) = 0.5), mean 0.85. The joint ratio 0.75 gives 0.75.
    logp = torch.log(torch.tensor([[1.5, 0.5]]))
    assert loss_pi(logp, torch.zeros(1, 2), torch.ones(1), 0.2).item() == pytest.approx(-0.85)
    assert loss_pi(logp.sum(-1), torch.zeros(1), torch.ones(1), 0.2).item() == pytest.approx(-0.75)


def test_authors_actor_has_tanh_mu_sigma_one_and_stores_the_clipped_action():
    agent = PPO(4, 2, PPOConfig(hidden=(8,), **AUTHORS))
    assert torch.equal(agent.pi.log_std.detach(), torch.zeros(2))
    assert isinstance(agent.pi.mu[-1], torch.nn.Tanh)
    torch.manual_seed(0)
    actions = [agent.act(np.zeros(4, dtype=np.float32)) for _ in range(200)]
    assert max(np.abs(a).max() for a, _ in actions) == 1.0          # σ = 1: some are clipped
    a, logp = actions[0]
    expected = lapan_log_prob(agent.pi.mu(torch.zeros(4)), agent.pi.log_std, torch.as_tensor(a))
    assert logp == pytest.approx(expected.detach().numpy())        # of the stored action


def test_authors_advantages_are_normalised_over_the_rollout_and_minibatches_in_order(monkeypatch):
    seen = []
    monkeypatch.setattr(ppo_module, "loss_pi",
                        lambda logp, old, adv, eps: seen.append(adv.clone()) or (logp * 0).sum())
    cfg = PPOConfig(rollout_steps=8, minibatch_size=4, epochs=2, **AUTHORS)
    agent, rollout = PPO(2, 1, cfg), Rollout(2, 1, 8, 1)
    rng = np.random.default_rng(0)
    for t in range(8):
        o = np.full(2, float(t), dtype=np.float32)
        a, logp = agent.act(o)
        rollout.store(o, a, float(t), o, False, False, logp)
    agent.update(rollout, rng)
    assert len(seen) == 4
    torch.testing.assert_close(seen[0], seen[2])                     # in order, each epoch
    whole = torch.cat(seen[:2])
    assert whole.mean().item() == pytest.approx(0.0, abs=1e-6)       # over the rollout,
    assert whole.std().item() == pytest.approx(1.0, abs=1e-5)        # not per minibatch
    assert abs(seen[0].mean().item()) > 0.1


def test_authors_ppo_trains_the_toy_task_to_the_end():
    cfg = PPOConfig(total_steps=512, rollout_steps=128, eval_every=256, eval_episodes=2,
                    epochs=2, **AUTHORS)
    rows = train(PointToOrigin, cfg)
    assert [r["step"] for r in rows] == [256, 512]
    assert all(np.isfinite(r["eval_return"]) for r in rows)
