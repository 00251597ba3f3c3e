"""Frames and angles of the Python side (docs/conventions.md, "Frames and units"; the C++
twin is ``include/ptinav/frames.hpp``).

REP-103 axes everywhere: x forward, y left, z up, right-handed; lengths in metres, angles in
radians. An attitude is the ZYX Euler triple (roll φ, pitch θ, yaw ψ) with
R_nb = Rz(ψ)·Ry(θ)·Rx(φ): positive yaw turns x toward y, positive pitch turns z toward x
(nose down), positive roll turns y toward z (left side up).

This module is the one definition of these transforms in Python: the simulator, the
figures, the live view and the ROS codec take them from here. It depends on nothing of
``ptinav`` but the core's :class:`~ptinav.core.Pose`.

- :func:`wrap_2pi`, :func:`wrap_pi`: headings into [0, 2π), differences into [−π, π).
- :func:`sector_of`: the PTI histogram's sector of a bearing (Eq. 19).
- :func:`xy_in_frame`, :func:`xy_from_frame`: points between a frame in the plane and its
  parent.
- :func:`rotation_from_euler`, :func:`euler_from_rotation`, :func:`rotation_log`,
  :func:`euler_rates_from_body_rates`: rotations and attitude rates.
- :func:`quaternion_from_euler`, :func:`quaternion_from_yaw`, :func:`yaw_from_quaternion`:
  unit quaternions (x, y, z, w) of the same rotations.
- :class:`NavFrame`: the navigation frame n placed in the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from ptinav.core.sensor_model import Pose

__all__ = [
    "TWO_PI",
    "NavFrame",
    "attitude_from_gravity",
    "gravity_in_body",
    "Pose",
    "euler_from_rotation",
    "euler_rates_from_body_rates",
    "quaternion_from_euler",
    "quaternion_from_yaw",
    "rotation_from_euler",
    "rotation_log",
    "sector_of",
    "wrap_2pi",
    "wrap_pi",
    "xy_from_frame",
    "xy_in_frame",
    "yaw_from_quaternion",
]

#: 2π [rad].
TWO_PI = 2.0 * math.pi


# --- angle wrapping (docs/conventions.md, "Frames and units") ---------------------------


def wrap_2pi(a):
    """Angle(s) [rad] wrapped into [0, 2π): the range of headings, yaw and bearings (Eq. 17).

    A float (or a NumPy scalar) gives the same type back; an array-like gives an array.
    Floating-point ``a % 2π`` can round up to 2π itself for a tiny negative ``a``: that
    case gives 0, as ``ptinav::wrap_2pi`` does. NaN stays NaN.
    """
    if isinstance(a, (float, int)):
        w = a % TWO_PI
        return 0.0 if w >= TWO_PI else w
    w = np.asarray(a, dtype=float) % TWO_PI
    return np.where(w >= TWO_PI, 0.0, w)


def wrap_pi(a):
    """Angle(s) [rad] wrapped into [−π, π): the range of a difference of two angles.

    ``wrap_pi(b - a)`` is the signed smallest rotation from ``a`` to ``b``. A float gives a
    float, an array-like an array.
    """
    if isinstance(a, (float, int)):
        return wrap_2pi(a + math.pi) - math.pi
    return wrap_2pi(np.asarray(a, dtype=float) + math.pi) - math.pi


def sector_of(direction_rad: float, sectors: int) -> int:
    """Sector k = ⌊ε / ξ⌋, ξ = 2π / ``sectors``, of a bearing ``direction_rad`` (any real
    value) given in the histogram's frame: sector k covers [k·ξ, (k+1)·ξ) counter-clockwise
    from the x axis (Eq. 19; docs/conventions.md, "Grids and histograms")."""
    return int(math.floor(wrap_2pi(direction_rad) / (TWO_PI / sectors))) % sectors


# --- frames in the plane: a pose (x0, y0, yaw0) of a frame in its parent -----------------


def xy_in_frame(x, y, x0: float, y0: float, yaw0: float):
    """A point (x, y) of the parent frame expressed in the frame at (x0, y0, yaw0):
    Rz(yaw0)ᵀ·(p − p0). Scalars or arrays (element by element)."""
    dx, dy = x - x0, y - y0
    c, s = math.cos(yaw0), math.sin(yaw0)
    return c * dx + s * dy, -s * dx + c * dy


def xy_from_frame(u, v, x0: float, y0: float, yaw0: float):
    """A point (u, v) of the frame at (x0, y0, yaw0) expressed in the parent frame:
    p0 + Rz(yaw0)·(u, v). Scalars or arrays (element by element)."""
    c, s = math.cos(yaw0), math.sin(yaw0)
    return x0 + c * u - s * v, y0 + s * u + c * v


# --- rotations: R = Rz(yaw)·Ry(pitch)·Rx(roll) (docs/conventions.md, "Frames and units") ---


def rotation_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll), 3 × 3: the columns are the rotated frame's axes."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def euler_from_rotation(r: np.ndarray) -> Tuple[float, float, float]:
    """(roll, pitch, yaw) of R = Rz(yaw)·Ry(pitch)·Rx(roll) [rad]: roll in [−π, π], pitch in
    [−π/2, π/2], yaw in [0, 2π)."""
    pitch = math.asin(max(-1.0, min(1.0, -float(r[2, 0]))))
    roll = math.atan2(float(r[2, 1]), float(r[2, 2]))
    yaw = wrap_2pi(math.atan2(float(r[1, 0]), float(r[0, 0])))
    return roll, pitch, yaw


def rotation_log(r: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (axis × angle) [rad], for angles below π. The
    simulator's body rates use its native twin (``sim_body_rates``); the tests compare the
    two."""
    cos_a = max(-1.0, min(1.0, 0.5 * (np.trace(r) - 1.0)))
    a = math.acos(cos_a)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if a < 1e-9:
        return 0.5 * w
    return w * (a / (2.0 * math.sin(a)))


def euler_rates_from_body_rates(rates, roll: float, pitch: float) -> np.ndarray:
    """Euler-angle rates (roll̇, pitcḣ, yaẇ) from body rates (p, q, r) [rad/s], ZYX.

    roll̇ = p + (q sin φ + r cos φ) tan θ, pitcḣ = q cos φ − r sin φ,
    yaẇ = (q sin φ + r cos φ) / cos θ.
    """
    w = np.asarray(rates, dtype=float)
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    sr, cr = math.sin(roll), math.cos(roll)
    tp, cp = math.tan(pitch), math.cos(pitch)
    return np.stack([p + (q * sr + r * cr) * tp, q * cr - r * sr, (q * sr + r * cr) / cp], axis=-1)


# --- quaternions (x, y, z, w), the order of ROS messages and three.js -----------------------


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> Tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(yaw)·Ry(pitch)·Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def quaternion_from_yaw(yaw: float) -> Tuple[float, float, float, float]:
    """(x, y, z, w) of Rz(yaw): the rotation of a pose in the plane."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw ψ [rad] in [−π, π] of the ZYX Euler angles of a unit quaternion (x, y, z, w)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# --- the navigation frame (docs/conventions.md, "Frames and units") --------------------


def _pose_matrix(p: Pose) -> Tuple[np.ndarray, np.ndarray]:
    return rotation_from_euler(p.roll, p.pitch, p.yaw), np.array([p.x, p.y, p.z])


@dataclass(frozen=True)
class NavFrame:
    """The navigation frame n as seen from the world (n = body frame at start, paper §7.2).

    Attributes
    ----------
    origin : Pose
        World pose of frame n.
    """

    origin: Pose

    @classmethod
    def from_start(cls, start_pose: Pose, level: bool = False) -> "NavFrame":
        """Frame n of a task that starts at world pose ``start_pose``.

        With ``level=True`` only the start's position and yaw are kept (n's z axis points
        up, as for a navigator that knows its initial roll and pitch); the default follows
        paper §7.2 to the letter, roll and pitch included.
        """
        if level:
            start_pose = Pose(start_pose.x, start_pose.y, start_pose.z, 0.0, 0.0, start_pose.yaw)
        return cls(start_pose)

    def to_nav(self, pose_w: Pose) -> Pose:
        """A world pose expressed in n."""
        r0, t0 = _pose_matrix(self.origin)
        r, t = _pose_matrix(pose_w)
        rn = r0.T @ r
        tn = r0.T @ (t - t0)
        roll, pitch, yaw = euler_from_rotation(rn)
        return Pose(float(tn[0]), float(tn[1]), float(tn[2]), roll, pitch, yaw)

    def to_world(self, pose_n: Pose) -> Pose:
        """A pose in n expressed in the world."""
        r0, t0 = _pose_matrix(self.origin)
        r, t = _pose_matrix(pose_n)
        rw = r0 @ r
        tw = r0 @ t + t0
        roll, pitch, yaw = euler_from_rotation(rw)
        return Pose(float(tw[0]), float(tw[1]), float(tw[2]), roll, pitch, yaw)

    def points_to_nav(self, points_w) -> np.ndarray:
        """World points (…, 3) expressed in n."""
        r0, t0 = _pose_matrix(self.origin)
        return (np.asarray(points_w, dtype=float) - t0) @ r0

    def points_to_world(self, points_n) -> np.ndarray:
        """Points (…, 3) of n expressed in the world."""
        r0, t0 = _pose_matrix(self.origin)
        return np.asarray(points_n, dtype=float) @ r0.T + t0


def attitude_from_gravity(gravity_body) -> Tuple[float, float]:
    """Roll and pitch [rad] (REP-103, docs/conventions.md) from the direction of gravity in
    the body frame, e.g. the mean of a standing robot's accelerometer readings turned into
    body axes (any length; the VG700M reports (0, 0, 1) g level in its forward-right-down
    axes, that is (0, 0, −1) in the body's).

    With R = Rz(yaw)·Ry(pitch)·Rx(roll) the body's attitude, gravity (0, 0, −1) reads in the
    body frame as g = (sin p, −sin r cos p, −cos r cos p), so p = atan2(g_x, √(g_y² + g_z²))
    and r = atan2(−g_y, −g_z).
    """
    g = np.asarray(gravity_body, dtype=np.float64).reshape(3)
    if not (np.all(np.isfinite(g)) and float(np.linalg.norm(g)) > 0.0):
        raise ValueError("gravity: must be a finite, non-zero vector")
    gx, gy, gz = (float(v) for v in g)
    return math.atan2(-gy, -gz), math.atan2(gx, math.hypot(gy, gz))


def gravity_in_body(roll: float, pitch: float) -> np.ndarray:
    """The unit direction of gravity in the body frame of a robot at ``roll``, ``pitch``
    [rad]: the inverse of :func:`attitude_from_gravity`."""
    return np.array([math.sin(pitch), -math.sin(roll) * math.cos(pitch), -math.cos(roll) * math.cos(pitch)])
