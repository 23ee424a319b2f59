"""DDPG, SAC and PPO, one self-contained file each, plus algos/common.py.

ALGOS maps each name to its (config class, agent class, train function).
"""
from algos import ddpg, ppo, sac

ALGOS = {
    "ddpg": (ddpg.DDPGConfig, ddpg.DDPG, ddpg.train),
    "sac": (sac.SACConfig, sac.SAC, sac.train),
    "ppo": (ppo.PPOConfig, ppo.PPO, ppo.train),
}
