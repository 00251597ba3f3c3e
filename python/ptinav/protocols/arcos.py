"""ARCOS codec of the Pioneer P3-DX: packets, checksum, commands, streaming parser, SIPs,
encoder packets, CONFIGpac and the P3-DX conversion factors (docs/devices.md, "Pioneer
P3-DX (ARCOS)"). No I/O: the driver (:mod:`ptinav.devices.p3dx`) and the emulator
(:mod:`ptinav.emulators.p3dx`) both build and read their bytes here.

Sources:

- **P3OM**: MobileRobots, *Pioneer 3 Operations Manual* (version 3, 2006), chapter 6
  "ARCOS": client–server packet protocol, client commands and argument types, the
  standard SIP, the ENCODERpac, the watchdog.
- ARIA (``ArRobot::processMotorPacket``, ``processEncoderPacket``; robot parameter file
  ``p3dx-sh.p``) and MobileSim/AMRISim (``EmulatePioneer.cc``), the widely used client and
  simulator, for byte order details and the P3-DX conversion factors.

A packet is ``0xFA 0xFB · count · payload · checksum`` with ``count`` = payload bytes + 2
and the checksum the big-endian 16-bit sum of the payload's byte pairs, an odd last byte
XOR-ed in (P3OM ch. 6). Integer command arguments are a type byte (0x3B positive, 0x1B
negative, 0x2B string) and a 16-bit little-endian magnitude. Framing lives here once.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, replace
from typing import List, Optional, Tuple

from ptinav import p3dx_geometry as geometry
from ptinav.protocols.errors import ProtocolError

HEADER = b"\xfa\xfb"
MAX_PACKET = 200  #: largest packet in bytes, header to checksum (P3OM ch. 6; ARIA)
MIN_COUNT = 3  #: a packet carries at least its type / command byte
MAX_COUNT = MAX_PACKET - 3

# Argument types (P3OM ch. 6, "Command packets")
ARG_POSITIVE = 0x3B
ARG_NEGATIVE = 0x1B
ARG_STRING = 0x2B

# Client commands (P3OM ch. 6, "ARCOS client commands")
SYNC0, SYNC1, SYNC2 = 0, 1, 2
PULSE, OPEN, CLOSE = 0, 1, 2
POLLING = 3
ENABLE = 4
SETA = 5
SETV = 6
SETO = 7
SETRV = 10
VEL = 11
HEAD = 12
DHEAD = 13
CONFIG = 18
ENCODER = 19
RVEL = 21
SETRA = 23
SONAR = 28
STOP = 29
VEL2 = 32
HOSTBAUD = 50
ESTOP = 55  #: E_STOP: emergency stop, overrides the deceleration (P3OM ch. 6)

# Server packet types
SIP_STOPPED = 0x32  #: standard SIP, motors stopped
SIP_MOVING = 0x33  #: standard SIP, robot moving
ENCODER_PACKET = 0x90  #: ENCODERpac: left, right encoder counts (int32 LE each)

#: baud rates ARCOS autobauds between on its HOST serial port (P3OM ch. 6)
ARCOS_BAUDS = (9600, 19200, 38400, 57600, 115200)


def checksum(payload: bytes) -> int:
    """ARCOS checksum: sum of big-endian byte pairs mod 0x10000, an odd last byte XOR-ed
    in (P3OM ch. 6)."""
    c = 0
    n = len(payload)
    for i in range(0, n - 1, 2):
        c = (c + ((payload[i] << 8) | payload[i + 1])) & 0xFFFF
    if n & 1:
        c ^= payload[-1]
    return c


def build_packet(payload: bytes) -> bytes:
    """Frame ``payload`` (command or packet type first) as an ARCOS packet."""
    payload = bytes(payload)
    if not 1 <= len(payload) <= MAX_COUNT - 2:
        raise ValueError(f"payload: length must be 1 … {MAX_COUNT - 2}, got {len(payload)}")
    return HEADER + bytes((len(payload) + 2,)) + payload + struct.pack(">H", checksum(payload))


def command(cmd: int) -> bytes:
    """A command without argument (SYNC0 is ``FA FB 03 00 00 00``)."""
    return build_packet(bytes((cmd,)))


def command_int(cmd: int, value: int) -> bytes:
    """A command with a signed integer argument: 0x3B / 0x1B then |value| (u16 LE)."""
    value = int(value)
    if abs(value) > 0x7FFF:
        raise ValueError(f"value: ARCOS integer arguments are within ±32767, got {value}")
    kind = ARG_NEGATIVE if value < 0 else ARG_POSITIVE
    return build_packet(bytes((cmd, kind)) + struct.pack("<H", abs(value)))


def command_str(cmd: int, text: bytes) -> bytes:
    """A command with a string argument: 0x2B, length byte, the bytes."""
    text = bytes(text)
    if len(text) > MAX_COUNT - 5:
        raise ValueError(f"text: at most {MAX_COUNT - 5} bytes")
    return build_packet(bytes((cmd, ARG_STRING, len(text))) + text)


def vel2_command(left_mmps: float, right_mmps: float, vel2_divisor: float = 20.0) -> bytes:
    """VEL2: wheel speeds as two signed bytes in units of ``vel2_divisor`` mm/s, the left
    one high, the right one low, behind type 0x3B (ARIA ``com2Bytes``)."""

    def byte(v: float) -> int:
        q = int(round(v / vel2_divisor))
        return max(-128, min(127, q)) & 0xFF

    return build_packet(bytes((VEL2, ARG_POSITIVE, byte(right_mmps), byte(left_mmps))))


def parse_int_argument(payload: bytes) -> Optional[int]:
    """The signed integer argument of a client command payload, or None if it has none."""
    if len(payload) < 4 or payload[1] not in (ARG_POSITIVE, ARG_NEGATIVE):
        return None
    (mag,) = struct.unpack_from("<H", payload, 2)
    return -mag if payload[1] == ARG_NEGATIVE else mag


# --------------------------------------------------------------------------------------
# Streaming parser
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Packet:
    """A checksum-valid ARCOS packet: ``payload`` (type byte first) and arrival time [s]."""

    payload: bytes
    t_monotonic: float = float("nan")

    @property
    def type(self) -> int:
        return self.payload[0]


@dataclass
class PacketCounters:
    """What an :class:`ArcosParser` has seen (see :class:`ptinav.protocols.lms200.LinkCounters`)."""

    packets: int = 0
    checksum_errors: int = 0
    framing_errors: int = 0
    dropped_partial: int = 0
    discarded_bytes: int = 0

    def snapshot(self) -> "PacketCounters":
        return replace(self)


class ArcosParser:
    """Incremental ARCOS packet parser: syncs on ``FA FB``, checks count and checksum, and
    after a rejected candidate resumes one byte later (valid packets inside are found).

    ``byte_time_s`` back-dates packets that complete inside a chunk by the line time of the
    bytes after them (see :class:`ptinav.protocols.lms200.TelegramParser`)."""

    def __init__(self, byte_time_s: float = 0.0) -> None:
        self.byte_time_s = float(byte_time_s)
        self._last_t = -math.inf
        self._buf = bytearray()
        self._pending_since: Optional[float] = None
        self.counters = PacketCounters()

    @property
    def pending_since(self) -> Optional[float]:
        return self._pending_since if self._buf else None

    def feed(self, data: bytes, t_monotonic: float = float("nan")) -> List[Packet]:
        if not data:
            return []
        self._buf += data
        out: List[Packet] = []
        self._scan(out, t_monotonic)
        return out

    def expire(self) -> List[Packet]:
        """Give up on an incomplete packet at the front; rescan the rest."""
        out: List[Packet] = []
        if self._buf:
            if self._buf[:1] == HEADER[:1]:
                self.counters.dropped_partial += 1
            self._drop(1)
            self._scan(out, self._pending_since if self._pending_since is not None else float("nan"))
        return out

    def flush(self) -> List[Packet]:
        out: List[Packet] = []
        while self._buf:
            out += self.expire()
        return out

    def reset(self) -> None:
        self._buf.clear()
        self._pending_since = None

    def _drop(self, n: int) -> None:
        self.counters.discarded_bytes += min(n, len(self._buf))
        del self._buf[:n]

    def _scan(self, out: List[Packet], t: float) -> None:
        buf = self._buf
        c = self.counters
        while buf:
            j = buf.find(HEADER)
            if j < 0:
                keep = 1 if buf[-1:] == HEADER[:1] else 0
                self._drop(len(buf) - keep)
                break
            if j:
                self._drop(j)
            if len(buf) < 3:
                break
            count = buf[2]
            if not MIN_COUNT <= count <= MAX_COUNT:
                c.framing_errors += 1
                self._drop(1)
                continue
            total = 3 + count
            if len(buf) < total:
                break
            payload = bytes(buf[3 : total - 2])
            if checksum(payload) != ((buf[total - 2] << 8) | buf[total - 1]):
                c.checksum_errors += 1
                self._drop(1)
                continue
            c.packets += 1
            del buf[:total]
            ts = max(t - len(buf) * self.byte_time_s, self._last_t)
            if ts == ts:
                self._last_t = ts
            out.append(Packet(payload, ts))
        self._pending_since = t if buf else None


# --------------------------------------------------------------------------------------
# Robot parameters, SIP, encoder packet
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class P3DXParams:
    """Conversion factors of the P3-DX (ARIA ``p3dx-sh.p``; docs/devices.md).

    Attributes
    ----------
    dist_conv_factor : float
        Millimetres per SIP position unit (1.0).
    vel_conv_factor : float
        (mm/s) per SIP wheel-velocity unit (1.0).
    angle_conv_factor : float
        Radians per SIP angle unit (0.001534 ≈ 2π/4096).
    diff_conv_factor : float
        Rotation rate [rad/s] per (mm/s) of half the wheel-speed difference (0.0056):
        ω = (v_right − v_left)/2 · DiffConvFactor, i.e. a kinematic track of 2/0.0056 mm
        (:mod:`ptinav.p3dx_geometry`).
    range_conv_factor : float
        Millimetres per sonar range unit (1.0).
    vel2_divisor : float
        (mm/s) per VEL2 byte unit (20).
    ticks_per_m : float
        Encoder ticks per metre of wheel travel. Default 128 000 (ARCOS ``TicksMM`` 128,
        the value usually configured for the P3-DX; about 2000 quadrature counts per
        motor turn · 38.3:1 gearing / (π · 0.195 m)). An assumption: calibrate it.
    wheel_diameter_m : float
        Drive wheel diameter [m] (0.195).
    max_wheel_speed_mps : float
        Fastest a drive wheel can turn [m/s] (2.2: ARIA's absolute maximum speed of the
        P3-DX in ``p3dx-sh.p``, 2200 mm/s); bounds the plausible encoder increment.
    sip_period_s : float
        The ARCOS server cycle: one SIP and one ENCODERpac per cycle [s] (0.1, P3OM ch. 6).
    """

    dist_conv_factor: float = 1.0
    vel_conv_factor: float = 1.0
    angle_conv_factor: float = 0.001534
    diff_conv_factor: float = geometry.DIFF_CONV_FACTOR
    range_conv_factor: float = 1.0
    vel2_divisor: float = 20.0
    ticks_per_m: float = 128_000.0
    wheel_diameter_m: float = geometry.WHEEL_DIAMETER_M
    max_wheel_speed_mps: float = 2.2
    sip_period_s: float = 0.1

    def __post_init__(self) -> None:
        for name in (
            "dist_conv_factor",
            "vel_conv_factor",
            "angle_conv_factor",
            "diff_conv_factor",
            "range_conv_factor",
            "vel2_divisor",
            "ticks_per_m",
            "wheel_diameter_m",
            "max_wheel_speed_mps",
            "sip_period_s",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"P3DXParams.{name}: must be finite and positive, got {v}")


@dataclass(frozen=True)
class Sip:
    """A standard server information packet (P3OM ch. 6, "Standard SIP"; ARIA).

    Attributes
    ----------
    t_monotonic : float
        Arrival time of its last byte [s].
    moving : bool
        Packet type 0x33 (moving) rather than 0x32 (stopped).
    x_raw, y_raw : int
        Position counters, 15 bits (they wrap).
    x_m, y_m : float
        ``x_raw``, ``y_raw`` × DistConvFactor [m] (wrapping; see :class:`Odometry`).
    theta_rad : float
        Heading × AngleConvFactor [rad].
    v_left_mps, v_right_mps : float
        Wheel velocities [m/s].
    battery_v : float
        Battery voltage, 0.1 V resolution [V].
    stall_left, stall_right : bool
        Wheel stall bits (bit 0 of each byte of STALL AND BUMPERS).
    bumpers_rear, bumpers_front : int
        Bumper bits (bits 1–7 of the low and of the high byte).
    control_rad : float
        Setpoint of the heading servo [rad].
    flags : int
        FLAGS word (bit 0: motors enabled, bits 1–4: sonar arrays).
    compass_deg : float
        Compass heading, 2° units [deg].
    sonar : tuple of (int, float)
        New sonar readings: (disc number, range [m]).
    grip_state, anport, analog, digin, digout : int or None
        The five bytes after the sonar block.
    battery_x10_v : float or None
        BATTERYX10 [V].
    charge_state : int or None
        Recharge stage.
    rot_vel_radps : float or None
        ROTVEL (0.1°/s units) [rad/s].
    fault_flags : int or None
        FAULTFLAGS.
    extra : bytes
        Bytes after the fields above (later ARCOS versions add more).
    """

    t_monotonic: float
    moving: bool
    x_raw: int
    y_raw: int
    x_m: float
    y_m: float
    theta_rad: float
    v_left_mps: float
    v_right_mps: float
    battery_v: float
    stall_left: bool = False
    stall_right: bool = False
    bumpers_rear: int = 0
    bumpers_front: int = 0
    control_rad: float = 0.0
    flags: int = 0
    compass_deg: float = 0.0
    sonar: Tuple[Tuple[int, float], ...] = ()
    grip_state: Optional[int] = None
    anport: Optional[int] = None
    analog: Optional[int] = None
    digin: Optional[int] = None
    digout: Optional[int] = None
    battery_x10_v: Optional[float] = None
    charge_state: Optional[int] = None
    rot_vel_radps: Optional[float] = None
    fault_flags: Optional[int] = None
    extra: bytes = b""

    @property
    def motors_enabled(self) -> bool:
        return bool(self.flags & 0x01)


def _i16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


def build_sip(sip: Sip, params: P3DXParams = P3DXParams()) -> bytes:
    """Payload of a standard SIP carrying ``sip``'s fields (inverse of :func:`parse_sip`).

    Fields that are None end the packet there (an older ARCOS sends fewer)."""
    p = bytearray((SIP_MOVING if sip.moving else SIP_STOPPED,))
    p += struct.pack(
        "<HHh", sip.x_raw & 0x7FFF, sip.y_raw & 0x7FFF, _i16(sip.theta_rad / params.angle_conv_factor)
    )
    p += struct.pack(
        "<hh",
        _i16(sip.v_left_mps * 1000.0 / params.vel_conv_factor),
        _i16(sip.v_right_mps * 1000.0 / params.vel_conv_factor),
    )
    p.append(max(0, min(255, int(round(sip.battery_v * 10.0)))))
    p.append((int(sip.stall_left) | ((sip.bumpers_rear & 0x7F) << 1)) & 0xFF)
    p.append((int(sip.stall_right) | ((sip.bumpers_front & 0x7F) << 1)) & 0xFF)
    p += struct.pack("<hH", _i16(sip.control_rad / params.angle_conv_factor), sip.flags & 0xFFFF)
    p.append(max(0, min(255, int(round(sip.compass_deg / 2.0)))))
    if len(sip.sonar) > 255:
        raise ValueError("sip.sonar: at most 255 readings")
    p.append(len(sip.sonar))
    for number, range_m in sip.sonar:
        p.append(int(number) & 0xFF)
        p += struct.pack("<H", max(0, min(0xFFFF, int(round(range_m * 1000.0 / params.range_conv_factor)))))
    tail = [sip.grip_state, sip.anport, sip.analog, sip.digin, sip.digout]
    if all(v is not None for v in tail):
        p += bytes(int(v) & 0xFF for v in tail)
        if sip.battery_x10_v is not None:
            p += struct.pack("<H", max(0, min(0xFFFF, int(round(sip.battery_x10_v * 10.0)))))
            if sip.charge_state is not None:
                p.append(int(sip.charge_state) & 0xFF)
                if sip.rot_vel_radps is not None:
                    p += struct.pack("<h", _i16(math.degrees(sip.rot_vel_radps) * 10.0))
                    if sip.fault_flags is not None:
                        p += struct.pack("<H", sip.fault_flags & 0xFFFF)
                        p += sip.extra
    return bytes(p)


def parse_sip(payload: bytes, t_monotonic: float = float("nan"), params: P3DXParams = P3DXParams()) -> Sip:
    """Decode a standard SIP payload (type byte 0x32/0x33 first).

    Raises
    ------
    ProtocolError
        Not a SIP, or shorter than its mandatory fields and sonar block.
    """
    if not payload or payload[0] not in (SIP_STOPPED, SIP_MOVING):
        raise ProtocolError(f"not a standard SIP (type 0x{payload[0]:02X})" if payload else "empty SIP")
    need = 1 + 2 * 5 + 1 + 2 + 2 + 2 + 1 + 1
    if len(payload) < need:
        raise ProtocolError(f"SIP of {len(payload)} bytes, at least {need} needed")
    x_raw, y_raw, th, vl, vr = struct.unpack_from("<HHhhh", payload, 1)
    x_raw &= 0x7FFF
    y_raw &= 0x7FFF
    off = 11
    battery = payload[off]
    stall_lo, stall_hi = payload[off + 1], payload[off + 2]
    control, flags = struct.unpack_from("<hH", payload, off + 3)
    compass = payload[off + 7]
    n_sonar = payload[off + 8]
    off += 9
    if len(payload) < off + 3 * n_sonar:
        raise ProtocolError(f"SIP announces {n_sonar} sonar readings, too short for them")
    sonar = []
    for _ in range(n_sonar):
        (rng,) = struct.unpack_from("<H", payload, off + 1)
        sonar.append((payload[off], rng * params.range_conv_factor / 1000.0))
        off += 3
    rest = payload[off:]
    tail5 = tuple(rest[:5]) if len(rest) >= 5 else (None,) * 5
    rest = rest[5:] if len(rest) >= 5 else b""
    batt10 = struct.unpack_from("<H", rest, 0)[0] / 10.0 if len(rest) >= 2 else None
    rest = rest[2:] if len(rest) >= 2 else b""
    charge = rest[0] if len(rest) >= 1 else None
    rest = rest[1:]
    rotvel = math.radians(struct.unpack_from("<h", rest, 0)[0] / 10.0) if len(rest) >= 2 else None
    rest = rest[2:] if len(rest) >= 2 else b""
    faults = struct.unpack_from("<H", rest, 0)[0] if len(rest) >= 2 else None
    rest = rest[2:] if len(rest) >= 2 else b""
    mm = params.dist_conv_factor / 1000.0
    return Sip(
        t_monotonic=t_monotonic,
        moving=payload[0] == SIP_MOVING,
        x_raw=x_raw,
        y_raw=y_raw,
        x_m=x_raw * mm,
        y_m=y_raw * mm,
        theta_rad=th * params.angle_conv_factor,
        v_left_mps=vl * params.vel_conv_factor / 1000.0,
        v_right_mps=vr * params.vel_conv_factor / 1000.0,
        battery_v=battery / 10.0,
        stall_left=bool(stall_lo & 1),
        stall_right=bool(stall_hi & 1),
        bumpers_rear=stall_lo >> 1,
        bumpers_front=stall_hi >> 1,
        control_rad=control * params.angle_conv_factor,
        flags=flags,
        compass_deg=2.0 * compass,
        sonar=tuple(sonar),
        grip_state=tail5[0],
        anport=tail5[1],
        analog=tail5[2],
        digin=tail5[3],
        digout=tail5[4],
        battery_x10_v=batt10,
        charge_state=charge,
        rot_vel_radps=rotvel,
        fault_flags=faults,
        extra=bytes(rest),
    )


def build_encoder_packet(left: int, right: int) -> bytes:
    """Payload of an ENCODERpac (0x90): left and right counts, int32 LE each."""
    return bytes((ENCODER_PACKET,)) + struct.pack("<ii", _wrap32(left), _wrap32(right))


def parse_encoder_packet(payload: bytes) -> Tuple[int, int]:
    """(left, right) counts of an ENCODERpac payload."""
    if len(payload) < 9 or payload[0] != ENCODER_PACKET:
        raise ProtocolError("not an encoder packet (type 0x90 + 8 bytes)")
    return struct.unpack_from("<ii", payload, 1)


def _wrap32(v: int) -> int:
    return ((int(v) + 2**31) % 2**32) - 2**31


def encoder_increment(previous: int, current: int) -> int:
    """Ticks from ``previous`` to ``current`` of a 32-bit encoder counter (wraps)."""
    return _wrap32(int(current) - int(previous))


def sync2_strings(payload: bytes) -> Tuple[str, str, str]:
    """(name, type, subtype) of a SYNC2 reply: NUL-terminated strings after the 0x02."""
    parts = payload[1:].split(b"\x00")
    parts = [p.decode("ascii", "replace") for p in parts] + ["", "", ""]
    return parts[0], parts[1], parts[2]


def build_sync2_reply(name: str, robot_type: str, subtype: str) -> bytes:
    """Payload of the SYNC2 reply."""
    return bytes((SYNC2,)) + b"".join(s.encode("ascii") + b"\x00" for s in (name, robot_type, subtype))


class EncoderPlausibility:
    """Reject checksum-valid encoder packets whose increment no wheel can turn (codec, no
    I/O; docs/devices.md, "Corruption that passes the checksum").

    The ARCOS 16-bit sum misses equal-position flips in opposite directions, and two
    flips of bit 15 of its words; in an ENCODERpac such a pair moves a count by 2^15
    ticks (0.256 m at 128 000 ticks/m), 2^23 or 2^31. A wheel turns at most
    ``max_wheel_speed_mps`` · ``sip_period_s`` per server cycle (0.22 m); the cycles
    between two packets are their arrival gap in whole cycles (at least one, so that
    packets bunched by the line do not shrink the bound). An implausible packet is
    dropped and the count it was measured against kept; if the next packet is
    plausible against the dropped one but not against the kept one, the counter really
    jumped (a reset) and counting goes on from the dropped packet.
    """

    def __init__(self, params: "P3DXParams") -> None:
        self.max_ticks_per_cycle = params.max_wheel_speed_mps * params.sip_period_s * params.ticks_per_m
        self.cycle_s = params.sip_period_s
        self.rejected = 0
        self.reset()

    def reset(self) -> None:
        self._accepted: Optional[Tuple[int, int, float]] = None
        self._dropped: Optional[Tuple[int, int, float]] = None

    def _fits(self, ref: Tuple[int, int, float], left: int, right: int, t: float) -> bool:
        gap = t - ref[2]
        cycles = max(1, round(gap / self.cycle_s)) if math.isfinite(gap) else 1
        bound = cycles * self.max_ticks_per_cycle
        return (
            abs(encoder_increment(ref[0], left)) <= bound and abs(encoder_increment(ref[1], right)) <= bound
        )

    def check(self, left: int, right: int, t: float) -> Optional[Tuple[int, int]]:
        """The (left, right) counts to take increments from, or None to drop the packet
        (counted in ``rejected``). The first packet is its own reference."""
        acc = self._accepted
        ref = None
        if acc is None or self._fits(acc, left, right, t):
            ref = acc
        elif self._dropped is not None and self._fits(self._dropped, left, right, t):
            ref = self._dropped
        else:
            self._dropped = (left, right, t)
            self.rejected += 1
            return None
        self._accepted, self._dropped = (left, right, t), None
        return (left, right) if ref is None else (ref[0], ref[1])


# --------------------------------------------------------------------------------------
# CONFIGpac: the reply to CONFIG (command 18)
# --------------------------------------------------------------------------------------
CONFIG_PACKET = 0x20  #: CONFIGpac packet type (P3OM ch. 6, "CONFIGpac and CONFIG command")
#: HOSTBAUD / AUX baud codes of CONFIGpac (P3OM ch. 6)
BAUD_CODES = {9600: 0, 19200: 1, 38400: 2, 57600: 3, 115200: 4}

#: CONFIGpac fields in wire order (P3OM ch. 6, CONFIGpac table; the order ARIA's
#: ``ArRobotConfigPacketReader`` reads, including the fields later ARCOS versions
#: appended): name and type, ``s`` a NUL-terminated string, ``B`` / ``b`` a byte,
#: ``H`` / ``h`` a 16-bit and ``I`` a 32-bit little-endian integer. Units are ARCOS's:
#: deg/s, deg/s², mm/s, mm/s², ms, 0.1 V.
CONFIG_LAYOUT = (
    ("robot_type", "s"),
    ("subtype", "s"),
    ("serial_number", "s"),
    ("four_mots", "B"),
    ("rot_vel_top", "H"),
    ("trans_vel_top", "H"),
    ("rot_accel_top", "H"),
    ("trans_accel_top", "H"),
    ("pwm_max", "H"),
    ("name", "s"),
    ("sip_cycle_ms", "B"),
    ("host_baud", "B"),
    ("aux1_baud", "B"),
    ("has_gripper", "H"),
    ("front_sonar", "H"),
    ("rear_sonar", "B"),
    ("low_battery_dv", "H"),
    ("rev_count", "H"),
    ("watchdog_ms", "H"),
    ("p2mpacs", "B"),
    ("stall_val", "H"),
    ("stall_count", "H"),
    ("joy_vel", "H"),
    ("joy_rvel", "H"),
    ("rot_vel_max", "H"),
    ("trans_vel_max", "H"),
    ("rot_accel", "H"),
    ("rot_decel", "H"),
    ("rot_kp", "H"),
    ("rot_kv", "H"),
    ("rot_ki", "H"),
    ("trans_accel", "H"),
    ("trans_decel", "H"),
    ("trans_kp", "H"),
    ("trans_kv", "H"),
    ("trans_ki", "H"),
    ("front_bumps", "B"),
    ("rear_bumps", "B"),
    ("charger", "B"),
    ("sonar_cycle_ms", "B"),
    ("autobaud", "B"),
    ("has_gyro", "B"),
    ("drift_factor", "h"),
    ("aux2_baud", "B"),
    ("aux3_baud", "B"),
    ("ticks_mm", "H"),
    ("shutdown_dv", "H"),
    ("firmware_version", "s"),
    ("gyro_cw", "H"),
    ("gyro_ccw", "H"),
    ("kinematics_delay_ms", "B"),
    ("lat_vel_top", "H"),
    ("lat_accel_top", "H"),
    ("lat_vel_max", "H"),
    ("lat_accel", "H"),
    ("lat_decel", "H"),
    ("charge_threshold_dv", "H"),
    ("pdb_port", "B"),
    ("gyro_rate_limit", "H"),
    ("high_temperature_shutdown", "b"),
    ("power_bits", "H"),
    ("battery_type", "B"),
    ("soc_low", "H"),
    ("soc_shutdown", "H"),
    ("bootloader_version", "s"),
    ("config_flags", "I"),
    ("gyro_fw_version", "h"),
)


@dataclass(frozen=True)
class ArcosConfig:
    """The contents of a CONFIGpac (:data:`CONFIG_LAYOUT`), in ARCOS units.

    What a client reads first: ``robot_type``, ``subtype``, ``serial_number``; the
    absolute limits ``rot_vel_top`` [deg/s], ``trans_vel_top`` [mm/s],
    ``rot_accel_top`` [deg/s²], ``trans_accel_top`` [mm/s²]; and the working limits
    ``rot_vel_max``, ``trans_vel_max``, ``rot_accel`` / ``rot_decel``,
    ``trans_accel`` / ``trans_decel`` (ARIA takes its speed and acceleration limits
    from these when the packet arrives). ``autobaud`` 2 would invite a client to switch
    the line rate with HOSTBAUD; 0 keeps it at the connect rate. Fields a packet does
    not reach (an older ARCOS sends fewer) parse as their defaults.
    """

    robot_type: str = "Pioneer"
    subtype: str = "p3dx-sh"
    serial_number: str = ""
    four_mots: int = 0
    rot_vel_top: int = 0
    trans_vel_top: int = 0
    rot_accel_top: int = 0
    trans_accel_top: int = 0
    pwm_max: int = 0
    name: str = ""
    sip_cycle_ms: int = 100
    host_baud: int = 0
    aux1_baud: int = 0
    has_gripper: int = 0
    front_sonar: int = 0
    rear_sonar: int = 0
    low_battery_dv: int = 0
    rev_count: int = 0
    watchdog_ms: int = 2000
    p2mpacs: int = 0
    stall_val: int = 0
    stall_count: int = 0
    joy_vel: int = 0
    joy_rvel: int = 0
    rot_vel_max: int = 0
    trans_vel_max: int = 0
    rot_accel: int = 0
    rot_decel: int = 0
    rot_kp: int = 0
    rot_kv: int = 0
    rot_ki: int = 0
    trans_accel: int = 0
    trans_decel: int = 0
    trans_kp: int = 0
    trans_kv: int = 0
    trans_ki: int = 0
    front_bumps: int = 0
    rear_bumps: int = 0
    charger: int = 0
    sonar_cycle_ms: int = 0
    autobaud: int = 0
    has_gyro: int = 0
    drift_factor: int = 0
    aux2_baud: int = 0
    aux3_baud: int = 0
    ticks_mm: int = 0
    shutdown_dv: int = 0
    firmware_version: str = ""
    gyro_cw: int = 0
    gyro_ccw: int = 0
    kinematics_delay_ms: int = 0
    lat_vel_top: int = 0
    lat_accel_top: int = 0
    lat_vel_max: int = 0
    lat_accel: int = 0
    lat_decel: int = 0
    charge_threshold_dv: int = 0
    pdb_port: int = 0
    gyro_rate_limit: int = 0
    high_temperature_shutdown: int = 0
    power_bits: int = 0
    battery_type: int = 0
    soc_low: int = 0
    soc_shutdown: int = 0
    bootloader_version: str = ""
    config_flags: int = 0
    gyro_fw_version: int = 0


_INT_BOUNDS = {"B": (0, 0xFF), "b": (-128, 127), "H": (0, 0xFFFF), "h": (-32768, 32767), "I": (0, 0xFFFFFFFF)}


def build_config_packet(cfg: ArcosConfig) -> bytes:
    """Payload of a CONFIGpac (type 0x20 first) carrying ``cfg``.

    Raises
    ------
    ValueError
        A string with a NUL byte or not ASCII, an integer outside its field, or a packet
        longer than an ARCOS packet may be.
    """
    out = bytearray((CONFIG_PACKET,))
    for name, kind in CONFIG_LAYOUT:
        v = getattr(cfg, name)
        if kind == "s":
            raw = str(v).encode("ascii")
            if b"\x00" in raw:
                raise ValueError(f"ArcosConfig.{name}: must not contain a NUL byte")
            out += raw + b"\x00"
        else:
            lo, hi = _INT_BOUNDS[kind]
            if not lo <= int(v) <= hi:
                raise ValueError(f"ArcosConfig.{name}: {v} does not fit a '{kind}' field ({lo} … {hi})")
            out += struct.pack("<" + kind, int(v))
    if len(out) > MAX_COUNT - 2:
        raise ValueError(f"CONFIGpac of {len(out)} bytes exceeds {MAX_COUNT - 2}")
    return bytes(out)


def parse_config_packet(payload: bytes) -> ArcosConfig:
    """Decode a CONFIGpac payload (type 0x20 first); fields past its end keep their defaults.

    Raises
    ------
    ProtocolError
        Not a CONFIGpac, or a field cut in the middle.
    """
    if not payload or payload[0] != CONFIG_PACKET:
        raise ProtocolError("not a CONFIGpac (type 0x20)")
    values = {}
    off = 1
    for name, kind in CONFIG_LAYOUT:
        if off >= len(payload):
            break
        if kind == "s":
            end = payload.find(b"\x00", off)
            if end < 0:
                raise ProtocolError(f"CONFIGpac: string {name} has no terminating NUL")
            values[name] = payload[off:end].decode("ascii", "replace")
            off = end + 1
        else:
            size = struct.calcsize("<" + kind)
            if off + size > len(payload):
                raise ProtocolError(f"CONFIGpac ends inside {name}")
            (values[name],) = struct.unpack_from("<" + kind, payload, off)
            off += size
    return ArcosConfig(**values)


@dataclass
class Odometry:
    """Continuous pose from successive SIPs: 15-bit position deltas unwrapped (as ARIA)."""

    x_m: float = 0.0
    y_m: float = 0.0
    theta_rad: float = 0.0
    _last: Optional[Tuple[int, int]] = None

    def update(self, sip: Sip, params: P3DXParams) -> None:
        if self._last is None:
            self.x_m, self.y_m = sip.x_m, sip.y_m
        else:
            dx = ((sip.x_raw - self._last[0] + 0x4000) % 0x8000) - 0x4000
            dy = ((sip.y_raw - self._last[1] + 0x4000) % 0x8000) - 0x4000
            self.x_m += dx * params.dist_conv_factor / 1000.0
            self.y_m += dy * params.dist_conv_factor / 1000.0
        self._last = (sip.x_raw, sip.y_raw)
        self.theta_rad = sip.theta_rad
