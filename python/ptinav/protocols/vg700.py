"""Crossbow VG700M codec: commands, packets, checksum, streaming parser and the count
conversions (docs/devices.md, "Rate gyro: Crossbow VG700M"). No I/O: the driver
(:mod:`ptinav.devices.gyro`) and the emulator (:mod:`ptinav.emulators.gyro`) both build
and read their bytes here.

The model is the Crossbow VG700M fiber-optic vertical gyro (VG700MB-200 / VG700MC-208),
after **VGM**: Moog Crossbow, *VG700M User's Manual*, doc. 7430-0280-01 rev. F:

- §3.1 DMU coordinate system: x through the connector face (forward when the connector
  faces aft), y to the right, z down; positive rotations by the right-hand rule. The
  driver turns these forward-right-down rates into REP-103 (``R_body_sensor``, by
  default :data:`R_FRD_TO_FLU`).
- §3.5.1 commands (single case-sensitive characters, some with a one-byte argument):
  ``R`` ping → ``H``; ``r``/``c``/``a`` voltage / scaled / angle mode → ``R``/``C``/``A``;
  ``P`` polled mode (no reply); ``C`` continuous packets; ``G`` one packet (and back to
  polled mode from continuous); ``T<x>`` erection rate [deg/min]; ``z<x>`` zero the rate
  biases → ``Z``; ``v`` version string; ``S`` serial-number packet.
- §3.6 packets: header 0xFF, 16-bit big-endian fields (signed in scaled and angle mode),
  one checksum byte = sum of the bytes between header and checksum mod 256. (The manual
  also says "divide by 255" for scaled and voltage mode in one sentence; the modulus is a
  parameter, 256 by default.) Table 3 gives the field order: scaled mode 18 bytes, angle
  (VG) mode 22 bytes.
- Appendix B §6.1: rate [°/s] = data · RR · 1.5 / (2^15 − 1) with RR the rate range
  (e.g. 200 for ±200 °/s), acceleration [g] = data · GR · 1.5 / (2^15 − 1), angle [°] =
  data · 180 / (2^15 − 1), temperature [°C] = (data · 5/4096 − 1.375) · 44.44.
- The serial line runs at 38400 baud, 8N1 (the rate the paper reads its gyro at).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, replace
from typing import List, Optional, Tuple

import numpy as np

from ptinav.protocols.errors import ProtocolError

BAUDRATE = 38400
HEADER = 0xFF
FULL_SCALE = 2**15 - 1  #: denominator of the conversions (VGM App. B §6.1)
SCALED_LEN = 18  #: scaled-sensor-mode packet, header to checksum (VGM Table 3)
ANGLE_LEN = 22  #: angle (VG) mode packet (VGM Table 3)
VOLTAGE_LEN = 18  #: voltage-mode packet (VGM Table 3)
SERIAL_LEN = 6  #: serial-number packet: header, u32, checksum (VGM §3.5.1)
MODE_LENS = {"scaled": SCALED_LEN, "angle": ANGLE_LEN, "voltage": VOLTAGE_LEN}

# Commands (VGM §3.5.1) and their replies
CMD_PING, REPLY_PING = b"R", b"H"
CMD_VOLTAGE_MODE, REPLY_VOLTAGE_MODE = b"r", b"R"
CMD_SCALED_MODE, REPLY_SCALED_MODE = b"c", b"C"
CMD_ANGLE_MODE, REPLY_ANGLE_MODE = b"a", b"A"
CMD_POLLED = b"P"
CMD_CONTINUOUS = b"C"
CMD_REQUEST = b"G"
CMD_ERECTION_RATE = b"T"
CMD_ZERO_BIAS, REPLY_ZERO_BIAS = b"z", b"Z"
CMD_VERSION = b"v"
CMD_SERIAL = b"S"
MODE_COMMANDS = {
    "scaled": (CMD_SCALED_MODE, REPLY_SCALED_MODE),
    "angle": (CMD_ANGLE_MODE, REPLY_ANGLE_MODE),
    "voltage": (CMD_VOLTAGE_MODE, REPLY_VOLTAGE_MODE),
}

#: DMU axes (forward, right, down) into REP-103 body axes (forward, left, up)
R_FRD_TO_FLU = np.diag([1.0, -1.0, -1.0])


def checksum(body: bytes, modulus: int = 256) -> int:
    """Sum of the bytes between header and checksum, mod ``modulus`` (VGM §3.6)."""
    return sum(body) % modulus


def erection_rate_command(deg_per_min: int) -> bytes:
    """``T<x>``: vertical-gyro erection rate [deg/min]; ``T<50>`` is ``54 32`` (VGM)."""
    if not 0 <= int(deg_per_min) <= 255:
        raise ValueError(f"deg_per_min: one byte, 0 … 255, got {deg_per_min}")
    return CMD_ERECTION_RATE + bytes((int(deg_per_min),))


def zero_bias_command(arg: int = 1) -> bytes:
    """``z<x>``: measure and store the rate biases (0 erases them) (VGM §3.5.1)."""
    if not 0 <= int(arg) <= 255:
        raise ValueError(f"arg: one byte, got {arg}")
    return CMD_ZERO_BIAS + bytes((int(arg),))


def rate_dps(counts, rate_range_dps: float):
    """Angular rate [°/s] of scaled-mode counts (VGM App. B §6.1)."""
    return np.asarray(counts, dtype=np.float64) * rate_range_dps * 1.5 / FULL_SCALE


def rate_counts(rate_deg_s, rate_range_dps: float) -> np.ndarray:
    """Scaled-mode counts of rates [°/s] (inverse of :func:`rate_dps`, saturating)."""
    c = np.rint(np.asarray(rate_deg_s, dtype=np.float64) * FULL_SCALE / (rate_range_dps * 1.5))
    return np.clip(c, -32768, 32767).astype(np.int64)


def accel_g(counts, accel_range_g: float):
    """Acceleration [g] of scaled-mode counts (VGM App. B §6.1)."""
    return np.asarray(counts, dtype=np.float64) * accel_range_g * 1.5 / FULL_SCALE


def accel_counts(accel, accel_range_g: float) -> np.ndarray:
    c = np.rint(np.asarray(accel, dtype=np.float64) * FULL_SCALE / (accel_range_g * 1.5))
    return np.clip(c, -32768, 32767).astype(np.int64)


def angle_deg(counts):
    """Roll / pitch [°] of angle-mode counts (VGM App. B §6.1)."""
    return np.asarray(counts, dtype=np.float64) * 180.0 / FULL_SCALE


def angle_counts(angle_deg_):
    c = np.rint(np.asarray(angle_deg_, dtype=np.float64) * FULL_SCALE / 180.0)
    return np.clip(c, -32768, 32767).astype(np.int64)


def temperature_c(counts: int) -> float:
    """Temperature [°C] of the temperature-sensor counts (VGM App. B §6.1)."""
    return (counts * 5.0 / 4096.0 - 1.375) * 44.44


def temperature_counts(t_c: float) -> int:
    return max(0, min(0xFFFF, int(round((t_c / 44.44 + 1.375) * 4096.0 / 5.0))))


@dataclass(frozen=True)
class VgPacket:
    """A decoded VG700M data packet, raw counts (VGM Table 3).

    Attributes
    ----------
    mode : {"scaled", "angle", "voltage"}
        Measurement type the packet belongs to.
    rates : tuple of int
        Roll, pitch, yaw rate (x, y, z of the DMU) counts (voltages in voltage mode).
    accels : tuple of int
        x, y, z acceleration counts.
    temperature : int
        Temperature-sensor counts (unsigned).
    timer : int
        Free-running timer (unsigned).
    angles : tuple of int or None
        Roll and pitch angle counts (angle mode only).
    """

    mode: str
    rates: Tuple[int, int, int]
    accels: Tuple[int, int, int]
    temperature: int
    timer: int
    angles: Optional[Tuple[int, int]] = None


def build_packet(pkt: VgPacket, modulus: int = 256) -> bytes:
    """The bytes of ``pkt``: header, big-endian fields, checksum (VGM §3.6, Table 3)."""
    signed = pkt.mode != "voltage"
    f = ">hhh" if signed else ">HHH"
    if pkt.mode == "angle":
        if pkt.angles is None:
            raise ValueError("pkt.angles: angle-mode packets carry roll and pitch")
        body = struct.pack(">hh", *pkt.angles)
    else:
        body = b""
    body += struct.pack(f, *pkt.rates) + struct.pack(f, *pkt.accels)
    body += struct.pack(">HH", pkt.temperature & 0xFFFF, pkt.timer & 0xFFFF)
    return bytes((HEADER,)) + body + bytes((checksum(body, modulus),))


def parse_packet(data: bytes, mode: str) -> VgPacket:
    """Decode one packet of ``mode`` (header to checksum; the checksum is not checked)."""
    n = MODE_LENS[mode]
    if len(data) != n or data[0] != HEADER:
        raise ProtocolError(f"{mode} packet: expected {n} bytes starting with 0xFF")
    off = 1
    angles = None
    if mode == "angle":
        angles = struct.unpack_from(">hh", data, off)
        off += 4
    f = ">hhh" if mode != "voltage" else ">HHH"
    rates = struct.unpack_from(f, data, off)
    accels = struct.unpack_from(f, data, off + 6)
    temp, timer = struct.unpack_from(">HH", data, off + 12)
    return VgPacket(mode, tuple(rates), tuple(accels), temp, timer, angles)


def build_serial_packet(serial_number: int, modulus: int = 256) -> bytes:
    """Reply to ``S``: header, u32 big-endian serial number, checksum (VGM §3.5.1;
    9911750 is sent as ``00 97 3D C6``)."""
    body = struct.pack(">I", int(serial_number))
    return bytes((HEADER,)) + body + bytes((checksum(body, modulus),))


@dataclass
class VgCounters:
    """What a :class:`VgPacketParser` has seen."""

    packets: int = 0
    checksum_errors: int = 0
    unconfirmed: int = 0  #: checksum-valid candidates out of sync without a header after them
    dropped_partial: int = 0
    discarded_bytes: int = 0
    implausible_range: int = 0  #: checksum-valid packets with a rate beyond the sensor's range
    implausible_step: int = 0  #: checksum-valid packets whose rate changed more than possible

    def snapshot(self) -> "VgCounters":
        return replace(self)


class VgPacketParser:
    """Incremental parser of fixed-length VG700M packets.

    With an 8-bit checksum a random 0xFF inside the data passes as a packet start once in
    256 tries, so out of sync (at the start and after an error) a candidate is accepted
    only when the next byte is again a header; in sync, each packet starting where the
    last one ended is accepted on its checksum alone. :meth:`expire` accepts a complete,
    checksum-valid candidate still waiting for that confirmation (the line went quiet).
    """

    def __init__(self, mode: str = "scaled", modulus: int = 256, byte_time_s: float = 0.0) -> None:
        self.byte_time_s = float(byte_time_s)
        self._last_t = -math.inf
        if mode not in MODE_LENS:
            raise ValueError(f"mode: expected one of {sorted(MODE_LENS)}, got {mode!r}")
        self.mode = mode
        self.length = MODE_LENS[mode]
        self.modulus = int(modulus)
        self._buf = bytearray()
        self._in_sync = False
        self._pending_since: Optional[float] = None
        self.counters = VgCounters()

    @property
    def pending_since(self) -> Optional[float]:
        return self._pending_since if self._buf else None

    def reset(self) -> None:
        self._buf.clear()
        self._in_sync = False
        self._pending_since = None

    def feed(self, data: bytes, t_monotonic: float = float("nan")) -> List[Tuple[VgPacket, float]]:
        if not data:
            return []
        self._buf += data
        out: List[Tuple[VgPacket, float]] = []
        self._scan(out, t_monotonic, final=False)
        return out

    def expire(self) -> List[Tuple[VgPacket, float]]:
        out: List[Tuple[VgPacket, float]] = []
        t = self._pending_since if self._pending_since is not None else float("nan")
        if not self._buf:
            return out
        if self._valid_front():
            self._accept(out, t)
        else:
            if self._buf[0] == HEADER:
                self.counters.dropped_partial += 1
            self._drop(1)
            self._in_sync = False
        self._scan(out, t, final=False)
        return out

    def flush(self) -> List[Tuple[VgPacket, float]]:
        out: List[Tuple[VgPacket, float]] = []
        while self._buf:
            out += self.expire()
        return out

    def _valid_front(self) -> bool:
        n = self.length
        return (
            len(self._buf) >= n
            and self._buf[0] == HEADER
            and checksum(self._buf[1 : n - 1], self.modulus) == self._buf[n - 1]
        )

    def _drop(self, n: int) -> None:
        self.counters.discarded_bytes += min(n, len(self._buf))
        del self._buf[:n]

    def _accept(self, out: list, t: float) -> None:
        n = self.length
        pkt = parse_packet(bytes(self._buf[:n]), self.mode)
        self.counters.packets += 1
        del self._buf[:n]
        self._in_sync = True
        # back-date by the bytes that arrived after its last byte (see TelegramParser)
        ts = max(t - len(self._buf) * self.byte_time_s, self._last_t)
        if ts == ts:
            self._last_t = ts
        out.append((pkt, ts))

    def _scan(self, out: list, t: float, final: bool) -> None:
        buf = self._buf
        n = self.length
        while buf:
            j = buf.find(HEADER)
            if j < 0:
                self._drop(len(buf))
                self._in_sync = False
                break
            if j:
                self._drop(j)
                self._in_sync = False
            if len(buf) < n:
                break
            if checksum(buf[1 : n - 1], self.modulus) != buf[n - 1]:
                self.counters.checksum_errors += 1
                self._drop(1)
                self._in_sync = False
                continue
            if not self._in_sync:
                if len(buf) == n:
                    break  # wait for the next byte to confirm the packet boundary
                if buf[n] != HEADER:
                    self.counters.unconfirmed += 1  # a false start that summed right
                    self._drop(1)
                    continue
            self._accept(out, t)
        self._pending_since = t if buf else None


class RatePlausibility:
    """Reject checksum-valid rate packets that cannot be right (codec, no I/O;
    docs/devices.md, "Corruption that passes the checksum").

    The 8-bit sum misses two flips of bit 7 (± 128 twice is 0 mod 256) and any pair of
    equal-position flips in opposite directions. In the high byte of a rate that is a
    change of 2^15, 2^14, … counts: ± 300, 150, 75 °/s … at RR = 200. A packet is
    rejected when

    - a rate lies beyond the sensor's range RR (the counts reach 1.5 · RR, VGM App. B
      §6.1, but the rate sensors measure ± RR only): cause ``"range"``;
    - a rate changed by more than ``max_step_dps`` since the last accepted packet, and
      also since the packet just before it (so that a real, fast change costs one
      packet, not all that follow): cause ``"step"``. The default, 50 °/s per packet,
      is 5000 °/s² at 100 Hz, beyond what the body of a wheeled robot turns at; it
      catches every flip of bits 13–15 of a rate (75 °/s and more at RR = 200).
    """

    def __init__(self, rate_range_dps: float, max_step_dps: float = 50.0) -> None:
        if not (math.isfinite(max_step_dps) and max_step_dps > 0):
            raise ValueError("max_step_dps: must be finite and positive")
        self.rate_range_dps = float(rate_range_dps)
        self.max_step_dps = float(max_step_dps)
        self._accepted: Optional[np.ndarray] = None
        self._previous: Optional[np.ndarray] = None

    def reset(self) -> None:
        self._accepted = self._previous = None

    def check(self, rates_dps) -> Optional[str]:
        """``None`` when the rates (sensor axes, °/s) are plausible, else the cause."""
        w = np.asarray(rates_dps, dtype=np.float64)
        if np.any(np.abs(w) > self.rate_range_dps):
            return "range"
        acc, prev = self._accepted, self._previous
        self._previous = w
        if (
            acc is not None
            and np.any(np.abs(w - acc) > self.max_step_dps)
            and (prev is acc or np.any(np.abs(w - prev) > self.max_step_dps))
        ):
            return "step"
        self._accepted = w
        return None
