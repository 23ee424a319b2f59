"""Laelaps II on ramps: the gait chain from ellipse centres to motor targets."""
