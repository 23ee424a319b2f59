"""Scenarios: a flat start, then straight inclined sections, then a flat top.

Built like the authors' Gazebo ramp world (mastns/Laelaps2_DDPG, laelaps_gazebo/worlds):
a flat block, then inclined blocks 1.524 m long and 1.524 m wide. Their "10 degree"
blocks were pitched 0.2 rad (11.5 degrees); the paper says 10 degrees, and 10 is used
here (docs/errata.md). The blocks are of the ramps' material (robot.params.RAMP_FRICTION,
slicker than the floor); the infinite plane under them is the lab floor.

Side view of the training ramp (x forward, z up):

                                       ______________  flat top
                            10 deg  .-'
               robot       ____.--'   2 x 1.524 m along the slope
    __________/''\\____.--'
    x = 0      ramp_start = 0.5 m         goal: 3.2 m from the start, just below the top
"""
import bisect
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pybullet as p

from robot.params import RAMP_FRICTION
from robot.sim import add_flat_ground

BLOCK_LENGTH = 1.524       # m, one ramp block of the authors' world [world]
RAMP_WIDTH = 1.524         # m [world]
RAMP_THICKNESS = 0.152     # m [world]
RAMP_START = 0.5           # m ahead of the trunk's start: the front toes stand 0.2 m short
FLAT_END_LENGTH = 4.0      # m of a raised flat end (the top of a ramp, the start of a descent)
GOAL_BEFORE_TOP = 0.3      # m: the goal lies this far before the top edge, as 3.2 m does


@dataclass(frozen=True)
class Scenario:
    """A terrain profile: straight sections (length along the slope in m, angle in degrees)."""

    name: str
    sections: tuple
    description: str

    def profile(self):
        """Corner points (x, z) of the ground line, from the ramp's foot to its far edge."""
        points = [(RAMP_START, 0.0)]
        for length, angle in self.sections:
            x, z = points[-1]
            a = math.radians(angle)
            points.append((x + length * math.cos(a), z + length * math.sin(a)))
        return np.array(points)

    @property
    def goal_distance(self):
        """Forward distance of the CoM from its start that counts as the top, m.

        Just before the far edge (3.2 m on the training ramp, as in the authors' code);
        on flat ground, the training ramp's.
        """
        scenario = self if self.sections else SCENARIOS["ramp10"]
        return float(scenario.profile()[-1, 0] - GOAL_BEFORE_TOP)

    @cached_property
    def _corners_x(self):
        return self.profile()[:, 0].tolist()

    def slope(self, x):
        """Ground pitch (rad, positive uphill) under forward position x."""
        i = bisect.bisect_left(self._corners_x, x) - 1     # the env asks every 10 ms
        if 0 <= i < len(self.sections):
            return math.radians(self.sections[i][1])
        return 0.0

    def height(self, x):
        """Ground height under forward position x, m."""
        pts = self.profile()
        return float(np.interp(x, pts[:, 0], pts[:, 1]))


SCENARIOS = {
    "flat": Scenario("flat", (), "flat ground; the goal as far as on the training ramp"),
    "ramp10": Scenario("ramp10", ((2 * BLOCK_LENGTH, 10.0),),
                       "training: +10 degrees, two blocks long (paper 4.1)"),
    "varying": Scenario("varying", ((BLOCK_LENGTH, 10.0), (BLOCK_LENGTH, 8.0),
                                    (BLOCK_LENGTH, 15.0)),
                        "generalization: 10 -> 8 -> 15 degrees (paper Fig. 5b, 5c)"),
    "long": Scenario("long", ((4 * BLOCK_LENGTH, 10.0),),
                     "+10 degrees, twice the training ramp's length (paper Fig. 6)"),
    "ramp15": Scenario("ramp15", ((2 * BLOCK_LENGTH, 15.0),), "+15 degrees, two blocks long"),
    "downhill10": Scenario("downhill10", ((2 * BLOCK_LENGTH, -10.0),), "-10 degrees, downhill"),
}


def _add_box(client, half_extents, position, pitch):
    """A static box of the ramps' material; pitch > 0 raises its +x end."""
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half_extents, physicsClientId=client)
    visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half_extents,
                                 rgbaColor=(0.55, 0.45, 0.35, 1), physicsClientId=client)
    # A rotation by −pitch about +y lifts the +x end.
    orn = p.getQuaternionFromEuler((0.0, -pitch, 0.0))
    body = p.createMultiBody(0, shape, visual, position, orn, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=RAMP_FRICTION, physicsClientId=client)
    return body


def build_terrain(client, scenario: Scenario):
    """Add the scenario's ground to a physics client; returns the body ids.

    An infinite plane at the profile's lowest height, a box per inclined section (its top
    face is the section), and a block under whichever flat end is raised above the plane:
    the top of an uphill ramp, or the start of a downhill one.
    """
    pts = scenario.profile()
    z_low = pts[:, 1].min()
    plane = add_flat_ground(client)
    p.resetBasePositionAndOrientation(plane, (0, 0, z_low), (0, 0, 0, 1), physicsClientId=client)
    bodies = [plane]
    for (x0, z0), (x1, z1) in zip(pts[:-1], pts[1:]):
        pitch = math.atan2(z1 - z0, x1 - x0)
        length = math.hypot(x1 - x0, z1 - z0)
        # The box's top face is the segment: its centre lies half a thickness below.
        normal = np.array([-math.sin(pitch), 0.0, math.cos(pitch)])
        centre = np.array([(x0 + x1) / 2, 0.0, (z0 + z1) / 2]) - normal * RAMP_THICKNESS / 2
        bodies.append(_add_box(client, (length / 2, RAMP_WIDTH / 2, RAMP_THICKNESS / 2),
                               centre, pitch))
    for x_edge, z_edge, direction in ((pts[0, 0], pts[0, 1], -1), (pts[-1, 0], pts[-1, 1], 1)):
        if z_edge > z_low:
            half_height = (z_edge - z_low) / 2
            bodies.append(_add_box(client, (FLAT_END_LENGTH / 2, RAMP_WIDTH / 2, half_height),
                                   (x_edge + direction * FLAT_END_LENGTH / 2, 0.0,
                                    z_low + half_height), 0.0))
    return bodies
