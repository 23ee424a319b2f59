"""SAC with a V network ([18], paper 3.3): the squash correction, losses by hand, one full
update on CPU, learning, determinism, resume."""
import dataclasses

import numpy as np
import pytest
import torch

from algos.config import config_from_dict
from algos.training_run import WALL_CLOCK
from algos.sac import (AUTHORS, SAC, SACConfig, gaussian_sample, loss_pi, loss_pi_deterministic,
                       loss_q, loss_v, policy_regularization, squashed_log_prob, train)
from tests.toy_env import PointToOrigin, after_one_update, random_batch

SMALL = dict(hidden=(64, 64), tau=0.005, inv_alpha=20.0, eval_episodes=5)


@pytest.mark.lab5
def test_squashed_log_prob_is_the_change_of_variables_formula():
    # a = tanh(u): p_a(a) = p_u(u) / |da/du|, with da/du measured by finite differences.
    mu, std = torch.tensor([0.3, -1.0]), torch.tensor([0.5, 2.0])
    u = torch.tensor([0.7, -2.5], dtype=torch.float64)
    h = 1e-6
    dadu = (torch.tanh(u + h) - torch.tanh(u - h)) / (2 * h)
    log_pu = torch.distributions.Normal(mu.double(), std.double()).log_prob(u).sum()
    expected = log_pu - torch.log(dadu).sum()
    got = squashed_log_prob(u, mu.double(), std.double()).item()
    assert got == pytest.approx(expected.item(), rel=1e-6), (
        f"log π(a|s) = {got:.3f}, but the density of a = tanh(u) gives {expected.item():.3f}: "
        f"{log_pu.item():.3f} is the log density of u. tanh squeezes u's line into (-1, 1), so "
        "the density of a is that of u divided by |da/du| = 1 - tanh²(u): subtract "
        "Σ log(1 - tanh²(u_i)), or the entropy bonus rewards a policy for pushing u far into "
        "the flat ends of the tanh")


def test_squashed_log_prob_stays_finite_far_in_the_tails():
    u = torch.tensor([30.0, -30.0])
    assert torch.isfinite(squashed_log_prob(u, torch.zeros(2), torch.ones(2)))


class SumQ(torch.nn.Module):
    def forward(self, o, a):
        return o.sum(-1) + a.sum(-1)


class ConstV(torch.nn.Module):
    def __init__(self, c):
        super().__init__()
        self.c = c

    def forward(self, o):
        return torch.full(o.shape[:1], self.c)


BATCH = {"o": torch.tensor([[1.0], [2.0]]), "a": torch.tensor([[0.5], [-0.5]]),
         "r": torch.tensor([1.0, 2.0]), "o2": torch.zeros(2, 1), "d": torch.tensor([0.0, 1.0])}
A_NEW, LOGP_NEW = torch.tensor([[0.2], [0.4]]), torch.tensor([-1.0, 0.5])


def test_v_loss_regresses_to_q_minus_alpha_log_pi_by_hand():
    # targets: Q(s, ã) − α log π = (1.2 + 0.1, 2.4 − 0.05) = (1.3, 2.35) with α = 0.1
    # V = 1 everywhere → ½ mean((1 − 1.3)², (1 − 2.35)²) = ½ (0.09 + 1.8225) / 2
    loss, v = loss_v(ConstV(1.0), [SumQ()], BATCH, A_NEW, LOGP_NEW, alpha=0.1)
    assert v.tolist() == [1.0, 1.0]
    assert loss.item() == pytest.approx(0.5 * (0.09 + 1.8225) / 2)


@pytest.mark.lab5
def test_the_v_target_is_data_no_gradient_reaches_q():
    torch.manual_seed(0)
    agent = SAC(4, 2, SACConfig(hidden=(8,)))
    o = torch.randn(6, 4)
    a, logp = agent.pi(o)
    l_v, _ = loss_v(agent.v, agent.qs, {"o": o}, a.detach(), logp.detach(), 0.1)
    l_v.backward()
    reached = [name for name, p in agent.qs.named_parameters() if p.grad is not None]
    assert not reached, (
        f"J_V's backward filled the gradients of the Q network ({', '.join(reached)}): the "
        "target E[Q(s, a) − α log π(a|s)] is data for V and must be computed under "
        "torch.no_grad(). Here update() happens to zero Q's gradients before J_Q's backward, "
        "so it only costs time; with one optimizer for V and Q, or gradients accumulated "
        "over batches, Q would be trained towards V as well as towards its own backup")


def test_q_loss_regresses_to_the_soft_bellman_backup_by_hand():
    # backup = r + γ (1 − d) V'(s') = (1 + 0.9·3, 2) = (3.7, 2); Q(s, a) = (1.5, 1.5)
    loss, q = loss_q([SumQ()], ConstV(3.0), BATCH, gamma=0.9)
    assert q.tolist() == [1.5, 1.5]
    assert loss.item() == pytest.approx(0.5 * ((1.5 - 3.7) ** 2 + (1.5 - 2.0) ** 2) / 2)


def test_policy_loss_is_alpha_log_pi_minus_q_by_hand():
    # mean(α log π − Q(s, ã)) = mean(−0.1 − 1.2, 0.05 − 2.4)
    loss = loss_pi([SumQ()], BATCH, A_NEW, LOGP_NEW, alpha=0.1)
    assert loss.item() == pytest.approx(np.mean([-1.3, -2.35]))


def test_two_q_networks_take_the_minimum():
    class Plus(torch.nn.Module):
        def forward(self, o, a):
            return SumQ()(o, a) + 1.0
    one = loss_pi([SumQ()], BATCH, A_NEW, LOGP_NEW, alpha=0.1)
    two = loss_pi([Plus(), SumQ()], BATCH, A_NEW, LOGP_NEW, alpha=0.1)
    assert two.item() == pytest.approx(one.item())


@pytest.mark.parametrize("two_q", [False, True])
def test_one_full_update_runs_on_cpu_and_moves_only_what_it_should(two_q):
    # The paper's sizes; this is the update that fails on torch 2.x when ordered badly.
    cfg = SACConfig(two_q=two_q, tau=0.1)
    agent = SAC(6, 8, cfg)
    rng = torch.Generator().manual_seed(0)
    batch = {"o": torch.randn(128, 6, generator=rng), "a": torch.rand(128, 8, generator=rng) * 2 - 1,
             "r": torch.randn(128, generator=rng), "o2": torch.randn(128, 6, generator=rng),
             "d": torch.zeros(128)}
    before = {k: [p.clone() for p in getattr(agent, k).parameters()] for k in ("pi", "qs", "v", "v_targ")}
    stats = agent.update(batch)
    assert all(np.isfinite(v) for v in stats.values())
    for name in ("pi", "qs", "v"):
        assert any(not torch.equal(b, p) for b, p in zip(before[name], getattr(agent, name).parameters()))
    for b, p, v in zip(before["v_targ"], agent.v_targ.parameters(), agent.v.parameters()):
        assert p.grad is None
        torch.testing.assert_close(p, 0.9 * b + 0.1 * v)


@pytest.mark.lab5
def test_validation_plays_the_deterministic_action_tanh_of_the_mean():
    agent = SAC(2, 1, SACConfig(hidden=(8,)))
    o = np.array([0.3, -0.2], dtype=np.float32)
    h = agent.pi.body(torch.as_tensor(o))
    tanh_mu = torch.tanh(agent.pi.mu(h)).detach().numpy()
    assert agent.act(o, deterministic=True) == pytest.approx(tanh_mu)
    played = [agent.policy(o) for _ in range(3)]     # what validation and evaluate.py play
    assert all(a == pytest.approx(tanh_mu) for a in played), (
        f"agent.policy(o) played {np.round(np.ravel(played).astype(float), 3).tolist()} for one "
        f"o, not tanh(μ(s)) = {np.round(tanh_mu.astype(float), 3).tolist()}: a validation "
        "that samples measures the exploring policy, with its noise, and two validations of "
        "one policy disagree. The paper's curves are of the deterministic policy")


# The final return of seeds 0-4 under five kernel settings (docs/performance.md,
# "Numerics"): -4.2 to -5.8, far from the -25 it must beat.
def test_sac_learns_the_toy_task():
    rows = train(PointToOrigin, SACConfig(total_steps=2000, eval_every=500, **SMALL))
    assert rows[-1]["eval_return"] > -25.0          # random policy: about -60, zero: -45


def test_same_seed_gives_identical_losses_and_returns():
    cfg = SACConfig(total_steps=500, eval_every=250, update_after=100, **SMALL)
    strip = lambda rows: [{k: v for k, v in r.items() if k not in WALL_CLOCK} for r in rows]
    assert strip(train(PointToOrigin, cfg)) == strip(train(PointToOrigin, cfg))


def tensors(state, prefix=""):
    """Every tensor of a checkpoint, by its path: networks, optimizers, buffer, RNG states."""
    if isinstance(state, torch.Tensor):
        return {prefix: state}
    items = state.items() if isinstance(state, dict) else \
        enumerate(state) if isinstance(state, (list, tuple)) else ()
    return {k: v for key, value in items for k, v in tensors(value, f"{prefix}/{key}").items()}


def test_resume_restores_every_network_optimizer_and_buffer_tensor(tmp_path):
    # 300 steps, then a resume to 450, against 450 steps in one go (the OU-noise variant,
    # whose state is in the checkpoint too): every tensor of the two checkpoints is equal.
    resumed, whole = tmp_path / "resumed", tmp_path / "whole"
    resumed.mkdir(), whole.mkdir()
    config = dict(eval_every=150, update_after=100, explore="ou", **SMALL)
    train(PointToOrigin, SACConfig(total_steps=300, **config), run_dir=resumed)
    rows = train(PointToOrigin, SACConfig(total_steps=450, **config), run_dir=resumed,
                 resume=True)
    train(PointToOrigin, SACConfig(total_steps=450, **config), run_dir=whole)
    assert [r["step"] for r in rows] == [450]
    a, b = (tensors(torch.load(d / "checkpoint.pt", weights_only=True)) for d in (resumed, whole))
    assert a.keys() == b.keys() and any(k.startswith("/agent/pi_opt") for k in a)
    assert {"/buffer/o", "/noise/x", "/rngs/torch"} <= a.keys()
    different = [k for k in a if not torch.equal(a[k], b[k])]
    assert not different, f"after the resume, {different[:5]} differ from the run that never stopped"


def test_policy_regularization_by_hand_and_only_when_asked():
    mu, log_std = torch.tensor([1.0, 2.0]), torch.tensor([0.0, -2.0])
    # ½ · 0.1 · (mean(0, 4) + mean(1, 4)) = 0.05 · (2 + 2.5)
    assert policy_regularization(mu, log_std, 0.1).item() == pytest.approx(0.225)

    def policy(reg):
        return after_one_update(lambda: SAC(4, 2, SACConfig(hidden=(16, 16), policy_reg=reg)), "pi")

    plain, _ = policy(0.0)
    assert not torch.equal(plain, policy(1.0)[0])


# --- The SAC the authors' code ran (AUTHORS: Lapan's book code) ----------------------------------
def authors_agent(obs_dim=4, act_dim=2, **changes):
    return SAC(obs_dim, act_dim, SACConfig(hidden=(16, 16), **{**AUTHORS, **changes}))


@pytest.mark.lab5
def test_authors_sigma_is_one_and_no_update_changes_it():
    torch.manual_seed(0)
    agent = authors_agent()
    for _ in range(5):
        stats = agent.update(random_batch(n=32))
    assert torch.equal(agent.pi.log_std, torch.zeros(2)), (
        "log σ moved: in the authors' code it is a parameter that no loss reaches, so σ = 1 "
        "for the whole run and the policy's entropy cannot collapse")
    # The entropy logged is that of N(ã; tanh μ, 1) in 2 dimensions: 2 · ½ log(2πe) on
    # average, estimated from one batch of 32 samples.
    assert stats["entropy"] == pytest.approx(np.log(2 * np.pi * np.e), abs=0.6)
    assert stats["log_std"] == 0.0


def test_authors_actor_gradient_is_the_deterministic_policy_gradient_at_mu():
    # Eq. (5) of DDPG: ∇_θ J = −1/N Σ ∇_a Q1(s, a)|_{a = tanh μ(s)} ∇_θ tanh μ(s).
    torch.manual_seed(0)
    agent, batch = authors_agent(), random_batch(n=16)
    _, _, mu, _ = agent.pi.sample(batch["o"])
    params = [p for p in agent.pi.parameters() if p.requires_grad]
    got = torch.autograd.grad(loss_pi_deterministic(agent.qs[0], batch, mu), params,
                              retain_graph=True)
    a = torch.tanh(mu).detach().requires_grad_(True)
    dq_da, = torch.autograd.grad(agent.qs[0](batch["o"], a).sum(), a)
    expected = torch.autograd.grad(torch.tanh(mu), params, grad_outputs=-dq_da / len(a),
                                   retain_graph=True)
    for g, e in zip(got, expected):
        torch.testing.assert_close(g, e)
    # Q2 plays no part: doubling it changes nothing.
    with torch.no_grad():
        for p in agent.qs[1].parameters():
            p.mul_(2.0)
    again = torch.autograd.grad(loss_pi_deterministic(agent.qs[0], batch, mu), params)
    assert all(torch.equal(g, h) for g, h in zip(got, again))


@pytest.mark.lab5
def test_authors_v_target_takes_an_unsquashed_gaussian_sample_and_its_density():
    torch.manual_seed(0)
    mu, log_std = torch.full((20_000, 1), 2.0), torch.zeros(20_000, 1)
    a, logp = gaussian_sample(mu, log_std)
    outside = (a.abs() > 1).float().mean().item()
    assert outside > 0.4 and a.mean().item() == pytest.approx(np.tanh(2.0), abs=0.03), (
        f"{outside:.0%} of the V target's samples lie outside [-1, 1], and their mean is "
        f"{a.mean().item():.3f}, not tanh(2) = 0.964: the authors' code draws ã from "
        "N(tanh μ, σ²) and feeds it to Q as it is, unsquashed (at σ = 1 about half of the "
        "samples around 0.96 leave the box), scored by the Gaussian's density with no tanh "
        "correction. Squashing it would turn this target back into the paper's")
    expected = torch.distributions.Normal(torch.tanh(mu), 1.0).log_prob(a).sum(-1)
    torch.testing.assert_close(logp, expected)                       # no tanh correction
    # By hand, σ = e⁻¹: log N(ã; m, σ) = −½ ((ã − m)/σ)² − log σ − ½ log 2π.
    a, logp = gaussian_sample(mu[:3], torch.full((3, 1), -1.0))
    xi = ((a - np.tanh(2.0)) * np.e).squeeze(-1)
    torch.testing.assert_close(logp, -0.5 * xi ** 2 + 1.0 - 0.5 * float(np.log(2 * np.pi)))


def test_authors_v_target_uses_the_minimum_of_the_twin_q_networks():
    class Plus(torch.nn.Module):
        def forward(self, o, a):
            return SumQ()(o, a) + 1.0
    l_two, _ = loss_v(ConstV(1.0), [Plus(), SumQ()], BATCH, A_NEW, LOGP_NEW, alpha=0.1)
    l_one, _ = loss_v(ConstV(1.0), [SumQ()], BATCH, A_NEW, LOGP_NEW, alpha=0.1)
    assert l_two.item() == pytest.approx(l_one.item())


def test_authors_exploration_is_the_tanh_mean_plus_noise_clipped(monkeypatch):
    # explore="ou" in train(): with the noise held at one value and no update made, every
    # stored action is clip(tanh μ(s) + noise, −1, 1) of the agent's deterministic policy.
    import algos.sac as sac_module
    noise = np.array([0.25, -5.0])

    class HeldNoise:
        def __init__(self, *args):
            pass

        def __call__(self):
            return noise

        def reset(self):
            pass

    agents, stored = [], []
    monkeypatch.setattr(sac_module, "OUNoise", HeldNoise)
    monkeypatch.setattr(sac_module, "SAC", lambda *args: agents.append(SAC(*args)) or agents[0])
    monkeypatch.setattr(sac_module.ReplayBuffer, "store",
                        lambda buf, o, a, *rest: stored.append((o.copy(), a.copy())))
    train(PointToOrigin, SACConfig(total_steps=40, eval_every=40, update_after=100,
                                   **{**SMALL, **AUTHORS}))
    assert len(stored) == 40
    for o, a in stored:
        assert a == pytest.approx(np.clip(agents[0].policy(o) + noise, -1, 1))
    assert {a[1] for _, a in stored} == {-1.0}                  # the noise's −5, clipped


def test_each_authors_field_alone_changes_the_update_and_the_preset_is_a_valid_config():
    for name, network in (("actor_loss", "pi"), ("v_target", "v")):
        plain, _ = after_one_update(lambda: SAC(4, 2, SACConfig(hidden=(16, 16))), network)
        changed, _ = after_one_update(
            lambda: SAC(4, 2, SACConfig(hidden=(16, 16), **{name: AUTHORS[name]})), network)
        assert not torch.equal(plain, changed), name
    # A run folder made before these fields existed loads with the paper's forms.
    old = {k: v for k, v in dataclasses.asdict(SACConfig()).items() if k not in AUTHORS
           or k.startswith(("lr_", "two_q"))}
    assert config_from_dict(SACConfig, old) == SACConfig()


def test_authors_sac_runs_the_toy_task_with_sigma_fixed_at_one_throughout():
    cfg = SACConfig(total_steps=600, eval_every=300, update_after=100, **{**SMALL, **AUTHORS})
    rows = train(PointToOrigin, cfg)
    assert [r["log_std"] for r in rows] == [0.0, 0.0]
    assert all(np.isfinite(r["eval_return"]) for r in rows)
