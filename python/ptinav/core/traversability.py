"""Stage 5: terrain traversability analysis (paper §5, Eqs. 15–16; docs/traversability.md).

A total-least-squares plane is fitted to the seen cells of the (2L+1)×(2L+1) patch around
each cell; a robot on that plane with yaw ψ has roll φ = asin(−n·l) and pitch
θ = atan2(n·f, n_z), and the traversability index is τ = F1·max(|φ|, |θ|) + F2·σ/N
(φ, θ in degrees, σ in mm², N seen cells). See docs/traversability.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ptinav import _core
from ptinav.core._checks import MAX_COORDINATE_M, angle, float_array, positive

#: Largest patch half size L [cells]: a 51 × 51 patch, 4 m of 80 mm cells (the paper's L
#: is 4); the work per window cell grows with (2L + 1)².
MAX_PATCH_HALF_SIZE = 25


@dataclass(frozen=True)
class TraversabilityParams:
    """Parameters of the traversability index (docs/traversability.md).

    Attributes
    ----------
    patch_half_size : int
        L [cells]: the patch is (2L+1)×(2L+1) cells. 4 (9×9 cells of 80 mm) envelopes a
        P3-DX (455 × 381 mm, half-diagonal 0.297 m) in every orientation.
    f1 : float
        F1, weight of the slope term [TI per degree] (default 3.7).
    f2 : float
        F2, weight of the roughness term σ/N [TI per mm²] (default 0.15).
    min_seen_fraction : float
        A patch needs N ≥ ceil(fraction·(2L+1)²) seen cells (default 0.6: 49 of 81),
        otherwise its TI is unknown.
    """

    patch_half_size: int = 4
    f1: float = 3.7
    f2: float = 0.15
    min_seen_fraction: float = 0.6

    def __post_init__(self) -> None:
        if (
            not isinstance(self.patch_half_size, (int, np.integer))
            or isinstance(self.patch_half_size, bool)
            or not 1 <= self.patch_half_size <= MAX_PATCH_HALF_SIZE
        ):
            raise ValueError(
                f"TraversabilityParams.patch_half_size: must be an integer in 1 … "
                f"{MAX_PATCH_HALF_SIZE}, got {self.patch_half_size!r}"
            )
        for name in ("f1", "f2"):
            v = getattr(self, name)
            if not math.isfinite(v) or not 0.0 <= v <= 1e6:
                raise ValueError(f"TraversabilityParams.{name}: must lie in [0, 1e6], got {v!r}")
        if not 0.0 < self.min_seen_fraction <= 1.0:
            raise ValueError("TraversabilityParams.min_seen_fraction: must be in (0, 1]")

    @property
    def min_seen_cells(self) -> int:
        """N_min = ceil(min_seen_fraction·(2L+1)²), at least 3."""
        return int(_core.min_seen_cells(self._native(False)))

    def _native(self, conventional: bool) -> _core._TraversabilityParams:
        p = _core._TraversabilityParams()
        p.patch_half_size = int(self.patch_half_size)
        p.f1, p.f2, p.min_seen_fraction = float(self.f1), float(self.f2), float(self.min_seen_fraction)
        p.conventional = bool(conventional)
        return p


def _elevation_and_seen(elevation, seen) -> tuple[np.ndarray, np.ndarray]:
    """Checked (float64, uint8 0/1) C-contiguous copies or views of a grid pair."""
    elev = float_array("elevation", elevation, ndim=2)
    s = np.asarray(seen)
    if s.dtype != np.bool_ and s.dtype.kind not in "iu":
        raise ValueError(f"seen: expected booleans or integers, got dtype {s.dtype}")
    if s.shape != elev.shape:
        raise ValueError(f"seen: expected shape {elev.shape} (that of elevation), got {s.shape}")
    s = np.ascontiguousarray(s != 0, dtype=np.uint8)
    if not np.all(np.isfinite(elev[s != 0])):
        raise ValueError("elevation: a seen cell holds NaN or infinity")
    return elev, s


def fit_plane(points) -> tuple[np.ndarray, float]:
    """Total-least-squares plane through points (paper §5; docs/traversability.md).

    Parameters
    ----------
    points : array_like, shape (N, 3)
        N ≥ 3 points (x, y, z) [m].

    Returns
    -------
    normal : numpy.ndarray, shape (3,)
        Unit normal with n_z ≥ 0: the right singular vector of the centred N×3 matrix with
        the smallest singular value s3.
    residual : float
        s3², the sum of squared orthogonal distances to the plane [m²].
    """
    pts = float_array("points", points, ndim=2, shape=(None, 3), finite=True, limit=MAX_COORDINATE_M)
    if pts.shape[0] < 3:
        raise ValueError(f"points: a plane needs at least 3 points, got {pts.shape[0]}")
    normal, residual = _core.fit_plane(pts)
    return np.asarray(normal, dtype=np.float64), float(residual)


def traversability(
    elevation,
    seen,
    cell_size: float,
    yaw: float,
    *,
    conventional: bool = False,
    params: TraversabilityParams | None = None,
) -> np.ndarray:
    """Traversability index (Eq. 16) of every cell for one heading (docs/traversability.md).

    Parameters
    ----------
    elevation : array_like, shape (rows, cols)
        Heights [m]; ``elevation[r, c]`` is the cell at x = c·cell_size, y = r·cell_size.
        Ignored where ``seen`` is false (may be NaN there).
    seen : array_like of bool or int, shape (rows, cols)
        True (nonzero) where the cell has been seen.
    cell_size : float
        Cell size [m].
    yaw : float
        Heading ψ of the robot, the same for every cell [rad].
    conventional : bool
        Use the yaw-independent slope acos(n_z) instead of max(|φ|, |θ|).
    params : TraversabilityParams, optional
        Patch size, weights and N_min; defaults when omitted.

    Returns
    -------
    numpy.ndarray of float64, shape (rows, cols)
        τ of every cell; NaN where the patch leaves the grid or has fewer than N_min seen
        cells.
    """
    params = TraversabilityParams() if params is None else params
    if not isinstance(params, TraversabilityParams):
        raise ValueError("params: expected a TraversabilityParams")
    elev, s = _elevation_and_seen(elevation, seen)
    cs = positive("cell_size", cell_size)
    return _core.traversability(elev, s, cs, angle("yaw", yaw), params._native(conventional))


def roll_pitch_on_plane(normal, yaw: float) -> tuple[float, float]:
    """Roll φ = asin(−n·l) and pitch θ = atan2(n·f, n_z) [rad] of a robot with yaw ``yaw``
    standing on the plane of unit normal ``normal`` (exact form of Eq. 15,
    docs/traversability.md)."""
    n = float_array("normal", normal, ndim=1, shape=(3,), finite=True)
    if abs(np.linalg.norm(n) - 1.0) > 1e-9:
        raise ValueError("normal: must be a unit vector")
    return tuple(_core.roll_pitch_on_plane(n, angle("yaw", yaw)))


def slope_deg(normal, yaw: float, *, conventional: bool = False) -> float:
    """Slope term of Eq. 16 [deg]: max(|φ|, |θ|) at heading ``yaw`` [rad], or acos(n_z)."""
    n = float_array("normal", normal, ndim=1, shape=(3,), finite=True)
    if abs(np.linalg.norm(n) - 1.0) > 1e-9 or n[2] < 0.0:
        raise ValueError("normal: must be a unit vector with n_z >= 0")
    return float(_core.slope_deg(n, angle("yaw", yaw), bool(conventional)))
