"""The map's layers as a ROS robot's tools want them (docs/ros.md, "Topics").

:func:`map_grid` makes the navigator's sparse terrain map (``NavigationCycle.map_cells``)
dense; :func:`traversability_values` turns it into the cost layer of an OccupancyGrid,
with the corridor check's own limits (docs/clearance.md), heading-free:

- **lethal (100)** where no heading is safe: the robot standing on the cell's TI patch
  would roll or pitch more than ``clearance.max_slope_deg`` at every heading (Eq. 15 over
  the headings 0 … 180° in 22.5° steps; a roll or pitch at ψ is the same at ψ + 180°), or
  the plane of the small roughness patch (``clearance.roughness_patch_half_size``) leaves
  σ/N above ``clearance.max_roughness_mm2`` (a step, whatever the slope: Eq. 16's
  roughness term);
- **unknown (−1)** where the TI patch has too few seen cells;
- otherwise **0 … 99**: 99 · (the best heading's max(|φ|, |θ|)) / max_slope_deg. A 1:12
  curb ramp (4.8°) reads 34 along its fall line and less across it at 45°; a 12 cm curb
  is lethal.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ptinav.core import traversability

#: Headings the best slope is taken over [rad] (0 … 157.5°; ψ and ψ + π are alike).
HEADINGS_RAD = tuple(k * math.pi / 8.0 for k in range(8))

LETHAL, UNKNOWN = 100, -1


def map_grid(cells: dict, cell_m: float, pad: int) -> dict:
    """Dense grids of map cells ``cells`` (``i``, ``j``, ``elevation``, ``certainty``):
    ``elevation`` [m] (NaN unseen), ``seen``, ``i0``, ``j0`` (map indices of element
    [0, 0]: column i − i0, row j − j0) and ``cell_m``; ``pad`` cells of margin around the
    seen ones. An empty map gives 0 × 0 grids."""
    i = np.asarray(cells["i"], dtype=np.int64)
    j = np.asarray(cells["j"], dtype=np.int64)
    if i.size == 0:
        return {
            "elevation": np.zeros((0, 0)),
            "seen": np.zeros((0, 0), bool),
            "i0": 0,
            "j0": 0,
            "cell_m": float(cell_m),
        }
    i0, j0 = int(i.min()) - pad, int(j.min()) - pad
    cols, rows = int(i.max()) - i0 + 1 + pad, int(j.max()) - j0 + 1 + pad
    elev = np.full((rows, cols), np.nan)
    elev[j - j0, i - i0] = cells["elevation"]
    seen = np.zeros((rows, cols), bool)
    seen[j - j0, i - i0] = np.asarray(cells["certainty"]) > 0
    return {"elevation": elev, "seen": seen, "i0": i0, "j0": j0, "cell_m": float(cell_m)}


def traversability_values(grid: dict, params) -> np.ndarray:
    """The OccupancyGrid values (int8, rows +y, columns +x) of a :func:`map_grid` under
    the navigator's :class:`ptinav.core.NavigationParams` ``params``."""
    elev, seen, cs = grid["elevation"], grid["seen"], grid["cell_m"]
    if elev.size == 0:
        return np.zeros(elev.shape, dtype=np.int8)
    h = np.where(seen, elev, 0.0)
    tp = params.histogram.traversability
    cl = params.clearance
    slope_only = replace(tp, f1=1.0, f2=0.0)  # τ = max(|φ|, |θ|) [deg]
    conventional = params.ti_mode == "conventional"
    best = None
    for yaw in HEADINGS_RAD:
        s = traversability(h, seen, cs, yaw, conventional=conventional, params=slope_only)
        best = s if best is None else np.fmin(best, s)
        if conventional:  # yaw-free: one heading says all
            break
    rough = traversability(
        h, seen, cs, 0.0, params=replace(tp, patch_half_size=cl.roughness_patch_half_size, f1=0.0, f2=1.0)
    )  # σ/N [mm²]
    out = np.full(elev.shape, UNKNOWN, dtype=np.int8)
    known = np.isfinite(best)
    with np.errstate(invalid="ignore"):
        lethal = known & ((best > cl.max_slope_deg) | (np.nan_to_num(rough, nan=0.0) > cl.max_roughness_mm2))
        cost = np.clip(np.round(99.0 * best / cl.max_slope_deg), 0, 99)
    out[known] = cost[known].astype(np.int8)
    out[lethal] = LETHAL
    return out


def elevation_points(grid: dict) -> np.ndarray:
    """Centres (x, y, elevation) of the seen cells, in the map's frame [m]."""
    rows, cols = np.nonzero(grid["seen"])
    cs = grid["cell_m"]
    return np.column_stack(
        [(cols + grid["i0"]) * cs, (rows + grid["j0"]) * cs, grid["elevation"][rows, cols]]
    ).astype(np.float64)
