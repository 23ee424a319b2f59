"""Scenario geometry, measured with ray casts: the slope along the path is the scenario's."""
import math

import numpy as np
import pybullet as p
import pytest

from envs.terrain import RAMP_START, SCENARIOS, build_terrain


def ground_heights(scenario, xs, y=0.0):
    client = p.connect(p.DIRECT)
    build_terrain(client, scenario)
    starts = [(x, y, 5.0) for x in xs]
    ends = [(x, y, -5.0) for x in xs]
    hits = p.rayTestBatch(starts, ends, physicsClientId=client)
    p.disconnect(client)
    return np.array([hit[3][2] for hit in hits])


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_measured_slope_along_the_path_is_the_scenarios(name):
    scenario = SCENARIOS[name]
    corners = scenario.profile()
    for (x0, _), (x1, _), (_, angle) in zip(corners[:-1], corners[1:], scenario.sections):
        xs = np.linspace(x0 + 0.05, x1 - 0.05, 20)
        z = ground_heights(scenario, xs)
        measured = math.degrees(math.atan(np.polyfit(xs, z, 1)[0]))
        assert measured == pytest.approx(angle, abs=0.01)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_ground_is_continuous_from_start_to_far_end(name):
    scenario = SCENARIOS[name]
    xs = np.linspace(-1.0, scenario.profile()[-1, 0] + 2.0, 400)
    z = ground_heights(scenario, xs)
    # Within a millimetre: Bullet rounds box edges by its collision margin.
    np.testing.assert_allclose(z, [scenario.height(x) for x in xs], atol=1e-3)


def test_training_ramp_is_two_ten_degree_blocks_with_the_goal_near_the_top():
    ramp = SCENARIOS["ramp10"]
    assert ramp.sections == ((2 * 1.524, 10.0),)
    assert ramp.goal_distance == pytest.approx(3.2, abs=0.01)
    assert ramp.slope(RAMP_START + 1.0) == pytest.approx(math.radians(10))
    assert ramp.slope(0.0) == 0.0


def test_varying_ramp_chains_ten_eight_and_fifteen_degrees():
    assert [angle for _, angle in SCENARIOS["varying"].sections] == [10.0, 8.0, 15.0]


def test_long_ramp_is_twice_the_training_ramp():
    length = lambda s: sum(part for part, _ in s.sections)
    assert length(SCENARIOS["long"]) == pytest.approx(2 * length(SCENARIOS["ramp10"]))
