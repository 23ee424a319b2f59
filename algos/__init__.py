"""DDPG, SAC and PPO, one self-contained file each, plus algos/common.py."""
