"""The frames module (docs/conventions.md, "Frames and units"): REP-103 signs of the
rotations, round trips, the ranges of the angle wrapping, the sector of a bearing (Eq. 19),
the navigation frame n and the planar frame changes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ptinav.core import Pose
from ptinav.frames import (
    TWO_PI,
    NavFrame,
    euler_from_rotation,
    euler_rates_from_body_rates,
    quaternion_from_euler,
    quaternion_from_yaw,
    rotation_from_euler,
    rotation_log,
    sector_of,
    wrap_2pi,
    wrap_pi,
    xy_from_frame,
    xy_in_frame,
    yaw_from_quaternion,
)

D = math.radians
EX, EY, EZ = np.eye(3)


# --- REP-103 signs ----------------------------------------------------------------------


def test_positive_yaw_turns_x_toward_y():
    r = rotation_from_euler(0.0, 0.0, D(30))
    assert r @ EX == pytest.approx([math.cos(D(30)), math.sin(D(30)), 0.0], abs=1e-15)
    assert (r @ EX)[1] > 0.0 and (r @ EY)[0] < 0.0
    np.testing.assert_allclose(rotation_from_euler(0.0, 0.0, D(90)) @ EX, EY, atol=1e-15)


def test_positive_pitch_is_nose_down_and_positive_roll_lifts_the_left_side():
    nose = rotation_from_euler(0.0, D(10), 0.0) @ EX
    assert nose[2] < 0.0 and nose[0] > 0.0  # z toward x: the nose goes down
    left = rotation_from_euler(D(10), 0.0, 0.0) @ EY
    assert left[2] > 0.0  # y toward z: the left side goes up
    # Climbing a slope reads as negative pitch (docs/conventions.md, "Frames and units").
    assert (rotation_from_euler(0.0, -D(10), 0.0) @ EX)[2] > 0.0


def test_the_rotation_is_yaw_after_pitch_after_roll():
    def rz(a):
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

    def ry(a):
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    roll, pitch, yaw = 0.3, -0.2, 2.0
    np.testing.assert_allclose(
        rotation_from_euler(roll, pitch, yaw), rz(yaw) @ ry(pitch) @ rx(roll), atol=1e-15
    )


# --- round trips ------------------------------------------------------------------------


def test_euler_angles_round_trip_through_the_rotation_with_yaw_in_0_to_2pi():
    rng = np.random.default_rng(11)
    for _ in range(500):
        roll, pitch = rng.uniform(-3.1, 3.1), rng.uniform(-1.5, 1.5)
        yaw = rng.uniform(-10.0, 10.0)
        r = rotation_from_euler(roll, pitch, yaw)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)
        e = euler_from_rotation(r)
        assert 0.0 <= e[2] < TWO_PI
        assert e == pytest.approx((roll, pitch, wrap_2pi(yaw)), abs=1e-9)


def test_a_yaw_a_hair_below_zero_comes_back_as_zero_not_2pi():
    # atan2 gives −1e-17; −1e-17 mod 2π rounds to 2π itself, outside [0, 2π).
    _, _, yaw = euler_from_rotation(rotation_from_euler(0.0, 0.0, -1e-17))
    assert yaw == 0.0


def test_rotation_log_is_the_axis_times_the_angle():
    axis = np.array([1.0, -2.0, 0.5]) / math.sqrt(5.25)
    for angle in (0.0, 1e-12, 0.3, 3.0):
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        r = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k  # Rodrigues
        np.testing.assert_allclose(rotation_log(r), angle * axis, atol=1e-12)


def test_quaternions_give_the_same_rotation_and_yaw():
    assert quaternion_from_euler(0.0, 0.0, math.pi / 2) == pytest.approx(
        (0, 0, math.sqrt(0.5), math.sqrt(0.5))
    )
    roll, pitch, yaw = 0.2, -0.3, 2.5
    x, y, z, w = quaternion_from_euler(roll, pitch, yaw)
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    np.testing.assert_allclose(r, rotation_from_euler(roll, pitch, yaw), atol=1e-12)
    assert yaw_from_quaternion(x, y, z, w) == pytest.approx(wrap_pi(yaw), abs=1e-12)
    for a in np.linspace(-7.0, 7.0, 29):
        q = quaternion_from_yaw(a)
        assert q == pytest.approx(quaternion_from_euler(0.0, 0.0, a), abs=1e-15)
        assert yaw_from_quaternion(*q) == pytest.approx(wrap_pi(a), abs=1e-12)


def test_planar_frame_changes_round_trip_and_turn_counter_clockwise():
    # A frame at (1, 2) heading +y: 1 m ahead of it is (1, 3), 1 m to its left (0, 2).
    assert xy_from_frame(1.0, 0.0, 1.0, 2.0, D(90)) == pytest.approx((1.0, 3.0), abs=1e-15)
    assert xy_from_frame(0.0, 1.0, 1.0, 2.0, D(90)) == pytest.approx((0.0, 2.0), abs=1e-15)
    assert xy_in_frame(1.0, 3.0, 1.0, 2.0, D(90)) == pytest.approx((1.0, 0.0), abs=1e-15)
    u, v = np.array([0.5, -2.0, 3.0]), np.array([1.0, 0.25, -4.0])
    x, y = xy_from_frame(u, v, -3.0, 5.0, 4.0)
    back = xy_in_frame(x, y, -3.0, 5.0, 4.0)
    np.testing.assert_allclose(back, (u, v), atol=1e-14)
    # The planar change is the 3-D rotation about z.
    r = rotation_from_euler(0.0, 0.0, 4.0)
    np.testing.assert_allclose(
        np.column_stack([x, y]), (r[:2, :2] @ np.stack([u, v])).T + [-3.0, 5.0], atol=1e-14
    )


# --- wrapping and sectors ---------------------------------------------------------------


def test_wrap_2pi_and_wrap_pi_stay_in_their_ranges():
    a = np.concatenate(
        [
            np.linspace(-50.0, 50.0, 10001),
            [-1e-300, -1e-17, 0.0, -0.0, math.pi, -math.pi, TWO_PI, -TWO_PI, 3 * math.pi],
        ]
    )
    w2, w1 = wrap_2pi(a), wrap_pi(a)
    assert np.all((w2 >= 0.0) & (w2 < TWO_PI)) and np.all((w1 >= -math.pi) & (w1 < math.pi))
    for x, a2, a1 in zip(a, w2, w1):
        s2, s1 = wrap_2pi(float(x)), wrap_pi(float(x))
        assert 0.0 <= s2 < TWO_PI and -math.pi <= s1 < math.pi and type(s2) is float and type(s1) is float
        assert s2 == a2 and s1 == a1  # scalars and arrays agree bit for bit
        assert math.remainder(s2 - x, TWO_PI) == pytest.approx(0.0, abs=1e-12)
        assert math.remainder(s1 - x, TWO_PI) == pytest.approx(0.0, abs=1e-12)
    assert wrap_2pi(-1e-17) == 0.0 and wrap_pi(math.pi) == -math.pi and wrap_pi(-math.pi) == -math.pi
    assert math.isnan(wrap_2pi(math.nan)) and math.isnan(wrap_pi(math.nan))
    np.testing.assert_allclose(wrap_pi([D(190), D(-190), D(10)]), [D(-170), D(170), D(10)], atol=1e-12)


def test_sector_of_follows_eq_19_with_5_degree_sectors():
    assert sector_of(0.0, 72) == 0
    assert sector_of(D(4.999), 72) == 0
    assert sector_of(D(5.0) + 1e-12, 72) == 1
    assert sector_of(D(359.0), 72) == 71
    assert sector_of(D(-1.0), 72) == 71  # −1° is 359°
    assert sector_of(D(725.0) + 1e-9, 72) == 1
    assert sector_of(-1e-17, 72) == 0  # a hair below 0° is sector 0, not 72
    assert sector_of(D(90.0) + 1e-9, 4) == 1 and sector_of(D(270.0) + 1e-9, 4) == 3


# --- the navigation frame ---------------------------------------------------------------


def test_euler_rates_from_body_rates_match_a_finite_difference():
    roll, pitch, yaw = 0.2, -0.3, 1.0
    rates = np.array([0.1, -0.2, 0.3])
    r0 = rotation_from_euler(roll, pitch, yaw)
    h = 1e-6
    k = np.array([[0, -rates[2], rates[1]], [rates[2], 0, -rates[0]], [-rates[1], rates[0], 0]])
    r1 = r0 @ (np.eye(3) + h * k)
    e1 = np.array(euler_from_rotation(r1))
    de = (e1 - np.array([roll, pitch, yaw])) / h
    assert euler_rates_from_body_rates(rates, roll, pitch) == pytest.approx(de, abs=1e-4)


def test_nav_frame_is_the_body_frame_at_the_start():
    start = Pose(3.0, 2.0, 0.2, 0.05, -0.1, 1.2)
    nav = NavFrame.from_start(start)
    at_start = nav.to_nav(start)
    assert (at_start.x, at_start.y, at_start.z, at_start.roll, at_start.pitch) == pytest.approx(
        (0, 0, 0, 0, 0), abs=1e-12
    )
    assert math.remainder(at_start.yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    other = Pose(5.0, -1.0, 0.4, -0.2, 0.3, 4.0)
    back = nav.to_world(nav.to_nav(other))
    assert (back.x, back.y, back.z, back.roll, back.pitch) == pytest.approx(
        (other.x, other.y, other.z, other.roll, other.pitch), abs=1e-12
    )
    assert back.yaw == pytest.approx(other.yaw, abs=1e-12)
    # A point 1 m ahead of a level start lies at +x of n.
    level = NavFrame.from_start(Pose(3.0, 2.0, 0.2, 0.0, 0.0, math.pi / 2))
    assert level.points_to_nav([3.0, 3.0, 0.2]) == pytest.approx([1.0, 0.0, 0.0], abs=1e-12)
    assert np.allclose(level.points_to_world([[1.0, 0.0, 0.0]]), [[3.0, 3.0, 0.2]], atol=1e-12)
    # level=True keeps only position and yaw.
    assert NavFrame.from_start(start, level=True).origin == Pose(3.0, 2.0, 0.2, 0.0, 0.0, 1.2)
