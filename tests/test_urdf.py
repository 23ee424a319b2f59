"""The committed URDF is the generator's output and carries the published masses."""
import xml.etree.ElementTree as ET

import pytest

from robot import params as P
from robot.urdf import URDF_PATH, laelaps_urdf


@pytest.fixture(scope="module")
def urdf():
    return ET.fromstring(URDF_PATH.read_text())


def test_committed_urdf_matches_its_generator():
    # If this fails after a change to robot/params.py, run: python -m robot.urdf
    assert URDF_PATH.read_text() == laelaps_urdf()


def test_total_mass_is_trunk_plus_four_legs(urdf):
    masses = [float(m.get("value")) for m in urdf.iter("mass")]
    assert sum(masses) == pytest.approx(P.TOTAL_MASS)
    assert sum(masses) == pytest.approx(46.1, abs=0.1)


def test_each_leg_weighs_the_sum_of_its_parts(urdf):
    for leg in P.LEG_NAMES:
        links = [link for link in urdf.iter("link") if link.get("name").startswith(leg + "_")]
        assert sum(float(link.find("inertial/mass").get("value")) for link in links) == \
            pytest.approx(P.LEG_MASS)


def test_trunk_inertia_is_the_published_one(urdf):
    trunk = next(link for link in urdf.iter("link") if link.get("name") == "trunk")
    inertia = trunk.find("inertial/inertia")
    assert tuple(float(inertia.get(k)) for k in ("ixx", "iyy", "izz")) == P.TRUNK_INERTIA


def test_every_leg_has_hip_knee_and_spring_joints_in_the_sagittal_plane(urdf):
    joints = {j.get("name"): j for j in urdf.iter("joint")}
    assert len(joints) == 12
    for leg in P.LEG_NAMES:
        assert joints[f"{leg}_hip"].get("type") == "revolute"
        assert joints[f"{leg}_knee"].get("type") == "revolute"
        assert joints[f"{leg}_spring"].get("type") == "prismatic"
        for kind in ("hip", "knee"):               # no abduction: every axis is lateral
            assert joints[f"{leg}_{kind}"].find("axis").get("xyz") == "0 -1 0"


def test_only_feet_and_trunk_can_collide(urdf):
    colliding = {link.get("name") for link in urdf.iter("link")
                 if link.find("collision") is not None}
    assert colliding == {"trunk"} | {f"{leg}_foot" for leg in P.LEG_NAMES}
