"""DDPG, SAC and PPO, one self-contained file each, built from the pieces in algos/core.py
(networks, buffer, soft update, optimizers), with their config checks in algos/config.py,
a training run's files on disk (progress.csv, checkpoints) in algos/disk.py, a run in
progress (signals, the exact resume, TrainingRun) in algos/training_run.py, and the
tests' fault hooks (a kill or a Ctrl-C at a chosen moment) in algos/faults.py.

ALGOS maps each name to its Algo: config class, agent class, train function, and the
fields the authors' code sets differently from the paper's equations (train.py --preset
authors).
"""
from typing import NamedTuple

from algos import ddpg, ppo, sac


class Algo(NamedTuple):
    config: type
    agent: type
    train: object
    authors: dict


ALGOS = {
    "ddpg": Algo(ddpg.DDPGConfig, ddpg.DDPG, ddpg.train, ddpg.AUTHORS),
    "sac": Algo(sac.SACConfig, sac.SAC, sac.train, sac.AUTHORS),
    "ppo": Algo(ppo.PPOConfig, ppo.PPO, ppo.train, ppo.AUTHORS),
}


def variant_label(algo, cfg):
    """algo, or "algo (authors' code)" when cfg sets every field of its --preset authors."""
    authors = ALGOS[algo].authors
    return f"{algo} (authors' code)" if all(getattr(cfg, k) == v for k, v in authors.items()) \
        else algo
