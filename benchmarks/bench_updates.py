"""Cost of one update step of each algorithm, with the paper's sizes, against two peers.

For DDPG and SAC (obs 6, action 8, batch 128, 500-400 hidden units, as on Laelaps):
  ours:   algos.ddpg.DDPG.update / algos.sac.SAC.update on batches from a ReplayBuffer;
  floor:  the same computation written as a bare PyTorch loop, no bookkeeping;
  SB3:    Stable-Baselines3's DDPG and SAC with the same sizes (an optional benchmark
          dependency: pip install stable-baselines3; skipped when missing). Its SAC is the
          later variant (no V network; fixed α here): with one Q it does less work than
          ours, with its default two Q networks about as much.
For PPO (rollout 256, 30 epochs, minibatch 64, 64-64 units): ours against its floor.

Figures per 1000 updates (PPO: per update of one rollout), best of `--repeats`.

Usage, from the repository root: python -m benchmarks.bench_updates [--threads N] [--updates N]
"""
import argparse
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn

from algos.core import ReplayBuffer, Rollout, mlp, soft_update
from algos.ddpg import DDPG, DDPGConfig
from algos.ppo import PPO, PPOConfig
from algos.sac import SAC, SACConfig, squashed_log_prob

OBS, ACT, BATCH, HIDDEN = 6, 8, 128, (500, 400)


def filled_buffer(rng):
    buf = ReplayBuffer(OBS, ACT, 10_000)
    for _ in range(2000):
        buf.store(rng.normal(size=OBS), rng.uniform(-1, 1, ACT), rng.normal(), rng.normal(size=OBS),
                  False)
    return buf


def timed(fn, n, repeats):
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn(n)
        best = min(best, time.perf_counter() - start)
    return best / n


# --- floors: the same maths, nothing else ----------------------------------------------------
def ddpg_floor(buf, rng):
    actor, critic = mlp([OBS, *HIDDEN, ACT], nn.ReLU, nn.Tanh), mlp([OBS + ACT, *HIDDEN, 1])
    actor_t, critic_t = mlp([OBS, *HIDDEN, ACT], nn.ReLU, nn.Tanh), mlp([OBS + ACT, *HIDDEN, 1])
    opt_pi, opt_q = torch.optim.Adam(actor.parameters(), 1e-4), torch.optim.Adam(critic.parameters(), 1e-3)

    def run(n):
        for _ in range(n):
            b = buf.sample(BATCH, rng)
            with torch.no_grad():
                q_next = critic_t(torch.cat([b["o2"], actor_t(b["o2"])], -1)).squeeze(-1)
                y = b["r"] + 0.99 * (1 - b["d"]) * q_next
            l_q = ((critic(torch.cat([b["o"], b["a"]], -1)).squeeze(-1) - y) ** 2).mean()
            opt_q.zero_grad()
            l_q.backward()
            opt_q.step()
            for p in critic.parameters():
                p.requires_grad_(False)
            l_pi = -critic(torch.cat([b["o"], actor(b["o"])], -1)).mean()
            opt_pi.zero_grad()
            l_pi.backward()
            opt_pi.step()
            for p in critic.parameters():
                p.requires_grad_(True)
            soft_update(actor_t, actor, 1e-3)
            soft_update(critic_t, critic, 1e-3)
    return run


def sac_floor(buf, rng):
    body = mlp([OBS, *HIDDEN], nn.ReLU, nn.ReLU)
    heads = nn.Linear(HIDDEN[-1], 2 * ACT)
    q, v, v_t = mlp([OBS + ACT, *HIDDEN, 1]), mlp([OBS, *HIDDEN, 1]), mlp([OBS, *HIDDEN, 1])
    opt_pi = torch.optim.Adam([*body.parameters(), *heads.parameters()], 1e-4)
    opt_q, opt_v = torch.optim.Adam(q.parameters(), 1e-3), torch.optim.Adam(v.parameters(), 1e-3)
    alpha = 1 / 150

    def pi(o):
        mu, log_std = heads(body(o)).chunk(2, -1)
        std = log_std.clamp(-20, 2).exp()
        u = mu + std * torch.randn_like(mu)
        return torch.tanh(u), squashed_log_prob(u, mu, std)

    def run(n):
        for _ in range(n):
            b = buf.sample(BATCH, rng)
            a_new, logp = pi(b["o"])
            with torch.no_grad():
                v_target = q(torch.cat([b["o"], a_new], -1)).squeeze(-1) - alpha * logp
                backup = b["r"] + 0.99 * (1 - b["d"]) * v_t(b["o2"]).squeeze(-1)
            l_v = 0.5 * ((v(b["o"]).squeeze(-1) - v_target) ** 2).mean()
            opt_v.zero_grad()
            l_v.backward()
            opt_v.step()
            l_q = 0.5 * ((q(torch.cat([b["o"], b["a"]], -1)).squeeze(-1) - backup) ** 2).mean()
            opt_q.zero_grad()
            l_q.backward()
            opt_q.step()
            for p in q.parameters():
                p.requires_grad_(False)
            l_pi = (alpha * logp - q(torch.cat([b["o"], a_new], -1)).squeeze(-1)).mean()
            opt_pi.zero_grad()
            l_pi.backward()
            opt_pi.step()
            for p in q.parameters():
                p.requires_grad_(True)
            soft_update(v_t, v, 1e-3)
    return run


def ppo_floor(rollout, rng):
    mu, v = mlp([OBS, 64, 64, ACT], nn.Tanh), mlp([OBS, 64, 64, 1], nn.Tanh)
    log_std = nn.Parameter(torch.full((ACT,), -0.5))
    opt_pi = torch.optim.Adam([*mu.parameters(), log_std], 1e-3)
    opt_v = torch.optim.Adam(v.parameters(), 1e-3)
    o, a = torch.as_tensor(rollout.o, dtype=torch.float32), torch.as_tensor(rollout.a, dtype=torch.float32)
    logp_old = torch.as_tensor(rollout.logp, dtype=torch.float32)
    adv, ret = torch.randn(256), torch.randn(256)

    def run(n):
        for _ in range(n):
            for _ in range(30):
                order = torch.as_tensor(rng.permutation(256))
                for k in range(0, 256, 64):
                    i = order[k:k + 64]
                    logp = torch.distributions.Normal(mu(o[i]), log_std.exp()).log_prob(a[i]).sum(-1)
                    ratio = torch.exp(logp - logp_old[i])
                    l_pi = -torch.min(ratio * adv[i], ratio.clamp(0.8, 1.2) * adv[i]).mean()
                    opt_pi.zero_grad()
                    l_pi.backward()
                    opt_pi.step()
                    l_v = ((v(o[i]).squeeze(-1) - ret[i]) ** 2).mean()
                    opt_v.zero_grad()
                    l_v.backward()
                    opt_v.step()
    return run


# --- Stable-Baselines3 -------------------------------------------------------------------------
class Dummy(gym.Env):
    """Only the spaces matter: SB3 builds its networks from them."""
    observation_space = gym.spaces.Box(-10, 10, (OBS,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (ACT,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(OBS, np.float32), {}


def sb3(kind, rng, n_critics=1):
    import stable_baselines3 as sb
    kwargs = dict(policy_kwargs=dict(net_arch=list(HIDDEN), n_critics=n_critics), batch_size=BATCH,
                  buffer_size=10_000, learning_starts=0, device="cpu")
    if kind == "sac":
        model = sb.SAC("MlpPolicy", Dummy(), ent_coef=1 / 150, **kwargs)
    else:
        model = sb.DDPG("MlpPolicy", Dummy(), **kwargs)
    for _ in range(2000):
        model.replay_buffer.add(rng.normal(size=(1, OBS)), rng.normal(size=(1, OBS)),
                                rng.uniform(-1, 1, (1, ACT)), rng.normal(size=1), np.zeros(1), [{}])
    model._setup_learn(0)
    return lambda n: model.train(gradient_steps=n, batch_size=BATCH)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    buf = filled_buffer(rng)
    n, rep = args.updates, args.repeats
    print(f"torch {torch.__version__}, {args.threads} thread(s); seconds per 1000 updates "
          f"(batch {BATCH}, {HIDDEN[0]}-{HIDDEN[1]} units)")

    ddpg = DDPG(OBS, ACT, DDPGConfig())
    sac = SAC(OBS, ACT, SACConfig())
    rows = [("DDPG", lambda k: [ddpg.update(buf.sample(BATCH, rng)) for _ in range(k)],
             ddpg_floor(buf, rng), "ddpg"),
            ("SAC", lambda k: [sac.update(buf.sample(BATCH, rng)) for _ in range(k)],
             sac_floor(buf, rng), "sac")]
    for name, ours, floor, kind in rows:
        t_ours, t_floor = timed(ours, n, rep), timed(floor, n, rep)
        try:
            t_sb3 = timed(sb3(kind, rng), n, rep)
            peer = f"SB3 {t_sb3 * 1e3:6.2f} s   ours/SB3 {t_ours / t_sb3:5.2f}"
            if kind == "sac":                      # SB3's default: two critics, min taken
                t_sb3_2 = timed(sb3(kind, rng, n_critics=2), n, rep)
                peer += f"   SB3 2 critics {t_sb3_2 * 1e3:6.2f} s   ours/that {t_ours / t_sb3_2:5.2f}"
        except ImportError:
            peer = "SB3 not installed"
        print(f"{name:5s} ours {t_ours * 1e3:6.2f} s   floor {t_floor * 1e3:6.2f} s   "
              f"ours/floor {t_ours / t_floor:5.2f}   {peer}")

    ppo = PPO(OBS, ACT, PPOConfig())
    rollout = Rollout(OBS, ACT, 256)

    def fill():
        for _ in range(256):
            o = rng.normal(size=OBS)
            a, logp = ppo.act(o)
            rollout.store(o, a, rng.normal(), rng.normal(size=OBS), False, False, logp)

    fill()
    floor = ppo_floor(rollout, rng)

    def ours(k):
        for _ in range(k):
            rollout.n = rollout.size              # the same collected data every time
            ppo.update(rollout, rng)

    k = max(1, n // 100)
    t_ours, t_floor = timed(ours, k, rep), timed(floor, k, rep)
    print(f"PPO   ours {t_ours:6.3f} s   floor {t_floor:6.3f} s per update of 256 steps "
          f"(30 epochs x 4 minibatches)   ours/floor {t_ours / t_floor:5.2f}")


if __name__ == "__main__":
    main()
