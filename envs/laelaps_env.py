"""LaelapsEnv: Laelaps II trots up a ramp; the policy chooses the toe-trajectory centres.

The MDP of the paper's section 3.1. Where the paper is silent, the authors' earlier code
(mastns/Laelaps2_DDPG, training_system/scripts/laelaps_env_ellipse.py) is followed; see
docs/env.md for every choice.

Observation (6, float32), from the trunk:
    | index | quantity                                  | unit  |
    | 0-2   | roll, pitch, yaw                          | rad   |
    | 3-5   | roll, pitch, yaw rates (trunk-frame gyro) | rad/s |

Action (8, in [-1, 1]): the ellipse centres [x_c1, y_c1, ..., x_c4, y_c4] in each leg's
hip frame, legs in the order LF, RF, LH, RH:
    x_c = 0.1 · a_x              ∈ [-0.1, 0.1] m      (paper 3.1)
    y_c = -0.535 + 0.015 · a_y   ∈ [-0.55, -0.52] m   (paper 3.1)
(y_c_range=(-0.55, -0.50): the authors' code's range, -0.525 + 0.025 · a_y.)
Finite values outside [-1, 1] are clipped; non-finite values or a wrong shape raise.

One step holds the action for `action_duration` s of simulated time (1 s, as in the
authors' code); at every physics tick the planner (eqs. 1-3), the leg IK and the motor
PIDs run (robot/sim.py).

Reward, eq. (4), from the whole robot's CoM:
    r = w_f (x_t − x_{t−1}) − w_d (y_t − y_{t−1}),   w_f = 1, w_d = 2
With reward="authors", the authors' code's (laelaps_env_ellipse.py, reward()):
    r = w_f (|x_t| − |x_{t−1}|) / cos(ramp pitch) − w_d (|y_t| − |y_{t−1}|),
a change of the distance from the centre line, not of y itself; their −1 when the IK
fails never occurs here, as every action of the box is within the legs' reach (tested).

Terminated when |roll| > 0.3, |pitch| > 0.3 + |ground pitch|, |yaw| > 0.2 rad, |y| > 0.2 m,
the physics state is not finite, or the goal is reached (the CoM has come
`goal_distance` m forward: 3.2 m on the training ramp). Checked every 10 ms inside the
step, as in the authors' env: the step ends at the tick a condition is first met.
Truncated by the time limit of the registration (gymnasium's TimeLimit).

Reset: the authors' drop into the trot from toes at (0, -0.58), with the start's heading,
placement and trot phase drawn from self.np_random (docs/env.md: why each).

Rendering (render_mode="rgb_array"): render() returns the frame of the current state from
`camera` (envs/camera.py: "side", the default, or "chase"), `frame_size` pixels;
metadata["render_fps"] is one frame per step, 1 / action_duration, so that one render()
per step plays in real time (gymnasium's RecordVideo). With `frame_every` (s of simulated
time), each step also takes frames inside itself, every frame_every s, and returns them in
info["frames"]: dicts of the image ("rgb"), the simulated time, the trunk's roll, pitch,
yaw and the pixels of the four ellipse centres. Taking them does not change the episode.
With render_mode="human" (the PyBullet window) the ellipse centres are drawn as debug
points, and each step takes its 1 s of wall time (real_time): the window shows the trot
at the speed it happens.
"""
import math
import time
from numbers import Real

import gymnasium as gym
import numpy as np
import pybullet as p

from envs import camera as cameras
from envs.gait import TROT, trot_targets
from envs.terrain import SCENARIOS, build_terrain
from robot.params import LEG_NAMES
from robot.sim import DEFAULT_PHYSICS_DT, HIP_POSITIONS, SOLVER_ITERATIONS, Laelaps

# Action bounds of the paper, section 3.1, and the authors' code's y_c range
# (laelaps_env_ellipse.py: y_low = -0.55, y_high = -0.50).
X_C_RANGE = (-0.1, 0.1)
Y_C_RANGE = (-0.55, -0.52)
AUTHORS_Y_C_RANGE = (-0.55, -0.50)
# Termination thresholds of the authors' earlier code.
MAX_ROLL, MAX_PITCH_OVER_SLOPE, MAX_YAW, MAX_LATERAL = 0.3, 0.3, 0.2, 0.2
# Termination is checked inside the step, as in the authors' env (its loop checks at every
# iteration within the 1 s step): every TERMINATION_CHECK_EVERY s of simulated time.
TERMINATION_CHECK_EVERY = 0.01
# The authors' reset [earlier code]: the robot at its spawn pose with every toe at
# (0, -0.58) in its hip frame, dropped into the trot after about 10 ms.
SPAWN_TOE = (0.0, -0.58)
DROP_TIME = 0.01
# What a real start varies, uniform [chosen here; docs/env.md gives the reasons]: the robot
# is set down by hand at the foot of the ramp, so its heading (rad), lateral and forward
# position (m) are off by a little; and the trot begins at an arbitrary phase of its period
# (in the authors' set-up the spawn and the planner's clock are separate ROS nodes).
INIT_YAW_NOISE, INIT_Y_NOISE, INIT_X_NOISE = 0.1, 0.05, 0.01
OBS_LIMIT = np.array([np.pi] * 3 + [100.0] * 3, dtype=np.float32)
GOAL_MARK_HEIGHT = 0.4   # m: the goal line a video draws, from the ground up [chosen here]


# Middle and half-width of each centre coordinate's range: x_c = mid + half · a.
X_MID, X_HALF = np.mean(X_C_RANGE), np.ptp(X_C_RANGE) / 2
Y_MID, Y_HALF = np.mean(Y_C_RANGE), np.ptp(Y_C_RANGE) / 2


def _mid_half(y_c_range):
    return (Y_MID, Y_HALF) if y_c_range == Y_C_RANGE else (np.mean(y_c_range),
                                                           np.ptp(y_c_range) / 2)


def action_to_centres(action, y_c_range=Y_C_RANGE):
    """Map an action in [-1, 1]^8 to (x_c, y_c), four centres each, m."""
    a = np.asarray(action, dtype=float).reshape(4, 2)
    y_mid, y_half = _mid_half(y_c_range)
    return X_MID + X_HALF * a[:, 0], y_mid + y_half * a[:, 1]


def centres_to_action(x_c, y_c, y_c_range=Y_C_RANGE):
    """The action that puts the four ellipse centres at (x_c, y_c): the inverse map."""
    y_mid, y_half = _mid_half(y_c_range)
    a = np.stack([(np.asarray(x_c) - X_MID) / X_HALF, (np.asarray(y_c) - y_mid) / y_half], axis=1)
    return np.clip(a.ravel(), -1.0, 1.0).astype(np.float32)


# Eq. (4): r = w_f (x_t − x_{t−1}) − w_d (y_t − y_{t−1})
# The authors' code: r = w_f (|x_t| − |x_{t−1}|) / cos(slope) − w_d (|y_t| − |y_{t−1}|)
def reward_terms(com, com_prev, w_f=1.0, w_d=2.0, variant="paper", slope=0.0):
    """The forward and drift terms of the reward (their sum is the reward)."""
    if variant == "paper":
        return w_f * (com[0] - com_prev[0]), -w_d * (com[1] - com_prev[1])
    return (w_f * (abs(com[0]) - abs(com_prev[0])) / math.cos(slope),
            -w_d * (abs(com[1]) - abs(com_prev[1])))


class LaelapsEnv(gym.Env):
    """Laelaps II on one of envs.terrain.SCENARIOS (see the module docstring).

    | argument          | default          | meaning                                        |
    | scenario          | "ramp10"         | terrain and goal (envs/terrain.py SCENARIOS)   |
    | action_duration   | 1.0              | s of simulated time one action is held         |
    | reward            | "paper"          | eq. (4) as printed, or "authors" (their code)  |
    | w_f, w_d          | 1.0, 2.0         | weights of the forward and drift terms         |
    | gait              | TROT             | the planner's timing and ellipse (GaitParams)  |
    | sample_every      | None             | s between info["samples"] (Figs. 6a, 6b)       |
    | render_mode       | None             | "rgb_array" (headless) or "human" (GUI)        |
    | physics_dt        | 2.5 ms           | PyBullet's time step (robot/sim.py)            |
    | solver_iterations | 20               | PyBullet's solver iterations (robot/sim.py)    |
    | y_c_range         | (-0.55, -0.52)   | the paper's, or the code's (-0.55, -0.50)      |
    | camera            | "side"           | render()'s camera, "side" or "chase"           |
    | frame_size        | (640, 360)       | frame width and height, pixels                 |
    | frame_every       | None             | s between frames inside a step, info["frames"] |
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 1}   # per instance below

    def __init__(self, scenario="ramp10", action_duration=1.0, reward="paper", w_f=1.0,
                 w_d=2.0, render_mode=None, gait=TROT, sample_every=None,
                 physics_dt=DEFAULT_PHYSICS_DT, solver_iterations=SOLVER_ITERATIONS,
                 y_c_range=Y_C_RANGE, camera="side", frame_size=(640, 360), frame_every=None):
        if scenario not in SCENARIOS:
            raise ValueError(f"unknown scenario {scenario!r}; choose one of {sorted(SCENARIOS)}")
        if reward not in ("paper", "authors"):
            raise ValueError(f"reward must be 'paper' or 'authors', got {reward!r}")
        if tuple(y_c_range) not in (Y_C_RANGE, AUTHORS_Y_C_RANGE):
            raise ValueError(f"y_c_range must be the paper's {Y_C_RANGE} or the authors' code's "
                             f"{AUTHORS_Y_C_RANGE}, got {y_c_range!r}")
        if not action_duration > 0:
            raise ValueError(f"action_duration must be positive, got {action_duration!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        if camera not in cameras.CAMERAS:
            raise ValueError(f"camera must be one of {cameras.CAMERAS}, got {camera!r}")
        if not (len(frame_size) == 2 and all(isinstance(n, int) and 16 <= n <= 4096
                                             for n in frame_size)):
            raise ValueError(f"frame_size must be (width, height), 16 to 4096 pixels each, "
                             f"got {frame_size!r}")
        if frame_every is not None and not (render_mode == "rgb_array" and frame_every > 0):
            raise ValueError(f"frame_every needs render_mode='rgb_array' and a positive "
                             f"number of s, got {frame_every!r} with {render_mode!r}")
        self.scenario = SCENARIOS[scenario]
        self.goal_distance = self.scenario.goal_distance
        self.action_duration, self.reward_variant = action_duration, reward
        self.w_f, self.w_d, self.gait = w_f, w_d, gait
        self.y_c_range = tuple(y_c_range)
        self.render_mode, self.sample_every = render_mode, sample_every
        self.camera, self.frame_size, self.frame_every = camera, tuple(frame_size), frame_every
        # One frame per step plays in real time (gymnasium's RecordVideo reads this).
        self.metadata = {**LaelapsEnv.metadata, "render_fps": 1.0 / action_duration}
        self.real_time, self._debug_points = render_mode == "human", -1
        self.observation_space = gym.spaces.Box(-OBS_LIMIT, OBS_LIMIT, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(8,), dtype=np.float32)

        self.robot = Laelaps(render_mode == "human", physics_dt, solver_iterations)
        build_terrain(self.robot.client, self.scenario)
        self.n_ticks = int(round(action_duration / self.robot.physics_dt))
        if self.n_ticks < 1:
            self.robot.close()
            raise ValueError(f"action_duration {action_duration!r} s is shorter than one physics "
                             f"tick of {self.robot.physics_dt} s")
        self.com_start = self.com_prev = np.zeros(3)
        self._x_clear, self._y_clear = -math.inf, MAX_LATERAL - self.robot.com_reach
        self.gait_phase = 0.0
        self._sliders = []
        self._centres = (np.full(4, SPAWN_TOE[0]), np.full(4, SPAWN_TOE[1]))   # what render draws

    # --- gymnasium API ---------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        """The authors' drop into the trot, from a start drawn by self.np_random.

        options={"start_yaw": ψ} sets the start heading to ψ rad instead of drawing it (the
        placement and the trot's phase are still drawn, with the same draws as without it):
        how the baselines depend on the heading error (benchmarks/bench_baselines.py).
        """
        super().reset(seed=seed)
        start_yaw = self._check_options(options)
        yaw = self.np_random.uniform(-INIT_YAW_NOISE, INIT_YAW_NOISE)
        yaw = yaw if start_yaw is None else start_yaw
        x = self.np_random.uniform(-INIT_X_NOISE, INIT_X_NOISE)
        y = self.np_random.uniform(-INIT_Y_NOISE, INIT_Y_NOISE)
        self.gait_phase = self.np_random.uniform(0.0, self.gait.T_traj)   # s into the period
        robot = self.robot
        toe_x, toe_y = SPAWN_TOE
        robot.reset(toe_x, toe_y, base_xyz=(x, y, robot.standing_height(toe_y) + 1e-3),
                    base_rpy=(0.0, 0.0, yaw))
        robot.set_toe_targets(np.full(4, toe_x), np.full(4, toe_y))
        for _ in range(int(round(DROP_TIME / robot.physics_dt))):
            robot.tick()
        robot.t = 0.0                          # the gait starts with the first step
        self._centres = (np.full(4, toe_x), np.full(4, toe_y))
        self.com_start = self.com_prev = robot.com()
        # _check_termination's bounds on the trunk's CoM, as plain floats (numpy scalars
        # would cost more than the comparisons).
        self._x_clear = float(self.com_start[0]) + self.goal_distance - robot.com_reach
        return self._observation(), self._info(self.com_start, (0.0, 0.0), None,
                                               np.full(4, toe_x), np.full(4, toe_y))

    def step(self, action):
        action = self._check_action(action)
        x_c, y_c = action_to_centres(action, self.y_c_range)
        self._centres = (x_c, y_c)
        robot = self.robot
        if self.render_mode == "human":
            self._show_centres()
        targets = trot_targets(robot.t + self.gait_phase, self.n_ticks, robot.physics_dt, x_c, y_c,
                               self.gait)
        com, obs, reason, samples, frames = self._run(targets)
        if reason == "physics" or not np.all(np.isfinite(obs)):
            # A physics blow-up ends the episode; it must never crash a training run.
            info = self._info(com, (0.0, 0.0), "physics", x_c, y_c, samples)
            return np.zeros(6, np.float32), 0.0, True, False, info
        slope = self.scenario.slope(com[0])
        terms = reward_terms(com, self.com_prev, self.w_f, self.w_d, self.reward_variant, slope)
        self.com_prev = com
        info = self._info(com, terms, reason, x_c, y_c, samples)
        if frames is not None:
            info["frames"] = frames
        return (np.clip(obs, -OBS_LIMIT, OBS_LIMIT), float(sum(terms)), reason is not None,
                False, info)

    def render(self):
        """The frame of the current state (height, width, 3), uint8; None unless rgb_array."""
        return self.frame()["rgb"] if self.render_mode == "rgb_array" else None

    def frame(self):
        """The current frame and what an overlay draws on it: {"rgb", "t" (s of simulated
        time), "rpy" (rad), "centres_px" (4, 2): the pixels (column, row) of the four
        ellipse centres, legs LF, RF, LH, RH; "goal_px" (2, 2): of the goal line's foot on
        the ground and of a point GOAL_MARK_HEIGHT above it, on the start's centre line}."""
        base, orn = self.robot.base_pose()
        rgb, (view, proj) = cameras.image(self.camera, base, self.frame_size, self.robot.client)
        x_goal = float(self.com_start[0]) + self.goal_distance
        ground = self.scenario.height(x_goal)
        goal = [(x_goal, self.com_start[1], ground), (x_goal, self.com_start[1],
                                                      ground + GOAL_MARK_HEIGHT)]
        return {"rgb": rgb, "t": self.robot.t, "rpy": self.robot.rpy(),
                "centres_px": cameras.project(self.centres_world(base, orn), view, proj,
                                              self.frame_size),
                "goal_px": cameras.project(goal, view, proj, self.frame_size)}

    def _show_centres(self):
        """The four ellipse centres as points in the PyBullet window (colours: LF red, RF
        blue, LH orange, RH green), replacing the last step's."""
        colours = (np.array(cameras.LEG_COLOURS) / 255).tolist()
        kwargs = {} if self._debug_points < 0 else {"replaceItemUniqueId": self._debug_points}
        self._debug_points = p.addUserDebugPoints(self.centres_world().tolist(), colours,
                                                  pointSize=8,
                                                  physicsClientId=self.robot.client, **kwargs)

    def centres_world(self, base=None, orn=None):
        """The four ellipse centres of the current step in the world frame (4, 3), m: each
        leg's (x_c, y_c) in its hip frame, the hips at HIP_POSITIONS in the trunk's."""
        if base is None:
            base, orn = self.robot.base_pose()
        x_c, y_c = self._centres
        local = np.c_[HIP_POSITIONS[:, 0] + x_c, HIP_POSITIONS[:, 1], y_c]
        return base + local @ np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3).T

    def close(self):
        self.robot.close()

    # --- driving by hand (render_mode="human") ---------------------------------------------
    def add_centre_sliders(self):
        """One GUI slider per ellipse centre coordinate, in metres, starting at neutral."""
        c = self.robot.client
        self._sliders = [(p.addUserDebugParameter(f"{leg} x_c", *X_C_RANGE, X_MID, physicsClientId=c),
                          p.addUserDebugParameter(f"{leg} y_c", *self.y_c_range,
                                                  np.mean(self.y_c_range), physicsClientId=c))
                         for leg in LEG_NAMES]

    def slider_action(self):
        """The action the sliders set (see centres_to_action)."""
        c = self.robot.client
        values = np.array([[p.readUserDebugParameter(s, physicsClientId=c) for s in pair]
                           for pair in self._sliders])
        return centres_to_action(values[:, 0], values[:, 1], self.y_c_range)

    def is_open(self):
        """False once the GUI window has been closed."""
        return p.isConnected(self.robot.client)

    # --- the pieces ---------------------------------------------------------------------------
    @staticmethod
    def _check_options(options):
        """The start heading that reset's options ask for, or None."""
        options = {} if options is None else dict(options)
        start_yaw = options.pop("start_yaw", None)
        if options:
            raise ValueError(f"unknown reset option(s) {sorted(options)}; the only one is 'start_yaw'")
        if start_yaw is not None and (isinstance(start_yaw, bool) or not isinstance(start_yaw, Real)
                                      or not abs(start_yaw) < MAX_YAW):
            raise ValueError(f"start_yaw must be a number of rad with abs below the yaw limit "
                             f"{MAX_YAW}, got {start_yaw!r}")
        return None if start_yaw is None else float(start_yaw)

    def _check_action(self, action):
        a = np.asarray(action, dtype=float)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        return np.clip(a, -1.0, 1.0)

    def _run(self, targets):
        """Run the step's ticks, checking termination every TERMINATION_CHECK_EVERY s.

        Returns the CoM, the observation and the termination reason (None if the step ran
        to its end) at the last tick run, with sample_every what Figs. 6a and 6b plot, and
        with frame_every the frames taken.
        """
        robot = self.robot
        check = max(1, int(round(TERMINATION_CHECK_EVERY / robot.physics_dt)))
        sample = None if self.sample_every is None else \
            max(1, int(round(self.sample_every / robot.physics_dt)))
        film = None if self.frame_every is None else \
            max(1, int(round(self.frame_every / robot.physics_dt)))
        chunk = math.gcd(check, *(n for n in (sample, film) if n is not None))
        samples = None if sample is None else {"t": [], "rpy": [], "com": [], "motor_torques": []}
        frames = None if film is None else []
        ticks, reason = 0, None
        wall_start, t_start = time.perf_counter(), robot.t

        def stop():
            """Called by robot.run every `chunk` ticks and after the last: True ends the step."""
            nonlocal ticks, reason
            ticks += chunk
            if samples is not None and ticks % sample == 0:
                samples["t"].append(robot.t)
                samples["rpy"].append(robot.rpy())
                samples["com"].append(robot.com())
                samples["motor_torques"].append(robot.motor_torques)
            if frames is not None and ticks % film == 0:
                frames.append(self.frame())
            if self.real_time:                 # wait for the wall clock to catch up
                time.sleep(max(0.0, wall_start + robot.t - t_start - time.perf_counter()))
            if ticks % check == 0 or ticks >= len(targets):
                reason = self._check_termination()
            return reason is not None

        robot.run(targets, chunk, stop)
        if samples is not None:
            samples = {key: np.array(value) for key, value in samples.items()}
        return robot.com(), self._observation(), reason, samples, frames

    def _observation(self):
        return np.concatenate([self.robot.rpy(), self.robot.angular_velocity()]).astype(np.float32)

    def _check_termination(self):
        """_termination_reason now, with the whole-robot CoM only where it could matter.

        The CoM's getLinkStates costs more than the rest of the check. The CoM lies within
        robot.com_reach (0.04 m) of the trunk's, so while the trunk's is finite and short of
        the bounds set at reset (the goal and the lateral limit, each less com_reach), and
        roll, pitch and yaw are within their limits (the pitch limit on flat ground, the
        lowest), no condition can be met. Only otherwise is the CoM computed, and the rule
        decides on it. (Chained comparisons are False for NaN, so NaN takes the rule's path.)
        """
        (x, y, z), (roll, pitch, yaw) = self.robot.trunk_com_rpy()
        if (-math.inf < x < self._x_clear and -self._y_clear <= y <= self._y_clear
                and -math.inf < z < math.inf and -MAX_ROLL <= roll <= MAX_ROLL
                and -MAX_PITCH_OVER_SLOPE <= pitch <= MAX_PITCH_OVER_SLOPE
                and -MAX_YAW <= yaw <= MAX_YAW):
            return None
        return self._termination_reason(self.robot.com(), (roll, pitch, yaw))

    def _termination_reason(self, com, rpy):
        """Why the episode ends with the whole robot's CoM at com and the trunk at rpy, or None."""
        roll, pitch, yaw = rpy
        x, y = float(com[0]), float(com[1])
        if not all(map(math.isfinite, (x, y, float(com[2]), roll, pitch, yaw))):
            return "physics"
        slope = self.scenario.slope(x)
        if x - self.com_start[0] >= self.goal_distance:
            return "goal"
        if abs(roll) > MAX_ROLL:
            return "roll"
        if abs(pitch) > MAX_PITCH_OVER_SLOPE + abs(slope):
            return "pitch"
        if abs(yaw) > MAX_YAW:
            return "yaw"
        if abs(y) > MAX_LATERAL:
            return "lateral"
        return None

    def _info(self, com, terms, reason, x_c, y_c, samples=None):
        info = {
            "com": com,
            "rpy": self.robot.rpy(),
            "reward_forward": terms[0],
            "reward_drift": terms[1],
            "distance": float(com[0] - self.com_start[0]),
            "reached_goal": reason == "goal",
            "termination_reason": reason,
            "motor_torques": self.robot.motor_torques,
            "toe_centres": np.stack([x_c, y_c], axis=1).ravel(),
            "t_sim": self.robot.t,
        }
        if samples is not None:
            info["samples"] = samples
        return info
