"""Laelaps II: parameters, leg kinematics, and (in robot.sim) the PyBullet model."""
