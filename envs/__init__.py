"""Laelaps II on ramps: the gymnasium env, its scenarios, and the gait chain.

`import envs` registers one env id per scenario (the same class, LaelapsEnv):

    | id                       | scenario   | time limit (steps of 1 s) |
    | Laelaps-Ramp10-v0        | ramp10     | 30 (training, paper 4.1)  |
    | Laelaps-VaryingRamp-v0   | varying    | 45 (Fig. 5b, 5c)          |
    | Laelaps-LongRamp-v0      | long       | 60 (Fig. 6)               |
    | Laelaps-Flat-v0          | flat       | 30                        |
    | Laelaps-Ramp15-v0        | ramp15     | 30                        |
    | Laelaps-Downhill10-v0    | downhill10 | 30                        |
    | Laelaps-Ramp10-Authors-v0| ramp10     | 30, the authors' code's reward and y_c range |

(ENV_OPTIONS: the constructor arguments an id adds to its scenario.)
"""
import gymnasium as gym
from gymnasium.envs.registration import register

import robot  # noqa: F401   first: it loads PyBullet without the line PyBullet prints
from envs.laelaps_env import AUTHORS_Y_C_RANGE, LaelapsEnv
from robot.params import LEG_NAMES

ENV_IDS = {
    "Laelaps-Ramp10-v0": ("ramp10", 30),
    "Laelaps-VaryingRamp-v0": ("varying", 45),
    "Laelaps-LongRamp-v0": ("long", 60),
    "Laelaps-Flat-v0": ("flat", 30),
    "Laelaps-Ramp15-v0": ("ramp15", 30),
    "Laelaps-Downhill10-v0": ("downhill10", 30),
    "Laelaps-Ramp10-Authors-v0": ("ramp10", 30),
}
ENV_OPTIONS = {"Laelaps-Ramp10-Authors-v0": {"reward": "authors", "y_c_range": AUTHORS_Y_C_RANGE}}

for _env_id, (_scenario, _steps) in ENV_IDS.items():
    register(id=_env_id, entry_point="envs.laelaps_env:LaelapsEnv",
             kwargs={"scenario": _scenario, **ENV_OPTIONS.get(_env_id, {})},
             max_episode_steps=_steps)



def registered_env_id(env_id):
    """env_id itself if it names an env registered in this process; ValueError otherwise.

    Trap: gym.make("some.module:Name-v0") imports some.module before it looks the id up,
    so an id read from a file (a run folder's config.json) could run any code beside it.
    This check is a dictionary lookup in gymnasium's registry and imports nothing: only the
    Laelaps ids above and gymnasium's own pass.
    """
    if not isinstance(env_id, str) or env_id not in gym.registry:
        raise ValueError(f"env {env_id!r} is not a registered env id (Laelaps ids: "
                         f"{', '.join(ENV_IDS)}); a run folder never imports code")
    return env_id


__all__ = ["ENV_IDS", "ENV_OPTIONS", "LEG_NAMES", "LaelapsEnv", "registered_env_id"]
