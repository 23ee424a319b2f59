"""Laelaps II parameters: every physical constant of the model, once, with its source.

Sources (see docs/paper-map.md and ../shared/reference/laelaps-facts.md):
  [paper]  Mastrogeorgiou et al., "Evaluating deep reinforcement learning algorithms
           for quadrupedal slope handling", section given with each value.
  [xacro]  mastns/Laelaps2_DDPG, xacro_model/laelaps_description/urdf/*.xacro
           (the authors' Gazebo model of Laelaps II).
  [ctrl]   mastns/Laelaps2_DDPG, xacro_model/laelaps_control/config/laelaps_control.yaml
  [world]  mastns/Laelaps2_DDPG, xacro_model/laelaps_gazebo/worlds/*.world
  [env]    mastns/Laelaps2_DDPG, training_system/scripts/laelaps_env_ellipse.py
  [derived] computed here from the values above.

Units: SI (m, kg, s, rad, N, Nm).
"""
import math

# --- Legs: order and names ------------------------------------------------------------
# The order used everywhere (actions, toe targets, motor arrays): left front, right
# front, left hind, right hind. The trot pairs the diagonals LF + RH and RF + LH.
LEG_NAMES = ("LF", "RF", "LH", "RH")

# --- Trunk ----------------------------------------------------------------------------
TRUNK_MASS = 40.0                      # kg [xacro]
TRUNK_INERTIA = (0.87, 1.23, 2.03)     # Ixx (roll), Iyy (pitch), Izz (yaw), kg m^2 [xacro]
TRUNK_SIZE = (0.6, 0.5, 0.1)           # collision box length x width x height, m [xacro]
# Trap: the Gazebo model walks towards its -x, so every fore-aft value of the xacro files
# changes sign here, where x points forward (robot/kinematics.py, docs/errata.md).
TRUNK_COM_X = 0.01                     # CoM 0.01 m AHEAD of the trunk centre, midway between
                                       # the hips (xacro com_pos = -0.01 with x backwards)

# Hip positions relative to the trunk origin, m [xacro]: front hips 0.30 ahead,
# hind hips 0.28 behind (0.58 apart), left-right spacing 0.40.
HIP_X_FRONT = 0.30
HIP_X_HIND = -0.28
HIP_Y_HALF_SPACING = 0.20

# --- Leg geometry -----------------------------------------------------------------------
L1 = 0.25   # femur (hip to knee), m [xacro; the authors' IK in toe4_ellipse_publisher.cpp]
L2 = 0.35   # effective knee-to-toe length used by the authors' IK, m [same]
# The parallelogram (rod = femur length, 0.05 m cranks [xacro]) makes the knee-motor angle
# equal to the tibia's absolute angle: robot/kinematics.py, no length of its own needed.

# --- Leg part masses, kg [xacro] ---------------------------------------------------------
TRANSMISSION_ARM_MASS = 0.244
FEMUR_MASS = 0.322
TIBIA_MASS = 0.583
FOOT_MASS = 0.185
ROD_MASS = 0.10
SPRING_PARTS_MASS = 2 * 0.05
LEG_MASS = (TRANSMISSION_ARM_MASS + FEMUR_MASS + TIBIA_MASS + FOOT_MASS + ROD_MASS
            + SPRING_PARTS_MASS)                 # 1.534 kg [derived]
TOTAL_MASS = TRUNK_MASS + 4 * LEG_MASS           # 46.1 kg [derived]

FEMUR_IZZ = 0.00302          # kg m^2, about the femur's own CoM [xacro]
FEMUR_COM = 0.109            # m down the femur from the hip [xacro]
TIBIA_IZZ = 0.00802          # kg m^2 [xacro]
TIBIA_COM = (-0.034, -0.113)  # m in the tibia frame (forward, up) from the knee [xacro: +0.034
                              # along its backward-pointing x]

# --- Leg spring: the "tendon-like part", a prismatic joint (paper section 2.2) ----------
SPRING_K = 26480.0           # N/m [paper 2.2]
SPRING_DAMPING = 0.1         # N s/m [xacro]
SPRING_TRAVEL = 0.05         # m; at rest on its upper limit, no preload [xacro]

# --- Joint limits (Gazebo model) [xacro] --------------------------------------------------
MOTOR_ANGLE_LIMIT = 1.25     # |hip motor| and |knee motor| angle, rad
KNEE_JOINT_LIMITS = (-1.57, 0.0)  # relative knee angle q_knee, rad (xacro 0 to 1.57, x backwards)

# --- Actuators (paper section 2.1) ---------------------------------------------------------
MAX_TORQUE = 50.0                          # Nm, hip and knee [paper 2.1]
MAX_SPEED_HIP = 75.0 * 2 * math.pi / 60    # 75 rpm = 7.85 rad/s [paper 2.1]
MAX_SPEED_KNEE = 55.0 * 2 * math.pi / 60   # 55 rpm = 5.76 rad/s [paper 2.1]

# PID position gains, the same on all eight motors [ctrl]
PID_P = 700.0
PID_I = 1.0
PID_D = 10.0

# --- Contact and physics [world] -----------------------------------------------------------
FRICTION = 1.2               # foot-ground Coulomb friction coefficient of the lab floor [world]
# Trap: Gazebo's ODE takes the SMALLER of the two surfaces' mu (1.2 on foot and ground: 1.2);
# Bullet MULTIPLIES the two bodies' lateralFriction (1.2 on both would be 1.44). So the feet
# carry 1.0 and every ground surface its foot-ground coefficient: the product is that
# coefficient, as in Gazebo for any surface no grippier than the foot's 1.2.
FOOT_LATERAL_FRICTION = 1.0
# A ramp is a board laid on the lab floor, with a surface of its own: foot-ramp coefficient
# 0.8, the value of the authors' 2-D model of Laelaps II [kostasmach/Laelaps-II-simulator].
RAMP_FRICTION = 0.8
CONTACT_STIFFNESS = 3e5      # N/m
CONTACT_DAMPING = 1e3        # N s/m
PHYSICS_DT = 0.001      # s, 1 kHz [world]; the simulation's default is robot.sim.DEFAULT_PHYSICS_DT
GRAVITY = 9.81               # m/s^2
