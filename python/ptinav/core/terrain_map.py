"""Stage 4: the extended terrain map (paper §4.2, Eqs. 12–14; docs/terrain-map.md).

Two 2.5-D layers over the navigation frame: elevation h [m] and certainty c (0 … 255,
0 = never seen). Cell (i, j) covers x ∈ [i·cs, (i+1)·cs), y ∈ [j·cs, (j+1)·cs); negative
indices are allowed. Storage grows with the area seen (tiles allocated on demand).
docs/terrain-map.md states every rule and default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ptinav import _core
from ptinav.core._checks import (
    MAX_ANGLE_RAD,
    MAX_COORDINATE_M,
    bool_array,
    float_array,
    integer,
    number,
    pose as check_pose,
    real,
)
from ptinav.core.sensor_model import MountParams, Pose

#: Largest |i| or |j| of a cell [cells] (2^30: 86 000 km at 8 cm).
MAX_CELL_INDEX = 1 << 30


#: Largest window :meth:`TerrainMap.extract_window` copies [cells]: 4.2 M cells, about
#: 40 MB with the certainty layer (the navigator's is ws + 2L = 63).
MAX_WINDOW_CELLS = 2047


def _check_pose(name: str, value) -> Pose:
    return check_pose(name, value, Pose)


#: Finest and coarsest map cell [m]: the map's tiles grow as the inverse square of the
#: cell (the paper's is 80 mm; 1 cm makes 64 times as many cells).
MIN_CELL_SIZE_M = 0.01
MAX_CELL_SIZE_M = 1.0


@dataclass(frozen=True)
class TerrainMapParams:
    """Parameters of the extended terrain map and its certainty-assisted filter.

    Attributes
    ----------
    cell_size_m : float
        Side of a square cell [m] (default 0.08, the paper's 80 × 80 mm).
    certainty_increment : int
        a of Eq. 13 [count per consistent hit] (default 3, 1 … 255).
    range_error_m : float
        δl of Eq. 12, the maximum range error of the LMS 200 [m] (default 0.032).
    tile_size_cells : int
        Side of a storage tile [cells], a power of two ≤ 4096 (default 64: 5.12 m).
    filter_enabled : bool
        Run the certainty-assisted filter after every scan (default True).
    filter_min_neighbours : int
        Seen cells needed among the 8 neighbours before a cell is judged (default 6).
    filter_certainty_margin : int
        The cell is "low certainty" if c + margin ≤ the lower median of its seen
        neighbours' certainties [count] (default 12: four consistent hits).
    filter_height_m : float
        The cell "stands out" if it is more than this above (or below) every seen
        neighbour [m] (default 0.05).
    """

    cell_size_m: float = 0.08
    certainty_increment: int = 3
    range_error_m: float = 0.032
    tile_size_cells: int = 64
    filter_enabled: bool = True
    filter_min_neighbours: int = 6
    filter_certainty_margin: int = 12
    filter_height_m: float = 0.05

    def __post_init__(self) -> None:
        c = number("TerrainMapParams.cell_size_m", self.cell_size_m, 0.0, strict=True)
        if not MIN_CELL_SIZE_M <= c <= MAX_CELL_SIZE_M:
            raise ValueError(
                f"TerrainMapParams.cell_size_m: must lie in {MIN_CELL_SIZE_M} … "
                f"{MAX_CELL_SIZE_M} m, got {self.cell_size_m!r}"
            )
        integer("TerrainMapParams.certainty_increment", self.certainty_increment, 1, 255)
        number("TerrainMapParams.range_error_m", self.range_error_m, 0.0)
        n = integer("TerrainMapParams.tile_size_cells", self.tile_size_cells, 1, 1024)
        if n & (n - 1):
            raise ValueError(f"TerrainMapParams.tile_size_cells: must be a power of two, got {n}")
        if not isinstance(self.filter_enabled, (bool, np.bool_)):
            raise ValueError(f"TerrainMapParams.filter_enabled: must be a bool, got {self.filter_enabled!r}")
        integer("TerrainMapParams.filter_min_neighbours", self.filter_min_neighbours, 1, 8)
        integer("TerrainMapParams.filter_certainty_margin", self.filter_certainty_margin, 0, 255)
        number("TerrainMapParams.filter_height_m", self.filter_height_m, 0.0)

    def _native(self) -> _core._TerrainMapParams:
        p = _core._TerrainMapParams()
        p.cell_size_m = float(self.cell_size_m)
        p.certainty_increment = int(self.certainty_increment)
        p.range_error_m = float(self.range_error_m)
        p.tile_size_cells = int(self.tile_size_cells)
        p.filter_enabled = bool(self.filter_enabled)
        p.filter_min_neighbours = int(self.filter_min_neighbours)
        p.filter_certainty_margin = int(self.filter_certainty_margin)
        p.filter_height_m = float(self.filter_height_m)
        return p


@dataclass(frozen=True)
class RegistrationStats:
    """What one :meth:`TerrainMap.register_scan` did (counts).

    Attributes
    ----------
    returns_total : int
        Returns in the scan.
    returns_masked : int
        Returns dropped by ``keep``.
    returns_invalid : int
        Returns skipped as not a distance: non-finite or non-positive range, non-finite
        bearing, or a point beyond the cell index range.
    returns_registered : int
        Returns that updated a cell by Eqs. 13–14.
    consistent_hits : int
        Registered returns for which the Eq. 13 condition held (|z − h| ≤ Δz_max or
        c = 0).
    inconsistent_hits : int
        Registered returns that violated Δz_max (certainty unchanged).
    elevation_raises : int
        Returns that raised h of an already seen cell (Eq. 14).
    new_cells : int
        Cells seen for the first time.
    cells_changed : int
        Distinct cells whose h or c changed, filter removals included.
    cells_removed : int
        Cells set back to unseen by the certainty-assisted filter.
    tiles_allocated : int
        Storage tiles created.
    """

    returns_total: int
    returns_masked: int
    returns_invalid: int
    returns_registered: int
    consistent_hits: int
    inconsistent_hits: int
    elevation_raises: int
    new_cells: int
    cells_changed: int
    cells_removed: int
    tiles_allocated: int

    @classmethod
    def _from_native(cls, s) -> "RegistrationStats":
        return cls(**{f.name: int(getattr(s, f.name)) for f in fields(cls)})


@dataclass(frozen=True)
class SeenCells:
    """Every seen cell of a map, as parallel arrays (ordered by tile, then row).

    Attributes
    ----------
    i, j : numpy.ndarray of int32
        Cell indices along x and y.
    elevation : numpy.ndarray of float64
        h [m].
    certainty : numpy.ndarray of uint8
        c, 1 … 255.
    """

    i: np.ndarray
    j: np.ndarray
    elevation: np.ndarray
    certainty: np.ndarray

    def __len__(self) -> int:
        return int(self.i.shape[0])


def motion_continuity_bound(
    range_m: float,
    bearing_rad: float,
    pose: Pose,
    previous_pose: Pose,
    mount: MountParams = MountParams(),
    range_error_m: float = 0.032,
) -> float:
    """Motion-continuity bound Δz_max of one return (Eq. 12, docs/terrain-map.md).

    Parameters
    ----------
    range_m, bearing_rad : float
        The return [m], [rad].
    pose, previous_pose : Pose
        Robot poses of this scan and of the previous one.
    mount : MountParams
        LRF mounting geometry.
    range_error_m : float
        δl [m].

    Returns
    -------
    float
        Δz_max [m].
    """
    _check_pose("pose", pose)
    _check_pose("previous_pose", previous_pose)
    return _core.motion_continuity_bound(
        pose._native(),
        previous_pose._native(),
        mount._native(),
        number("range_m", range_m, 0.0, strict=True),
        number("bearing_rad", bearing_rad, -math.inf),
        number("range_error_m", range_error_m, 0.0),
    )


class TerrainMap:
    """The extended terrain map: elevation + certainty grids (paper §4.2, docs/terrain-map.md).

    Parameters
    ----------
    params : TerrainMapParams, optional
        Cell size, Eq. 12–13 constants and the filter's thresholds.

    Examples
    --------
    >>> m = TerrainMap()
    >>> stats = m.register_scan(ranges, bearings, pose, previous_pose)   # doctest: +SKIP
    >>> elevation, seen = m.extract_window(*m.cell_of(pose.x, pose.y), 55)  # doctest: +SKIP
    """

    def __init__(self, params: TerrainMapParams | None = None) -> None:
        if params is None:
            params = TerrainMapParams()
        if not isinstance(params, TerrainMapParams):
            raise ValueError(f"params: expected TerrainMapParams, got {type(params).__name__}")
        self._params = params
        self._map = _core._TerrainMap(params._native())

    @property
    def params(self) -> TerrainMapParams:
        """The parameters the map was built with."""
        return self._params

    def register_scan(
        self,
        ranges,
        bearings,
        pose: Pose,
        previous_pose: Pose | None = None,
        *,
        keep=None,
        mount: MountParams = MountParams(),
    ) -> RegistrationStats:
        """Register one scan (Eqs. 11–14), then run the certainty-assisted filter.

        Returns are registered in scan order, each against its cell's current h and c;
        Δz_max (Eq. 12) comes from the pose change ``previous_pose`` → ``pose``.

        Parameters
        ----------
        ranges : array_like, shape (n,)
            Ranges [m]. NaN, infinite or non-positive ranges are skipped and counted in
            ``returns_invalid``.
        bearings : array_like, shape (n,)
            Bearings [rad] from x_r, counter-clockwise.
        pose : Pose
            Robot pose while the scan was taken.
        previous_pose : Pose, optional
            Pose of the previous registered scan; None (the first scan) means no motion,
            so only the range term bounds Δz_max.
        keep : array_like of bool, shape (n,), optional
            False drops a return (e.g. the output of ``filter_mixed_pixels``).
        mount : MountParams
            LRF mounting geometry.

        Returns
        -------
        RegistrationStats
        """
        _check_pose("pose", pose)
        prev = pose if previous_pose is None else _check_pose("previous_pose", previous_pose)
        r = float_array("ranges", ranges, ndim=1, limit=MAX_COORDINATE_M)
        b = float_array("bearings", bearings, ndim=1, shape=(r.shape[0],), limit=MAX_ANGLE_RAD)
        k = np.ones(r.shape[0], dtype=np.bool_) if keep is None else bool_array("keep", keep, r.shape[0])
        if not isinstance(mount, MountParams):
            raise ValueError(f"mount: expected MountParams, got {type(mount).__name__}")
        s = self._map.register_scan(pose._native(), prev._native(), mount._native(), r, b, k)
        return RegistrationStats._from_native(s)

    def register_point(self, x: float, y: float, z: float, dz_max: float) -> bool:
        """Apply Eqs. 13–14 to one point of the navigation frame (no filter).

        Parameters
        ----------
        x, y, z : float
            The point [m].
        dz_max : float
            Its motion-continuity bound Δz_max [m].

        Returns
        -------
        bool
            False if the point was not finite or beyond the index range (then ignored).
        """
        args = [real(name, v) for name, v in (("x", x), ("y", y), ("z", z), ("dz_max", dz_max))]
        return bool(self._map.register_point(*args))

    def filter_cells(self, cells) -> int:
        """Run the certainty-assisted filter on cells and their 8-neighbours.

        Parameters
        ----------
        cells : array_like of int, shape (n, 2)
            (i, j) of each cell.

        Returns
        -------
        int
            Cells set back to unseen.
        """
        arr = np.asarray(cells)
        if arr.size == 0:
            arr = np.zeros((0, 2), dtype=np.int32)
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.dtype.kind not in "iu":
            raise ValueError(f"cells: expected integers of shape (n, 2), got {arr.dtype} {arr.shape}")
        if arr.size and np.abs(arr.astype(np.int64)).max() > MAX_CELL_INDEX - 1:
            raise ValueError(f"cells: indices must lie within ±{MAX_CELL_INDEX - 1}")
        return int(self._map.filter_cells(np.ascontiguousarray(arr, dtype=np.int32)))

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """Indices (i, j) of the cell holding the point (x, y) [m] (floor division)."""
        xf = number("x", x, -math.inf)
        yf = number("y", y, -math.inf)
        try:
            return self._map.cell_of(xf, yf)
        except IndexError:
            raise ValueError(f"(x, y) = ({x!r}, {y!r}): beyond the cell index range") from None

    def cell_center(self, i: int, j: int) -> tuple[float, float]:
        """Centre (x, y) [m] of cell (i, j)."""
        return self._map.cell_center(self._index("i", i), self._index("j", j))

    def elevation_at(self, i: int, j: int) -> float:
        """Elevation h [m] of cell (i, j); 0.0 if unseen."""
        return float(self._map.elevation_at(self._index("i", i), self._index("j", j)))

    def certainty_at(self, i: int, j: int) -> int:
        """Certainty c of cell (i, j); 0 = unseen."""
        return int(self._map.certainty_at(self._index("i", i), self._index("j", j)))

    def seen(self, i: int, j: int) -> bool:
        """True if cell (i, j) has been seen."""
        return self.certainty_at(i, j) > 0

    def extract_window(self, center_i: int, center_j: int, size: int, *, with_certainty: bool = False):
        """Copy a square window of the map for traversability analysis (docs/conventions.md layout).

        Parameters
        ----------
        center_i, center_j : int
            Cell at the centre of the window.
        size : int
            Side of the window [cells], odd.
        with_certainty : bool
            Also return the certainty layer.

        Returns
        -------
        elevation : numpy.ndarray, float64, shape (size, size)
            ``elevation[r, c]`` is cell (center_i − size//2 + c, center_j − size//2 + r):
            rows go with +y, columns with +x. Unseen cells hold 0.0.
        seen : numpy.ndarray, bool, shape (size, size)
        certainty : numpy.ndarray, uint8, shape (size, size)
            Only with ``with_certainty=True``.
        """
        ci, cj = self._index("center_i", center_i), self._index("center_j", center_j)
        n = integer("size", size, 1, MAX_WINDOW_CELLS)
        if n % 2 == 0:
            raise ValueError(f"size: must be odd, got {n}")
        h, seen, c = self._map.extract_window(ci, cj, n)
        return (h, seen, c) if with_certainty else (h, seen)

    def seen_cells(self) -> SeenCells:
        """Every seen cell as parallel arrays (for plots and exports)."""
        i, j, h, c = self._map.seen_cells()
        return SeenCells(i=i, j=j, elevation=h, certainty=c)

    @property
    def seen_cell_count(self) -> int:
        """Number of seen cells."""
        return int(self._map.seen_cell_count())

    def last_changed_cells(self) -> np.ndarray:
        """Cells whose h or c changed in the last :meth:`register_scan`, sorted.

        Returns
        -------
        numpy.ndarray, int32, shape (n, 2)
            (i, j) rows, filter removals included.
        """
        return self._map.last_changed_cells()

    @property
    def revision(self) -> int:
        """Number of :meth:`register_scan` calls so far."""
        return int(self._map.revision())

    def tile_revision(self, i: int, j: int) -> int:
        """Revision at which the tile holding cell (i, j) last changed (0: never)."""
        return int(self._map.tile_revision(self._index("i", i), self._index("j", j)))

    @property
    def tile_count(self) -> int:
        """Storage tiles allocated."""
        return int(self._map.tile_count())

    @property
    def memory_bytes(self) -> int:
        """Bytes held by the map (tiles, their headers and the hash table)."""
        return int(self._map.memory_bytes())

    def clear(self) -> None:
        """Remove every cell and tile."""
        self._map.clear()

    @staticmethod
    def _index(name: str, value) -> int:
        return integer(name, value, -MAX_CELL_INDEX + 1, MAX_CELL_INDEX - 1)
