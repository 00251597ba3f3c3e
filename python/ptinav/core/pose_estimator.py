"""Robot pose by 3-D dead reckoning from the 3-axis gyro and the wheel encoders (paper §2).

Attitude: ZYX Euler angles (R_nb = Rz(yaw)·Ry(pitch)·Rx(roll), docs/conventions.md) integrated from
body angular rates; position: the mean wheel travel along the body x axis, rotated into
the navigation frame, so that climbing a ramp raises z. docs/pose-estimator.md states the
equations, the integration scheme and the limits.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from ptinav import _core
from ptinav.core._checks import MAX_COORDINATE_M, MAX_RATE_RADPS, float_array, number, pose as check_pose
from ptinav.core.sensor_model import Pose

#: Most samples kept per stream whatever ``history_s`` says (a stalled stream's bound).
MAX_HISTORY_SAMPLES = int(_core.POSE_HISTORY_MAX_SAMPLES)

#: How :meth:`PoseEstimator.query` answered, by the native status code.
QUERY_STATUS = ("interpolated", "before", "after", "extrapolated")


def _time(name: str, value) -> float:
    return number(name, value, unit="seconds")


def _pose_of(p) -> Pose:
    return Pose(p.x, p.y, p.z, p.roll, p.pitch, p.yaw)


#: Longest history (and extrapolation) [s]: the estimator keeps at most 65536 samples per
#: stream, 655 s of the gyro at 100 Hz.
MAX_HISTORY_S = 600.0


@dataclass(frozen=True)
class PoseEstimatorParams:
    """Parameters of the dead-reckoning pose estimator.

    Attributes
    ----------
    history_s : float
        History kept for :meth:`PoseEstimator.pose_at`, counted back from
        :attr:`PoseEstimator.latest_time` [s] (default 3.0, > 0).
    max_extrapolation_s : float
        After the newest sample, extrapolate at the newest rates for at most this long,
        then hold [s] (default 0.0: always clamp to the newest sample).
    """

    history_s: float = 3.0
    max_extrapolation_s: float = 0.0

    def __post_init__(self) -> None:
        for name, strict in (("history_s", True), ("max_extrapolation_s", False)):
            v = getattr(self, name)
            ok = not isinstance(v, bool) and isinstance(v, numbers.Real) and math.isfinite(v)
            if not ok or v < 0.0 or (strict and v == 0.0) or v > MAX_HISTORY_S:
                raise ValueError(
                    f"PoseEstimatorParams.{name}: must be a finite number "
                    f"{'>' if strict else '>='} 0 and at most {MAX_HISTORY_S:g} s, got {v!r}"
                )

    def _native(self) -> _core._PoseEstimatorParams:
        p = _core._PoseEstimatorParams()
        p.history_s = float(self.history_s)
        p.max_extrapolation_s = float(self.max_extrapolation_s)
        return p


class PoseEstimator:
    """Dead reckoning of the robot pose from gyro body rates and encoder travel.

    The gyro and the encoders are two independent streams; each must have strictly
    increasing timestamps, but they may arrive interleaved in any order.

    Parameters
    ----------
    params : PoseEstimatorParams, optional
    pose : Pose, optional
        Start pose; with ``t`` given, :meth:`reset` is called at once.
    t : float, optional
        Start time [s].
    """

    def __init__(
        self, params: PoseEstimatorParams | None = None, pose: Pose | None = None, t: float | None = None
    ) -> None:
        if params is None:
            params = PoseEstimatorParams()
        if not isinstance(params, PoseEstimatorParams):
            raise ValueError(f"params: expected PoseEstimatorParams, got {type(params).__name__}")
        self._params = params
        self._est = _core._PoseEstimator(params._native())
        if t is not None:
            self.reset(Pose() if pose is None else pose, t)
        elif pose is not None:
            raise ValueError("t: the start time is needed with a start pose")

    @property
    def params(self) -> PoseEstimatorParams:
        """The parameters the estimator was built with."""
        return self._params

    @property
    def started(self) -> bool:
        """True once :meth:`reset` has been called."""
        return bool(self._est.started())

    def reset(self, pose: Pose, t: float) -> None:
        """Start (or restart) at ``pose`` at time ``t`` [s]; clears the history."""
        check_pose("pose", pose, Pose)
        self._est.reset(pose._native(), _time("t", t))

    def add_gyro(self, t: float, rate) -> None:
        """Add one gyro sample.

        Parameters
        ----------
        t : float
            Timestamp [s], after the previous gyro sample.
        rate : array_like, shape (3,)
            Body angular rates about the body x, y and z axes [rad/s].

        Raises
        ------
        ValueError
            Non-finite values, or a timestamp not after the previous gyro sample.
        RuntimeError
            Before :meth:`reset`.
        """
        self._require_started()
        w = float_array("rate", rate, ndim=1, shape=(3,), finite=True, limit=MAX_RATE_RADPS)
        self._est.add_gyro(_time("t", t), w)

    def add_gyro_samples(self, t, rates) -> None:
        """Add gyro samples in time order (see :meth:`add_gyro`).

        Parameters
        ----------
        t : array_like, shape (n,)
            Timestamps [s].
        rates : array_like, shape (n, 3)
            Body rates [rad/s].
        """
        self._require_started()
        ts = float_array("t", t, ndim=1, finite=True)
        w = float_array("rates", rates, ndim=2, shape=(ts.shape[0], 3), finite=True, limit=MAX_RATE_RADPS)
        self._est.add_gyro_samples(ts, w)

    def add_encoders(self, t: float, left_m: float, right_m: float) -> None:
        """Add one encoder sample: wheel travel since the previous one (or the reset).

        Parameters
        ----------
        t : float
            Timestamp [s], after the previous encoder sample.
        left_m, right_m : float
            Travel of the left and right wheels over the interval [m] (negative backwards).
        """
        self._require_started()
        left = number("left_m", left_m, unit="metres")
        right = number("right_m", right_m, unit="metres")
        if max(abs(left), abs(right)) > MAX_COORDINATE_M:
            raise ValueError(
                f"left_m, right_m: must lie within ±{MAX_COORDINATE_M:g} m, got {left_m!r}, {right_m!r}"
            )
        self._est.add_encoders(_time("t", t), left, right)

    def add_encoder_samples(self, t, left_m, right_m) -> None:
        """Add encoder samples in time order (see :meth:`add_encoders`).

        Parameters
        ----------
        t : array_like, shape (n,)
            Timestamps [s].
        left_m, right_m : array_like, shape (n,)
            Wheel travel of each interval [m].
        """
        self._require_started()
        ts = float_array("t", t, ndim=1, finite=True)
        left = float_array(
            "left_m", left_m, ndim=1, shape=(ts.shape[0],), finite=True, limit=MAX_COORDINATE_M
        )
        right = float_array(
            "right_m", right_m, ndim=1, shape=(ts.shape[0],), finite=True, limit=MAX_COORDINATE_M
        )
        self._est.add_encoder_samples(ts, np.ascontiguousarray(np.stack([left, right], axis=1)))

    @property
    def pose(self) -> Pose:
        """Newest estimate: attitude at the newest gyro sample, position at the newest
        encoder sample."""
        self._require_started()
        return _pose_of(self._est.pose())

    def pose_at(self, t: float) -> Pose:
        """Pose at time ``t`` [s], interpolated from the history (clamped outside it).

        Angles interpolate through their wrap-around; yaw is in [0, 2π). Use
        :meth:`query` to learn whether ``t`` was inside the history.
        """
        return self.query(t)[0]

    def query(self, t: float) -> tuple[Pose, str]:
        """Pose at time ``t`` [s] and how it was obtained.

        Returns
        -------
        pose : Pose
        status : str
            ``"interpolated"`` inside the history; ``"before"`` / ``"after"`` when clamped
            to its oldest / newest samples; ``"extrapolated"`` within
            ``max_extrapolation_s`` after the newest sample.
        """
        self._require_started()
        p, code = self._est.pose_at(_time("t", t))
        return _pose_of(p), QUERY_STATUS[code]

    def poses_at(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Poses at many times.

        Parameters
        ----------
        t : array_like, shape (n,)
            Query times [s].

        Returns
        -------
        poses : numpy.ndarray, float64, shape (n, 6)
            Columns x, y, z [m], roll, pitch, yaw [rad].
        status : numpy.ndarray, int8, shape (n,)
            Index into :data:`QUERY_STATUS`.
        """
        self._require_started()
        ts = float_array("t", t, ndim=1, finite=True)
        return self._est.poses_at(ts)

    @property
    def earliest_time(self) -> float:
        """Oldest time at which both streams have history [s]."""
        self._require_started()
        return float(self._est.earliest_time())

    @property
    def latest_time(self) -> float:
        """Newest time up to which both streams have data [s]."""
        self._require_started()
        return float(self._est.latest_time())

    @property
    def last_gyro_time(self) -> float:
        """Time of the newest gyro sample (the reset time before the first) [s]."""
        return float(self._est.last_gyro_time())

    @property
    def last_encoder_time(self) -> float:
        """Time of the newest encoder sample (the reset time before the first) [s]."""
        return float(self._est.last_encoder_time())

    @property
    def distance_travelled(self) -> float:
        """Signed mean wheel travel since the reset [m]."""
        return float(self._est.distance_travelled())

    def _require_started(self) -> None:
        if not self._est.started():
            raise RuntimeError("PoseEstimator: call reset(pose, t) first")
