"""Stage 6: the polar traversability index (PTI) histogram (paper §6, Eqs. 17–20;
docs/polar-histogram.md).

Every cell of the ws×ws window S* around the robot geometric centre (RGC) lies in the
sector k = floor(ε/ξ) of its bearing ε; its TI is evaluated for that sector's heading
ρ_k = k·ξ and adds m = τ²·(d_max − d) to h_k. See docs/polar-histogram.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ptinav import _core
from ptinav.core._checks import float_array, positive
from ptinav.core.traversability import TraversabilityParams, _elevation_and_seen

#: Largest window side ws [cells]: 40 m of 80 mm cells (the paper's is 55); the window's
#: grids take about 20 bytes per cell, 5 MB at this size.
MAX_WINDOW_SIZE = 501
#: Most sectors: 0.1° each.
MAX_SECTORS = 3600


@dataclass(frozen=True)
class PolarHistogramParams:
    """Parameters of the PTI histogram (docs/polar-histogram.md).

    Attributes
    ----------
    window_size : int
        ws, side of the window S* [cells], odd (default 55: 4.4 m of 80 mm cells).
    sectors : int
        n, number of sectors; ξ = 360°/n (default 72: 5°).
    unknown_ti : float
        TI counted for a window cell whose TI is unknown (default 0: it adds nothing).
    equalize_sectors : bool
        Scale h_k by W̄/W_k, W_k = Σ (d_max − d) over the cells of sector k: removes the
        grid's unequal share of cells among sectors (up to 3× between neighbours). Off by
        default (Eq. 20 as written); the steering defaults assume it on.
    pool_sectors : int
        l: sector k reads the cells of the sectors k−l … k+l, weighted l + 1 − |i| (default
        0: its own cells, Eq. 20; the navigator uses 1, docs/polar-histogram.md).
    known_weight_floor : float
        f ∈ (0, 1]: divide each sector's (pooled) sum by max(K, f·W) instead of W, K the
        weight of its cells whose TI is known and W that of all its cells, so that a
        sector seen in part reads what its seen part reads (default 1: unknown cells add
        nothing, Eq. 20 as written; the navigator uses 0.25, docs/polar-histogram.md).
    traversability : TraversabilityParams
        Patch size, weights and N_min of the TIs.

    Notes
    -----
    The grid passed to :func:`polar_histogram` must be square with an odd side G ≥ ws;
    its centre cell is the RGC and its central ws×ws cells are S*. A grid of side
    ws + 2L gives every window cell a complete patch.
    """

    window_size: int = 55
    sectors: int = 72
    unknown_ti: float = 0.0
    equalize_sectors: bool = False
    pool_sectors: int = 0
    known_weight_floor: float = 1.0
    traversability: TraversabilityParams = field(default_factory=TraversabilityParams)

    def __post_init__(self) -> None:
        ws = self.window_size
        if (
            not isinstance(ws, (int, np.integer))
            or isinstance(ws, bool)
            or not 3 <= ws <= MAX_WINDOW_SIZE
            or ws % 2 == 0
        ):
            raise ValueError(
                f"PolarHistogramParams.window_size: must be an odd integer in 3 … "
                f"{MAX_WINDOW_SIZE}, got {ws!r}"
            )
        if (
            not isinstance(self.sectors, (int, np.integer))
            or isinstance(self.sectors, bool)
            or not 1 <= self.sectors <= MAX_SECTORS
        ):
            raise ValueError(
                f"PolarHistogramParams.sectors: must be an integer in 1 … {MAX_SECTORS}, got {self.sectors!r}"
            )
        if not math.isfinite(self.unknown_ti) or self.unknown_ti < 0.0:
            raise ValueError("PolarHistogramParams.unknown_ti: must be finite and >= 0")
        if not isinstance(self.equalize_sectors, (bool, np.bool_)):
            raise ValueError("PolarHistogramParams.equalize_sectors: must be a bool")
        if (
            not isinstance(self.pool_sectors, (int, np.integer))
            or isinstance(self.pool_sectors, bool)
            or self.pool_sectors < 0
            or 2 * self.pool_sectors >= self.sectors
        ):
            raise ValueError(
                "PolarHistogramParams.pool_sectors: must be an integer >= 0 and below half the sectors"
            )
        if not (
            isinstance(self.known_weight_floor, (int, float, np.floating, np.integer))
            and not isinstance(self.known_weight_floor, bool)
            and 0.0 < self.known_weight_floor <= 1.0
        ):
            raise ValueError("PolarHistogramParams.known_weight_floor: must lie in (0, 1]")
        if not isinstance(self.traversability, TraversabilityParams):
            raise ValueError("PolarHistogramParams.traversability: expected a TraversabilityParams")

    @property
    def grid_size(self) -> int:
        """Side of the grid that gives every window cell a complete patch: ws + 2L [cells]."""
        return self.window_size + 2 * self.traversability.patch_half_size

    def _native(self) -> _core._PolarHistogramParams:
        p = _core._PolarHistogramParams()
        p.window_size, p.sectors, p.unknown_ti = (
            int(self.window_size),
            int(self.sectors),
            float(self.unknown_ti),
        )
        p.equalize_sectors = bool(self.equalize_sectors)
        p.known_weight_floor = float(self.known_weight_floor)
        p.pool_sectors = int(self.pool_sectors)
        return p


def _check_grid(elevation, seen, cell_size, params: PolarHistogramParams):
    elev, s = _elevation_and_seen(elevation, seen)
    g = elev.shape[0]
    if elev.shape[1] != g or g % 2 == 0:
        raise ValueError(
            f"elevation: expected a square grid of odd side (its centre cell is the RGC), "
            f"got shape {elev.shape}"
        )
    if g < params.window_size:
        raise ValueError(
            f"elevation: the grid ({g} cells) is smaller than the window (window_size = {params.window_size})"
        )
    return elev, s, positive("cell_size", cell_size)


class PolarHistogram:
    """Reusable PTI histogram: geometry tables and buffers built once per parameter set.

    Parameters
    ----------
    params : PolarHistogramParams, optional
    conventional : bool
        Use the conventional (yaw-free) TI.

    Notes
    -----
    Not safe to share between threads; use one object per thread.
    """

    def __init__(self, params: PolarHistogramParams | None = None, *, conventional: bool = False):
        self.params = PolarHistogramParams() if params is None else params
        if not isinstance(self.params, PolarHistogramParams):
            raise ValueError("params: expected a PolarHistogramParams")
        self.conventional = bool(conventional)
        self._impl = _core._PolarHistogram(
            self.params._native(), self.params.traversability._native(self.conventional)
        )

    def compute(self, elevation, seen, cell_size: float) -> np.ndarray:
        """PTI h_k of the window centred on the grid's centre cell [TI²·m], shape (sectors,)."""
        elev, s, cs = _check_grid(elevation, seen, cell_size, self.params)
        return self._impl.compute(elev, s, cs)

    def accumulate(self, ti_window, cell_size: float) -> np.ndarray:
        """Eqs. 18–20 on TIs already evaluated per sector heading (ws × ws, NaN unknown)."""
        ws = self.params.window_size
        ti = float_array("ti_window", ti_window, ndim=2, shape=(ws, ws))
        return self._impl.accumulate(ti, positive("cell_size", cell_size))

    @property
    def window_ti(self) -> np.ndarray:
        """Polar TI of every window cell from the last :meth:`compute` (ws × ws, NaN unknown)."""
        return self._impl.window_ti

    @property
    def sector_table(self) -> np.ndarray:
        """Sector of every window cell (ws × ws, −1 at the RGC)."""
        return self._impl.sector_table

    @property
    def weight_table_cells(self) -> np.ndarray:
        """d_max − d of every window cell in cells (ws × ws, 0 at the RGC); × cell size = [m]."""
        return self._impl.weight_table_cells

    @property
    def sector_scale(self) -> np.ndarray:
        """Factor applied to each h_k: W̄/W_k with ``equalize_sectors``, else 1."""
        return self._impl.sector_scale

    def sector_heading(self, k: int) -> float:
        """ρ_k = k·ξ [rad], the heading at which sector k's TIs are evaluated."""
        return float(self._impl.sector_heading_rad(int(k)))


def polar_histogram(
    elevation,
    seen,
    cell_size: float,
    *,
    conventional: bool = False,
    params: PolarHistogramParams | None = None,
) -> np.ndarray:
    """PTI h_k (Eqs. 17–20) of the window whose RGC is the centre cell of the grid
    (docs/polar-histogram.md).

    Parameters
    ----------
    elevation : array_like, shape (G, G)
        Heights [m], G odd and ≥ window_size; ``elevation[r, c]`` is the cell at
        x = c·cell_size, y = r·cell_size. The window S* is the central ws×ws cells.
    seen : array_like of bool or int, shape (G, G)
        True where seen.
    cell_size : float
        Cell size [m].
    conventional : bool
        Use the conventional (yaw-free) TI.
    params : PolarHistogramParams, optional

    Returns
    -------
    numpy.ndarray of float64, shape (sectors,)
        h_k [TI²·m]; sector k covers bearings [k·ξ, (k+1)·ξ) from +x.
    """
    return PolarHistogram(params, conventional=conventional).compute(elevation, seen, cell_size)
