"""Laelaps II in PyBullet: one object owns one physics client and one robot.

Each physics tick (robot.tick; robot.run_by_ticks runs them in a row, robot.run is the same
loop at PyBullet's floor, fenced at the end of this file and held to it bit for bit):
    motor angles θ and speeds ω   <- joint states, through the parallelogram map
    motor torques τ_m              <- PID on (θ_target − θ), saturated, speed-limited
    joint torques τ_j              <- τ_m through the parallelogram (virtual work)
    spring force  F = −k s − c ṡ   on each leg's prismatic spring joint
    step the physics

PyBullet traps handled here:
  - Every joint comes with a velocity motor that holds it still; it is switched off
    once (force 0), or the torques below would fight it.
  - TORQUE_CONTROL lasts one stepSimulation call: motor torques and spring forces are
    sent before every tick. (With numSubSteps = n, one call applies the torque on all n
    sub-steps: it works, but holds the controller's output n ticks and so slows the
    control rate, which changes the gait; it is not used here.)
  - Bullet multiplies the two bodies' lateralFriction (Gazebo takes the smaller): the
    feet carry 1.0, so a surface's own value is the foot-ground coefficient
    (params.FOOT_LATERAL_FRICTION).
  - contactBreakingThreshold (setPhysicsEngineParameter) is a C global of the pybullet
    module, not a per-client setting: changing it for one robot changes every client
    in the process. It is left at its default here.
  - PyBullet's base position is the trunk's centre of mass, not the URDF link origin.
  - No global state: every call names this object's client, so several robots (several
    envs, a GUI and tests) live side by side in one process.
"""
import os
import sys

import numpy as np
import pybullet as p

from robot import params as P
from robot.kinematics import joint_to_motor_angles, leg_ik, motor_to_joint_angles
from robot.motor import MAX_SPEED, SPEED_TAPER, MotorPID
from robot.urdf import FEMUR_LINK_MASS, FOOT_LINK_MASS, FOOT_RADIUS, URDF_PATH

JOINT_KINDS = ("hip", "knee", "spring")
MOTOR_NAMES = tuple(f"{leg}_{kind}" for leg in P.LEG_NAMES for kind in ("hip", "knee"))
HIP_POSITIONS = np.array([[P.HIP_X_FRONT, P.HIP_Y_HALF_SPACING],
                          [P.HIP_X_FRONT, -P.HIP_Y_HALF_SPACING],
                          [P.HIP_X_HIND, P.HIP_Y_HALF_SPACING],
                          [P.HIP_X_HIND, -P.HIP_Y_HALF_SPACING]])   # (x, y) in the trunk frame


def parallelogram_matrix():
    """J (8 x 12) with θ_motors = J q_joints, built from robot.kinematics.

    Joints leg by leg (hip, knee, spring), motors leg by leg (hip, knee). By virtual work
    the joint torques of motor torques τ_m are Jᵀ τ_m (robot.kinematics explains both).
    """
    J = np.zeros((8, 12))
    for leg in range(4):
        for k, unit in enumerate(((1.0, 0.0), (0.0, 1.0))):       # a unit rate of hip, knee
            J[2 * leg:2 * leg + 2, 3 * leg + k] = joint_to_motor_angles(*unit)
    return J


J_PARALLELOGRAM = parallelogram_matrix()
# Spring rows of the joint vector: F = −k s − c ṡ on each spring joint, 0 elsewhere.
SPRING_K_ROWS = np.tile([0.0, 0.0, P.SPRING_K], 4)
SPRING_C_ROWS = np.tile([0.0, 0.0, P.SPRING_DAMPING], 4)
# Physics step and solver iterations. The authors' Gazebo world steps at 1 ms
# (params.PHYSICS_DT). 2.5 ms with 20 solver iterations keeps trotting speed, body height
# and the roll/pitch spread within 5 % of the 1 ms step with PyBullet's default 50
# iterations, at less than half the wall time; 4 ms, or 10 iterations, do not
# (benchmarks/bench_robot.py, docs/performance.md).
DEFAULT_PHYSICS_DT = 0.0025
SOLVER_ITERATIONS = 20


def com_reach(total_mass):
    """How far the whole robot's CoM can be from the trunk's, m (about 0.04).

    CoM − trunk CoM = Σ_legs m_leg (hip − trunk CoM) / M + Σ_links m_i (p_i − its hip) / M.
    The first sum is 0 when the trunk's CoM lies midway between four equal legs' hips (the
    facts file; its size is kept here all the same). In the second, each link's CoM is at
    most its chain's length from the hip: the femur's at FEMUR_COM, the tibia's within
    L1 + |TIBIA_COM|, the foot's within L1 + L2 + SPRING_TRAVEL (any spring position, with
    room for Bullet's soft joint limit). The env uses it to skip the CoM where the trunk's
    decides its checks alike.
    """
    hips = HIP_POSITIONS - np.array([P.TRUNK_COM_X, 0.0])
    legs = np.linalg.norm(P.LEG_MASS * hips.sum(axis=0))
    links = (FEMUR_LINK_MASS * P.FEMUR_COM + P.TIBIA_MASS * (P.L1 + np.hypot(*P.TIBIA_COM))
             + FOOT_LINK_MASS * (P.L1 + P.L2 + P.SPRING_TRAVEL))
    return float(legs + 4 * links) / total_mass


def add_flat_ground(client, friction=P.FRICTION):
    """A static infinite plane at z = 0; friction is the foot-ground coefficient. Returns its id."""
    shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    ground = p.createMultiBody(0, shape, physicsClientId=client)
    p.changeDynamics(ground, -1, lateralFriction=friction, physicsClientId=client)
    return ground


def display_problem():
    """Why a PyBullet window cannot open here, or None. Without this check,
    p.connect(p.GUI) with no X server prints "cannot connect to X server" and then hangs."""
    if sys.platform != "linux":
        return None
    display = os.environ.get("DISPLAY")
    if not display:
        return "DISPLAY is not set"
    host, _, number = display.partition(":")
    socket = f"/tmp/.X11-unix/X{number.split('.')[0]}"
    if host in ("", "unix") and not os.path.exists(socket):
        return f"DISPLAY={display} but there is no X server socket {socket}"
    return None


class Laelaps:
    """Laelaps II in its own PyBullet client (DIRECT by default, GUI on request)."""

    def __init__(self, gui: bool = False, physics_dt: float = DEFAULT_PHYSICS_DT,
                 solver_iterations: int = SOLVER_ITERATIONS):
        if not physics_dt > 0:
            raise ValueError(f"physics_dt must be positive, got {physics_dt!r}")
        if gui and (problem := display_problem()):
            raise RuntimeError(f"the PyBullet window needs a display: {problem}")
        self.physics_dt = physics_dt
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        c = self.client
        p.setGravity(0, 0, -P.GRAVITY, physicsClientId=c)
        # deterministicOverlappingPairs: Bullet solves contacts in the order of its cache of
        # overlapping body pairs, which otherwise keeps the history of earlier episodes. With
        # it off, reset(seed) after an episode near several terrain bodies (the downhill
        # start) gave a different episode than on a fresh env; sorted pairs give the same.
        p.setPhysicsEngineParameter(fixedTimeStep=physics_dt, numSolverIterations=solver_iterations,
                                    deterministicOverlappingPairs=1, physicsClientId=c)
        self.body = p.loadURDF(str(URDF_PATH), flags=p.URDF_USE_INERTIA_FROM_FILE,
                               physicsClientId=c)
        names = {p.getJointInfo(self.body, j, physicsClientId=c)[1].decode(): j
                 for j in range(p.getNumJoints(self.body, physicsClientId=c))}
        # Joint indices leg by leg: (hip, knee, spring) for LF, RF, LH, RH.
        self.joints = [names[f"{leg}_{kind}"] for leg in P.LEG_NAMES for kind in JOINT_KINDS]
        self.feet = [names[f"{leg}_spring"] for leg in P.LEG_NAMES]   # a joint's child link
        self.masses = np.array([p.getDynamicsInfo(self.body, link, physicsClientId=c)[0]
                                for link in range(-1, len(names))])
        self._links = list(range(len(names)))                  # every link but the base
        self._link_masses, self._total_mass = self.masses.tolist(), float(self.masses.sum())
        self.com_reach = com_reach(self._total_mass)
        p.setJointMotorControlArray(self.body, self.joints, p.VELOCITY_CONTROL,
                                    forces=[0.0] * len(self.joints), physicsClientId=c)
        for link in range(-1, len(names)):
            p.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0,
                             physicsClientId=c)
        for foot in self.feet:
            p.changeDynamics(self.body, foot, lateralFriction=P.FOOT_LATERAL_FRICTION,
                             contactStiffness=P.CONTACT_STIFFNESS,
                             contactDamping=P.CONTACT_DAMPING, physicsClientId=c)
        self.pid = MotorPID(physics_dt)
        self.motor_targets = np.zeros(8)
        self._tau = np.zeros(8)
        self.t = 0.0

    # --- set-up ------------------------------------------------------------------------
    def close(self):
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def standing_height(self, toe_y):
        """Trunk height above flat ground with the toes at depth toe_y (< 0), springs unloaded."""
        return -toe_y + FOOT_RADIUS

    def reset(self, toe_x=0.0, toe_y=-0.53, base_xyz=None, base_rpy=(0.0, 0.0, 0.0)):
        """Put the robot at rest, every toe at (toe_x, toe_y) in its hip frame.

        toe_x and toe_y may be floats or arrays of four (one per leg). By default the
        trunk is placed on flat ground at the height where the feet just touch it.
        """
        c = self.client
        toe_x = np.broadcast_to(np.asarray(toe_x, float), (4,))
        toe_y = np.broadcast_to(np.asarray(toe_y, float), (4,))
        theta = np.stack(leg_ik(toe_x, toe_y), axis=1)                 # (4, 2) motor angles
        q_hip, q_knee = motor_to_joint_angles(theta[:, 0], theta[:, 1])
        if base_xyz is None:
            base_xyz = (0.0, 0.0, self.standing_height(toe_y.min()) + 1e-3)
        orn = p.getQuaternionFromEuler(base_rpy)
        # PyBullet places the base by its centre of mass, TRUNK_COM_X (+0.01 m) along the
        # trunk's x axis from the URDF origin.
        com = np.array(base_xyz) + np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3) @ \
            np.array([P.TRUNK_COM_X, 0.0, 0.0])
        p.resetBasePositionAndOrientation(self.body, com, orn, physicsClientId=c)
        p.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        values = np.stack([q_hip, q_knee, np.zeros(4)], axis=1).ravel()
        for joint, value in zip(self.joints, values):
            p.resetJointState(self.body, joint, value, 0.0, physicsClientId=c)
        self.pid.reset()
        self.motor_targets = theta.ravel().copy()
        self._tau = np.zeros(8)
        self.t = 0.0

    # --- one tick, many ticks --------------------------------------------------------------
    @property
    def motor_torques(self):
        """The motor torques τ (8, leg by leg: hip, knee) of the last tick run, N·m; a copy."""
        return np.array(self._tau)

    def joint_states(self):
        """Joint positions q and velocities q̇ (12 each, leg by leg: hip, knee, spring)."""
        states = p.getJointStates(self.body, self.joints, physicsClientId=self.client)
        q, dq = np.array([s[:2] for s in states]).T
        return q, dq

    def tick(self, motor_targets=None):
        """One physics tick towards the given motor angles (8, leg by leg; default: the last)."""
        if motor_targets is not None:
            self.motor_targets = np.clip(motor_targets, -P.MOTOR_ANGLE_LIMIT, P.MOTOR_ANGLE_LIMIT)
        self.control()
        p.stepSimulation(physicsClientId=self.client)
        self.t += self.physics_dt

    def control(self):
        """Motor PID, parallelogram and springs: send this tick's joint torques."""
        q, dq = self.joint_states()
        theta, omega = J_PARALLELOGRAM @ q, J_PARALLELOGRAM @ dq      # motor angles and speeds
        self._tau = self.pid.torque(self.motor_targets, theta, omega)
        # Parallelogram by virtual work (τ_joints = Jᵀ τ_motors), plus the leg springs of
        # paper 2.2 applied explicitly: F = −k s − c ṡ.
        forces = J_PARALLELOGRAM.T @ self._tau - SPRING_K_ROWS * q - SPRING_C_ROWS * dq
        p.setJointMotorControlArray(self.body, self.joints, p.TORQUE_CONTROL,
                                    forces=forces.tolist(), physicsClientId=self.client)

    def run_by_ticks(self, motor_targets, every=0, until=None):
        """The control loop as it reads: one tick() (the numpy control()) per row of
        motor_targets, shape (n_ticks, 8). With `until`, until() is called after every
        `every` ticks and after the last; the loop stops at the first call that returns
        True. Returns the number of ticks run. run() does the same, faster."""
        for n, row in enumerate(motor_targets, 1):
            self.tick(row)
            if until is not None and (n % every == 0 or n == len(motor_targets)) and until():
                return n
        return len(motor_targets)

    def run(self, motor_targets, every=0, until=None):
        """What run_by_ticks does, at PyBullet's floor: the fast loop at the end of this file."""
        return run_fast(self, motor_targets, every, until)

    def set_toe_targets(self, toe_x, toe_y):
        """Aim every leg's toe at (toe_x, toe_y) in its hip frame, through the IK."""
        theta_hip, theta_knee = leg_ik(np.asarray(toe_x, float), np.asarray(toe_y, float))
        self.motor_targets = np.clip(np.stack([theta_hip, theta_knee], axis=1).ravel(),
                                     -P.MOTOR_ANGLE_LIMIT, P.MOTOR_ANGLE_LIMIT)

    # --- what the robot feels ------------------------------------------------------------------
    def base_pose(self):
        """Trunk position (of its URDF origin, the body centre) and quaternion (x, y, z, w)."""
        com, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.array(com) - rot @ np.array([P.TRUNK_COM_X, 0.0, 0.0]), np.array(orn)

    def trunk_com_rpy(self):
        """The trunk's CoM (world, m) and its roll, pitch, yaw (rad), as plain tuples."""
        com, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return com, p.getEulerFromQuaternion(orn)

    def rpy(self):
        """Roll, pitch, yaw of the trunk, rad."""
        _, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return np.array(p.getEulerFromQuaternion(orn))

    def angular_velocity(self):
        """Trunk angular velocity in the trunk's own frame (what an IMU measures), rad/s."""
        _, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        _, w = p.getBaseVelocity(self.body, physicsClientId=self.client)
        rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return rot.T @ np.array(w)

    def com(self):
        """Whole-robot centre of mass in the world frame, m: Σ m_i p_i / Σ m_i over the links.

        In plain floats: the env calls it every 10 ms, and numpy's conversion of 16 short
        tuples cost more than the sum itself.
        """
        base, _ = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        links = p.getLinkStates(self.body, self._links, physicsClientId=self.client)
        m = self._link_masses
        x, y, z = m[0] * base[0], m[0] * base[1], m[0] * base[2]
        for m_i, link in zip(m[1:], links):
            position = link[0]
            x, y, z = x + m_i * position[0], y + m_i * position[1], z + m_i * position[2]
        return np.array([x, y, z]) / self._total_mass

    def motor_angles(self):
        """Motor angles θ (8, leg by leg: hip, knee), rad."""
        return J_PARALLELOGRAM @ self.joint_states()[0]

    def spring_compression(self):
        """Compression s of each leg's spring (4), m."""
        return self.joint_states()[0][2::3]

    def foot_contacts(self, other=-1):
        """True for each foot touching another body (any, or the given one)."""
        kwargs = {} if other < 0 else {"bodyB": other}
        touching = {pt[3] for pt in p.getContactPoints(bodyA=self.body, physicsClientId=self.client,
                                                       **kwargs)}
        return np.array([foot in touching for foot in self.feet])


# === The fast loop ==============================================================================
# Laelaps.run_by_ticks, the readable loop above, in plain floats; everything from here to the
# end of the file is this one loop and its constants.
# Laelaps.run's speed limits, per motor, as plain floats: ω_max, the taper's width, and
# w_free, below which the headroom (ω_max − |ω|) / taper is exactly 1 in floats, so the cap
# is ±τ_max. It is one ulp under ω_max − taper: |ω| < w_free means ω_max − |ω| > taper
# before rounding, and so at least taper after it.
W_MAX = MAX_SPEED.tolist()
W_TAPER = [SPEED_TAPER * w for w in W_MAX]
W_FREE = [float(np.nextafter(w - w_t, 0.0)) for w, w_t in zip(W_MAX, W_TAPER)]


def run_fast(robot, motor_targets, every=0, until=None):
    """Laelaps.run: one tick per row of motor_targets, shape (n_ticks, 8), at PyBullet's floor.

    With `until`, until() is called after every `every` ticks and after the last; the
    run stops at the first call that returns True (t and motor_torques are current then,
    the PID's integral is written back at the end). Returns the number of ticks run.

    The arithmetic of control() followed by stepSimulation, step for step in the same
    order, in plain Python floats on the lists PyBullet returns: on arrays of 8 and 12
    numbers, numpy's cost per call, not the arithmetic, is most of control()'s time
    (docs/performance.md). control() stays the readable reference; tests/test_sim.py
    holds this loop to it bit for bit. Each motor m below is one entry of
    MotorPID.torque and limit_torque; the forces sent are Jᵀ τ − k s − c ṡ.
    """
    if until is not None and not every >= 1:
        raise ValueError(f"every must be a positive number of ticks, got {every!r}")
    rows = np.clip(motor_targets, -P.MOTOR_ANGLE_LIMIT, P.MOTOR_ANGLE_LIMIT)
    if len(rows) == 0:
        return 0
    pid, c, body, joints = robot.pid, robot.client, robot.body, robot.joints
    kp, ki, kd, dt, i_max = pid.kp, pid.ki, pid.kd, pid.dt, pid.integral_limit
    integral = pid.integral.tolist()
    w_max, w_taper, w_free = W_MAX, W_TAPER, W_FREE
    tau_max, k, damping = P.MAX_TORQUE, P.SPRING_K, P.SPRING_DAMPING
    tau = robot._tau = [0.0] * 8                     # motor_torques reads it, until() too
    get_states, set_torques, step = p.getJointStates, p.setJointMotorControlArray, \
        p.stepSimulation
    torque_control, tick_dt, t_sim = p.TORQUE_CONTROL, robot.physics_dt, robot.t
    rows, n, stopped = rows.tolist(), 0, False
    every = every if until is not None else len(rows)
    while n < len(rows) and not stopped:
        for row in rows[n:n + every]:                 # the ticks up to the next until()
            # Joint j = 3 leg + (0 hip, 1 knee, 2 spring): position q_j, rate dq_j.
            ((q0, dq0, _, _), (q1, dq1, _, _), (q2, dq2, _, _),
             (q3, dq3, _, _), (q4, dq4, _, _), (q5, dq5, _, _),
             (q6, dq6, _, _), (q7, dq7, _, _), (q8, dq8, _, _),
             (q9, dq9, _, _), (q10, dq10, _, _), (q11, dq11, _, _)) = \
                get_states(body, joints, physicsClientId=c)
            # Parallelogram: θ_hip = q_hip, θ_knee = q_hip + q_knee, and so the rates.
            thetas = (q0, q0 + q1, q3, q3 + q4, q6, q6 + q7, q9, q9 + q10)
            omegas = (dq0, dq0 + dq1, dq3, dq3 + dq4, dq6, dq6 + dq7, dq9, dq9 + dq10)
            for m in range(8):
                omega = omegas[m]
                # PID: e, the clamped integral, P e + I ∫e − D ω.
                e = row[m] - thetas[m]
                i_e = integral[m] + e * dt
                if i_e < -i_max:
                    i_e = -i_max
                elif i_e > i_max:
                    i_e = i_max
                integral[m] = i_e
                t = kp * e + ki * i_e - kd * omega
                # Saturation, and the taper of torque in the direction of motion.
                free = w_free[m]
                if -free < omega < free:
                    tau[m] = tau_max if t > tau_max else (-tau_max if t < -tau_max else t)
                    continue
                speed = omega if omega >= 0.0 else -omega    # abs(), without the call
                headroom = (w_max[m] - speed) / w_taper[m]
                headroom = 0.0 if 0.0 > headroom else headroom
                headroom = 1.0 if 1.0 < headroom else headroom
                capped = tau_max * headroom
                upper = capped if omega > 0.0 else tau_max
                lower = -capped if omega < 0.0 else -tau_max
                t = lower if lower > t else t
                tau[m] = upper if upper < t else t
            # τ_joints = Jᵀ τ_motors on hip and knee, the spring F = −k s − c ṡ.
            forces = [tau[0] + tau[1], tau[1], -k * q2 - damping * dq2,
                      tau[2] + tau[3], tau[3], -k * q5 - damping * dq5,
                      tau[4] + tau[5], tau[5], -k * q8 - damping * dq8,
                      tau[6] + tau[7], tau[7], -k * q11 - damping * dq11]
            set_torques(body, joints, torque_control, forces=forces, physicsClientId=c)
            step(physicsClientId=c)
            t_sim += tick_dt
        n = min(n + every, len(rows))
        if until is not None:
            robot.t = t_sim                              # what until() may look at
            stopped = until()
    pid.integral[:] = integral
    robot.motor_targets = np.array(rows[n - 1])
    robot.t = t_sim
    return n
