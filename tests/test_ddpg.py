"""DDPG (paper 3.2, eq. 5): losses by hand, OU noise, targets, learning, determinism, resume."""
import numpy as np
import pytest
import torch

from algos import ddpg
from algos.training_run import WALL_CLOCK
from algos.ddpg import DDPG, DDPGConfig, OUNoise, loss_pi, loss_q, train
from tests.toy_env import PointToOrigin, after_one_update

SMALL = dict(hidden=(64, 64), tau=0.005, eval_episodes=5)


class LinearQ(torch.nn.Module):
    """Q(s, a) = Σ s + 2 Σ a: simple enough to compute a loss by hand."""

    def forward(self, o, a):
        return o.sum(-1) + 2 * a.sum(-1)


class HalfPolicy(torch.nn.Module):
    """μ(s) = s / 2."""

    def forward(self, o):
        return 0.5 * o


def batch():
    return {"o": torch.tensor([[1.0], [2.0]]), "a": torch.tensor([[0.5], [-1.0]]),
            "r": torch.tensor([1.0, 0.0]), "o2": torch.tensor([[2.0], [4.0]]),
            "d": torch.tensor([0.0, 1.0])}


def test_critic_loss_is_the_td_error_squared_by_hand():
    # y = r + γ (1 − d) Q'(s', μ'(s')): sample 1: 1 + 0.9 (2 + 2·1) = 4.6; sample 2: 0 (done)
    # Q(s, a): 1 + 1 = 2 and 2 − 2 = 0  →  L = ((2 − 4.6)² + (0 − 0)²) / 2 = 3.38
    loss, _ = loss_q(HalfPolicy(), LinearQ(), LinearQ(), batch(), gamma=0.9)
    assert loss.item() == pytest.approx(3.38)


def test_actor_loss_is_minus_the_mean_q_of_the_actor_s_action():
    # −mean(Q(s, μ(s))) = −mean(1 + 2·0.5, 2 + 2·1) = −3
    assert loss_pi(HalfPolicy(), LinearQ(), batch())[0].item() == pytest.approx(-3.0)


def test_ou_noise_reverts_to_its_mean():
    noise = OUNoise(1, mu=0.0, theta=0.15, sigma=0.0, dt=1.0, rng=np.random.default_rng(0))
    noise.x[:] = 1.0
    values = [noise()[0] for _ in range(10)]
    np.testing.assert_allclose(values, 0.85 ** np.arange(1, 11))


def test_ou_noise_stationary_std_is_the_discretisation_s():
    noise = OUNoise(1, mu=0.0, theta=0.15, sigma=0.2, dt=1.0, rng=np.random.default_rng(0))
    samples = np.array([noise()[0] for _ in range(200_000)])
    assert samples.std() == pytest.approx(0.2 / np.sqrt(2 * 0.15 - 0.15 ** 2), rel=0.03)


def test_ou_reset_returns_the_state_to_mu():
    noise = OUNoise(3, mu=0.1, theta=0.15, sigma=0.2, dt=1.0, rng=np.random.default_rng(0))
    for _ in range(5):
        noise()
    noise.reset()
    np.testing.assert_array_equal(noise.x, 0.1)


@pytest.mark.lab4
def test_every_training_episode_starts_its_ou_noise_at_mu(monkeypatch):
    drawn_from = []                                  # the OU state before each draw

    class Recorded(OUNoise):
        def __call__(self):
            drawn_from.append(self.x.copy())
            return super().__call__()

    monkeypatch.setattr(ddpg, "OUNoise", Recorded)
    cfg = DDPGConfig(total_steps=20, eval_every=20, eval_episodes=1, update_after=10,
                     batch_size=8, hidden=(8,))
    train(lambda: PointToOrigin(max_steps=5), cfg)   # episodes of exactly 5 steps
    for episode, x in enumerate(drawn_from[::5]):
        assert np.all(x == cfg.ou_mu), (
            f"training episode {episode} starts with the OU state at {np.round(x, 2)}, not "
            f"μ = {cfg.ou_mu}: without noise.reset() when an episode ends, the drift of the "
            "last episode's noise carries into the next one, and its first actions are "
            "pushed the way the old noise had wandered")


def test_one_update_trains_the_networks_and_moves_the_targets_by_tau_only():
    cfg = DDPGConfig(hidden=(8, 8), tau=0.1)
    agent = DDPG(1, 1, cfg)
    targ_before = [p.clone() for p in agent.q_targ.parameters()]
    q_before = [p.clone() for p in agent.q.parameters()]
    agent.update(batch())
    for t0, t1, c1 in zip(targ_before, agent.q_targ.parameters(), agent.q.parameters()):
        assert t1.grad is None                               # no gradient reaches a target
        torch.testing.assert_close(t1, 0.9 * t0 + 0.1 * c1)
    assert any(not torch.equal(c0, c1) for c0, c1 in zip(q_before, agent.q.parameters()))


# The final return of seeds 0-4 under five kernel settings (docs/performance.md,
# "Numerics"): -5.1 to -12.8, against the -25 it must beat.
def test_ddpg_learns_the_toy_task():
    rows = train(PointToOrigin, DDPGConfig(total_steps=2000, eval_every=500, **SMALL))
    assert rows[-1]["eval_return"] > -25.0          # random policy: about -60, zero: -45


def test_same_seed_gives_identical_losses_and_returns():
    cfg = DDPGConfig(total_steps=600, eval_every=300, update_after=100, **SMALL)
    strip = lambda rows: [{k: v for k, v in r.items() if k not in WALL_CLOCK} for r in rows]
    assert strip(train(PointToOrigin, cfg)) == strip(train(PointToOrigin, cfg))


def test_resume_continues_from_the_checkpoint_and_appends(tmp_path):
    cfg = DDPGConfig(total_steps=400, eval_every=200, update_after=100, **SMALL)
    train(PointToOrigin, cfg, run_dir=tmp_path)
    longer = DDPGConfig(total_steps=600, eval_every=200, update_after=100, **SMALL)
    rows = train(PointToOrigin, longer, run_dir=tmp_path, resume=True)
    assert [r["step"] for r in rows] == [600]
    lines = (tmp_path / "progress.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in lines] == ["step", "200", "400", "600"]


def test_lillicraps_options_weight_decay_and_final_layer_init():
    agent = DDPG(4, 2, DDPGConfig(hidden=(16, 16), init_final=3e-3))
    for net in (agent.pi.mu, agent.q.q):
        last = [m for m in net if isinstance(m, torch.nn.Linear)][-1]
        assert last.weight.abs().max() <= 3e-3 and last.bias.abs().max() <= 3e-3

    def q_after_one_update(weight_decay):
        return after_one_update(lambda: DDPG(4, 2, DDPGConfig(hidden=(16, 16),
                                                              weight_decay=weight_decay)), "q")

    plain, stats = q_after_one_update(0.0)
    assert not torch.equal(plain, q_after_one_update(1e-2)[0])
    assert 0 <= stats["saturation"] <= 1 and stats["q_max"] >= stats["q_mean"]


def test_adabound_closes_in_on_the_final_lr_of_the_config():
    agent = DDPG(4, 2, DDPGConfig(hidden=(16, 16), optimizer="adabound", final_lr=0.01))
    assert agent.pi_opt.param_groups[0]["final_lr"] == 0.01


# --- The authors' DDPG (AUTHORS: mastns/Laelaps2_DDPG) ------------------------------------------
def test_authors_critic_joins_the_action_after_its_first_layer():
    critic = ddpg.QFunction(3, 2, (5, 4), action_layer="hidden")
    first, second = [m for m in critic.modules() if isinstance(m, torch.nn.Linear)][:2]
    assert first.in_features == 3 and second.in_features == 5 + 2
    o, a = torch.randn(6, 3), torch.randn(6, 2)
    h = torch.relu(first(o))
    by_hand = critic.q(torch.cat([h, a], dim=-1)).squeeze(-1)
    torch.testing.assert_close(critic(o, a), by_hand)
    # The paper's layout takes both at the input, and old checkpoints' keys are kept.
    assert set(ddpg.QFunction(3, 2, (5, 4)).state_dict()) == {f"q.{i}.{w}" for i in (0, 2, 4)
                                                          for w in ("weight", "bias")}


def test_authors_ddpg_stores_the_noisy_action_unclipped():
    agent = DDPG(2, 1, DDPGConfig(hidden=(8,), **ddpg.AUTHORS))
    o = np.zeros(2, dtype=np.float32)
    mu = agent.act(o)
    assert agent.act(o, noise=np.array([3.0])) == pytest.approx(mu + 3.0)
    paper = DDPG(2, 1, DDPGConfig(hidden=(8,)))
    assert paper.act(o, noise=np.array([3.0])) == pytest.approx([1.0])


def test_authors_ddpg_learning_rates_are_both_1e_4_and_it_trains():
    cfg = DDPGConfig(total_steps=400, eval_every=200, update_after=100, **SMALL, **ddpg.AUTHORS)
    assert (cfg.lr_pi, cfg.lr_q) == (1e-4, 1e-4)
    rows = train(PointToOrigin, cfg)
    assert [r["step"] for r in rows] == [200, 400]
    assert all(np.isfinite(r["eval_return"]) for r in rows)
