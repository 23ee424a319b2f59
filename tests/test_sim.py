"""Laelaps II in PyBullet: it is built as documented, stands, carries its load on the
springs, tracks its motor targets, trots, and keeps to its own physics client."""
import numpy as np
import pybullet as p
import pytest

from envs.baselines import yaw_feedback
from envs.gait import TROT, trot, trot_targets
from envs.laelaps_env import LaelapsEnv
from robot import params as P
from robot.kinematics import leg_ik
from robot.motor import limit_torque
from robot.sim import J_PARALLELOGRAM, MOTOR_NAMES, W_FREE, W_MAX, W_TAPER, Laelaps, \
    add_flat_ground
from robot.urdf import FOOT_RADIUS, FOOT_LINK_MASS

NEUTRAL_Y = -0.535                 # the middle of the paper's y_c range [-0.55, -0.52]


@pytest.fixture
def robot():
    r = Laelaps()
    add_flat_ground(r.client)
    yield r
    r.close()


def settle(robot, seconds, toe_x=0.0, toe_y=NEUTRAL_Y):
    robot.reset(toe_x, toe_y)
    robot.set_toe_targets(np.full(4, toe_x), np.full(4, toe_y))
    for _ in range(int(round(seconds / robot.physics_dt))):
        robot.tick()


def test_simulated_mass_is_the_published_total(robot):
    assert robot.masses.sum() == pytest.approx(P.TOTAL_MASS)


def test_simulated_trunk_inertia_is_the_published_one(robot):
    inertia = p.getDynamicsInfo(robot.body, -1, physicsClientId=robot.client)[2]
    assert inertia == pytest.approx(P.TRUNK_INERTIA)


def test_joint_limits_are_the_gazebo_models(robot):
    info = {p.getJointInfo(robot.body, j, physicsClientId=robot.client)[1].decode():
            p.getJointInfo(robot.body, j, physicsClientId=robot.client)[8:10] for j in robot.joints}
    assert info["LF_hip"] == pytest.approx((-P.MOTOR_ANGLE_LIMIT, P.MOTOR_ANGLE_LIMIT))
    assert info["RH_knee"] == pytest.approx(P.KNEE_JOINT_LIMITS)
    assert info["LH_spring"] == pytest.approx((0.0, P.SPRING_TRAVEL))


def in_trunk_frame(robot, world_point):
    """A world point in the trunk frame (origin at the trunk's URDF origin, x forward)."""
    origin, orn = robot.base_pose()
    rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    return rot.T @ (np.asarray(world_point) - origin)


def link_origin(robot, link):
    """World position of a link's URDF frame: for femur and tibia, their hip and knee joint."""
    return p.getLinkState(robot.body, link, computeForwardKinematics=True,
                          physicsClientId=robot.client)[4]


def test_every_knee_points_in_the_direction_the_robot_walks(robot):
    robot.reset(0.0, NEUTRAL_Y)
    start = robot.base_pose()[0]
    trace = trot(robot, 2.0, 0.0, NEUTRAL_Y)
    walked = in_trunk_frame(robot, trace["xyz"][-1]) - in_trunk_frame(robot, start)
    assert walked[0] > 0.5                           # the trot goes to the trunk's +x
    for leg in range(4):
        tibia = robot.feet[leg] - 1
        femur = tibia - 1
        hip, knee = in_trunk_frame(robot, link_origin(robot, femur)), \
            in_trunk_frame(robot, link_origin(robot, tibia))
        assert knee[0] - hip[0] > 0.05               # the knee sits ahead of its hip


def test_trunk_centre_of_mass_lies_midway_between_front_and_hind_hips(robot):
    robot.reset(0.0, NEUTRAL_Y)
    com, _ = p.getBasePositionAndOrientation(robot.body, physicsClientId=robot.client)
    hips = [in_trunk_frame(robot, link_origin(robot, robot.feet[leg] - 2)) for leg in range(4)]
    midway = (np.mean([h[0] for h in hips[:2]]) + np.mean([h[0] for h in hips[2:]])) / 2
    assert in_trunk_frame(robot, com)[0] == pytest.approx(midway, abs=1e-6)   # float32 links
    assert midway == pytest.approx(0.01)             # 0.30 ahead, 0.28 behind the origin


def test_whole_robot_com_stays_within_com_reach_of_the_trunks(robot):
    # The env skips the costly whole-robot CoM while the trunk's is com_reach from every
    # limit: that is exact only if no pose of the legs takes the CoM farther than this.
    assert 0.03 < robot.com_reach < 0.05             # the legs are 13 % of the mass
    rng, farthest = np.random.default_rng(0), 0.0
    for _ in range(300):
        rpy = rng.uniform(-np.pi, np.pi, 3)
        p.resetBasePositionAndOrientation(robot.body, rng.uniform(-1, 1, 3),
                                          p.getQuaternionFromEuler(rpy), physicsClientId=robot.client)
        for joint in robot.joints:
            low, high = p.getJointInfo(robot.body, joint, physicsClientId=robot.client)[8:10]
            margin = 0.02 * (high - low)             # a little past the soft limits
            p.resetJointState(robot.body, joint, rng.uniform(low - margin, high + margin),
                              physicsClientId=robot.client)
        trunk, _ = p.getBasePositionAndOrientation(robot.body, physicsClientId=robot.client)
        farthest = max(farthest, np.linalg.norm(robot.com() - np.array(trunk)))
    assert farthest <= robot.com_reach
    assert farthest > 0.5 * robot.com_reach          # the bound is not loose by much


def test_foot_ground_friction_is_the_product_bullet_uses(robot):
    # Bullet multiplies the two lateralFriction values; Gazebo took the smaller, 1.2.
    ground = add_flat_ground(robot.client)
    foot = p.getDynamicsInfo(robot.body, robot.feet[0], physicsClientId=robot.client)[1]
    floor = p.getDynamicsInfo(ground, -1, physicsClientId=robot.client)[1]
    assert foot * floor == pytest.approx(P.FRICTION)


def slides(friction, slope):
    """Does a block carrying the feet's friction slide down a plane of the given friction?"""
    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -P.GRAVITY, physicsClientId=client)
    plane = add_flat_ground(client, friction)
    tilt = p.getQuaternionFromEuler((0.0, -np.arctan(slope), 0.0))
    p.resetBasePositionAndOrientation(plane, (0, 0, 0), tilt, physicsClientId=client)
    # A flat block (0.2 x 0.2 x 0.04 m): it slides long before it could tip over.
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.1, 0.1, 0.02], physicsClientId=client)
    on_plane = p.multiplyTransforms((0, 0, 0), tilt, (0, 0, 0.02), (0, 0, 0, 1))[0]
    box = p.createMultiBody(1.0, shape, basePosition=on_plane, baseOrientation=tilt,
                            physicsClientId=client)
    p.changeDynamics(box, -1, lateralFriction=P.FOOT_LATERAL_FRICTION, physicsClientId=client)
    start = np.array(p.getBasePositionAndOrientation(box, physicsClientId=client)[0])
    for _ in range(500):
        p.stepSimulation(physicsClientId=client)
    moved = np.linalg.norm(np.array(p.getBasePositionAndOrientation(box, physicsClientId=client)[0])
                           - start)
    p.disconnect(client)
    return moved > 0.01


@pytest.mark.parametrize("friction", [P.FRICTION, P.RAMP_FRICTION])
def test_effective_friction_coefficient_is_the_surfaces_own(friction):
    # A block stays put on a slope whose tangent is below mu, and slides above it.
    assert not slides(friction, 0.9 * friction)
    assert slides(friction, 1.1 * friction)


def test_motor_names_go_leg_by_leg_hip_then_knee():
    assert MOTOR_NAMES[:4] == ("LF_hip", "LF_knee", "RF_hip", "RF_knee")


def test_motor_angles_follow_the_parallelogram(robot):
    robot.reset(0.03, -0.53)
    expected = np.stack(leg_ik(np.full(4, 0.03), np.full(4, -0.53)), axis=1).ravel()
    np.testing.assert_allclose(robot.motor_angles(), expected, atol=1e-9)


def test_joint_torques_are_the_transpose_of_the_angle_map():
    # Virtual work: θ = J q  ⇒  τ_joints = Jᵀ τ_motors (see robot/kinematics.py).
    tau_m = np.arange(1.0, 9.0)
    tau_j = J_PARALLELOGRAM.T @ tau_m
    np.testing.assert_allclose(tau_j[0::3], tau_m[0::2] + tau_m[1::2])     # hips
    np.testing.assert_allclose(tau_j[1::3], tau_m[1::2])                   # knees
    np.testing.assert_allclose(tau_j[2::3], 0.0)                           # springs


@pytest.mark.parametrize("toe_y", [-0.52, -0.55])
def test_robot_stands_three_seconds_at_the_height_the_kinematics_predict(robot, toe_y):
    settle(robot, 3.0, toe_y=toe_y)
    roll, pitch, _ = robot.rpy()
    assert abs(roll) < 0.05 and abs(pitch) < 0.05
    # Hip height: toe depth, plus the toe sphere, less the springs' static compression
    # projected on the vertical (the tibia leans by theta_knee).
    theta_knee = leg_ik(0.0, toe_y)[1]
    predicted = -toe_y + FOOT_RADIUS - robot.spring_compression().mean() * np.cos(theta_knee)
    assert robot.base_pose()[0][2] == pytest.approx(predicted, abs=0.02)
    assert robot.foot_contacts().all()


def contact_force_on_foot(robot, leg):
    """Total ground force on one foot (normal plus both friction directions), world frame."""
    force = np.zeros(3)
    for pt in p.getContactPoints(bodyA=robot.body, linkIndexA=robot.feet[leg],
                                 physicsClientId=robot.client):
        # Normals point from the other body (B) onto the foot (A).
        force += pt[9] * np.array(pt[7]) + pt[10] * np.array(pt[11]) + pt[12] * np.array(pt[13])
    return force


def test_springs_deflect_by_f_over_k_under_the_standing_load(robot):
    settle(robot, 3.0)
    s = robot.spring_compression()
    for leg in range(4):
        tibia = robot.feet[leg] - 1
        orn = p.getLinkState(robot.body, tibia, physicsClientId=robot.client)[1]
        axis = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)[:, 2]   # towards the knee
        # At rest the spring pushes the foot down with k s; the ground pushes it up.
        weight = np.array([0.0, 0.0, -FOOT_LINK_MASS * P.GRAVITY])
        f_axis = (contact_force_on_foot(robot, leg) + weight) @ axis
        assert s[leg] == pytest.approx(f_axis / P.SPRING_K, rel=0.10)
    total = sum(contact_force_on_foot(robot, leg)[2] for leg in range(4))
    assert total == pytest.approx(robot.masses.sum() * P.GRAVITY, rel=0.02)


def test_hip_step_in_the_air_settles_without_exceeding_fifty_newton_metres():
    robot = Laelaps(physics_dt=P.PHYSICS_DT)                # no ground: hung in the air
    robot.reset(0.0, NEUTRAL_Y, base_xyz=(0, 0, 1.0))
    p.createConstraint(robot.body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, 1.0],
                       physicsClientId=robot.client)
    targets = robot.motor_targets.copy()
    targets[0] += 0.3                                      # LF hip: a 0.3 rad step
    angles, torques = [], []
    for _ in range(600):
        robot.tick(targets)
        angles.append(robot.motor_angles()[0])
        torques.append(robot.motor_torques.copy())
    robot.close()
    angles, torques = np.array(angles), np.array(torques)
    assert np.abs(torques).max() <= P.MAX_TORQUE + 1e-9
    assert np.abs(torques[:, 0]).max() == pytest.approx(P.MAX_TORQUE)    # the step saturates
    assert angles[-100:] == pytest.approx(targets[0], abs=0.01)          # settled
    assert angles.max() - targets[0] < 0.1 * 0.3                         # overshoot < 10 %


def test_trot_on_flat_ground_for_ten_seconds(robot):
    robot.reset(0.0, NEUTRAL_Y)
    trace = trot(robot, 10.0, 0.0, NEUTRAL_Y)
    roll, pitch, yaw = trace["rpy"].T
    distance = trace["xyz"][-1, 0] - trace["xyz"][0, 0]
    assert np.abs(roll).max() < 0.3 and np.abs(pitch).max() < 0.3          # never fell
    assert trace["xyz"][:, 2].min() > 0.4
    assert distance / 10.0 >= 0.8 * TROT.v           # 0.91 measured; 0.62 with knees mirrored
    assert np.abs(yaw).max() < 0.2
    assert np.abs(trace["tau"]).max() <= P.MAX_TORQUE + 1e-9


def full_state(robot):
    """Everything the next tick depends on, and what it reports."""
    c = robot.client
    q, dq = robot.joint_states()
    base = p.getBasePositionAndOrientation(robot.body, physicsClientId=c)
    velocity = p.getBaseVelocity(robot.body, physicsClientId=c)
    return np.concatenate([q, dq, *base, *velocity, robot.motor_torques, robot.pid.integral,
                           robot.motor_targets, [robot.t]])


def test_fast_run_is_tick_bit_for_bit_over_a_five_second_trot():
    fast, readable = Laelaps(), Laelaps()
    for robot in (fast, readable):
        add_flat_ground(robot.client)
        robot.reset(0.0, NEUTRAL_Y)
    n = int(round(5.0 / fast.physics_dt))
    targets = trot_targets(0.0, n, fast.physics_dt, np.zeros(4), np.full(4, NEUTRAL_Y))
    for k in range(0, n, 40):                       # chunks, as the env runs them
        fast.run(targets[k:k + 40])
        readable.run_by_ticks(targets[k:k + 40])
        np.testing.assert_array_equal(full_state(fast), full_state(readable))
    assert np.abs(fast.motor_torques).max() > 0.0
    fast.close()
    readable.close()


def test_below_w_free_limit_torque_only_saturates_as_the_fast_loop_assumes():
    # Laelaps.run skips the speed taper while |ω| < W_FREE: there limit_torque must give
    # exactly the saturated torque, up to the last float below W_FREE.
    rng = np.random.default_rng(0)
    for m in range(8):
        speeds = np.append(rng.uniform(0.0, W_FREE[m], 2000), np.nextafter(W_FREE[m], 0.0))
        omega = np.zeros((2 * len(speeds), 8))
        omega[:, m] = np.concatenate([speeds, -speeds])
        tau = rng.uniform(-2.0, 2.0, omega.shape) * P.MAX_TORQUE
        tau[:, m] = 2.0 * P.MAX_TORQUE * np.sign(omega[:, m])     # along the motion: tapered
        limited = limit_torque(tau, omega)
        np.testing.assert_array_equal(limited, np.clip(tau, -P.MAX_TORQUE, P.MAX_TORQUE))
        assert W_FREE[m] == pytest.approx(W_MAX[m] - W_TAPER[m], rel=1e-15)   # not loose
        # At the taper's start the cap falls below τ_max for torque along the motion.
        omega[:, m] = W_MAX[m] - 0.5 * W_TAPER[m]
        assert limit_torque(tau, omega)[0, m] == pytest.approx(0.5 * P.MAX_TORQUE)


def test_fast_run_is_tick_bit_for_bit_over_a_ramp_episode():
    fast, readable = LaelapsEnv("ramp10"), LaelapsEnv("ramp10")
    readable.robot.run = readable.robot.run_by_ticks
    obs, _ = fast.reset(seed=50_001)
    assert np.array_equal(obs, readable.reset(seed=50_001)[0])
    for _ in range(30):
        step = fast.step(yaw_feedback(obs))
        twin = readable.step(yaw_feedback(obs))
        obs = step[0]
        np.testing.assert_array_equal(obs, twin[0])
        assert step[1:4] == twin[1:4]                  # reward, terminated, truncated
        np.testing.assert_array_equal(step[4]["com"], twin[4]["com"])
        np.testing.assert_array_equal(full_state(fast.robot), full_state(readable.robot))
        if step[2]:
            break
    assert step[4]["termination_reason"] == "goal"     # a whole climb, steered
    fast.close()
    readable.close()


def test_two_robots_in_two_clients_do_not_interfere():
    alone = Laelaps()
    add_flat_ground(alone.client)
    alone.reset(0.0, NEUTRAL_Y)
    reference = np.concatenate([trot(alone, 0.1, 0.0, NEUTRAL_Y)["xyz"] for _ in range(10)])
    alone.close()

    a, b = Laelaps(), Laelaps()
    add_flat_ground(a.client)                 # b has no ground: it falls, a must not care
    a.reset(0.0, NEUTRAL_Y)
    b.reset(0.05, -0.52)
    trace_a = []
    for _ in range(10):
        trace_a.append(trot(a, 0.1, 0.0, NEUTRAL_Y)["xyz"])
        b.tick(np.zeros(8))
    np.testing.assert_array_equal(np.concatenate(trace_a), reference)
    assert a.client != b.client
    a.close()
    b.close()
