"""Plain NumPy reference of stages 5 and 6 (paper Eqs. 15–20;
docs/traversability.md, docs/polar-histogram.md).

Written for clarity, not speed: one ``numpy.linalg.svd`` per patch and Python loops over
cells, exactly as the equations read. The compiled core (:mod:`ptinav.core`) must agree
with it; the tests compare the two and ``ptinav bench`` times them.

Grids follow docs/conventions.md: ``elevation[r, c]`` is the cell at x = c·cell_size,
y = r·cell_size.
"""

from __future__ import annotations

import math

import numpy as np

#: Bearings on a sector border land in the sector they open (see docs/polar-histogram.md).
BORDER_GUARD_SECTORS = 1e-9


def fit_plane(points) -> tuple[np.ndarray, float]:
    """Total-least-squares plane by SVD of the centred N×3 matrix (paper §5).

    Returns the unit normal (the right singular vector of the smallest singular value,
    oriented n_z ≥ 0) and the residual s3² [m²].
    """
    pts = np.asarray(points, dtype=np.float64)
    centred = pts - pts.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    normal = vt[2]
    if normal[2] < 0.0:
        normal = -normal
    return normal, float(s[2] ** 2)


def slope_deg(normal, yaw: float, conventional: bool = False) -> float:
    """max(|φ|, |θ|) of Eq. 15 at heading ``yaw`` [rad], or the conventional slope, in degrees."""
    nx, ny, nz = normal
    if conventional:
        # acos(n_z), in the form that stays accurate for small slopes.
        return math.degrees(math.atan2(math.hypot(nx, ny), nz))
    f = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    roll = math.asin(max(-1.0, min(1.0, -float(np.dot(normal, left)))))
    pitch = math.atan2(float(np.dot(normal, f)), nz)
    return math.degrees(max(abs(roll), abs(pitch)))


def traversability_index(
    normal,
    residual_m2: float,
    count: int,
    yaw: float,
    f1: float = 3.7,
    f2: float = 0.15,
    conventional: bool = False,
) -> float:
    """Eq. 16: τ = F1·max(|φ|, |θ|)[deg] + F2·σ[mm²]/N."""
    return f1 * slope_deg(normal, yaw, conventional) + f2 * (residual_m2 * 1e6) / count


def min_seen_cells(patch_half_size: int = 4, min_seen_fraction: float = 0.6) -> int:
    """N_min = ceil(fraction·(2L+1)²), at least 3."""
    side = 2 * patch_half_size + 1
    return max(3, math.ceil(min_seen_fraction * side * side - 1e-9))


def patch_ti(
    elevation,
    seen,
    cell_size: float,
    r: int,
    c: int,
    yaw: float,
    patch_half_size: int = 4,
    f1: float = 3.7,
    f2: float = 0.15,
    min_seen_fraction: float = 0.6,
    conventional: bool = False,
) -> float:
    """TI of the patch centred on cell (r, c); NaN if it leaves the grid or is too sparse."""
    rows, cols = elevation.shape
    L = patch_half_size
    if r - L < 0 or c - L < 0 or r + L >= rows or c + L >= cols:
        return math.nan
    points = []
    for rr in range(r - L, r + L + 1):
        for cc in range(c - L, c + L + 1):
            if seen[rr, cc]:
                points.append((cc * cell_size, rr * cell_size, elevation[rr, cc]))
    if len(points) < min_seen_cells(L, min_seen_fraction):
        return math.nan
    normal, residual = fit_plane(np.array(points))
    return traversability_index(normal, residual, len(points), yaw, f1, f2, conventional)


def traversability(
    elevation,
    seen,
    cell_size: float,
    yaw: float,
    *,
    conventional: bool = False,
    patch_half_size: int = 4,
    f1: float = 3.7,
    f2: float = 0.15,
    min_seen_fraction: float = 0.6,
) -> np.ndarray:
    """TI of every cell for one heading ``yaw`` [rad] (as ``ptinav.core.traversability``)."""
    elevation = np.asarray(elevation, dtype=np.float64)
    seen = np.asarray(seen).astype(bool)
    out = np.full(elevation.shape, math.nan)
    for r in range(elevation.shape[0]):
        for c in range(elevation.shape[1]):
            out[r, c] = patch_ti(
                elevation,
                seen,
                cell_size,
                r,
                c,
                yaw,
                patch_half_size,
                f1,
                f2,
                min_seen_fraction,
                conventional,
            )
    return out


def sector_of_offset(dx: float, dy: float, sectors: int = 72) -> int:
    """Eqs. 17, 19: k = floor(ε/ξ), ε = atan2(dy, dx) in [0, 2π)."""
    eps = math.atan2(dy, dx)
    if eps < 0.0:
        eps += 2.0 * math.pi
    k = math.floor(eps / (2.0 * math.pi / sectors) + BORDER_GUARD_SECTORS)
    return k % sectors


def polar_histogram(
    elevation,
    seen,
    cell_size: float,
    *,
    conventional: bool = False,
    window_size: int = 55,
    sectors: int = 72,
    unknown_ti: float = 0.0,
    equalize_sectors: bool = False,
    patch_half_size: int = 4,
    f1: float = 3.7,
    f2: float = 0.15,
    min_seen_fraction: float = 0.6,
) -> np.ndarray:
    """PTI h_k (Eqs. 17–20) of the window S* centred on the centre cell of the grid.

    S* is the central ``window_size``² cells; each cell other than the RGC adds
    τ²·(d_max − d) to its sector, τ evaluated at the sector's heading ρ_k = k·ξ and an
    unknown τ counted as ``unknown_ti``. With ``equalize_sectors`` each h_k is then scaled
    by W̄/W_k, W_k the sum of d_max − d over the cells of sector k.
    """
    elevation = np.asarray(elevation, dtype=np.float64)
    seen = np.asarray(seen).astype(bool)
    g = elevation.shape[0]
    half = window_size // 2
    centre = g // 2
    d_max = math.sqrt(2.0) * half * cell_size
    xi = 2.0 * math.pi / sectors
    h = np.zeros(sectors)
    weight_sum = np.zeros(sectors)
    for r in range(centre - half, centre + half + 1):
        for c in range(centre - half, centre + half + 1):
            dy, dx = r - centre, c - centre
            if dx == 0 and dy == 0:
                continue
            k = sector_of_offset(dx, dy, sectors)
            tau = patch_ti(
                elevation,
                seen,
                cell_size,
                r,
                c,
                k * xi,
                patch_half_size,
                f1,
                f2,
                min_seen_fraction,
                conventional,
            )
            if math.isnan(tau):
                tau = unknown_ti
            d = math.hypot(dx, dy) * cell_size
            h[k] += tau * tau * (d_max - d)
            weight_sum[k] += d_max - d
    if equalize_sectors:
        for k in range(sectors):
            if weight_sum[k] > 0.0:
                h[k] *= weight_sum.mean() / weight_sum[k]
    return h
