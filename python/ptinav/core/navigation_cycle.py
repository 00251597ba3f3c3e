"""Stage 9: one navigation cycle (paper §7.2) — K scans in, one motion command out.

segment (Eqs. 1–10) → remove mixed pixels (§4.1) → register each scan at its interpolated
pose (Eqs. 11–14) → local window S* → TI and PTI (Eqs. 15–20) → steering. One Python call
per cycle; the GIL is released while the core works.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from ptinav import _core
from ptinav.core._checks import MAX_COORDINATE_M, MAX_RATE_RADPS, float_array, pose as check_pose
from ptinav.core.clearance import ClearanceParams
from ptinav.core.polar_histogram import PolarHistogramParams
from ptinav.core.pose_estimator import PoseEstimatorParams
from ptinav.core.route import RouteParams
from ptinav.core.scan import MixedPixelParams, SegmenterParams
from ptinav.core.search import SearchParams
from ptinav.core.sensor_model import MountParams, Pose
from ptinav.core.steering import SteeringCommand, SteeringParams
from ptinav.core.terrain_map import TerrainMapParams

TI_MODES = ("polar", "conventional")


#: Most values per scan: the 0xB0 count word has 10 bits (SICK telegram listing, Table 7-25).
MAX_BEAMS = 1023
#: Most scans per cycle: one second of the LMS 200 at 75 Hz (the paper's K is 7).
MAX_SCANS_PER_CYCLE = 75
#: Range of the time between scans [s]: 1 kHz … 1 Hz. Together with MAX_SCANS_PER_CYCLE it
#: bounds the nominal cycle period, which sizes the acceleration steps of the first command.
SCAN_PERIOD_RANGE_S = (0.001, 1.0)


@dataclass(frozen=True)
class ScanLayout:
    """Layout of one LMS 200 scan and the part the cycle uses (docs/conventions.md).

    Attributes
    ----------
    beams : int
        Values per scan (181 for the 180°/1° variant).
    first_bearing_rad : float
        Bearing of value 0, the rightmost [rad] (−90°).
    angular_step_rad : float
        δ: bearing step [rad] (1°).
    first_used_beam, last_used_beam : int
        The values used, inclusive (paper: the 151 central values, 15 … 165).
    scan_period_s : float
        Time from one scan to the next [s] (1/75: the LMS 200's mirror turns at 75 Hz in
        its 180°/1° variant, TL p. 19; the paper's 13.3 ms). A cycle of ``scans_per_cycle``
        scans lasts this many periods (7/75 s = 93.3 ms): the robot loop's metrics and
        command limiter take that as the nominal cycle period (docs/navigation-cycle.md,
        "Decisions", also for the first cycle's steering step).
    """

    beams: int = 181
    first_bearing_rad: float = math.radians(-90.0)
    angular_step_rad: float = math.radians(1.0)
    first_used_beam: int = 15
    last_used_beam: int = 165
    scan_period_s: float = _core._ScanLayout().scan_period_s  # defined in navigation_cycle.hpp

    def __post_init__(self) -> None:
        if (
            isinstance(self.beams, bool)
            or not isinstance(self.beams, numbers.Integral)
            or not 3 <= self.beams <= MAX_BEAMS
        ):
            raise ValueError(f"ScanLayout.beams: must be an integer in 3 … {MAX_BEAMS}, got {self.beams!r}")
        for name in ("first_used_beam", "last_used_beam"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral):
                raise ValueError(f"ScanLayout.{name}: must be an integer, got {v!r}")
        if not (math.isfinite(self.angular_step_rad) and 0.0 < self.angular_step_rad < math.pi / 2):
            raise ValueError("ScanLayout.angular_step_rad: must lie in (0, pi/2)")
        if not math.isfinite(self.first_bearing_rad):
            raise ValueError("ScanLayout.first_bearing_rad: must be finite")
        if not 0 <= self.first_used_beam <= self.last_used_beam - 2 < self.beams - 2:
            raise ValueError(
                "ScanLayout.first_used_beam/last_used_beam: need 0 <= first, first + 2 <= last < beams"
            )
        lo, hi = SCAN_PERIOD_RANGE_S
        p = self.scan_period_s
        if isinstance(p, bool) or not isinstance(p, numbers.Real) or not lo <= p <= hi:
            raise ValueError(f"ScanLayout.scan_period_s: must lie in [{lo}, {hi}] s, got {p!r}")

    @property
    def scan_rate_hz(self) -> float:
        """Scans per second [Hz], 1 / ``scan_period_s`` (75.0 exactly by default)."""
        return 1.0 / self.scan_period_s

    def _native(self) -> _core._ScanLayout:
        s = _core._ScanLayout()
        s.beams, s.first_bearing_rad, s.angular_step_rad = (
            self.beams,
            self.first_bearing_rad,
            self.angular_step_rad,
        )
        s.first_used_beam, s.last_used_beam = self.first_used_beam, self.last_used_beam
        s.scan_period_s = float(self.scan_period_s)
        return s


@dataclass(frozen=True)
class NavigationParams:
    """Every parameter of the navigation cycle, grouped by stage.

    Attributes
    ----------
    scans_per_cycle : int
        K: scans per cycle (paper: 7 × 13.3 ms = 93.3 ms).
    ti_mode : str
        ``"polar"`` (each cell's TI at its sector's heading, the paper's PTI) or
        ``"conventional"`` (the yaw-independent slope, for comparison).
    scan, mount, segmenter, mixed_pixel, map, histogram, clearance, steering, search, route, pose
        The stage parameter groups, each with its documented defaults. The TI parameters
        (Eqs. 15–16) are ``histogram.traversability``. The navigator's histogram has
        ``equalize_sectors`` on, ``pool_sectors = 1`` and ``known_weight_floor = 0.25``
        (docs/polar-histogram.md): the steering thresholds assume them; they keep the
        grid's uneven share of cells per sector, its sectors without near cells and the
        scanner's blind parts of a sector from reading as terrain.
    """

    scans_per_cycle: int = 7
    ti_mode: str = "polar"
    scan: ScanLayout = field(default_factory=ScanLayout)
    mount: MountParams = field(default_factory=MountParams)
    segmenter: SegmenterParams = field(default_factory=SegmenterParams)
    mixed_pixel: MixedPixelParams = field(default_factory=MixedPixelParams)
    map: TerrainMapParams = field(default_factory=TerrainMapParams)
    histogram: PolarHistogramParams = field(
        default_factory=lambda: PolarHistogramParams(
            equalize_sectors=True, pool_sectors=1, known_weight_floor=0.25
        )
    )
    clearance: ClearanceParams = field(default_factory=ClearanceParams)
    steering: SteeringParams = field(default_factory=SteeringParams)
    search: SearchParams = field(default_factory=SearchParams)
    route: RouteParams = field(default_factory=RouteParams)
    pose: PoseEstimatorParams = field(default_factory=PoseEstimatorParams)

    def __post_init__(self) -> None:
        k = self.scans_per_cycle
        if isinstance(k, bool) or not isinstance(k, numbers.Integral) or not 1 <= k <= MAX_SCANS_PER_CYCLE:
            raise ValueError(
                f"NavigationParams.scans_per_cycle: must be an integer in 1 … "
                f"{MAX_SCANS_PER_CYCLE}, got {k!r}"
            )
        if self.ti_mode not in TI_MODES:
            raise ValueError(f"NavigationParams.ti_mode: must be one of {TI_MODES}, got {self.ti_mode!r}")

    def _native(self) -> _core._NavigationParams:
        p = _core._NavigationParams()
        p.scans_per_cycle = int(self.scans_per_cycle)
        p.scan = self.scan._native()
        p.mount = self.mount._native()
        p.segmenter = self.segmenter._native(self.scan.angular_step_rad)
        p.mixed_pixel = self.mixed_pixel._native()
        p.map = self.map._native()
        p.traversability = self.histogram.traversability._native(self.ti_mode == "conventional")
        p.histogram = self.histogram._native()
        p.clearance = self.clearance._native()
        p.steering = self.steering._native()
        p.search = self.search._native()
        p.route = self.route._native()
        p.pose = self.pose._native()
        return p


@dataclass(frozen=True)
class CycleDiagnostics:
    """What one cycle did (counts per cycle, times in seconds).

    Attributes
    ----------
    t : float
        Time of the cycle: the last scan's timestamp [s].
    pose : Pose
        Estimated pose at ``t`` used for the window and for steering.
    histogram : numpy.ndarray, shape (sectors,)
        PTI h_k (Eq. 20) [TI²·m].
    counts : dict
        ``scans``, ``returns_used``, ``returns_invalid``, ``returns_isolated``,
        ``mixed_pixels_removed``, ``returns_registered``, ``inconsistent_hits``,
        ``map_cells_removed``, ``map_cells_changed``, ``pose_clamped``.
    rgc_cell : tuple of int
        Map cell (i, j) of the robot geometric centre.
    timings : dict
        Wall time of ``preprocess``, ``register``, ``window``, ``histogram`` (TI, PTI and
        the corridor check), ``steering`` and ``total`` [s].
    clearance : dict
        The corridor check per sector (docs/clearance.md): ``free_m`` [m], ``blocked``
        (bool) and ``reason`` (0 clear, 1 unseen, 2 slope, 3 step), numpy arrays of
        ``sectors`` values.
    search : dict
        Stage 8 (docs/search.md): ``mode`` (0 steering at the goal, 1 searching, 2
        exhausted: gave up), ``side`` (+1 the leg runs left of the goal's bearing, −1
        right) and ``legs`` (legs ended).
    route : dict
        Stage 8, the route (docs/route.md; with ``route.enabled``): ``has_route``,
        ``exhausted``, ``target`` (x, y) [m], ``cost_m``, ``plan_cells``,
        ``obstacle_cells``, ``probed_cells``, ``plan_s`` (wall time of the last replan)
        [s].
    """

    t: float
    pose: Pose
    histogram: np.ndarray
    counts: dict
    rgc_cell: tuple
    timings: dict
    clearance: dict = field(default_factory=dict)
    search: dict = field(default_factory=dict)
    route: dict = field(default_factory=dict)


_COUNTS = (
    "scans",
    "returns_used",
    "returns_invalid",
    "returns_isolated",
    "mixed_pixels_removed",
    "returns_registered",
    "inconsistent_hits",
    "map_cells_removed",
    "map_cells_changed",
    "pose_clamped",
)
_TIMINGS = ("preprocess", "register", "window", "histogram", "steering", "total")
_EMPTY1 = np.zeros(0)


class NavigationCycle:
    """The navigation cycle of the paper's §7.2: one :meth:`run` call per K scans.

    The object owns the pose estimator, the terrain map, the PTI stage and the steering
    state, so a simulator and a real robot drive exactly the same code.

    Parameters
    ----------
    params : NavigationParams, optional
        Every stage's parameters (defaults: ``NavigationParams()``).
    """

    def __init__(self, params: NavigationParams | None = None) -> None:
        if params is None:
            params = NavigationParams()
        if not isinstance(params, NavigationParams):
            raise ValueError(f"params: expected NavigationParams, got {type(params).__name__}")
        self._params = params
        self._native = _core._NavigationCycle(params._native())
        self._started = False

    @property
    def params(self) -> NavigationParams:
        return self._params

    def reset(self, start: Pose, t: float, goal_xy) -> None:
        """Start a task at pose ``start`` (navigation frame) at time ``t`` [s] with goal
        ``goal_xy`` = (x, y) [m] in the navigation frame; the map starts empty."""
        check_pose("start", start, Pose)
        gx, gy = _goal(goal_xy)
        t = float(t)
        if not math.isfinite(t):
            raise ValueError("t: must be finite")
        self._native.reset(start._native(), t, gx, gy)
        self._started = True

    def set_goal(self, goal_xy) -> None:
        """Move the goal (x, y) [m] without touching the map."""
        self._native.set_goal(*_goal(goal_xy))

    def run(
        self,
        scan_times,
        ranges,
        reflectivity,
        valid,
        *,
        gyro_t=None,
        gyro_rates=None,
        encoder_t=None,
        encoder_lr=None,
    ) -> tuple[SteeringCommand, CycleDiagnostics]:
        """Run one cycle.

        Parameters
        ----------
        scan_times : array_like, shape (K,)
            Timestamps of the scans, increasing [s].
        ranges : array_like, shape (K, beams)
            Ranges [m]; invalid values may be anything (NaN included).
        reflectivity : array_like, shape (K, beams)
            Reflectivity [device units, 0 … 255].
        valid : array_like of bool, shape (K, beams)
            Device validity flags.
        gyro_t, gyro_rates : array_like, shapes (M,) and (M, 3), optional
            Gyro samples since the last cycle: times [s] and body rates [rad/s].
        encoder_t, encoder_lr : array_like, shapes (E,) and (E, 2), optional
            Encoder samples since the last cycle: times [s] and (left, right) travel [m].

        Returns
        -------
        (SteeringCommand, CycleDiagnostics)
        """
        if not self._started:
            raise RuntimeError("NavigationCycle.run: call reset() first")
        beams = self._params.scan.beams
        times = float_array("scan_times", scan_times, ndim=1, finite=True)
        k = times.shape[0]
        if k == 0:
            raise ValueError("scan_times: at least one scan is needed")
        r = float_array("ranges", ranges, ndim=2, shape=(k, beams), limit=MAX_COORDINATE_M)
        refl = float_array("reflectivity", reflectivity, ndim=2, shape=(k, beams), finite=True)
        v = np.ascontiguousarray(valid)
        if v.dtype != np.bool_:
            raise ValueError(f"valid: expected booleans, got dtype {v.dtype}")
        if v.shape != (k, beams):
            raise ValueError(f"valid: expected shape ({k}, {beams}), got {v.shape}")
        gt, gr = _samples("gyro", gyro_t, gyro_rates, 3)
        et, el = _samples("encoder", encoder_t, encoder_lr, 2)
        command, diag = self._native.run(times, r, refl, v, gt, gr, et, el)
        return SteeringCommand._from_native(command), _diagnostics(diag)

    @property
    def pose(self) -> Pose:
        """Latest dead-reckoned pose in the navigation frame."""
        return _pose(self._native.pose())

    def pose_at(self, t: float) -> Pose:
        """Dead-reckoned pose at time ``t`` [s] (interpolated from the history)."""
        return _pose(self._native.pose_at(float(t)))

    def window(self) -> dict:
        """The last cycle's local grids: ``elevation`` [m] and ``seen`` (ws + 2L square,
        centred on the RGC, rows +y, columns +x) and ``ti`` (ws × ws polar TIs, NaN unknown)."""
        return {
            "elevation": self._native.elevation_grid(),
            "seen": self._native.seen_grid().astype(bool),
            "ti": self._native.window_ti(),
        }

    def route_grid(self) -> dict:
        """The route's last plan grid (docs/route.md): ``kind`` (rows +y, columns +x; 0
        unseen, 1 seen, 2 obstacle, 3 closed to the robot's centre), ``cost_m`` (cost of
        the way to the goal, inf where none) [m], ``first_i``, ``first_j`` (plan cell
        indices of element [0, 0]) and ``cell_m`` (a plan cell's side) [m]."""
        return dict(self._native.route_grid())

    def map_cells(self) -> dict:
        """Every seen map cell: ``i``, ``j`` (int), ``elevation`` [m], ``certainty`` (1 … 255)."""
        i, j, h, c = self._native.map_seen_cells()
        return {
            "i": np.asarray(i, dtype=np.int32),
            "j": np.asarray(j, dtype=np.int32),
            "elevation": np.asarray(h, dtype=np.float64),
            "certainty": np.asarray(c, dtype=np.uint8),
        }

    def save_map(self, path, frame_origin=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)) -> None:
        """Write ``map.npz`` (docs/run-format.md): :meth:`map_cells`, ``cell_size`` [m] and
        ``frame_origin`` (x, y, z, roll, pitch, yaw of frame n in the world; zero: the map
        stays in frame n)."""
        np.savez_compressed(
            path,
            cell_size=self.params.map.cell_size_m,
            frame_origin=np.asarray(frame_origin, dtype=np.float64).reshape(6),
            **self.map_cells(),
        )

    @property
    def map_memory_bytes(self) -> int:
        """Bytes held by the terrain map (grows with the area seen)."""
        return int(self._native.map_memory_bytes())


def _goal(goal_xy) -> tuple[float, float]:
    g = float_array("goal_xy", goal_xy, ndim=1, shape=(2,), finite=True, limit=MAX_COORDINATE_M)
    return float(g[0]), float(g[1])


def _samples(name: str, t, values, width: int) -> tuple[np.ndarray, np.ndarray]:
    if t is None and values is None:
        return _EMPTY1, np.zeros((0, width))
    if t is None or values is None:
        raise ValueError(f"{name}_t and the {name} values must be given together")
    tt = float_array(f"{name}_t", t, ndim=1, finite=True)
    vv = float_array(
        f"{name} values",
        values,
        ndim=2,
        shape=(tt.shape[0], width),
        finite=True,
        limit=MAX_RATE_RADPS if name == "gyro" else MAX_COORDINATE_M,
    )
    return tt, vv


def _pose(p) -> Pose:
    return Pose(p.x, p.y, p.z, p.roll, p.pitch, p.yaw)


def _diagnostics(d: dict) -> CycleDiagnostics:
    return CycleDiagnostics(
        t=d["t_s"],
        pose=Pose(*d["pose"]),
        histogram=np.asarray(d["histogram"]),
        counts={k: int(d[k]) for k in _COUNTS},
        rgc_cell=tuple(d["rgc_cell"]),
        timings={k: float(d[f"{k}_s"]) for k in _TIMINGS},
        clearance={
            "free_m": np.asarray(d["clearance_free_m"], dtype=np.float64),
            "blocked": np.asarray(d["clearance_blocked"], dtype=bool),
            "reason": np.asarray(d["clearance_reason"], dtype=np.int8),
            "pivot_free": bool(d["clearance_pivot_free"]),
        },
        search={"mode": int(d["search_mode"]), "side": int(d["search_side"]), "legs": int(d["search_legs"])},
        route={
            "has_route": bool(d["route_has_route"]),
            "exhausted": bool(d["route_exhausted"]),
            "target": tuple(d["route_target"]),
            "cost_m": float(d["route_cost_m"]),
            "plan_cells": int(d["route_plan_cells"]),
            "obstacle_cells": int(d["route_obstacle_cells"]),
            "probed_cells": int(d["route_probed_cells"]),
            "plan_s": float(d["route_plan_s"]),
        },
    )
