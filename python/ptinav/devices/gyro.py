"""Rate gyros: the :class:`RateGyro` interface and the Crossbow VG700M driver (docs/devices.md).

The navigation loop needs body angular rates with timestamps; a :class:`RateGyro` gives
:class:`GyroSample` s whose ``rates_radps`` are REP-103 body rates (x forward, y left,
z up). Another gyro model is one new file implementing :class:`RateGyro`.

:class:`CrossbowVG700` does the I/O of the VG700M (start-up, continuous stream, reads and
stamps); its commands, packets, checksum and count conversions are the codec's
(:mod:`ptinav.protocols.vg700`, after the *VG700M User's Manual*, VGM, §3.5.1–§3.6 and
App. B §6.1). The sensor's axes are forward-right-down (VGM §3.1); ``R_body_sensor``
turns them into REP-103.
"""

from __future__ import annotations

import abc
import math
import time
from collections import deque
from dataclasses import dataclass
from typing import Deque, Optional

import numpy as np

from ptinav.devices.clock import SteadyRateClock, TimedPort, open_port
from ptinav.devices.errors import DeviceTimeout, ProtocolError, WrongDevice
from ptinav.protocols.vg700 import (
    BAUDRATE,
    CMD_CONTINUOUS,
    CMD_PING,
    CMD_POLLED,
    MODE_COMMANDS,
    R_FRD_TO_FLU,
    REPLY_PING,
    RatePlausibility,
    VgCounters,
    VgPacket,
    VgPacketParser,
    accel_g,
    angle_deg,
    rate_dps,
    temperature_c,
)


@dataclass(frozen=True, eq=False)
class GyroSample:
    """Body angular rates with their timestamp.

    Attributes
    ----------
    t_monotonic : float
        ``time.monotonic()`` when the packet was sent [s]: its arrival, or for a packet
        that came in a burst, dated back at the stream's period
        (:class:`ptinav.devices.clock.SteadyRateClock`); never later than ``t_arrival``
        (docs/devices.md, "Rate gyro").
    rates_radps : numpy.ndarray, shape (3,)
        Body angular rates about REP-103 x (forward), y (left), z (up) [rad/s].
    accel_g_sensor : numpy.ndarray or None
        Accelerations in the sensor's own axes and sign convention [g], if sent.
    gravity_body : numpy.ndarray or None
        The same turned into REP-103 body axes (``R_body_sensor``): at rest, the direction
        of gravity [g] ((0, 0, −1) level, VGM §3.1).
    roll_rad, pitch_rad : float or None
        The vertical gyro's own attitude (angle mode).
    temperature_c : float or None
        Sensor temperature [°C].
    timer : int or None
        The sensor's raw timer counter.
    t_arrival : float
        ``time.monotonic()`` when the packet's last byte arrived [s] (NaN if not read
        from a port).
    """

    t_monotonic: float
    rates_radps: np.ndarray
    accel_g_sensor: Optional[np.ndarray] = None
    gravity_body: Optional[np.ndarray] = None
    roll_rad: Optional[float] = None
    pitch_rad: Optional[float] = None
    temperature_c: Optional[float] = None
    timer: Optional[int] = None
    t_arrival: float = math.nan


class RateGyro(abc.ABC):
    """The small interface the navigation loop uses: open, timed samples, close."""

    @abc.abstractmethod
    def open(self) -> "RateGyro":
        """Connect and start the sample stream; returns ``self``."""

    @abc.abstractmethod
    def read(self, timeout_s: float = 0.1) -> GyroSample:
        """The oldest unread sample, waiting up to ``timeout_s`` [s];
        :class:`DeviceTimeout` if none arrives."""

    @abc.abstractmethod
    def close(self) -> None:
        """Stop the stream and release the port."""

    def __enter__(self) -> "RateGyro":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()


class CrossbowVG700(RateGyro):
    """Crossbow VG700M vertical gyro on a serial port (38400 baud).

    :meth:`open` stops any continuous output (``P``), pings (``R`` → ``H``), selects the
    measurement type (``c`` → ``C`` for scaled rates, or ``a`` → ``A`` for angle mode) and
    starts continuous output (``C``).

    Parameters
    ----------
    port : str
        Serial device path.
    rate_range_dps : float
        RR, the rate sensors' range [°/s] (from the unit's data sheet; 200 by default).
    accel_range_g : float
        GR, the accelerometers' range [g] (4 by default).
    mode : {"scaled", "angle"}
        Measurement type to run in.
    R_body_sensor : array_like, shape (3, 3)
        Rotation of sensor axes into REP-103 body axes; default: the DMU mounted with its
        connector aft and base plate down (forward-right-down → forward-left-up).
    checksum_modulus : int
        256 (see the module notes).
    timeout_s : float
        Wait for each command reply [s].
    max_queued : int
        Samples kept for :meth:`read`.
    """

    def __init__(
        self,
        port: str,
        *,
        rate_range_dps: float = 200.0,
        accel_range_g: float = 4.0,
        mode: str = "scaled",
        R_body_sensor=R_FRD_TO_FLU,
        checksum_modulus: int = 256,
        timeout_s: float = 0.3,
        max_queued: int = 256,
    ) -> None:
        if mode not in ("scaled", "angle"):
            raise ValueError(f"mode: expected 'scaled' or 'angle', got {mode!r}")
        if not (math.isfinite(rate_range_dps) and rate_range_dps > 0):
            raise ValueError("rate_range_dps: must be finite and positive")
        if not (math.isfinite(accel_range_g) and accel_range_g > 0):
            raise ValueError("accel_range_g: must be finite and positive")
        R = np.asarray(R_body_sensor, dtype=np.float64)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9):
            raise ValueError("R_body_sensor: expected a 3×3 rotation matrix")
        if checksum_modulus not in (255, 256):
            raise ValueError("checksum_modulus: 256 (or 255)")
        self.port_name = port
        self.rate_range_dps = float(rate_range_dps)
        self.accel_range_g = float(accel_range_g)
        self.mode = mode
        self.R_body_sensor = R
        self.timeout_s = float(timeout_s)
        self._parser = VgPacketParser(mode, checksum_modulus, byte_time_s=10.0 / BAUDRATE)
        self._clock = SteadyRateClock()  # continuous mode sends at a steady rate
        self.plausibility = RatePlausibility(self.rate_range_dps)
        self._samples: Deque[GyroSample] = deque(maxlen=int(max_queued))
        self._port: Optional[TimedPort] = None
        self._n_samples = 0
        self._n_overrun = 0
        self.streaming = False

    @property
    def counters(self) -> VgCounters:
        return self._parser.counters.snapshot()

    @property
    def samples_overrun(self) -> int:
        return self._n_overrun

    def open(self) -> "CrossbowVG700":
        """Start-up sequence.

        Raises
        ------
        PortNotFound
            No such port.
        DeviceTimeout
            Nothing answers the ping.
        WrongDevice
            Something answers, but not with the VG700M's replies.
        """
        self.close()
        self._port = open_port(self.port_name, BAUDRATE)
        try:
            self._port.write(CMD_POLLED)  # stop continuous output, if any
            time.sleep(0.05)
            self._port.discard_input()
            self._expect(CMD_PING, REPLY_PING, "ping")
            cmd, rep = MODE_COMMANDS[self.mode]
            self._expect(cmd, rep, f"{self.mode} mode")
            self._parser.reset()
            self.plausibility.reset()
            self._clock.reset()
            self._port.write(CMD_CONTINUOUS)
            self.streaming = True
            self.read(timeout_s=max(0.5, self.timeout_s))
        except BaseException:
            self._port.close()
            self._port = None
            self.streaming = False
            raise
        return self

    def _expect(self, cmd: bytes, reply: bytes, what: str, attempts: int = 3) -> None:
        seen = b""
        for _ in range(attempts):
            self._port.write(cmd)
            deadline = time.monotonic() + self.timeout_s
            while time.monotonic() < deadline:
                data, _ = self._port.read(deadline - time.monotonic())
                seen += data
                if reply in data:
                    return
        if seen:
            raise WrongDevice(
                f"{self.port_name}: {what} ({cmd!r}) answered with "
                f"{seen[:16].hex(' ')}, not {reply!r}: not a VG700M "
                f"(or not at {BAUDRATE} baud)"
            )
        raise DeviceTimeout(f"{self.port_name}: no reply to {what} ({cmd!r}) at {BAUDRATE} baud")

    def read(self, timeout_s: float = 0.1) -> GyroSample:
        if self._port is None:
            raise ProtocolError(f"{self.port_name}: read() before open()")
        deadline = time.monotonic() + max(0.0, float(timeout_s))
        while not self._samples:
            now = time.monotonic()
            if now >= deadline:
                raise DeviceTimeout(f"{self.port_name}: no gyro packet within {timeout_s:g} s")
            data, t = self._port.read(min(deadline - now, 0.02))
            if data:
                self._take(self._parser.feed(data, t))
            elif self._parser.pending_since is not None and t - self._parser.pending_since > 0.05:
                self._take(self._parser.expire())
        return self._samples.popleft()

    def _take(self, packets) -> None:
        packets = list(packets)
        dates = self._clock.date_read([t for _, t in packets])
        for (pkt, t), t_sent in zip(packets, dates):
            if pkt.mode != "voltage":
                cause = self.plausibility.check(rate_dps(pkt.rates, self.rate_range_dps))
                if cause is not None:
                    c = self._parser.counters
                    if cause == "range":
                        c.implausible_range += 1
                    else:
                        c.implausible_step += 1
                    continue
            if len(self._samples) == self._samples.maxlen:
                self._n_overrun += 1
            self._samples.append(self.sample_from_packet(pkt, t_sent, t_arrival=t))
            self._n_samples += 1

    def sample_from_packet(
        self, pkt: VgPacket, t_monotonic: float, t_arrival: float = math.nan
    ) -> GyroSample:
        """Convert a packet's counts into a :class:`GyroSample` (REP-103 rates) dated
        ``t_monotonic``."""
        w_sensor = np.radians(rate_dps(pkt.rates, self.rate_range_dps))
        roll = pitch = None
        if pkt.angles is not None:
            roll, pitch = (math.radians(a) for a in angle_deg(pkt.angles))
        acc = accel_g(pkt.accels, self.accel_range_g)
        return GyroSample(
            t_monotonic=t_monotonic,
            rates_radps=self.R_body_sensor @ w_sensor,
            accel_g_sensor=acc,
            gravity_body=self.R_body_sensor @ acc,
            roll_rad=roll,
            pitch_rad=pitch,
            temperature_c=temperature_c(pkt.temperature),
            timer=pkt.timer,
            t_arrival=t_arrival,
        )

    def close(self) -> None:
        if self._port is not None:
            if self.streaming:
                try:
                    self._port.write(CMD_POLLED)
                except Exception:
                    pass
            self._port.close()
            self._port = None
        self.streaming = False
