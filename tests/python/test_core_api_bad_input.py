"""Bad input into the core API raises a ValueError naming the argument instead of a silent
wrong result: non-finite angles and poses, non-numeric dtypes, finite values beyond the
documented valid range (coordinates and ranges within ±1e6 m, angles within ±1e6 rad,
rates within ±1e3 rad/s: docs/navigation-cycle.md, "Valid input"), sizes beyond their
bound."""

import math
import time

import numpy as np
import pytest

from ptinav.core import (
    NavigationCycle,
    NavigationParams,
    Pose,
    PoseEstimator,
    TerrainMap,
    fit_plane,
    height_partials,
    roll_pitch_on_plane,
    scan_to_points,
    slope_deg,
    traversability,
)

UP = np.array([0.0, 0.0, 1.0])


@pytest.mark.parametrize("yaw", [math.nan, math.inf, -math.inf, 1e300])
def test_slope_and_attitude_on_a_plane_refuse_a_bad_heading(yaw):
    with pytest.raises(ValueError, match="yaw"):
        slope_deg(UP, yaw)
    with pytest.raises(ValueError, match="yaw"):
        roll_pitch_on_plane(UP, yaw)
    with pytest.raises(ValueError, match="yaw"):
        traversability(np.zeros((12, 12)), np.ones((12, 12), bool), 0.08, yaw)
    assert slope_deg(UP, 1.0) == 0.0  # flat ground is flat at any real heading


@pytest.mark.parametrize("field", ["x", "y", "z", "roll", "pitch", "yaw"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, 1e300])
def test_scan_to_points_and_height_partials_refuse_a_bad_pose(field, bad):
    pose = Pose(**{field: bad})
    with pytest.raises(ValueError, match=f"pose.{field}"):
        scan_to_points([1.0, 2.0], [0.0, 0.1], pose)
    with pytest.raises(ValueError, match=f"pose.{field}"):
        height_partials(2.0, 0.1, pose)


def test_a_plane_through_points_beyond_the_valid_range_is_refused_not_degenerate():
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    with pytest.raises(ValueError, match="points: values beyond"):
        fit_plane(pts * 1e155)  # its squares overflow: the normal came out [6.9e-310, 0, 0]
    n, res = fit_plane(pts * 1e5 + 3e5)  # inside the range: still the right plane
    assert np.allclose(np.abs(n), UP) and res < 1e-6


@pytest.mark.parametrize(
    "make",
    [
        lambda: np.array(["1.0", "2.0"]),
        lambda: np.array([True, False]),
        lambda: np.array([1 + 2j, 3 + 0j]),
        lambda: np.array(["2026-01-01", "2026-01-02"], dtype="datetime64[D]"),
        lambda: np.array([1, 2], dtype="timedelta64[s]"),
        lambda: np.array([object(), object()], dtype=object),
    ],
    ids=["str", "bool", "complex", "datetime64", "timedelta64", "object"],
)
def test_arrays_that_are_not_numbers_are_refused(make):
    with pytest.raises(ValueError, match="ranges: expected numbers"):
        scan_to_points(make(), [0.0, 0.1])
    with pytest.raises(ValueError, match="points: expected numbers"):
        fit_plane(np.stack([make()] * 3, axis=1) if make().dtype.kind != "O" else make())
    est = PoseEstimator()
    est.reset(Pose(), 0.0)
    with pytest.raises(ValueError, match="t: expected numbers|rates: expected numbers"):
        est.add_gyro_samples(np.array([0.1, 0.2]), np.stack([make()] * 3, axis=1))


def test_huge_finite_rates_travel_and_scans_are_refused_not_turned_into_inf():
    est = PoseEstimator()
    est.reset(Pose(), 0.0)
    with pytest.raises(ValueError, match="rate: values beyond"):
        est.add_gyro(0.01, [0.0, 0.0, 1e308])
    with pytest.raises(ValueError, match="left_m, right_m"):
        est.add_encoders(0.1, 1e308, 1e308)
    est.add_gyro(0.01, [0.0, 0.0, 0.5])
    assert all(math.isfinite(v) for v in vars(est.pose).values())
    m = TerrainMap()
    with pytest.raises(ValueError, match="pose.z"):
        m.register_scan([2.0, 2.0], [0.0, 0.1], Pose(z=1e300))
    with pytest.raises(ValueError, match="ranges: values beyond"):
        m.register_scan([1e300, 2.0], [0.0, 0.1], Pose())
    m.register_scan([2.0, math.nan, math.inf], [0.0, 0.1, 0.2], Pose())  # codes still skipped
    assert np.all(np.isfinite(m.seen_cells().elevation))


def test_a_window_beyond_its_bound_is_refused_before_anything_is_allocated():
    m = TerrainMap()
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="size: must be in 1 … 2047"):
        m.extract_window(0, 0, 65535)  # asked for 43 GB
    with pytest.raises(ValueError, match="center_i"):
        m.extract_window(2**70, 0, 5)
    assert time.perf_counter() - t0 < 5.0  # generous: nothing was built
    h, seen = m.extract_window(0, 0, 2047)
    assert h.shape == (2047, 2047) and not seen.any()


def test_the_cycle_refuses_a_bad_start_pose_and_huge_odometry():
    cyc = NavigationCycle(NavigationParams())
    with pytest.raises(ValueError, match="start.yaw"):
        cyc.reset(Pose(yaw=math.nan), 0.0, (3.0, 0.0))
    cyc.reset(Pose(), 0.0, (3.0, 0.0))
    k, beams = 7, 181
    times = 0.01 + np.arange(k) / 75.0
    args = (times, np.full((k, beams), 2.0), np.full((k, beams), 80.0), np.ones((k, beams), bool))
    with pytest.raises(ValueError, match="gyro values: values beyond"):
        cyc.run(*args, gyro_t=[0.05], gyro_rates=[[0.0, 0.0, 1e308]])
    with pytest.raises(ValueError, match="encoder values: values beyond"):
        cyc.run(*args, encoder_t=[0.05], encoder_lr=[[1e300, 1e300]])
