"""Steering (VFH+-style, docs/steering.md): the Python face, its commands and limits."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ptinav import _core, core


def pose(x=0.0, y=0.0, yaw=0.0):
    return core.Pose(x=x, y=y, yaw=yaw)


def test_free_histogram_heads_for_the_target_and_accelerates_within_the_limit():
    s = core.Steering()
    c = s.step(np.zeros(72), pose(), 3.0, 3.0, 0.1)
    assert isinstance(c, core.SteeringCommand)
    assert c.heading_rad == pytest.approx(math.pi / 4)
    assert c.target_direction_rad == pytest.approx(math.pi / 4)
    assert c.valleys == ((0, 71),) and c.winning_valley == 0
    assert c.v_mps == pytest.approx(s.params.max_accel_mps2 * 0.1)
    assert c.blocked_sectors.dtype == bool and not c.blocked_sectors.any()
    assert c.threshold_low == s.params.threshold_low and c.threshold_high == s.params.threshold_high


def test_blocked_sectors_and_valley_borders_are_reported_for_plots():
    h = np.zeros(72)
    h[0:6] = 1e7  # 0° … 30° blocked
    c = core.Steering().step(h, pose(), 5.0, 0.0, 0.1)
    np.testing.assert_array_equal(np.flatnonzero(c.blocked_sectors), np.arange(6))
    assert c.valleys == ((6, 71),)
    assert (c.winning_valley_start, c.winning_valley_end) == (6, 71)
    # Wide valley: candidates s_max/2 = 8 sectors inside its borders, 70° and 320°; the
    # target (0°) is outside [70°, 320°], and 320° is nearer to it.
    np.testing.assert_allclose(np.degrees(c.candidate_headings_rad), [70.0, 320.0])
    assert math.degrees(c.heading_rad) == pytest.approx(320.0)
    assert c.omega_radps < 0.0


def test_the_goal_stops_the_robot():
    s = core.Steering()
    for _ in range(20):
        s.step(np.zeros(72), pose(), 2.0, 0.0, 0.1)
    c = s.step(np.zeros(72), pose(x=1.8), 2.0, 0.0, 0.1)
    assert c.reached and c.v_mps == 0.0 and c.omega_radps == 0.0
    assert c.distance_to_goal_m == pytest.approx(0.2)


def test_nothing_free_stops_and_reports_blocked():
    c = core.Steering().step(np.full(72, 1e7), pose(), 2.0, 0.0, 0.1)
    assert c.blocked and c.v_mps == 0.0 and c.valleys == ()
    assert c.winning_valley == -1 and c.winning_valley_start == -1


def test_find_valleys_joins_a_run_through_sector_zero():
    b = np.zeros(72, bool)
    b[10:21] = True
    assert core.find_valleys(b) == [(21, 9)]
    assert core.find_valleys(np.ones(72, bool)) == []


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.lists(st.floats(0.0, 5e5), min_size=72, max_size=72),
            st.floats(0.01, 0.3),
            st.floats(-math.pi, math.pi),
        ),
        min_size=1,
        max_size=15,
    )
)
def test_commands_never_exceed_the_limits(steps):
    s = core.Steering()
    p = s.params
    v_prev = w_prev = 0.0
    for h, dt, yaw in steps:
        c = s.step(np.array(h), pose(yaw=yaw), 4.0, 1.0, dt)
        assert 0.0 <= c.v_mps <= p.max_speed_mps
        assert abs(c.omega_radps) <= p.max_turn_rate_radps + 1e-15
        assert abs(c.omega_radps - w_prev) <= p.max_turn_accel_radps2 * dt + 1e-12
        if c.blocked:
            assert c.v_mps == 0.0
        else:
            assert abs(c.v_mps - v_prev) <= p.max_accel_mps2 * dt + 1e-12
        v_prev, w_prev = c.v_mps, c.omega_radps


def test_reset_forgets_the_previous_command():
    s = core.Steering()
    for _ in range(10):
        s.step(np.zeros(72), pose(), 5.0, 0.0, 0.1)
    s.reset()
    c = s.step(np.zeros(72), pose(), 5.0, 0.0, 0.1)
    assert c.v_mps == pytest.approx(s.params.max_accel_mps2 * 0.1)


@pytest.mark.parametrize(
    "field, value",
    [
        ("target_weight", 4.0),
        ("threshold_high", 1.0),
        ("sectors", 0),
        ("sectors", 7.5),
        ("max_speed_mps", float("nan")),
        ("turn_in_place_rad", 4.0),
        ("blocked_turn_rate_radps", 10.0),
    ],
)
def test_invalid_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        core.SteeringParams(**{field: value})


@pytest.mark.parametrize(
    "h, dt, match",
    [
        (np.zeros(36), 0.1, "h"),
        (np.full(72, -1.0), 0.1, "h"),
        (np.full(72, np.nan), 0.1, "h"),
        (np.zeros(72), 0.0, "dt"),
    ],
)
def test_bad_step_arguments_are_value_errors(h, dt, match):
    with pytest.raises(ValueError, match=match):
        core.Steering().step(h, pose(), 1.0, 1.0, dt)


def test_python_and_cpp_steering_defaults_are_the_same():
    native, cpp = core.SteeringParams()._native(), _core._SteeringParams()
    for f in dataclasses.fields(core.SteeringParams):
        assert getattr(native, f.name) == pytest.approx(getattr(cpp, f.name), rel=0, abs=0), f.name


def test_the_climb_guard_reads_the_roll_and_pitch_of_the_pose():
    # Nose up 15° facing +x: the headings within ~34° of +x climb more than 12.5° on the
    # robot's own plane and are blocked, though the PTI is free; the robot stands and turns.
    s = core.Steering()
    c = s.step(np.zeros(72), core.Pose(0.0, 0.0, 0.0, 0.0, math.radians(-15.0), 0.0), 10.0, 0.0, 0.1)
    assert c.climb_guard_sectors > 0
    assert c.blocked_sectors[0] and c.blocked_sectors[71] and not c.blocked_sectors[9]
    assert c.v_mps == 0.0
    s.reset()
    c = s.step(np.zeros(72), core.Pose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 10.0, 0.0, 0.1)
    assert c.climb_guard_sectors == 0 and not c.blocked_sectors.any()
