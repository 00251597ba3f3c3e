"""The small interfaces through which the loop knows its devices (ARCHITECTURE.md).

The loop needs four things: a scan with a timestamp, body rates with a timestamp, encoder
increments with a timestamp, and a way to send a velocity command. The drivers of
:mod:`ptinav.devices` (``LMS200``, any ``RateGyro`` such as ``CrossbowVG700``, ``P3DX``)
implement these protocols as they are; the simulator or a test's fake objects can stand
in for them.

Every timestamp is ``time.monotonic()`` at the arrival of the sample's last byte [s], as
the drivers provide it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, Protocol, Tuple

import numpy as np


class Laser(Protocol):
    """A scanning rangefinder: ``read_scan`` returns an object with ``t_monotonic`` [s],
    ``ranges_m`` [m], ``valid`` (bool) and ``reflectivity`` (device units, or None)."""

    def open(self) -> Any: ...

    def read_scan(self, timeout_s: float) -> Any: ...

    def close(self) -> None: ...


class Gyro(Protocol):
    """A rate gyro: ``read`` returns an object with ``t_monotonic`` [s] and
    ``rates_radps`` (REP-103 body x, y, z) [rad/s]."""

    def open(self) -> Any: ...

    def read(self, timeout_s: float) -> Any: ...

    def close(self) -> None: ...


class Base(Protocol):
    """A differential-drive base: ``read_encoders`` returns an object with
    ``t_monotonic`` [s], ``d_left_m`` and ``d_right_m`` (wheel travel since the previous
    reading) [m]; ``set_velocity`` sends (v [m/s], ω [rad/s]) and returns what was sent;
    ``emergency_stop`` brings the wheels to rest as fast as the base can (the P3-DX's
    E_STOP). A base without ``emergency_stop`` gets ``set_velocity(0, 0)`` instead."""

    def open(self) -> Any: ...

    def read_encoders(self, timeout_s: float) -> Any: ...

    def set_velocity(self, v_mps: float, omega_radps: float) -> Tuple[float, float]: ...

    def emergency_stop(self) -> None: ...

    def close(self) -> None: ...


@dataclass(frozen=True, eq=False)
class ScanSample:
    """One scan as the loop keeps it.

    Attributes
    ----------
    t : float
        When the scan was taken [s]: its middle value's measurement (the LMS driver's
        ``t_scan``), or the arrival of its last byte for a driver that cannot tell; the
        pose is interpolated at this time.
    ranges_m : numpy.ndarray, float64
        Ranges [m] (anything where not ``valid``).
    reflectivity : numpy.ndarray, float64
        Reflectivity [device units]; zeros when the scanner sends none.
    valid : numpy.ndarray, bool
        Device validity flags.
    t_arrival : float
        Arrival of the scan's last byte [s] (what the scan watchdog and the latency
        count from); NaN: the same as ``t``.
    """

    t: float
    ranges_m: np.ndarray
    reflectivity: np.ndarray
    valid: np.ndarray
    t_arrival: float = float("nan")

    @property
    def arrived(self) -> float:
        """``t_arrival``, or ``t`` when it is not known."""
        return self.t_arrival if self.t_arrival == self.t_arrival else self.t

    @property
    def usable(self) -> bool:
        """At least one return is a distance (what the scan watchdog counts as valid)."""
        return bool(self.valid.any())


@dataclass(frozen=True)
class RateSample:
    """Body angular rates: ``t`` [s] (when they were measured), ``rates`` (x, y, z)
    [rad/s]; ``gravity``: where the unit's accelerometers say down is, in body axes (any
    unit; None if it sends none); ``t_arrival``: when the packet arrived [s] (NaN: at
    ``t``), what the watchdogs judge."""

    t: float
    rates: Tuple[float, float, float]
    gravity: Optional[Tuple[float, float, float]] = None
    t_arrival: float = float("nan")

    @property
    def arrived(self) -> float:
        return self.t_arrival if math.isfinite(self.t_arrival) else self.t


@dataclass(frozen=True)
class EncoderSample:
    """Wheel travel since the previous sample: ``t`` [s] (its arrival too), ``d_left_m``,
    ``d_right_m`` [m]."""

    t: float
    d_left_m: float
    d_right_m: float

    @property
    def arrived(self) -> float:
        return self.t


def scan_sample(scan: Any) -> Optional[ScanSample]:
    """A :class:`ScanSample` from a driver's scan (``ptinav.devices.Scan`` or alike: its
    ``t_scan`` when finite, else ``t_monotonic``); None if it has no timestamp."""
    arrival = float(scan.t_monotonic)
    if not np.isfinite(arrival):
        return None
    t_scan = float(getattr(scan, "t_scan", math.nan))
    t = t_scan if math.isfinite(t_scan) else arrival
    ranges = np.asarray(scan.ranges_m, dtype=np.float64)
    valid = np.asarray(scan.valid, dtype=bool) & np.isfinite(ranges)
    refl = scan.reflectivity
    reflectivity = np.zeros(ranges.shape) if refl is None else np.asarray(refl, dtype=np.float64)
    return ScanSample(t, ranges, reflectivity, valid, arrival)


def rate_sample(sample: Any) -> Optional[RateSample]:
    """A :class:`RateSample` from a gyro sample; None if it is not finite."""
    t = float(sample.t_monotonic)
    w = np.asarray(sample.rates_radps, dtype=np.float64).reshape(3)
    if not (np.isfinite(t) and np.all(np.isfinite(w))):
        return None
    g = getattr(sample, "gravity_body", None)
    if g is not None:
        g = np.asarray(g, dtype=np.float64).reshape(3)
        g = (float(g[0]), float(g[1]), float(g[2])) if np.all(np.isfinite(g)) else None
    arrival = float(getattr(sample, "t_arrival", math.nan))
    return RateSample(t, (float(w[0]), float(w[1]), float(w[2])), g, arrival)


def encoder_sample(reading: Any) -> Optional[EncoderSample]:
    """An :class:`EncoderSample` from an encoder reading; None if it is not finite."""
    t, dl, dr = float(reading.t_monotonic), float(reading.d_left_m), float(reading.d_right_m)
    if not (np.isfinite(t) and np.isfinite(dl) and np.isfinite(dr)):
        return None
    return EncoderSample(t, dl, dr)
