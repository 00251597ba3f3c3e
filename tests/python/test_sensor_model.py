"""Python face of the sensor model (Eq. 11): analytic values and argument checks."""

import math

import numpy as np
import pytest

from ptinav.core import MountParams, Pose, height_partials, scan_to_points


def test_central_beam_hits_ground_at_analytic_range():
    mt = MountParams()
    a = mt.tilt_rad
    z0 = mt.bracket_z_m + math.cos(a) * mt.receiver_z_m  # receiver height above the axle
    rng = z0 / math.sin(a)  # ground at the axle's height
    pts = scan_to_points([rng], [0.0])
    assert pts.shape == (1, 3)
    assert pts[0, 2] == pytest.approx(0.0, abs=1e-12)
    assert pts[0, 1] == pytest.approx(0.0, abs=1e-12)


def test_left_beam_lands_left_rep103():
    pts = scan_to_points([2.0, 2.0], [math.radians(-30), math.radians(30)])
    assert pts[0, 1] < 0.0 < pts[1, 1]


def test_yaw_does_not_change_height():
    assert height_partials(2.0, 0.3, Pose(roll=0.1, pitch=0.05, yaw=1.0))[3] == 0.0


def test_mismatched_lengths_are_a_value_error():
    with pytest.raises(ValueError, match="bearings"):
        scan_to_points(np.ones(3), np.zeros(2))


def test_impossible_tilt_is_a_value_error():
    with pytest.raises(ValueError, match="tilt_rad"):
        MountParams(tilt_rad=-0.1)
