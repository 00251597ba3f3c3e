"""The SICK LMS 200 beam model (docs/simulator.md, "LMS 200 beam model").

181 beams at 1°, bearings β_i = (i − 90)°, index 0 the rightmost (docs/conventions.md), cast from the
exact pose of the receiver (paper Eq. 11 with ptinav's :class:`MountParams`) into the
:class:`Terrain` by the C++ ray caster. Each beam has a footprint (exit diameter plus
divergence), so a spot straddling a depth edge returns a mixed pixel: a range between the
two surfaces and a reflectivity much higher than either (paper §4.1, Fig. 3). Ranges get
Gaussian noise and the LMS's millimetre quantisation; reflectivity is the 8-bit value of
the 0xC4 telegram. Beyond 8.183 m, or from too dark a surface, there is no echo (SICK code
8191).

All randomness comes from one seeded :class:`numpy.random.Generator`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Optional

import numpy as np

from ptinav import _core
from ptinav.core.navigation_cycle import ScanLayout
from ptinav.core.sensor_model import MountParams, Pose
from ptinav.frames import wrap_pi
from ptinav.sim.terrain import Terrain

__all__ = [
    "LMS_MAX_RANGE_M",
    "LMS_FIRST_ERROR_CODE_MM",
    "LMS_NO_ECHO_MM",
    "LMS_DAZZLE_MM",
    "Lms200Model",
    "Lms200Params",
    "LmsScan",
    "lms_bearings",
]

#: Number of values of the LMS 200 in its 180°/1° variant (docs/conventions.md).
LMS_N_BEAMS = 181
#: Farthest distance reported in mm mode [m] (values ≥ 8183 mm are codes, docs/devices.md).
LMS_MAX_RANGE_M = 8.183
#: Lowest mm-mode value that is not a distance (LMS 2xx telegram listing, mm mode).
LMS_FIRST_ERROR_CODE_MM = 8183
#: "No echo" / measuring range exceeded, mm mode.
LMS_NO_ECHO_MM = 8191
#: Dazzle (receiver blinded), mm mode. The model never produces it; listed for emulators.
LMS_DAZZLE_MM = 8190

# LmsScan.noise of every scan without noise returns (read-only, shared).
_NO_NOISE = np.zeros(LMS_N_BEAMS, dtype=bool)
_NO_NOISE.setflags(write=False)


def _between(a: Pose, b: Pose, u: float) -> tuple:
    """(x, y, z, roll, pitch, yaw) a fraction u from a to b (see :func:`pose_between`)."""
    dyaw = wrap_pi(b.yaw - a.yaw)
    return (
        a.x + u * (b.x - a.x),
        a.y + u * (b.y - a.y),
        a.z + u * (b.z - a.z),
        a.roll + u * (b.roll - a.roll),
        a.pitch + u * (b.pitch - a.pitch),
        a.yaw + u * dyaw,
    )


def pose_between(a: Pose, b: Pose, u: float) -> Pose:
    """The pose a fraction u from a to b: linear, yaw along the shorter arc (as the caster)."""
    return Pose(*_between(a, b, u))


def lms_bearings() -> np.ndarray:
    """Bearings β_i = (i − 90)° of the 181 beams [rad], index 0 rightmost (docs/conventions.md)."""
    return np.radians(np.arange(LMS_N_BEAMS, dtype=np.float64) - 90.0)


@dataclass(frozen=True)
class Lms200Params:
    """Parameters of the LMS 200 beam model (sources in docs/simulator.md).

    Attributes
    ----------
    max_range_m : float
        Farthest measurable range [m] (8.183: the 13-bit mm-mode scale, docs/devices.md).
    range_noise_std_m : float
        Standard deviation of the range noise [m] (0.010, σ_r of docs/scan-preprocessing.md).
    divergence_rad : float
        Full divergence angle of the beam [rad] (0.25°).
    exit_diameter_m : float
        Beam diameter at the front screen [m] (0.010).
    footprint_rays : int
        Sub-rays per beam: 1 (a thin ray, no mixed pixels), 5 (default) or 9.
    incidence_exponent : float
        γ of the remission law material·cos(incidence)^γ (0.3: a matte surface that
        stays visible at grazing incidence).
    min_remission : float
        Echoes weaker than this fraction of full scale are "no echo" (0.02).
    mixed_gap_min_m : float
        Depth gap within a spot above which it is a mixed pixel [m] (0.05).
    mixed_gap_saturation_m : float
        Depth gap at which the mixed pixel's reflectivity boost is full [m] (0.50).
    mixed_boost : float
        Strength of that boost, 0 (none) … 1 (up to full scale; default).
    mixed_full_share : float
        Energy share of the weaker of the two echoes from which the boost is full (0.10);
        below it the boost falls linearly to 0.
    noise_return_probability : float
        Chance per beam of a spurious return at a random range (0: off).
    scan_period_s : float
        Time between scans [s] (the default of ``ScanLayout.scan_period_s``, 1/75: 13.3 ms,
        paper §7.2); the mirror turns once per scan, so the 181 beams are fired over half of
        it, 1/360 of a period apart.
    quantize_mm : bool
        Round ranges to whole millimetres, as the device reports them (True).
    """

    max_range_m: float = LMS_MAX_RANGE_M
    range_noise_std_m: float = 0.010
    divergence_rad: float = math.radians(0.25)
    exit_diameter_m: float = 0.010
    footprint_rays: int = 5
    incidence_exponent: float = 0.3
    min_remission: float = 0.02
    mixed_gap_min_m: float = 0.05
    mixed_gap_saturation_m: float = 0.50
    mixed_boost: float = 1.0
    mixed_full_share: float = 0.10
    noise_return_probability: float = 0.0
    scan_period_s: float = ScanLayout.scan_period_s
    quantize_mm: bool = True

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, rule: str) -> None:
            if not ok:
                raise ValueError(f"Lms200Params.{name}: {rule}, got {getattr(self, name)!r}")

        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "quantize_mm":
                need(isinstance(v, bool), f.name, "must be true or false")
            elif f.name == "footprint_rays":
                need(
                    isinstance(v, int) and not isinstance(v, bool) and v in (1, 5, 9),
                    f.name,
                    "must be 1, 5 or 9",
                )
            else:
                need(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v),
                    f.name,
                    "must be a finite number",
                )
        need(0.0 < self.max_range_m <= LMS_MAX_RANGE_M, "max_range_m", f"must lie in (0, {LMS_MAX_RANGE_M}]")
        need(0.0 <= self.range_noise_std_m <= 1.0, "range_noise_std_m", "must lie in [0, 1] m")
        need(0.0 <= self.divergence_rad < 0.1, "divergence_rad", "must lie in [0, 0.1)")
        need(0.0 <= self.exit_diameter_m < 0.1, "exit_diameter_m", "must lie in [0, 0.1)")
        need(0.0 <= self.incidence_exponent <= 4.0, "incidence_exponent", "must lie in [0, 4]")
        need(0.0 <= self.min_remission < 1.0, "min_remission", "must lie in [0, 1)")
        need(self.mixed_gap_min_m > 0.0, "mixed_gap_min_m", "must be > 0")
        need(
            self.mixed_gap_saturation_m > self.mixed_gap_min_m,
            "mixed_gap_saturation_m",
            "must exceed mixed_gap_min_m",
        )
        need(0.0 <= self.mixed_boost <= 1.0, "mixed_boost", "must lie in [0, 1]")
        need(0.0 < self.mixed_full_share <= 0.5, "mixed_full_share", "must lie in (0, 0.5]")
        need(0.0 <= self.noise_return_probability <= 1.0, "noise_return_probability", "must lie in [0, 1]")
        # the simulation steps once per scan: a period far below the LMS's 13.3 ms
        # (75 Hz, TL p. 19) multiplies the work without end
        need(0.005 <= self.scan_period_s <= 1.0, "scan_period_s", "must lie in [0.005, 1] s")

    @property
    def beam_interval_s(self) -> float:
        """Time between two consecutive beams [s]: the mirror turns 1° in 1/360 period."""
        return self.scan_period_s / 360.0

    def _native(self) -> "_core._BeamParams":
        p = _core._BeamParams()
        # Cast a little beyond the range limit, so that noise can carry a return across it.
        p.cast_range_m = self.max_range_m + 0.05 + 5.0 * self.range_noise_std_m
        p.divergence_rad = self.divergence_rad
        p.exit_diameter_m = self.exit_diameter_m
        p.footprint_rays = self.footprint_rays
        p.incidence_exponent = self.incidence_exponent
        p.min_remission = self.min_remission
        p.mixed_gap_min_m = self.mixed_gap_min_m
        p.mixed_gap_saturation_m = self.mixed_gap_saturation_m
        p.mixed_boost = self.mixed_boost
        p.mixed_full_share = self.mixed_full_share
        return p


@dataclass(frozen=True)
class LmsScan:
    """One simulated LMS 200 scan.

    Attributes
    ----------
    t : float
        Time of beam 0 (the rightmost) [s]; beam i fires at ``t + i·beam_interval_s``.
    bearings : numpy.ndarray, float64[181]
        β_i [rad].
    ranges : numpy.ndarray, float64[181]
        Measured ranges [m]. Where not ``valid`` it holds the device's code in metres
        (8.191 for no echo), exactly what ``range_mm / 1000`` gives.
    reflectivity : numpy.ndarray, uint8[181]
        8-bit reflectivity of the 0xC4 telegram (0 where no echo).
    valid : numpy.ndarray, bool[181]
        True where the value is a distance.
    range_mm : numpy.ndarray, uint16[181]
        Values as the LMS sends them in mm mode: distances 0 … 8182, codes ≥ 8183
        (8191 = no echo).
    beam_interval_s : float
        Time between consecutive beams [s].
    true_ranges : numpy.ndarray, float64[181]
        Noise-free range of each echo [m] (NaN where none): ground truth for evaluation.
    mixed : numpy.ndarray, bool[181]
        Ground truth: the beam's spot straddled a depth edge.
    noise : numpy.ndarray, bool[181]
        Ground truth: the value is a spurious noise return (a shared read-only array of
        False when the model has no noise returns).
    """

    t: float
    bearings: np.ndarray
    ranges: np.ndarray
    reflectivity: np.ndarray
    valid: np.ndarray
    range_mm: np.ndarray
    beam_interval_s: float
    true_ranges: np.ndarray
    mixed: np.ndarray
    noise: np.ndarray

    @property
    def beam_times(self) -> np.ndarray:
        """Firing time of every beam [s]."""
        return self.t + self.beam_interval_s * np.arange(self.bearings.shape[0])

    @property
    def angular_step(self) -> float:
        """Bearing step between consecutive beams [rad] (1°)."""
        return math.radians(1.0)


class Lms200Model:
    """A SICK LMS 200 on the robot, scanning the simulated terrain.

    Parameters
    ----------
    terrain : Terrain
        The world.
    mount : MountParams
        Mounting geometry of the LRF on the robot (docs/conventions.md).
    params : Lms200Params
        Beam and noise model.
    seed : int, numpy.random.Generator or None
        Source of the range noise and noise returns.
    cast_beams : (int, int), optional
        First and last index (inclusive) of the beams to simulate (default: all 181). The
        others read "no echo": a navigator that uses only some of the values (the paper's
        151 central ones, 15 … 165) need not pay for casting the rest.

    Examples
    --------
    >>> lidar = Lms200Model(Terrain.from_scenario(load_scenario("fig7")), seed=1)  # doctest: +SKIP
    >>> scan = lidar.scan(robot.true_pose, t=robot.t)                           # doctest: +SKIP
    """

    def __init__(
        self,
        terrain: Terrain,
        mount: MountParams = MountParams(),
        params: Lms200Params = Lms200Params(),
        seed=None,
        cast_beams=None,
    ):
        if not isinstance(terrain, Terrain):
            raise ValueError("terrain: expected a ptinav.sim.Terrain")
        if not isinstance(mount, MountParams):
            raise ValueError("mount: expected a ptinav.core.MountParams")
        if not isinstance(params, Lms200Params):
            raise ValueError("params: expected an Lms200Params")
        self.terrain = terrain
        self.mount = mount
        self.params = params
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._bearings = lms_bearings()
        self._bearings.setflags(write=False)
        if cast_beams is None or tuple(cast_beams) == (0, LMS_N_BEAMS - 1):
            self._cast = None
            self._bearing_list = self._bearings.tolist()
        else:
            lo, hi = (int(v) for v in cast_beams)
            if not 0 <= lo <= hi < LMS_N_BEAMS:
                raise ValueError(
                    f"cast_beams: must be (first, last) with 0 <= first <= last <= {LMS_N_BEAMS - 1}"
                )
            self._cast = (lo, hi)
            self._bearing_list = self._bearings[lo : hi + 1].tolist()
        self._native_bearings = _core._ScanBearings(self._bearing_list)
        self._native_mount = mount._native()
        self._native_params = params._native()

    @property
    def bearings(self) -> np.ndarray:
        """β_i of the 181 beams [rad], read-only."""
        return self._bearings

    def scan(self, pose: Pose, t: float = 0.0, pose_end: Optional[Pose] = None) -> LmsScan:
        """Take one scan.

        Parameters
        ----------
        pose : Pose
            True world pose of the robot's body origin when beam 0 fires.
        t : float
            Time of beam 0 [s].
        pose_end : Pose or None
            True pose when the last beam fires (``t + 180·beam_interval_s``); the pose of
            each beam is interpolated between the two. None: the robot stands still.

        Returns
        -------
        LmsScan
        """
        if not isinstance(pose, Pose):
            raise ValueError("pose: expected a ptinav.core.Pose")
        if pose_end is not None and not isinstance(pose_end, Pose):
            raise ValueError("pose_end: expected a ptinav.core.Pose or None")
        for p, name in ((pose, "pose"), (pose_end or pose, "pose_end")):
            if not all(map(math.isfinite, (p.x, p.y, p.z, p.roll, p.pitch, p.yaw))):
                raise ValueError(f"{name}: contains NaN or infinity")
        end = pose if pose_end is None else pose_end
        if self._cast is not None:
            # The caster spreads the poses of the beams it is given evenly from the first to
            # the last; beam i fires at t + i·Δt whether or not it is simulated, so the subset
            # is cast between the poses of its own first and last beams.
            lo, hi = self._cast
            first = _core._Pose(*_between(pose, end, lo / (LMS_N_BEAMS - 1)))
            last = _core._Pose(*_between(pose, end, hi / (LMS_N_BEAMS - 1)))
        else:
            first = pose._native()
            last = first if end is pose else end._native()
        p = self.params
        if p.noise_return_probability == 0.0:
            # Casting and the device side in one native call (_measure's arithmetic, see
            # include/ptinav/sim/lms200.hpp), with the normals drawn here, as _measure does.
            normals = self.rng.standard_normal(LMS_N_BEAMS)
            ranges, refl, valid, range_mm, true_ranges, mixed = _core.sim_lms_scan(
                self.terrain._native,
                first,
                last,
                self._native_mount,
                self._native_bearings,
                self._native_params,
                self._cast[0] if self._cast is not None else 0,
                normals,
                p.range_noise_std_m,
                p.max_range_m,
                p.quantize_mm,
            )
            return LmsScan(
                t=float(t),
                bearings=self._bearings,
                ranges=ranges,
                reflectivity=refl,
                valid=valid,
                range_mm=range_mm,
                beam_interval_s=p.beam_interval_s,
                true_ranges=true_ranges,
                mixed=mixed,
                noise=_NO_NOISE,
            )
        rng_true, remission, echo, mixed, _gap = _core.sim_cast_scan(
            self.terrain._native, first, last, self._native_mount, self._bearing_list, self._native_params
        )
        if self._cast is not None:
            rng_true, remission, echo, mixed = self._scatter(rng_true, remission, echo, mixed)
        return self._measure(float(t), rng_true, remission, echo, mixed)

    def _scatter(self, rng_true, remission, echo, mixed):
        lo, hi = self._cast
        full_r = np.full(LMS_N_BEAMS, np.nan)
        full_e = np.zeros(LMS_N_BEAMS)
        full_echo = np.zeros(LMS_N_BEAMS, dtype=bool)
        full_mixed = np.zeros(LMS_N_BEAMS, dtype=bool)
        full_r[lo : hi + 1], full_e[lo : hi + 1] = rng_true, remission
        full_echo[lo : hi + 1], full_mixed[lo : hi + 1] = echo, mixed
        return full_r, full_e, full_echo, full_mixed

    def _measure(self, t, true_range, remission, echo, mixed) -> LmsScan:
        """Noise, quantisation, range limit, codes and noise returns (device side)."""
        p = self.params
        n = true_range.shape[0]
        measured = true_range + p.range_noise_std_m * self.rng.standard_normal(n)
        refl = np.clip(np.rint(255.0 * remission), 0, 255)
        noise = np.zeros(n, dtype=bool)
        if p.noise_return_probability > 0.0:
            noise = self.rng.random(n) < p.noise_return_probability
            k = int(noise.sum())
            if k:
                # A spurious return: anywhere in front of the true surface (or the range
                # limit), with a reflectivity at either end of the scale (paper §4.1:
                # noise may read smaller or bigger than its surroundings).
                far = np.where(echo[noise], np.minimum(true_range[noise], p.max_range_m), p.max_range_m)
                measured[noise] = self.rng.uniform(0.05, 1.0, k) * far
                high = self.rng.random(k) < 0.5
                refl[noise] = (
                    np.where(high, self.rng.uniform(0.85, 1.0, k), self.rng.uniform(0.0, 0.2, k)) * 255.0
                )
                echo = echo | noise
        mm = np.rint(np.maximum(measured, 0.0) * 1000.0)
        limit_mm = min(LMS_FIRST_ERROR_CODE_MM, math.floor(p.max_range_m * 1000.0 + 1e-6) + 1)
        valid = echo & (mm < limit_mm)
        range_mm = np.where(valid, mm, LMS_NO_ECHO_MM).astype(np.uint16)
        if p.quantize_mm:
            ranges = range_mm / 1000.0
        else:
            ranges = np.where(valid, measured, LMS_NO_ECHO_MM / 1000.0)
        reflectivity = np.where(valid, refl, 0).astype(np.uint8)
        return LmsScan(
            t=t,
            bearings=self._bearings,
            ranges=ranges,
            reflectivity=reflectivity,
            valid=valid,
            range_mm=range_mm,
            beam_interval_s=p.beam_interval_s,
            true_ranges=np.where(echo & ~noise, true_range, np.nan),
            mixed=mixed & valid & ~noise,
            noise=noise & valid,
        )
