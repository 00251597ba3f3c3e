"""An emulated Crossbow VG700M vertical gyro at 38400 baud (:mod:`ptinav.protocols.vg700`).

It answers the single-character commands of the VG700M User's Manual §3.5.1 (``R`` ping,
``r``/``c``/``a`` measurement type, ``P`` polled, ``C`` continuous, ``G`` request, ``T<x>``,
``z<x>``, ``v``, ``S``) and sends the 18- or 22-byte packets of its Table 3, fed by a
``rates_source() -> (wx, wy, wz)`` callback giving REP-103 body rates [rad/s].

Emulator choices where the manual is silent here: continuous output at ``rate_hz``
(100 Hz by default), the timer counts microseconds (mod 2^16), and voltage mode reports
2.5 V ± 2 V across ± the sensor range in 12-bit counts (0 … 4095 = 0 … 5 V).
"""

from __future__ import annotations

from typing import Callable, Optional, Sequence, Tuple

import numpy as np

from ptinav.emulators.pty import DeviceEmulator, FaultConfig, Link, PtyLink
from ptinav.protocols import vg700 as vg

Vector = Sequence[float]


class VG700Emulator(DeviceEmulator):
    """Serve an emulated VG700M on a pseudo-terminal.

    Parameters
    ----------
    rates_source : callable, optional
        ``rates_source() -> (wx, wy, wz)``: body angular rates, REP-103 [rad/s].
        Default: at rest.
    attitude_source : callable, optional
        ``attitude_source() -> (roll_rad, pitch_rad)`` for angle mode (default level).
    accel_source : callable, optional
        ``accel_source() -> (ax, ay, az)`` in the sensor's axes and convention [g]
        (default (0, 0, 1): level and at rest, VGM §3.1).
    link : PtyLink, optional
        Default: a new pseudo-terminal (see ``symlink``).
    symlink : str or Path, optional
        Stable path of a new pseudo-terminal.
    rate_range_dps, accel_range_g : float
        RR and GR of the emulated unit (200 °/s, 4 g).
    R_body_sensor : array_like, shape (3, 3)
        Mounting: sensor axes into REP-103 body axes (the driver's default).
    rate_hz : float
        Continuous packet rate [Hz].
    temperature_c : float
        Reported temperature [°C].
    version : str
        Reply to ``v``.
    serial_number : int
        Reply to ``S``.
    checksum_modulus : int
        256 (see :mod:`ptinav.protocols.vg700`).
    faults : FaultConfig, optional
        Injected transmission faults.
    pace : bool
        Send at 38400 baud.
    """

    def __init__(
        self,
        rates_source: Optional[Callable[[], Vector]] = None,
        *,
        attitude_source: Optional[Callable[[], Tuple[float, float]]] = None,
        accel_source: Optional[Callable[[], Vector]] = None,
        link: Optional[Link] = None,
        symlink=None,
        rate_range_dps: float = 200.0,
        accel_range_g: float = 4.0,
        R_body_sensor=vg.R_FRD_TO_FLU,
        rate_hz: float = 100.0,
        temperature_c: float = 25.0,
        version: str = "VG700MB-200 ptinav emulator",
        serial_number: int = 9911750,
        checksum_modulus: int = 256,
        faults: Optional[FaultConfig] = None,
        pace: bool = True,
    ) -> None:
        if not rate_hz > 0:
            raise ValueError("rate_hz: must be positive")
        link = link if link is not None else PtyLink(symlink, baud=vg.BAUDRATE)
        super().__init__(link, baud=vg.BAUDRATE, faults=faults, pace=pace, check_baud=True)
        self.rates_source = rates_source
        self.attitude_source = attitude_source
        self.accel_source = accel_source
        self.rate_range_dps = float(rate_range_dps)
        self.accel_range_g = float(accel_range_g)
        self.R_body_sensor = np.asarray(R_body_sensor, dtype=np.float64)
        self.rate_hz = float(rate_hz)
        self.temperature_c = float(temperature_c)
        self.version = version
        self.serial_number = int(serial_number)
        self.modulus = int(checksum_modulus)
        self.mode = "scaled"
        self.continuous = False
        self.erection_rate = 0
        self.bias_zeroed = 0
        self.packets_sent = 0
        self.source_errors = 0
        self.last_source_error: Optional[BaseException] = None
        self._want_arg: Optional[bytes] = None
        self._next = 0.0
        self._t0: Optional[float] = None

    def on_link_reset(self) -> None:
        self._want_arg = None

    def on_bytes(self, data: bytes, now: float) -> None:
        for b in data:
            c = bytes((b,))
            if self._want_arg is not None:
                cmd, self._want_arg = self._want_arg, None
                if cmd == vg.CMD_ERECTION_RATE:
                    self.erection_rate = b
                else:
                    self.bias_zeroed += 1
                    self.send(vg.REPLY_ZERO_BIAS)
                continue
            if c == vg.CMD_PING:
                self.send(vg.REPLY_PING)
            elif c in (vg.CMD_SCALED_MODE, vg.CMD_ANGLE_MODE, vg.CMD_VOLTAGE_MODE):
                self.mode = {
                    vg.CMD_SCALED_MODE: "scaled",
                    vg.CMD_ANGLE_MODE: "angle",
                    vg.CMD_VOLTAGE_MODE: "voltage",
                }[c]
                self.send(vg.MODE_COMMANDS[self.mode][1])
            elif c == vg.CMD_POLLED:
                self.continuous = False
            elif c == vg.CMD_CONTINUOUS:
                self.continuous = True
                self._next = now
            elif c == vg.CMD_REQUEST:
                self.continuous = False
                self._emit_packet(now)
            elif c in (vg.CMD_ERECTION_RATE, vg.CMD_ZERO_BIAS):
                self._want_arg = c
            elif c == vg.CMD_VERSION:
                self.send(self.version.encode("ascii", "replace"))
            elif c == vg.CMD_SERIAL:
                self.send(vg.build_serial_packet(self.serial_number, self.modulus))

    def on_tick(self, now: float) -> float:
        if not self.continuous:
            return now + 0.05
        period = 1.0 / self.rate_hz
        if now - self._next > period:
            self._next = now
        if now >= self._next:
            self._next += period
            if self.output_pending < vg.ANGLE_LEN:  # never queue more than the line carries
                self._emit_packet(now)
        return self._next

    def _emit_packet(self, now: float) -> None:
        try:
            w_body = (
                np.zeros(3)
                if self.rates_source is None
                else np.asarray(self.rates_source(), dtype=np.float64).reshape(3)
            )
            w_sensor = self.R_body_sensor.T @ w_body
            acc = (
                np.array([0.0, 0.0, 1.0])
                if self.accel_source is None
                else np.asarray(self.accel_source(), dtype=np.float64).reshape(3)
            )
            att = (0.0, 0.0) if self.attitude_source is None else tuple(self.attitude_source())
        except Exception as exc:  # a broken source must not kill the device
            self.source_errors += 1
            self.last_source_error = exc
            return
        if self._t0 is None:
            self._t0 = now
        timer = int((now - self._t0) * 1e6) & 0xFFFF
        temp = vg.temperature_counts(self.temperature_c)
        if self.mode == "voltage":
            volts_w = 2.5 + 2.0 * np.degrees(w_sensor) / self.rate_range_dps
            volts_a = 2.5 + 2.0 * acc / self.accel_range_g

            def counts(v):
                return tuple(int(x) for x in np.clip(np.rint(v * 4096 / 5.0), 0, 4095))

            pkt = vg.VgPacket("voltage", counts(volts_w), counts(volts_a), temp, timer)
        else:
            rates = tuple(int(x) for x in vg.rate_counts(np.degrees(w_sensor), self.rate_range_dps))
            accels = tuple(int(x) for x in vg.accel_counts(acc, self.accel_range_g))
            angles = None
            if self.mode == "angle":
                angles = tuple(int(x) for x in vg.angle_counts(np.degrees(att)))
            pkt = vg.VgPacket(self.mode, rates, accels, temp, timer, angles)
        self.send(vg.build_packet(pkt, self.modulus))
        self.packets_sent += 1
