"""Leg kinematics of Laelaps II and the parallelogram that drives the knee.

Convention: the toe (x, y) is given in the hip frame O_H, x FORWARD (the walking
direction), y up, so a toe below the hip has y < 0. Angles are measured from the
downward vertical, positive when the link swings forward. Laelaps II's knees point
forward, ahead of the hip-toe line:

        hip o                      theta_hip:  femur angle to the vertical (here > 0)
            |\\  L1 = 0.25          theta_knee: tibia angle to the vertical (here < 0)
            | \\                                (= the knee-motor angle, below)
            |  o knee              theta = theta_knee - theta_hip:
            | /                                the relative knee angle
            |/  L2 = 0.35                      (0 = straight leg, < 0 = bent)
            o toe
        y (up)
        +---------> x (forward, the walking direction)

Trap: the authors' IK (toe4_ellipse_publisher.cpp) is written in the Gazebo model's
frame, whose x points BACKWARDS (that robot walks towards -x), with the + branch of the
square root. Read with x forward, the same formulas give knees pointing backwards: a
fore-aft mirror of the robot (docs/errata.md). Here x forward and the − branch: every
x and every angle is the authors' times −1, and the knee is where theirs is.

Forward kinematics:
    x =   L1 sin(theta_hip) + L2 sin(theta_knee)
    y = -(L1 cos(theta_hip) + L2 cos(theta_knee))

The knee motor sits on the body and drives the tibia through a parallelogram (rod
length = femur length), so the knee-motor angle is the tibia's absolute angle to the
body. An open-chain simulation has joints (q_hip, q_knee) instead:
    q_hip = theta_hip,  q_knee = theta_knee - theta_hip.
"""
import numpy as np

from robot.params import L1, L2


def leg_fk(theta_hip, theta_knee):
    """Toe position (x, y) in O_H from the hip- and knee-motor angles."""
    x = L1 * np.sin(theta_hip) + L2 * np.sin(theta_knee)
    y = -(L1 * np.cos(theta_hip) + L2 * np.cos(theta_knee))
    return x, y


def leg_ik(x, y):
    """Hip- and knee-motor angles (theta_hip, theta_knee) that put the toe at (x, y) in O_H.

    Law of cosines for the relative knee angle, with the knee bent forwards (theta <= 0):
        c = (x² + y² − L1² − L2²) / (2 L1 L2),   theta = atan2(−√(1 − c²), c)
        theta_hip  = atan2(y, x) − atan2(L2 sin theta, L1 + L2 cos theta) + π/2
        theta_knee = theta + theta_hip
    Raises ValueError if a point is out of reach (|c| > 1).
    """
    c = (x * x + y * y - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    if np.abs(c).max() > 1.0:   # .max(): a few us cheaper per tick than np.any
        reach = np.hypot(x, y)
        raise ValueError(
            f"toe target out of reach: (x, y) = ({np.round(x, 4).tolist()}, "
            f"{np.round(y, 4).tolist()}) m at distance {np.round(reach, 4).tolist()} m from "
            f"the hip; the leg reaches from {abs(L2 - L1):.2f} to {L1 + L2:.2f} m"
        )
    s = -np.sqrt(1.0 - c * c)                # the − branch: knee ahead of the hip-toe line
    theta = np.arctan2(s, c)
    theta_hip = np.arctan2(y, x) - np.arctan2(L2 * s, L1 + L2 * c) + 0.5 * np.pi
    return theta_hip, theta + theta_hip


# Parallelogram, angles: q_hip = theta_hip, q_knee = theta_knee − theta_hip
def motor_to_joint_angles(theta_hip, theta_knee):
    """Open-chain joint angles (q_hip, q_knee) from the motor angles."""
    return theta_hip, theta_knee - theta_hip


def joint_to_motor_angles(q_hip, q_knee):
    """Motor angles (theta_hip, theta_knee) from the open-chain joint angles."""
    return q_hip, q_hip + q_knee


# Parallelogram, torques by virtual work: τ_hm θ̇_h + τ_km θ̇_k = τ_hj q̇_h + τ_kj q̇_k
#   ⇒ τ_hip_joint = τ_hip_motor + τ_knee_motor,  τ_knee_joint = τ_knee_motor
def motor_to_joint_torques(tau_hip_motor, tau_knee_motor):
    """Open-chain joint torques that do the same work as the motor torques."""
    return tau_hip_motor + tau_knee_motor, tau_knee_motor


def joint_to_motor_torques(tau_hip_joint, tau_knee_joint):
    """Motor torques from the open-chain joint torques (inverse of the above)."""
    return tau_hip_joint - tau_knee_joint, tau_knee_joint
