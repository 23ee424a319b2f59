"""A tiny continuous-control task for the algorithm tests: steer a point to the origin.

obs = (x, v) in the plane, action = acceleration in [-2, 2]^2 (a Box that is not [-1, 1],
so that action scaling is exercised), reward = -|x|^2 - 0.01 |a|^2 per step, 30 steps
an episode (truncation, never termination, unless the point leaves the box |x| > 3).
A random policy scores about -80; a good one about -10.
"""
import gymnasium as gym
import numpy as np
import torch


class PointToOrigin(gym.Env):
    def __init__(self, max_steps=30, dt=0.1):
        self.observation_space = gym.spaces.Box(-10.0, 10.0, shape=(4,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-2.0, 2.0, shape=(2,), dtype=np.float32)
        self.max_steps, self.dt = max_steps, dt

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-1.5, 1.5, 2)
        self.v = np.zeros(2)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        a = np.clip(action, -2.0, 2.0)
        self.v = self.v + a * self.dt
        self.x = self.x + self.v * self.dt
        self.t += 1
        reward = -float(self.x @ self.x) - 0.01 * float(a @ a)
        terminated = bool(np.abs(self.x).max() > 3.0)
        truncated = self.t >= self.max_steps
        return self._obs(), reward - (10.0 if terminated else 0.0), terminated, truncated, {}

    def _obs(self):
        return np.clip(np.concatenate([self.x, self.v]), -10, 10).astype(np.float32)


def random_batch(obs_dim=4, act_dim=2, n=8):
    """A replay batch of n random transitions of PointToOrigin's sizes, for one update."""
    return {"o": torch.randn(n, obs_dim), "a": torch.rand(n, act_dim) * 2 - 1,
            "r": torch.randn(n), "o2": torch.randn(n, obs_dim), "d": torch.zeros(n)}


def after_one_update(make_agent, network):
    """(agent.<network>'s parameters as one vector, the update's stats) after one update of
    make_agent() on a random batch, from torch seed 0: two options compared alike."""
    torch.manual_seed(0)
    agent = make_agent()
    stats = agent.update(random_batch())
    return torch.cat([p.detach().ravel() for p in getattr(agent, network).parameters()]), stats
