"""Baseline policies for the slope task: what a learned policy has to beat.

Each is a function obs -> action in the env's action space [-1, 1]^8:

  - neutral:        every ellipse centre in the middle of its range, whatever it sees;
  - constant(a):    any other fixed action (benchmarks/bench_baselines.py searches 100);
  - yaw_feedback:   a hand-made feedback policy that uses only the observation.

The hand-made feedback steers with the legs' depth. Turned left (yaw ψ > 0), it pushes the
left toes deeper (y_c towards −0.55 m) and pulls the right ones up (towards −0.52 m), in
proportion to u = K ψ. The trunk then rolls to the right: the CoM shifts right and the
trot turns right, back to heading 0. With K = 25 the whole depth range is used from
|ψ| = 0.04 rad on: the steering is weak (a few hundredths of a rad/s), so it has to act
early and fully.
Laelaps II has no hip abduction and the planner fixes the stride, so leg depth is the
strongest steering the action offers; x_c differences steer much less (docs/env.md).
The gain was chosen by hand on the training ramp, on seeds that no table reports (a yaw
rate term made the trunk roll over more often than it helped).
"""
import numpy as np

# The baselines' validation returns on the episodes every training run validates on (10
# episodes, seeds 10,000-10,009 of Laelaps-Ramp10-v0; algos/training_run.py, VALIDATION_SEED),
# measured by python evaluate.py --policy neutral --episodes 10 --seed 10000 (and --policy
# feedback; tests/test_figures.py measures them again). A learning curve above the neutral
# line reacts to what the robot observes; one under it has not learnt to use it.
VALIDATION_LEVELS = {"neutral action, same 10 episodes": 2.855,
                     "hand-made feedback, same 10 episodes": 3.187}


def validation_levels(env_id, episodes):
    """VALIDATION_LEVELS for runs that validate on those episodes, else none."""
    return VALIDATION_LEVELS if (env_id, episodes) == ("Laelaps-Ramp10-v0", 10) else {}


YAW_GAIN = 25.0        # K: action units per rad of yaw
LEFT_Y, RIGHT_Y = [1, 5], [3, 7]     # action indices of y_c for LF, LH and for RF, RH


def neutral(obs):
    """Every centre in the middle of its range."""
    return np.zeros(8, dtype=np.float32)


def constant(action):
    """The policy that always plays `action`."""
    action = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
    return lambda obs: action


def yaw_feedback(obs, gain=YAW_GAIN):
    """Hand-made feedback: left legs deeper and right legs shorter in proportion to the yaw."""
    u = gain * obs[2]
    action = neutral(obs)
    action[LEFT_Y] -= u
    action[RIGHT_Y] += u
    return np.clip(action, -1.0, 1.0)


def random_constants(n, seed):
    """n constant actions drawn uniformly from the action box, reproducibly."""
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (n, 8)).astype(np.float32)

POLICIES = {"neutral": neutral, "feedback": yaw_feedback}
