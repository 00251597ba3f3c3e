"""Stages 2 and 3: EKF scan segmentation (paper Eqs. 1–10) and mixed-pixel
removal by reflectivity (paper §4.1); docs/scan-preprocessing.md.

A scan is given in scan order (increasing bearing, equal steps ``angular_step``). Every
return gets a label: the index of its straight-line segment (0, 1, … in scan order),
:data:`LABEL_ISOLATED` (−1) for a return in a process of fewer than
``min_segment_points`` returns, or :data:`LABEL_INVALID` (−2) for a return the device
flagged invalid or whose range is not finite or not positive. An isolated return whose
reflectivity differs by more than the threshold from its neighbouring segments is removed.
docs/scan-preprocessing.md states every rule and default.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from ptinav import _core
from ptinav.core._checks import bool_array, float_array, number, params_or_default

#: Label of a return that lies in no line segment (docs/scan-preprocessing.md, "Labels").
LABEL_ISOLATED = -1
#: Label of a return that is not a distance (docs/scan-preprocessing.md, "Labels").
LABEL_INVALID = -2


@dataclass(frozen=True)
class SegmenterParams:
    """Parameters of the EKF line segmentation (docs/scan-preprocessing.md, "Defaults").

    The bearing step δ is not a field: it is the ``angular_step`` argument of
    :func:`segment_scan` and its siblings, since it belongs to the scan.

    Attributes
    ----------
    range_sigma_m : float
        σ_r, standard deviation of a range [m] (default 0.010): the measurement noise
        R = σ_r² and the initial covariance P(2|2) = σ_r²·I.
    process_sigma_m : float
        σ_q, process noise [m] (default 0.005): Q = diag(σ_q², σ_q²).
    gate : float
        ε, the largest squared Mahalanobis distance ζ = y²/S of a return that continues
        the line [-] (default 3.84, χ² with 1 degree of freedom at 95 %).
    min_segment_points : int
        Shortest process that is a line segment [returns] (default 3, at least 3: two
        returns always lie on a line).
    """

    range_sigma_m: float = 0.010
    process_sigma_m: float = 0.005
    gate: float = 3.84
    min_segment_points: int = 3

    def __post_init__(self) -> None:
        number("SegmenterParams.range_sigma_m", self.range_sigma_m, minimum=0.0, strict=True)
        number("SegmenterParams.process_sigma_m", self.process_sigma_m, minimum=0.0)
        # the filter works with 1/σ²: below 0.1 mm it overflows nothing but means nothing
        for name in ("range_sigma_m", "process_sigma_m"):
            v = getattr(self, name)
            if v > 10.0 or (name == "range_sigma_m" and v < 1e-4):
                raise ValueError(
                    f"SegmenterParams.{name}: must lie in "
                    f"[{1e-4 if name == 'range_sigma_m' else 0:g}, 10] m, got {v!r}"
                )
        number("SegmenterParams.gate", self.gate, minimum=0.0, strict=True)
        if self.gate > 1000.0:  # a χ² gate at one degree of freedom (3.84: 95 %)
            raise ValueError(f"SegmenterParams.gate: must lie in (0, 1000], got {self.gate!r}")
        m = self.min_segment_points
        if isinstance(m, bool) or not isinstance(m, numbers.Integral) or not 3 <= m <= 1023:
            raise ValueError(
                f"SegmenterParams.min_segment_points: must be an integer in 3 … 1023 "
                f"(values of a scan), got {m!r}"
            )

    def _native(self, angular_step_rad: float) -> _core._SegmenterParams:
        p = _core._SegmenterParams()
        p.angular_step_rad = angular_step_rad
        p.range_sigma_m, p.process_sigma_m = float(self.range_sigma_m), float(self.process_sigma_m)
        p.gate, p.min_segment_points = float(self.gate), int(self.min_segment_points)
        return p


@dataclass(frozen=True)
class MixedPixelParams:
    """Parameters of the mixed-pixel filter (docs/scan-preprocessing.md, "Defaults").

    Attributes
    ----------
    reflectivity_threshold : float
        Largest reflectivity difference between an isolated return and a neighbouring
        segment that still counts as the same surface [device units: the LMS 2xx 8-bit
        reflectivity of telegram 0xC4, 0 … 255] (default 60; the paper's 300 is on a scale
        it does not define, see docs/scan-preprocessing.md). A difference must exceed it.
    use_segment_mean : bool
        Compare with the neighbouring segment's mean reflectivity (default True);
        False compares with the segment's return nearest to the isolated one.
    mixed_run_max_points : int
        Runs of mixed pixels (docs/scan-preprocessing.md, "Runs of mixed pixels"): a
        segment of at most this many returns that reflects more than both neighbouring
        segments by over ``reflectivity_threshold`` and lies between them in range is
        judged as isolated returns. 0 (default): off, the paper's filter alone.
    """

    reflectivity_threshold: float = 60.0
    use_segment_mean: bool = True
    mixed_run_max_points: int = 0

    def __post_init__(self) -> None:
        number("MixedPixelParams.reflectivity_threshold", self.reflectivity_threshold, minimum=0.0)
        if not isinstance(self.use_segment_mean, (bool, np.bool_)):
            raise ValueError(
                f"MixedPixelParams.use_segment_mean: must be a bool, got {self.use_segment_mean!r}"
            )
        m = self.mixed_run_max_points
        if isinstance(m, (bool, np.bool_)) or not isinstance(m, (int, np.integer)) or not 0 <= m <= 180:
            raise ValueError(
                f"MixedPixelParams.mixed_run_max_points: must be an integer in [0, 180], got {m!r}"
            )

    def _native(self) -> _core._MixedPixelParams:
        p = _core._MixedPixelParams()
        p.reflectivity_threshold = float(self.reflectivity_threshold)
        p.use_segment_mean = bool(self.use_segment_mean)
        p.mixed_run_max_points = int(self.mixed_run_max_points)
        return p


@dataclass(frozen=True)
class MixedPixelStats:
    """Per-scan counts of the mixed-pixel filter (docs/scan-preprocessing.md).

    Attributes
    ----------
    isolated : int
        Valid returns that lie in no segment.
    removed : int
        Isolated returns removed as mixed pixels or noise.
    invalid : int
        Invalid returns (never kept).
    """

    isolated: int
    removed: int
    invalid: int


@dataclass(frozen=True)
class ScanPreprocessing:
    """Result of :func:`preprocess_scan`.

    Attributes
    ----------
    labels : numpy.ndarray of int32, shape (n,)
        Segment index, :data:`LABEL_ISOLATED` or :data:`LABEL_INVALID` per return.
    keep : numpy.ndarray of bool, shape (n,)
        True where the return is kept.
    segments : int
        Number of line segments.
    stats : MixedPixelStats
        Counts of isolated, removed and invalid returns.
    """

    labels: np.ndarray
    keep: np.ndarray
    segments: int
    stats: MixedPixelStats


def segment_scan(ranges, valid, angular_step: float, params: SegmenterParams | None = None) -> np.ndarray:
    """Segment one scan into straight-line segments and isolated points (Eqs. 1–10).

    Parameters
    ----------
    ranges : array_like of float, shape (n,)
        Ranges in scan order [m]; NaN, infinite, zero or negative ranges are invalid.
    valid : array_like of bool, shape (n,)
        Device flags: True where the return is a distance.
    angular_step : float
        δ, bearing step between consecutive returns [rad], 0 < δ < π/2.
    params : SegmenterParams, optional
        EKF parameters; ``SegmenterParams()`` when omitted.

    Returns
    -------
    numpy.ndarray of int32, shape (n,)
        Per return, its segment index (0, 1, … in scan order; each segment is a contiguous
        run of at least ``min_segment_points`` returns), −1 if isolated, −2 if invalid.
    """
    r = _scan("ranges", ranges)
    v = bool_array("valid", valid, r.shape[0])
    native = params_or_default("params", params, SegmenterParams)._native(_angular_step(angular_step))
    labels, _ = _core.segment_scan(r, v, native)
    return labels


def filter_mixed_pixels(
    ranges,
    reflectivity,
    valid,
    angular_step: float,
    params: MixedPixelParams | None = None,
    *,
    segmenter: SegmenterParams | None = None,
) -> np.ndarray:
    """Segment one scan, then mark the returns to keep (Eqs. 1–10 and paper §4.1).

    Parameters
    ----------
    ranges : array_like of float, shape (n,)
        Ranges in scan order [m]; NaN, infinite, zero or negative ranges are invalid.
    reflectivity : array_like of float, shape (n,)
        Reflectivity per return [device units, 0 … 255 for the LMS 2xx]; finite.
    valid : array_like of bool, shape (n,)
        Device flags: True where the return is a distance.
    angular_step : float
        δ, bearing step between consecutive returns [rad], 0 < δ < π/2.
    params : MixedPixelParams, optional
        Filter parameters; defaults when omitted.
    segmenter : SegmenterParams, optional
        EKF parameters; ``SegmenterParams()`` when omitted.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True where the return is kept: valid, and not an isolated return that differs in
        reflectivity by more than the threshold from every neighbouring segment.
    """
    params = params_or_default("params", params, MixedPixelParams)
    return preprocess_scan(
        ranges, reflectivity, valid, angular_step, segmenter=segmenter, mixed_pixel=params
    ).keep


def preprocess_scan(
    ranges,
    reflectivity,
    valid,
    angular_step: float,
    *,
    segmenter: SegmenterParams | None = None,
    mixed_pixel: MixedPixelParams | None = None,
) -> ScanPreprocessing:
    """Segment and filter one scan, returning labels, keep mask and counts.

    Parameters are those of :func:`filter_mixed_pixels`, with ``mixed_pixel`` in place of
    ``params``.

    Returns
    -------
    ScanPreprocessing
        Labels as :func:`segment_scan` returns them, the keep mask as
        :func:`filter_mixed_pixels` returns it, the number of segments and the counts.
    """
    r = _scan("ranges", ranges)
    n = r.shape[0]
    rho = float_array("reflectivity", reflectivity, ndim=1, shape=(n,), finite=True)
    v = bool_array("valid", valid, n)
    seg = params_or_default("segmenter", segmenter, SegmenterParams)._native(_angular_step(angular_step))
    mp = params_or_default("mixed_pixel", mixed_pixel, MixedPixelParams)
    labels, keep, segments, isolated, removed, invalid = _core.preprocess_scan(r, v, rho, seg, mp._native())
    return ScanPreprocessing(
        labels=labels,
        keep=keep,
        segments=int(segments),
        stats=MixedPixelStats(int(isolated), int(removed), int(invalid)),
    )


def _scan(name: str, value) -> np.ndarray:
    return float_array(name, value, ndim=1)


def _angular_step(value) -> float:
    try:
        step = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"angular_step: must be a number of radians, got {value!r}") from None
    if not (math.isfinite(step) and 0.0 < step < math.pi / 2):
        raise ValueError(f"angular_step: must lie in (0, pi/2) rad, got {value!r}")
    return step
