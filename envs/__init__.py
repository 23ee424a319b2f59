"""Laelaps II on ramps: the gymnasium env, its scenarios, and the gait chain.

`import envs` registers one env id per scenario (the same class, LaelapsEnv):

    | id                       | scenario   | time limit (steps of 1 s) |
    | Laelaps-Ramp10-v0        | ramp10     | 30 (training, paper 4.1)  |
    | Laelaps-VaryingRamp-v0   | varying    | 45 (Fig. 5b, 5c)          |
    | Laelaps-LongRamp-v0      | long       | 60 (Fig. 6)               |
    | Laelaps-Flat-v0          | flat       | 30                        |
    | Laelaps-Ramp15-v0        | ramp15     | 30                        |
    | Laelaps-Downhill10-v0    | downhill10 | 30                        |
"""
from gymnasium.envs.registration import register

from envs.laelaps_env import LaelapsEnv
from robot.params import LEG_NAMES

ENV_IDS = {
    "Laelaps-Ramp10-v0": ("ramp10", 30),
    "Laelaps-VaryingRamp-v0": ("varying", 45),
    "Laelaps-LongRamp-v0": ("long", 60),
    "Laelaps-Flat-v0": ("flat", 30),
    "Laelaps-Ramp15-v0": ("ramp15", 30),
    "Laelaps-Downhill10-v0": ("downhill10", 30),
}

for _env_id, (_scenario, _steps) in ENV_IDS.items():
    register(id=_env_id, entry_point="envs.laelaps_env:LaelapsEnv",
             kwargs={"scenario": _scenario}, max_episode_steps=_steps)

__all__ = ["ENV_IDS", "LEG_NAMES", "LaelapsEnv"]
