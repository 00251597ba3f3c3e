"""Stage 1: the tilted LRF's geometry (paper Eq. 11; docs/conventions.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ptinav import _core
from ptinav.core._checks import (
    MAX_ANGLE_RAD,
    MAX_COORDINATE_M,
    angle,
    float_array,
    number,
    pose as check_pose,
)


@dataclass(frozen=True)
class Pose:
    """Pose of the robot body (axle midpoint) in the navigation frame (docs/conventions.md).

    Attributes
    ----------
    x, y, z : float
        Position [m].
    roll, pitch, yaw : float
        Euler angles [rad], R_nb = Rz(yaw)·Ry(pitch)·Rx(roll); pitch is nose down positive.
    """

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0

    def _native(self) -> _core._Pose:
        return _core._Pose(self.x, self.y, self.z, self.roll, self.pitch, self.yaw)


@dataclass(frozen=True)
class MountParams:
    """Mounting geometry of the LRF (docs/conventions.md, "Scanner mount and scan layout").

    Attributes
    ----------
    bracket_x_m : float
        m: bracket origin ahead of the body origin [m] (default 0.15).
    bracket_z_m : float
        g+h: bracket origin above the body origin [m] (default 0.30).
    tilt_rad : float
        α: tilt of the scan plane, nose down positive [rad] (default 10°).
    receiver_x_m, receiver_z_m : float
        b, p: receiver origin in the LRF frame [m] (defaults 0.0 and 0.06).
    """

    bracket_x_m: float = 0.15
    bracket_z_m: float = 0.30
    tilt_rad: float = math.radians(10.0)
    receiver_x_m: float = 0.0
    receiver_z_m: float = 0.06

    def __post_init__(self) -> None:
        for name in ("bracket_x_m", "bracket_z_m", "tilt_rad", "receiver_x_m", "receiver_z_m"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"MountParams.{name}: must be finite")
        if not 0.0 < self.tilt_rad < math.pi / 2:
            raise ValueError("MountParams.tilt_rad: the scanner must look down, 0 < tilt < 90°")

    def _native(self) -> _core._MountParams:
        m = _core._MountParams()
        m.bracket_x_m, m.bracket_z_m, m.tilt_rad = self.bracket_x_m, self.bracket_z_m, self.tilt_rad
        m.receiver_x_m, m.receiver_z_m = self.receiver_x_m, self.receiver_z_m
        return m


def scan_to_points(ranges, bearings, pose: Pose = Pose(), mount: MountParams = MountParams()) -> np.ndarray:
    """Transform returns into the navigation frame (Eq. 11).

    Parameters
    ----------
    ranges : array_like, shape (n,)
        Ranges [m].
    bearings : array_like, shape (n,)
        Bearings in the scan plane from x_r, counter-clockwise [rad].
    pose : Pose
        Robot pose during the scan.
    mount : MountParams
        LRF mounting geometry.

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        Points (x, y, z) in the navigation frame [m].
    """
    check_pose("pose", pose, Pose)
    _check_mount(mount)
    r = float_array("ranges", ranges, ndim=1, limit=MAX_COORDINATE_M)
    b = float_array("bearings", bearings, ndim=1, shape=(r.shape[0],), limit=MAX_ANGLE_RAD)
    return _core.scan_to_points(pose._native(), mount._native(), r, b)


def height_partials(
    range_m: float, bearing_rad: float, pose: Pose = Pose(), mount: MountParams = MountParams()
) -> tuple[float, float, float, float]:
    """Analytic partial derivatives of a return's height z_n (for Eq. 12).

    Returns
    -------
    tuple of float
        (∂z/∂l [m/m], ∂z/∂roll [m/rad], ∂z/∂pitch [m/rad], ∂z/∂yaw [m/rad]).
    """
    check_pose("pose", pose, Pose)
    _check_mount(mount)
    r = number("range_m", range_m, unit="metres")
    if r > MAX_COORDINATE_M:
        raise ValueError(f"range_m: must be at most {MAX_COORDINATE_M:g} m, got {range_m!r}")
    return _core.height_partials(pose._native(), mount._native(), r, angle("bearing_rad", bearing_rad))


def _check_mount(mount) -> None:
    if not isinstance(mount, MountParams):
        raise ValueError(f"mount: expected MountParams, got {type(mount).__name__}")
