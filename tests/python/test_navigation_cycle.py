"""Python face of the navigation cycle: one call per K scans, argument checks."""

import math

import numpy as np
import pytest

from ptinav.core import NavigationCycle, NavigationParams, Pose, ScanLayout, scan_to_points

AXLE = 0.0975  # body origin above the ground [m]


def flat_ground_ranges(pose: Pose, layout: ScanLayout) -> np.ndarray:
    """Ranges of every beam to the ground plane z = −AXLE (bisection on Eq. 11); NaN for
    a beam that meets no ground within 8 m (the outer beams of the tilted fan)."""
    bearings = layout.first_bearing_rad + np.arange(layout.beams) * layout.angular_step_rad
    lo, hi = np.full(layout.beams, 0.05), np.full(layout.beams, 8.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        above = scan_to_points(mid, bearings, pose)[:, 2] > -AXLE
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    r = 0.5 * (lo + hi)
    return np.where(r < 7.9, r, np.nan)


def drive(cycle: NavigationCycle, cycles: int, speed: float = 0.3):
    layout = cycle.params.scan
    k = cycle.params.scans_per_cycle
    t, result = 0.0, None
    for _ in range(cycles):
        times = t + np.arange(1, k + 1) / 75.0
        ranges = np.stack([flat_ground_ranges(Pose(x=speed * ts), layout) for ts in times])
        odo_t = np.arange(t + 0.01, times[-1] + 0.0101, 0.01)
        steps = np.diff(np.concatenate(([t], odo_t))) * speed
        result = cycle.run(
            times,
            ranges,
            np.full_like(ranges, 100.0),
            np.isfinite(ranges),
            gyro_t=odo_t,
            gyro_rates=np.zeros((len(odo_t), 3)),
            encoder_t=odo_t,
            encoder_lr=np.column_stack([steps, steps]),
        )
        t = odo_t[-1]
    return result


def test_flat_ground_gives_a_free_way_toward_the_goal():
    cycle = NavigationCycle()
    cycle.reset(Pose(), 0.0, (6.0, 0.0))
    command, diag = drive(cycle, 12)
    assert diag.counts["scans"] == 7
    assert diag.counts["returns_used"] == 7 * 151
    assert diag.counts["returns_registered"] == 7 * 151 - diag.counts["returns_invalid"]
    assert diag.counts["returns_invalid"] < 7 * 40
    assert diag.histogram.shape == (72,)
    assert np.all(diag.histogram == 0.0)
    assert not command.blocked and not command.reached
    assert 0.0 < command.v_mps <= cycle.params.steering.max_speed_mps
    assert abs(math.remainder(command.heading_rad, 2 * math.pi)) < math.radians(5)
    cells = cycle.map_cells()
    assert len(cells["i"]) > 50
    np.testing.assert_allclose(cells["elevation"], -AXLE, atol=1e-6)
    assert diag.pose.x == pytest.approx(cycle.pose_at(diag.t).x)
    assert set(diag.timings) == {"preprocess", "register", "window", "histogram", "steering", "total"}


def test_window_grids_have_the_documented_shapes():
    cycle = NavigationCycle()
    cycle.reset(Pose(), 0.0, (6.0, 0.0))
    drive(cycle, 2)
    w = cycle.window()
    side = cycle.params.histogram.window_size + 2 * cycle.params.histogram.traversability.patch_half_size
    assert w["elevation"].shape == (side, side)
    assert w["seen"].dtype == bool
    assert w["ti"].shape == (cycle.params.histogram.window_size,) * 2


def test_run_before_reset_is_an_error():
    with pytest.raises(RuntimeError, match="reset"):
        NavigationCycle().run([0.1], np.ones((1, 181)), np.zeros((1, 181)), np.ones((1, 181), bool))


@pytest.mark.parametrize(
    "bad, match",
    [
        (dict(ranges=np.ones((7, 180))), "ranges"),
        (dict(valid=np.ones((7, 181))), "valid"),
        (dict(reflectivity=np.full((7, 181), np.nan)), "reflectivity"),
        (dict(scan_times=np.zeros(7)), "scan times"),
    ],
)
def test_bad_cycle_input_is_a_value_error(bad, match):
    cycle = NavigationCycle()
    cycle.reset(Pose(), 0.0, (1.0, 0.0))
    args = dict(
        scan_times=np.arange(1, 8) / 75.0,
        ranges=np.ones((7, 181)),
        reflectivity=np.zeros((7, 181)),
        valid=np.ones((7, 181), bool),
    )
    args.update(bad)
    with pytest.raises(ValueError, match=match):
        cycle.run(**args)


def test_impossible_parameters_name_the_field():
    with pytest.raises(ValueError, match="ti_mode"):
        NavigationParams(ti_mode="sideways")
    with pytest.raises(ValueError, match="scans_per_cycle"):
        NavigationParams(scans_per_cycle=0)


def test_the_scan_period_is_one_lms_200_mirror_turn_defined_once():
    from ptinav import _core
    from ptinav.sim import Lms200Params, P3dxParams

    layout = ScanLayout()
    assert layout.scan_period_s == 1.0 / 75.0 == _core._ScanLayout().scan_period_s
    assert layout.scan_rate_hz == 75.0
    # the simulator's LMS 200 and its integration step take the same default
    assert Lms200Params().scan_period_s == P3dxParams().max_substep_s == layout.scan_period_s
    # a non-default period reaches the core
    assert ScanLayout(scan_period_s=0.02)._native().scan_period_s == 0.02
    NavigationCycle(NavigationParams(scan=ScanLayout(scan_period_s=0.02)))


@pytest.mark.parametrize("bad", [0.0, -1.0 / 75.0, math.nan, math.inf, 1e-4, 2.0, True, "0.02"])
def test_an_impossible_scan_period_is_a_one_line_error(bad):
    with pytest.raises(
        ValueError, match=r"^ScanLayout\.scan_period_s: must lie in \[0\.001, 1\.0\] s, got "
    ) as err:
        ScanLayout(scan_period_s=bad)
    assert "\n" not in str(err.value)
