"""The eight motors of Laelaps II: a PID position loop each, then the gearbox limits.

Pure numpy, no simulator. Arrays hold one entry per motor, leg by leg:
(LF hip, LF knee, RF hip, RF knee, LH hip, LH knee, RH hip, RH knee).

Motor model (paper section 2.1: the gearboxes limit torque and speed):
  1. PID in motor space: τ = P e + I ∫e dt − D ω,   e = θ_target − θ.
     The D term acts on the measured speed ω (not on de/dt), so a jump in the target
     gives no derivative kick. The integral is clamped so that I ∫e alone never
     exceeds the torque limit (anti-windup).
  2. Saturation: |τ| ≤ τ_max = 50 Nm.
  3. Speed limit: a motor cannot push itself past ω_max. Torque in the direction of
     motion is capped at τ_max · clip((ω_max − |ω|) / (0.1 ω_max), 0, 1): full torque
     up to 90 % of ω_max, falling linearly to zero at ω_max. Braking torque is never
     capped. (A hard on/off cut at ω_max chatters from one tick to the next.)
"""
import numpy as np

from robot.params import (MAX_SPEED_HIP, MAX_SPEED_KNEE, MAX_TORQUE, PID_D, PID_I, PID_P)

N_MOTORS = 8
MAX_SPEED = np.tile([MAX_SPEED_HIP, MAX_SPEED_KNEE], N_MOTORS // 2)   # rad/s, per motor
SPEED_TAPER = 0.1   # fraction of ω_max over which the torque tapers to zero [chosen here]


def limit_torque(tau, omega, max_torque=MAX_TORQUE, max_speed=MAX_SPEED):
    """Saturate at ±max_torque, then cap torque that would speed the motor past max_speed."""
    headroom = np.minimum(np.maximum((max_speed - np.abs(omega)) / (SPEED_TAPER * max_speed),
                                     0.0), 1.0)
    capped = max_torque * headroom                   # the cap in the direction of motion
    upper = np.where(omega > 0.0, capped, max_torque)
    lower = np.where(omega < 0.0, -capped, -max_torque)
    # np.minimum(np.maximum(...)) rather than np.clip: half the cost on 8-element arrays,
    # and this runs at every physics tick.
    return np.minimum(np.maximum(tau, lower), upper)


class MotorPID:
    """PID position loops of the eight motors, stepped once per physics tick of dt seconds."""

    def __init__(self, dt, kp=PID_P, ki=PID_I, kd=PID_D, n=N_MOTORS):
        if not dt > 0:
            raise ValueError(f"dt must be a positive tick length in seconds, got {dt!r}")
        for name, gain in (("kp", kp), ("ki", ki), ("kd", kd)):
            if not gain >= 0:
                raise ValueError(f"PID gain {name} must be non-negative, got {gain!r}")
        self.dt, self.kp, self.ki, self.kd = dt, kp, ki, kd
        self.integral = np.zeros(n)
        # Largest |∫e dt| whose I term stays within the torque limit (anti-windup).
        self.integral_limit = MAX_TORQUE / ki if ki > 0 else 0.0

    def reset(self):
        self.integral[:] = 0.0

    def torque(self, theta_target, theta, omega):
        """Motor torques after saturation and the speed limit, for one tick."""
        e = theta_target - theta
        self.integral += e * self.dt
        np.minimum(np.maximum(self.integral, -self.integral_limit), self.integral_limit,
                   out=self.integral)
        tau = self.kp * e + self.ki * self.integral - self.kd * omega
        return limit_torque(tau, omega)
