"""The toe-level trajectory planner of the paper's section 2.3 (eqs. 1-3)."""
from planner.trajectory import (
    GaitParams,
    in_stance,
    leg_time,
    stance_position,
    swing_angle,
    swing_position,
    toe_position,
    trot_phase_shifts,
)

__all__ = [
    "GaitParams",
    "in_stance",
    "leg_time",
    "stance_position",
    "swing_angle",
    "swing_position",
    "toe_position",
    "trot_phase_shifts",
]
