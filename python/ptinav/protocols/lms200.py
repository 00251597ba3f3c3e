"""SICK LMS 2xx codec: telegrams, CRC, streaming parser, requests, replies, measured
values and their SI decoding (docs/devices.md, "SICK LMS 2xx"). No I/O: the driver
(:mod:`ptinav.devices.lms200`) and the emulator (:mod:`ptinav.emulators.lms200`) both
build and read their bytes here.

Sources (cited by section below):

- **TL**: SICK, *Telegram listing LMS2xx laser measurement systems* (8007954, 2006-08):
  §4.2 frame (Table 4-4), §4.3 timing, §7.4 mode switch 0x20 (Tables 7-11 … 7-20),
  §7.5 measured values 0xB0 (Table 7-25), §7.6 status 0xB1 (Tables 7-30 … 7-34),
  §7.15 type 0x3A, §7.16 variant 0x3B, §7.43 / §7.46 configuration 0x74 / 0x77
  (Tables 7-108 … 7-124), §8 status byte, §9 CRC, §10.8 special range values.
- **QM**: SICK, *Quick manual for LMS communication setup* (2001), example telegrams C.2–C.9.
- The open-source SICK LMS toolbox (``sicktoolbox``, ``SickLMS2xx.cc``) for the layout of
  the status reply and of the 0x50 / 0xC4 range + reflectivity output, which its LMS
  2xx-S14 support uses.

A telegram is ``STX · address · length u16 LE · payload · CRC u16 LE`` where the payload
is the command byte, its data and (in LMS replies) one status byte, and ``length`` counts
the payload. Framing, CRC, request builders and reply encoders/decoders live here once.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, replace
from typing import Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np

from ptinav.protocols.errors import ProtocolError

# --------------------------------------------------------------------------------------
# Frame constants (TL §4.2, Table 4-4)
# --------------------------------------------------------------------------------------
STX = 0x02
ACK = 0x06  #: single byte the LMS sends before it answers a request (TL §4.3)
NAK = 0x15  #: single byte the LMS sends for a request it could not take (TL §4.3)
LMS_ADDRESS = 0x00  #: address byte of host→LMS telegrams (broadcast / default address)
HOST_ADDRESS = 0x80  #: address byte of LMS→host telegrams (device address | 0x80)
MAX_PAYLOAD = 812  #: largest length field (TL §4.2)
HEADER_LEN = 4
CRC_LEN = 2
REPLY_BIT = 0x80  #: a reply's command is the request's command + 0x80

# Commands (TL §7)
CMD_MODE = 0x20
CMD_VALUES = 0x30  #: request measured values once (``30 01``: all values, QM C.8)
CMD_STATUS = 0x31
CMD_ERRORS = 0x32  #: request errors and test messages (reply 0xB2)
CMD_TYPE = 0x3A
CMD_VARIANT = 0x3B
CMD_CONFIG_READ = 0x74
CMD_CONFIG_WRITE = 0x77
REPLY_MODE = 0xA0
REPLY_VALUES = 0xB0  #: measured values (TL §7.5)
REPLY_STATUS = 0xB1
REPLY_ERRORS = 0xB2
REPLY_TYPE = 0xBA
REPLY_VARIANT = 0xBB
REPLY_RANGE_REFLECTIVITY = 0xC4
REPLY_CONFIG_READ = 0xF4
REPLY_CONFIG_WRITE = 0xF7
REPLY_INCORRECT = 0x92  #: "incorrect command" response (TL §7.3.4)

# Operating modes of 0x20 (TL §7.4.1, Tables 7-11 … 7-18)
MODE_INSTALLATION = 0x00
MODE_CONTINUOUS_ALL = 0x24  #: continuous output of all values (0xB0)
MODE_ON_REQUEST = 0x25  #: values on request only: stops continuous output
MODE_RANGE_REFLECTIVITY = 0x50  #: continuous range + reflectivity (0xC4)
INSTALLATION_PASSWORD = b"SICK_LMS"  #: factory password (TL Table 7-12)
#: 0x20 mode byte of each line rate (TL Table 7-17/7-18)
BAUD_CODES = {9600: 0x42, 19200: 0x41, 38400: 0x40, 500000: 0x48}
#: baud word of the status reply, block B2 (TL Table 7-33, p. 56)
BAUD_WORDS = {9600: 0x8067, 19200: 0x8033, 38400: 0x8019, 500000: 0x8001}
#: (angle [deg], resolution [1/100 deg]) pairs the 0x3B variant command accepts (TL §7.16)
VARIANTS = {(100, 100), (100, 50), (100, 25), (180, 100), (180, 50)}
#: complete scans per mirror rotation pair: 1°, 0.5°, 0.25° need 1, 2, 4 rotations at
#: 75 Hz (TL p. 19)
ROTATIONS_PER_SCAN = {100: 1, 50: 2, 25: 4}
MIRROR_HZ = 75.0

# Range values (TL §10.8): the low 13 bits carry the distance, values from 0x1FF7 up are
# codes (0x1FFF no echo, 0x1FFE dazzle, 0x1FFD overflow, 0x1FFB low S/N, 0x1FFA channel
# read error, 0x1FF7 above maximum), never distances.
RANGE_MASK = 0x1FFF
FIRST_CODE_VALUE = 8183
CODE_NO_ECHO = 0x1FFF
CODE_DAZZLE = 0x1FFE
CODE_ABOVE_MAX = 0x1FF7
#: dazzle flag (bit 15 of a value, bit 2 of ``flags``) in measuring mode 0 (TL §7.46 p. 98)
FLAG_DAZZLE = 0x04

STATUS_DATA_LEN = 152  #: data bytes of the 0xB1 reply (TL Table 7-34)
CONFIG_LENS = (32, 34)  #: configuration block, old (QM) and current (TL p. 102) form


# --------------------------------------------------------------------------------------
# CRC (TL §9)
# --------------------------------------------------------------------------------------
def crc16(data: Union[bytes, bytearray, memoryview, Iterable[int]]) -> int:
    """The LMS 2xx CRC-16 of ``data`` (TL §9).

    Start value 0; per byte the 16-bit register is shifted left once (XOR-ing generator
    0x8005 in when its top bit falls out), then XOR-ed with ``previous_byte << 8 |
    byte``. The telegram carries the result low byte first.
    """
    crc = 0
    prev = 0
    for cur in data:
        if crc & 0x8000:
            crc = ((crc & 0x7FFF) << 1) ^ 0x8005
        else:
            crc = (crc << 1) & 0xFFFF
        crc ^= cur | (prev << 8)
        prev = cur
    return crc & 0xFFFF


# The CRC is linear: each step multiplies the register by x modulo P(x) = x^16 + 0x8005
# and adds the word (previous byte << 8 | byte), so crc16(b_0 … b_(m-1)) = Σ w_i · x^(m-1-i)
# mod P. With the running value R(e) of that sum over a whole stream (R(e+1) = x·R(e) + w_e),
# the CRC of the m bytes from s is R(s+m) + x^m·R(s) + x^(m-1)·(b_(s-1) << 8): the frame's
# first word has no previous byte. A candidate telegram then costs two multiplications by
# powers of x, not a pass over its bytes, and resynchronisation stays linear in the stream
# however many false starts it holds.
_X_POWERS = [1]
for _ in range(16 + HEADER_LEN + MAX_PAYLOAD + CRC_LEN):
    _c = _X_POWERS[-1]
    _X_POWERS.append((((_c & 0x7FFF) << 1) ^ 0x8005) if _c & 0x8000 else (_c << 1) & 0xFFFF)


def _times_x_power(a: int, k: int) -> int:
    """a · x^k mod P(x) for a 16-bit a (the CRC register's arithmetic)."""
    r = 0
    j = k
    while a:
        if a & 1:
            r ^= _X_POWERS[j]
        a >>= 1
        j += 1
    return r


def build_telegram(payload: bytes, address: int = LMS_ADDRESS) -> bytes:
    """Frame ``payload`` (command, data and, for replies, the status byte) as a telegram.

    Parameters
    ----------
    payload : bytes
        Command byte followed by its data (and status byte, for LMS replies).
    address : int
        0x00 for host→LMS, 0x80 (device address | 0x80) for LMS→host.
    """
    payload = bytes(payload)
    if not 1 <= len(payload) <= MAX_PAYLOAD:
        raise ValueError(f"payload: length must be 1 … {MAX_PAYLOAD}, got {len(payload)}")
    if not 0 <= address <= 0xFF:
        raise ValueError(f"address: must be a byte, got {address}")
    head = bytes((STX, address)) + struct.pack("<H", len(payload)) + payload
    return head + struct.pack("<H", crc16(head))


# --------------------------------------------------------------------------------------
# Streaming parser
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Telegram:
    """One CRC-checked telegram.

    Attributes
    ----------
    address : int
        Address byte (0x80 for LMS replies).
    payload : bytes
        Command byte, data, and (for replies) the final status byte.
    t_monotonic : float
        ``time.monotonic()`` when its last byte arrived [s].
    """

    address: int
    payload: bytes
    t_monotonic: float = float("nan")

    @property
    def command(self) -> int:
        return self.payload[0]

    @property
    def body(self) -> bytes:
        """Everything after the command byte."""
        return self.payload[1:]

    @property
    def data(self) -> bytes:
        """A reply's data: between the command byte and the status byte."""
        return self.payload[1:-1]

    @property
    def status(self) -> int:
        """A reply's status byte (TL §8)."""
        return self.payload[-1] if len(self.payload) > 1 else 0

    def to_bytes(self) -> bytes:
        return build_telegram(self.payload, self.address)


@dataclass(frozen=True)
class Control:
    """A stand-alone ACK (0x06) or NAK (0x15) byte outside any telegram."""

    byte: int
    t_monotonic: float = float("nan")

    @property
    def is_ack(self) -> bool:
        return self.byte == ACK


@dataclass
class LinkCounters:
    """What a :class:`TelegramParser` has seen.

    Attributes
    ----------
    telegrams : int
        CRC-valid telegrams delivered.
    crc_errors : int
        Candidate telegrams whose CRC did not match (rejected).
    framing_errors : int
        Candidates with an impossible length field (0 or > 812).
    dropped_partial : int
        Incomplete candidates given up on (stream stalled or ended inside them).
    discarded_bytes : int
        Bytes skipped while searching for a telegram start (not ACK/NAK).
    acks, naks : int
        Stand-alone ACK and NAK bytes taken while ``controls`` was on (for the driver:
        the answers to its requests).
    """

    telegrams: int = 0
    crc_errors: int = 0
    framing_errors: int = 0
    dropped_partial: int = 0
    discarded_bytes: int = 0
    acks: int = 0
    naks: int = 0

    def snapshot(self) -> "LinkCounters":
        return replace(self)


class TelegramParser:
    """Incremental LMS telegram parser: syncs on ``STX · address``, checks length and CRC.

    Feed it bytes in any chunking; it returns the telegrams (and, with ``controls``,
    the stand-alone ACK/NAK bytes) in stream order. After a CRC or length error it
    resumes the search one byte after the rejected start, so a valid telegram that begins
    inside the rejected bytes is still found. An incomplete candidate waits for more bytes
    until :meth:`expire` gives up on it (the driver does so when the line has been quiet
    for longer than the rest of the telegram would take).

    Parameters
    ----------
    addresses : sequence of int
        Address bytes that may follow STX (``(0x80,)`` on the host side, ``(0x00,)`` on
        the device side).
    controls : bool
        Report stand-alone ACK/NAK bytes as :class:`Control` events (the attribute
        ``controls`` may be changed between feeds). Off, such bytes are discarded like any
        other stray byte: the LMS sends ACK/NAK only in answer to a request (TL §4.3), so
        the driver turns controls on only while it waits for one, and a corrupted scan's
        0x06 or 0x15 bytes are not mistaken for answers.
    byte_time_s : float
        Line time of one byte [s] (10 bits / baud). A telegram that completes inside a
        chunk is stamped earlier than the chunk by the line time of the bytes after it,
        since those arrived after its last byte; stamps never decrease. 0: no correction.
    """

    def __init__(
        self, addresses: Sequence[int] = (HOST_ADDRESS,), controls: bool = True, byte_time_s: float = 0.0
    ) -> None:
        self._addresses = frozenset(int(a) for a in addresses)
        self.controls = bool(controls)
        self.byte_time_s = float(byte_time_s)
        self._last_t = -math.inf
        self._buf = bytearray()
        self._run: List[int] = [0]  # R at each offset of the buffer (see _times_x_power)
        self._before = 0  # the byte before the buffer's first
        self._pending_since: Optional[float] = None
        self.counters = LinkCounters()

    @property
    def pending_since(self) -> Optional[float]:
        """Arrival time of the oldest byte of an incomplete candidate, or ``None``."""
        return self._pending_since if self._buf else None

    @property
    def pending_total(self) -> int:
        """Bytes the incomplete candidate needs in all (0 when unknown or none)."""
        if len(self._buf) >= HEADER_LEN and self._buf[0] == STX:
            return HEADER_LEN + (self._buf[2] | (self._buf[3] << 8)) + CRC_LEN
        return 0

    def feed(self, data: bytes, t_monotonic: float = float("nan")) -> List[Union[Telegram, Control]]:
        """Add ``data`` (arrived at ``t_monotonic``) and return the completed events."""
        if not data:
            return []
        if not self._buf:
            self._pending_since = t_monotonic
        run = self._run
        r = run[-1]
        prev = self._buf[-1] if self._buf else self._before
        for b in data:
            r = ((((r & 0x7FFF) << 1) ^ 0x8005) if r & 0x8000 else (r << 1) & 0xFFFF) ^ (b | (prev << 8))
            prev = b
            run.append(r)
        self._buf += data
        events: List[Union[Telegram, Control]] = []
        self._scan(events, t_monotonic)
        return events

    def expire(self) -> List[Union[Telegram, Control]]:
        """Give up on the incomplete candidate at the front; rescan the rest."""
        events: List[Union[Telegram, Control]] = []
        if not self._buf:
            return events
        if self._buf[0] == STX:
            self.counters.dropped_partial += 1
            self._skip(events, 1, self._pending_since)
        t = self._pending_since if self._pending_since is not None else float("nan")
        self._scan(events, t)
        return events

    def reset(self) -> None:
        """Forget buffered bytes without counting them (the port was reopened)."""
        self._drop(len(self._buf))
        self._pending_since = None

    def flush(self) -> List[Union[Telegram, Control]]:
        """Expire until nothing is pending (end of stream)."""
        events: List[Union[Telegram, Control]] = []
        while self._buf:
            events += self.expire()
        return events

    # -- internals -----------------------------------------------------------------
    def _skip(self, events: list, n: int, t: Optional[float]) -> None:
        """Discard ``n`` bytes from the front, reporting ACK/NAK among them."""
        for b in self._buf[:n]:
            if self.controls and b == ACK:
                self.counters.acks += 1
                events.append(Control(b, t if t is not None else float("nan")))
            elif self.controls and b == NAK:
                self.counters.naks += 1
                events.append(Control(b, t if t is not None else float("nan")))
            else:
                self.counters.discarded_bytes += 1
        self._drop(n)

    def _drop(self, n: int) -> None:
        """Remove ``n`` bytes from the front of the buffer and of the running CRC."""
        if n <= 0:
            return
        n = min(n, len(self._buf))
        self._before = self._buf[n - 1]
        del self._buf[:n]
        del self._run[:n]

    def _stamp(self, t: float, after: int) -> float:
        """Arrival time of a telegram's last byte: ``t`` less the bytes that followed it."""
        ts = t - after * self.byte_time_s
        if ts < self._last_t:
            ts = self._last_t
        if ts == ts:  # not NaN
            self._last_t = ts
        return ts

    def _scan(self, events: list, t: float) -> None:
        buf = self._buf
        c = self.counters
        while buf:
            j = buf.find(STX)
            if j < 0:
                self._skip(events, len(buf), t)
                break
            if j > 0:
                self._skip(events, j, t)
                continue
            if len(buf) < 2:
                break
            if buf[1] not in self._addresses:
                self._skip(events, 1, t)
                continue
            if len(buf) < HEADER_LEN:
                break
            length = buf[2] | (buf[3] << 8)
            if length == 0 or length > MAX_PAYLOAD:
                c.framing_errors += 1
                self._skip(events, 1, t)
                continue
            total = HEADER_LEN + length + CRC_LEN
            if len(buf) < total:
                break
            m = total - CRC_LEN  # the CRC covers STX … the last payload byte
            run = self._run
            crc = run[m] ^ _times_x_power(run[0], m) ^ _times_x_power(self._before << 8, m - 1)
            if crc != (buf[m] | (buf[m + 1] << 8)):
                c.crc_errors += 1
                self._skip(events, 1, t)
                continue
            frame = bytes(buf[:total])
            c.telegrams += 1
            self._drop(total)
            events.append(Telegram(frame[1], frame[HEADER_LEN:-CRC_LEN], self._stamp(t, len(buf))))
        # the oldest remaining byte arrived no earlier than this chunk (conservative)
        self._pending_since = t if buf else None


# --------------------------------------------------------------------------------------
# Requests (host → LMS)
# --------------------------------------------------------------------------------------
def request(command: int, data: bytes = b"") -> bytes:
    """A host→LMS telegram: ``command`` followed by ``data``."""
    return build_telegram(bytes((command,)) + bytes(data), LMS_ADDRESS)


def status_request() -> bytes:
    """0x31: request status (TL §7.6; QM C.2: ``02 00 01 00 31 15 12``)."""
    return request(CMD_STATUS)


def type_request() -> bytes:
    """0x3A: request the type string (TL §7.15)."""
    return request(CMD_TYPE)


def config_read_request() -> bytes:
    """0x74: read the configuration (TL §7.43)."""
    return request(CMD_CONFIG_READ)


def config_write_request(config: "LmsConfig") -> bytes:
    """0x77: write the configuration; needs installation mode (TL §7.46)."""
    return request(CMD_CONFIG_WRITE, config.to_bytes())


def mode_request(mode: int, data: bytes = b"") -> bytes:
    """0x20: switch operating mode or line rate (TL §7.4.1)."""
    return request(CMD_MODE, bytes((mode,)) + bytes(data))


def installation_mode_request(password: bytes = INSTALLATION_PASSWORD) -> bytes:
    """0x20 0x00 + 8-byte password: installation mode (TL Table 7-12)."""
    password = bytes(password)
    if len(password) != 8:
        raise ValueError(f"password: must be 8 bytes, got {len(password)}")
    return mode_request(MODE_INSTALLATION, password)


def baud_request(baudrate: int) -> bytes:
    """0x20 0x42/0x41/0x40/0x48: switch to 9600/19200/38400/500000 baud (TL Table 7-17)."""
    if baudrate not in BAUD_CODES:
        raise ValueError(f"baudrate: the LMS 2xx supports {sorted(BAUD_CODES)}, got {baudrate}")
    return mode_request(BAUD_CODES[baudrate])


def continuous_all_request() -> bytes:
    """0x20 0x24: continuous output of all values as 0xB0 (QM C.7)."""
    return mode_request(MODE_CONTINUOUS_ALL)


def stop_continuous_request() -> bytes:
    """0x20 0x25: values on request only, i.e. stop continuous output (QM C.9)."""
    return mode_request(MODE_ON_REQUEST)


def range_reflectivity_request(start: int = 1, stop: int = 181) -> bytes:
    """0x20 0x50 start stop: continuous range + reflectivity of values start … stop as
    0xC4 (1-based indices, u16 LE each)."""
    if not 1 <= start <= stop <= 0xFFFF:
        raise ValueError(f"start, stop: need 1 <= start <= stop, got {start}, {stop}")
    return mode_request(MODE_RANGE_REFLECTIVITY, struct.pack("<HH", start, stop))


def variant_request(angle_deg: int, resolution_cdeg: int) -> bytes:
    """0x3B: scan angle [deg] and resolution [1/100 deg] (TL §7.16)."""
    if (angle_deg, resolution_cdeg) not in VARIANTS:
        raise ValueError(
            f"angle_deg, resolution_cdeg: ({angle_deg}, {resolution_cdeg}) is not one of {sorted(VARIANTS)}"
        )
    return request(CMD_VARIANT, struct.pack("<HH", angle_deg, resolution_cdeg))


# --------------------------------------------------------------------------------------
# Replies (LMS → host)
# --------------------------------------------------------------------------------------
#: status byte of a healthy LMS reply as in the TL example ``02 80 03 00 A0 00 10 16 0A``
#: (TL Table 7-20)
STATUS_OK = 0x10


def reply(command: int, data: bytes = b"", status: int = STATUS_OK, address: int = HOST_ADDRESS) -> bytes:
    """An LMS→host reply telegram to ``command`` (command | 0x80, data, status)."""
    return build_telegram(bytes((command | REPLY_BIT,)) + bytes(data) + bytes((status,)), address)


def status_severity(status: int) -> int:
    """Bits 0–2 of a status byte: 0 ok, 1 info, 2 warning, 3 error, 4 fatal (TL §8)."""
    return status & 0x07


def _ascii(raw: bytes, n: int) -> bytes:
    return raw[:n].ljust(n, b" ")


@dataclass(frozen=True)
class LmsStatus:
    """The 152 data bytes of the 0xB1 status reply (TL Tables 7-33/7-34).

    Offsets are into the data (after 0xB1); they follow the wire layout the SICK LMS
    toolbox reads (its payload offsets minus one). Bytes not named here are kept in
    ``raw`` and written back unchanged.
    """

    software_version: str = "GRO1.14"
    operating_mode: int = MODE_ON_REQUEST
    device_status: int = 0
    variant_type: int = 0
    measuring_mode: int = 0
    scan_angle_deg: int = 180
    resolution_cdeg: int = 100
    baudrate: int = 9600
    permanent_baud: int = 0
    address: int = 0
    units: int = 0  #: 0 cm, 1 mm
    laser_mode: int = 0
    prom_version: str = "BOOT1.0"
    raw: bytes = b""

    OFF_VERSION = 0
    OFF_MODE = 7
    OFF_DEVICE_STATUS = 8
    OFF_VARIANT = 17
    OFF_MEASURING_MODE = 101
    OFF_ANGLE = 106
    OFF_RESOLUTION = 108
    OFF_BAUD = 115
    OFF_PERMANENT_BAUD = 118
    OFF_ADDRESS = 119
    OFF_UNITS = 121
    OFF_LASER = 122
    OFF_PROM = 123

    def to_bytes(self) -> bytes:
        b = bytearray(self.raw[:STATUS_DATA_LEN].ljust(STATUS_DATA_LEN, b"\x00"))
        b[0:7] = _ascii(self.software_version.encode("ascii", "replace"), 7)
        b[self.OFF_MODE] = self.operating_mode & 0xFF
        b[self.OFF_DEVICE_STATUS] = self.device_status & 0xFF
        b[self.OFF_VARIANT] = self.variant_type & 0xFF
        b[self.OFF_MEASURING_MODE] = self.measuring_mode & 0xFF
        struct.pack_into("<H", b, self.OFF_ANGLE, self.scan_angle_deg)
        struct.pack_into("<H", b, self.OFF_RESOLUTION, self.resolution_cdeg)
        struct.pack_into("<H", b, self.OFF_BAUD, BAUD_WORDS.get(self.baudrate, 0))
        b[self.OFF_PERMANENT_BAUD] = self.permanent_baud & 0xFF
        b[self.OFF_ADDRESS] = self.address & 0xFF
        b[self.OFF_UNITS] = self.units & 0xFF
        b[self.OFF_LASER] = self.laser_mode & 0xFF
        b[self.OFF_PROM : self.OFF_PROM + 7] = _ascii(self.prom_version.encode("ascii", "replace"), 7)
        return bytes(b)

    @classmethod
    def from_bytes(cls, data: bytes) -> "LmsStatus":
        if len(data) != STATUS_DATA_LEN:
            raise ProtocolError(f"status reply: expected {STATUS_DATA_LEN} data bytes, got {len(data)}")
        words = {v: k for k, v in BAUD_WORDS.items()}
        (angle,) = struct.unpack_from("<H", data, cls.OFF_ANGLE)
        (res,) = struct.unpack_from("<H", data, cls.OFF_RESOLUTION)
        (baud_word,) = struct.unpack_from("<H", data, cls.OFF_BAUD)
        return cls(
            software_version=data[0:7].decode("ascii", "replace"),
            operating_mode=data[cls.OFF_MODE],
            device_status=data[cls.OFF_DEVICE_STATUS],
            variant_type=data[cls.OFF_VARIANT],
            measuring_mode=data[cls.OFF_MEASURING_MODE],
            scan_angle_deg=angle,
            resolution_cdeg=res,
            baudrate=words.get(baud_word, 0),
            permanent_baud=data[cls.OFF_PERMANENT_BAUD],
            address=data[cls.OFF_ADDRESS],
            units=data[cls.OFF_UNITS],
            laser_mode=data[cls.OFF_LASER],
            prom_version=data[cls.OFF_PROM : cls.OFF_PROM + 7].decode("ascii", "replace"),
            raw=bytes(data),
        )


@dataclass(frozen=True)
class LmsConfig:
    """The configuration block of 0x74 / 0x77 (TL Table 7-122; blocks A … A4).

    Attributes
    ----------
    blanking : int
        Block A, u16.
    stop_threshold, peak_threshold : int
        Block B.
    availability : int
        Block C (bit 1: real-time indices in measured-value telegrams).
    measuring_mode : int
        Block D (0: 8 m / 80 m range, fields A/B and dazzle flags).
    units : int
        Block E: 0 cm, 1 mm.
    rest : bytes
        Blocks F … A4 (25 or 27 bytes), kept byte for byte.
    """

    blanking: int = 0
    stop_threshold: int = 0
    peak_threshold: int = 0
    availability: int = 0
    measuring_mode: int = 0
    units: int = 0
    rest: bytes = bytes(27)

    def to_bytes(self) -> bytes:
        return struct.pack(
            "<HBBBBB",
            self.blanking,
            self.stop_threshold,
            self.peak_threshold,
            self.availability,
            self.measuring_mode,
            self.units,
        ) + bytes(self.rest)

    @classmethod
    def from_bytes(cls, data: bytes) -> "LmsConfig":
        if len(data) not in CONFIG_LENS:
            raise ProtocolError(f"configuration: expected {CONFIG_LENS} bytes, got {len(data)}")
        blanking, stop, peak, avail, mode, units = struct.unpack_from("<HBBBBB", data, 0)
        return cls(blanking, stop, peak, avail, mode, units, bytes(data[7:]))


# --------------------------------------------------------------------------------------
# Measured values: 0xB0 (TL §7.5, Table 7-25) and 0xC4 (range + reflectivity)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RawScan:
    """The contents of one 0xB0 or 0xC4 telegram, undecoded units.

    Attributes
    ----------
    codes : numpy.ndarray of uint16
        The low 13 bits of each value: a distance, or a special code (>= 8183).
    flags : numpy.ndarray of uint8
        The top 3 bits of each value (bit 2 is the dazzle flag in measuring mode 0).
    units_mm : bool or None
        Units bits of the 0xB0 count word (None for 0xC4, which has none).
    partial : bool
        0xB0 partial-scan bit.
    partial_index : int
        0xB0 partial-scan index (bits 11–12 of the count word).
    reflectivity : numpy.ndarray of uint8 or None
        0xC4 reflectivity of values ``reflectivity_start`` … ``reflectivity_stop``.
    reflectivity_start, reflectivity_stop : int
        1-based value indices of the reflectivity subrange.
    scan_index, telegram_index : int or None
        Trailing index bytes, when the telegram carries them.
    status : int
        The status byte.
    """

    codes: np.ndarray
    flags: np.ndarray
    units_mm: Optional[bool] = None
    partial: bool = False
    partial_index: int = 0
    reflectivity: Optional[np.ndarray] = None
    reflectivity_start: int = 0
    reflectivity_stop: int = 0
    scan_index: Optional[int] = None
    telegram_index: Optional[int] = None
    status: int = STATUS_OK


def _values(data: bytes, offset: int, n: int) -> Tuple[np.ndarray, np.ndarray]:
    words = np.frombuffer(data, dtype="<u2", count=n, offset=offset).astype(np.uint16)
    return (words & RANGE_MASK).astype(np.uint16), (words >> 13).astype(np.uint8)


def _pack_values(codes, flags) -> bytes:
    codes = np.asarray(codes, dtype=np.int64)
    if codes.ndim != 1:
        raise ValueError("codes: expected a 1-D array")
    if np.any(codes < 0) or np.any(codes > RANGE_MASK):
        raise ValueError("codes: every value must be 0 … 8191")
    flags = np.zeros_like(codes) if flags is None else np.asarray(flags, dtype=np.int64)
    if flags.shape != codes.shape or np.any(flags < 0) or np.any(flags > 7):
        raise ValueError("flags: expected 0 … 7 per value, same length as codes")
    return ((flags << 13) | codes).astype("<u2").tobytes()


def _indices(extra: bytes) -> Tuple[Optional[int], Optional[int]]:
    if len(extra) == 2:
        return extra[0], extra[1]
    if len(extra) == 1:
        return None, extra[0]
    return None, None


def encode_b0(
    codes,
    flags=None,
    *,
    units_mm: bool = True,
    partial: bool = False,
    partial_index: int = 0,
    scan_index: Optional[int] = None,
    telegram_index: Optional[int] = None,
) -> bytes:
    """Data of a 0xB0 telegram (without command and status): count word, values, indices.

    The count word holds the number of values in bits 0–9, the partial-scan index in
    bits 11–12, the partial-scan flag in bit 13 and the units in bits 14–15 (01 = mm)
    (TL Table 7-25).
    """
    n = len(codes)
    if not 0 <= n <= 0x3FF:
        raise ValueError(f"codes: at most 1023 values, got {n}")
    word = n | ((partial_index & 0x3) << 11) | (int(partial) << 13) | ((1 if units_mm else 0) << 14)
    out = struct.pack("<H", word) + _pack_values(codes, flags)
    if scan_index is not None:
        out += bytes((scan_index & 0xFF,))
    if telegram_index is not None:
        out += bytes((telegram_index & 0xFF,))
    return out


def decode_b0(data: bytes, status: int = STATUS_OK) -> RawScan:
    """Decode 0xB0 data (between command and status byte)."""
    if len(data) < 2:
        raise ProtocolError("0xB0: shorter than its count word")
    (word,) = struct.unpack_from("<H", data, 0)
    n = word & 0x3FF
    extra = len(data) - 2 - 2 * n
    if not 0 <= extra <= 2:
        raise ProtocolError(
            f"0xB0: count word says {n} values, but the telegram carries {len(data) - 2} data bytes"
        )
    codes, flags = _values(data, 2, n)
    unit_bits = (word >> 14) & 0x3
    scan_index, telegram_index = _indices(data[2 + 2 * n :])
    return RawScan(
        codes=codes,
        flags=flags,
        units_mm=(unit_bits == 1) if unit_bits in (0, 1) else None,
        partial=bool(word & 0x2000),
        partial_index=(word >> 11) & 0x3,
        scan_index=scan_index,
        telegram_index=telegram_index,
        status=status,
    )


def encode_c4(
    codes,
    reflectivity,
    *,
    start: int = 1,
    stop: Optional[int] = None,
    flags=None,
    scan_index: Optional[int] = None,
    telegram_index: Optional[int] = 0,
) -> bytes:
    """Data of a 0xC4 telegram: n_range u16, ranges, n_refl u16, start u16, stop u16,
    reflectivity bytes of values start … stop, then the index byte(s) (docs/devices.md)."""
    n = len(codes)
    stop = n if stop is None else stop
    if not 1 <= start <= stop <= n:
        raise ValueError(f"start, stop: need 1 <= start <= stop <= {n}, got {start}, {stop}")
    refl = np.asarray(reflectivity)
    if refl.shape != (stop - start + 1,):
        raise ValueError(f"reflectivity: expected {stop - start + 1} values, got shape {refl.shape}")
    if np.any(refl < 0) or np.any(refl > 255):
        raise ValueError("reflectivity: every value must be 0 … 255")
    out = struct.pack("<H", n) + _pack_values(codes, flags)
    out += struct.pack("<HHH", stop - start + 1, start, stop) + refl.astype(np.uint8).tobytes()
    if scan_index is not None:
        out += bytes((scan_index & 0xFF,))
    if telegram_index is not None:
        out += bytes((telegram_index & 0xFF,))
    return out


def decode_c4(data: bytes, status: int = STATUS_OK) -> RawScan:
    """Decode 0xC4 data (between command and status byte)."""
    if len(data) < 2:
        raise ProtocolError("0xC4: shorter than its range count")
    (word,) = struct.unpack_from("<H", data, 0)
    n = word & 0x3FF
    off = 2 + 2 * n
    if len(data) < off + 6:
        raise ProtocolError(f"0xC4: {n} ranges announced, telegram too short for them")
    codes, flags = _values(data, 2, n)
    n_refl, start, stop = struct.unpack_from("<HHH", data, off)
    n_refl &= 0x3FF
    off += 6
    if n_refl != stop - start + 1 or start < 1 or stop > n:
        raise ProtocolError(
            f"0xC4: reflectivity subrange {start} … {stop} does not fit {n_refl} values of a {n}-value scan"
        )
    extra = len(data) - off - n_refl
    if not 0 <= extra <= 2:
        raise ProtocolError(
            f"0xC4: {len(data) - off} bytes after the subrange header, "
            f"expected {n_refl} (+ up to 2 index bytes)"
        )
    refl = np.frombuffer(data, dtype=np.uint8, count=n_refl, offset=off).copy()
    scan_index, telegram_index = _indices(data[off + n_refl :])
    return RawScan(
        codes=codes,
        flags=flags,
        reflectivity=refl,
        reflectivity_start=start,
        reflectivity_stop=stop,
        scan_index=scan_index,
        telegram_index=telegram_index,
        status=status,
    )


# --------------------------------------------------------------------------------------
# Reset and power-on; mean values (0xB6), sub-range (0xB7), mean sub-range (0xBF)
# --------------------------------------------------------------------------------------
CMD_RESET = 0x10  #: initialisation and reset: the device restarts (TL §7)
REPLY_RESET = 0x91  #: the reset is acknowledged, before the restart
REPLY_POWER_ON = 0x90  #: power-on message, sent at 9600 baud once the device is up
MODE_MEAN = 0x26  #: continuous mean values of n scans (0xB6); argument n
MODE_SUBRANGE = 0x27  #: continuous values start … stop (0xB7); arguments u16 LE each
MODE_MEAN_SUBRANGE = 0x28  #: continuous means of n scans over start … stop (0xBF)
REPLY_MEAN = 0xB6
REPLY_SUBRANGE = 0xB7
REPLY_MEAN_SUBRANGE = 0xBF
#: scans a mean may span (0x20 0x26 / 0x28 argument; the SICK LMS toolbox checks the same)
MEAN_SCANS = (2, 250)


def mean_values_request(n_scans: int) -> bytes:
    """0x20 0x26 n: continuous output of the mean of every n scans as 0xB6."""
    if not MEAN_SCANS[0] <= int(n_scans) <= MEAN_SCANS[1]:
        raise ValueError(f"n_scans: must lie in {MEAN_SCANS[0]} … {MEAN_SCANS[1]}, got {n_scans}")
    return mode_request(MODE_MEAN, bytes((int(n_scans),)))


def subrange_request(start: int, stop: int) -> bytes:
    """0x20 0x27 start stop: continuous output of values start … stop (1-based) as 0xB7."""
    if not 1 <= start <= stop <= 0xFFFF:
        raise ValueError(f"start, stop: need 1 <= start <= stop, got {start}, {stop}")
    return mode_request(MODE_SUBRANGE, struct.pack("<HH", start, stop))


def mean_subrange_request(n_scans: int, start: int, stop: int) -> bytes:
    """0x20 0x28 n start stop: continuous means of n scans over values start … stop (0xBF)."""
    if not MEAN_SCANS[0] <= int(n_scans) <= MEAN_SCANS[1] or not 1 <= start <= stop <= 0xFFFF:
        raise ValueError(
            f"n_scans, start, stop: need n in {MEAN_SCANS[0]} … {MEAN_SCANS[1]} and "
            f"1 <= start <= stop, got {n_scans}, {start}, {stop}"
        )
    return mode_request(MODE_MEAN_SUBRANGE, bytes((int(n_scans),)) + struct.pack("<HH", start, stop))


def encode_b6(n_scans: int, codes, **b0) -> bytes:
    """Data of a 0xB6 telegram: the number of scans averaged, then a 0xB0 body (count
    word, values, index bytes) of the means (the layout the SICK LMS toolbox reads)."""
    return bytes((int(n_scans) & 0xFF,)) + encode_b0(codes, **b0)


def encode_b7(start: int, stop: int, codes, **b0) -> bytes:
    """Data of a 0xB7 telegram: start u16, stop u16, then a 0xB0 body of those values."""
    return struct.pack("<HH", start, stop) + encode_b0(codes, **b0)


def encode_bf(n_scans: int, start: int, stop: int, codes, **b0) -> bytes:
    """Data of a 0xBF telegram: scans averaged, start u16, stop u16, then a 0xB0 body."""
    return bytes((int(n_scans) & 0xFF,)) + struct.pack("<HH", start, stop) + encode_b0(codes, **b0)


def decode_b6(data: bytes, status: int = STATUS_OK) -> Tuple[int, RawScan]:
    """(scans averaged, the mean values) of 0xB6 data."""
    if len(data) < 1:
        raise ProtocolError("0xB6: empty")
    return data[0], decode_b0(data[1:], status)


def decode_b7(data: bytes, status: int = STATUS_OK) -> Tuple[int, int, RawScan]:
    """(start, stop, the values) of 0xB7 data."""
    if len(data) < 4:
        raise ProtocolError("0xB7: shorter than its sub-range")
    start, stop = struct.unpack_from("<HH", data, 0)
    raw = decode_b0(data[4:], status)
    if raw.codes.size != stop - start + 1:
        raise ProtocolError(f"0xB7: sub-range {start} … {stop} but {raw.codes.size} values")
    return start, stop, raw


def decode_bf(data: bytes, status: int = STATUS_OK) -> Tuple[int, int, int, RawScan]:
    """(scans averaged, start, stop, the mean values) of 0xBF data."""
    if len(data) < 5:
        raise ProtocolError("0xBF: shorter than its header")
    start, stop = struct.unpack_from("<HH", data, 1)
    raw = decode_b0(data[5:], status)
    if raw.codes.size != stop - start + 1:
        raise ProtocolError(f"0xBF: sub-range {start} … {stop} but {raw.codes.size} values")
    return data[0], start, stop, raw


def value_count(angle_deg: int, resolution_cdeg: int) -> int:
    """Values per complete scan: 181 for 180°/1° (docs/conventions.md)."""
    return angle_deg * 100 // resolution_cdeg + 1


def bearings(angle_deg: int = 180, resolution_cdeg: int = 100) -> np.ndarray:
    """Bearing of each value in the scan plane [rad], REP-103 (docs/conventions.md).

    The LMS counts its angle counter-clockwise from its right (0°) through ahead (90°);
    value 0 is the rightmost. Ahead is bearing 0, left positive: β_i = −angle/2 + i·res.
    """
    n = value_count(angle_deg, resolution_cdeg)
    return np.radians(-angle_deg / 2.0 + np.arange(n) * (resolution_cdeg / 100.0))


@dataclass(frozen=True, eq=False)
class Scan:
    """One complete scan, decoded into SI units (docs/devices.md, "Measured values").

    Attributes
    ----------
    t_monotonic : float
        ``time.monotonic()`` when the telegram's last byte arrived [s].
    ranges_m : numpy.ndarray of float64, shape (n,)
        Range of each value [m]; NaN where ``valid`` is False.
    valid : numpy.ndarray of bool, shape (n,)
        False for special codes (>= 8183: no echo, dazzle, errors) and dazzle-flagged
        values; such codes are never distances.
    reflectivity : numpy.ndarray of uint8, shape (n,), or None
        8-bit reflectivity (0xC4; device units), 0 outside the requested subrange;
        None when the scanner sends ranges only (0xB0).
    bearings_rad : numpy.ndarray of float64, shape (n,)
        Bearing of each value [rad]; index 0 rightmost (−90° for 180°/1°).
    codes : numpy.ndarray of uint16
        The raw 13-bit values.
    flags : numpy.ndarray of uint8
        The 3 flag bits of each value.
    telegram_index : int or None
        The telegram's index byte, when it has one.
    status : int
        The telegram's status byte (TL §8).
    """

    t_monotonic: float
    ranges_m: np.ndarray
    valid: np.ndarray
    reflectivity: Optional[np.ndarray]
    bearings_rad: np.ndarray
    codes: np.ndarray
    flags: np.ndarray
    telegram_index: Optional[int] = None
    status: int = STATUS_OK
    t_scan: float = float("nan")
    """When the middle value was measured [s] (the driver's
    :meth:`ptinav.devices.lms200.LMS200.scan_time`); NaN if unknown."""


def scan_from_raw(
    raw: RawScan,
    t_monotonic: float,
    *,
    angle_deg: int = 180,
    resolution_cdeg: int = 100,
    units_mm: bool = True,
    measuring_mode: int = 0,
    t_scan: float = float("nan"),
) -> Scan:
    """Convert a :class:`RawScan` into a :class:`Scan` for the given variant.

    Raises
    ------
    ProtocolError
        When the number of values does not match the variant, or it is a partial scan.
    """
    n = value_count(angle_deg, resolution_cdeg)
    if raw.partial:
        raise ProtocolError("partial scan (0xB0 partial-scan bit set)")
    if raw.codes.shape != (n,):
        raise ProtocolError(
            f"scan of {raw.codes.shape[0]} values, the {angle_deg}°/"
            f"{resolution_cdeg / 100:g}° variant has {n}"
        )
    mm = raw.units_mm if raw.units_mm is not None else units_mm
    valid = raw.codes < FIRST_CODE_VALUE
    if measuring_mode == 0:
        valid &= (raw.flags & FLAG_DAZZLE) == 0
    ranges = raw.codes.astype(np.float64) * (0.001 if mm else 0.01)
    ranges[~valid] = np.nan
    refl = None
    if raw.reflectivity is not None:
        refl = np.zeros(n, dtype=np.uint8)
        refl[raw.reflectivity_start - 1 : raw.reflectivity_stop] = raw.reflectivity
    return Scan(
        t_monotonic=t_monotonic,
        ranges_m=ranges,
        valid=valid,
        reflectivity=refl,
        bearings_rad=bearings(angle_deg, resolution_cdeg),
        codes=raw.codes,
        flags=raw.flags,
        telegram_index=raw.telegram_index,
        status=raw.status,
        t_scan=t_scan,
    )


def range_codes(ranges_m, *, units_mm: bool = True) -> np.ndarray:
    """Range codes for ranges [m] (used by the emulator): NaN, inf or <= 0 → 0x1FFF (no
    echo); beyond the 13-bit scale → 0x1FF7 (above maximum)."""
    r = np.asarray(ranges_m, dtype=np.float64)
    scale = 1000.0 if units_mm else 100.0
    codes = np.full(r.shape, CODE_NO_ECHO, dtype=np.uint16)
    ok = np.isfinite(r) & (r > 0)
    q = np.rint(np.where(ok, r, 0.0) * scale)
    codes[ok] = np.where(q[ok] >= FIRST_CODE_VALUE, CODE_ABOVE_MAX, q[ok]).astype(np.uint16)
    return codes


# --------------------------------------------------------------------------------------
# Plausibility of CRC-valid scans (docs/devices.md, "Corruption that passes the checksum")
# --------------------------------------------------------------------------------------
@dataclass
class ScanPlausibilityCounters:
    """CRC-valid scans rejected by :class:`ScanPlausibility`, by cause.

    Attributes
    ----------
    status : int
        Status byte of error or fatal severity (TL §8), or an undefined severity (5–7).
    range_jump : int
        One or two neighbouring values jumped from the previous scan while their
        neighbours stayed put, where the previous scan was smooth: the signature of a
        two-bit error the CRC cannot see (TL §9 CRC: bit k of byte i with bit k+d of byte
        i+d), not of a scene seen 13 ms later.
    """

    status: int = 0
    range_jump: int = 0


class ScanPlausibility:
    """Reject CRC-valid scans whose status or values are inconsistent (codec, no I/O).

    The LMS CRC misses every error pair "bit k of byte i and bit k+d of byte i+d"
    (k + d ≤ 7): inside one value (d = 1) that moves a range by ± 2^k ± 2^(k+9) mm, across
    neighbours (d = 2, 3) by powers of two in both. A scan 13.3 ms after the last one sees
    almost the same scene, so such a value stands out as an isolated jump: beam i (or
    beams i, i+1) changed by more than ``jump_m`` since the previous scan, the beams on
    either side changed by less than ``jump_m / 2``, and in the previous scan beam i lay
    within ``smooth_m`` of the line through its neighbours. A validity change (a code
    turned into a distance or back) counts as a change. The test is made against the
    previous CRC-valid scan and against the last accepted one, and a scan is rejected
    only when both say so: a thin object that really appears costs one scan, a corrupted
    scan is not followed by a rejection of the clean one after it. The two outermost
    values of a scan are not checked; changes below ``jump_m`` pass (they are also too
    small to matter to the map).
    """

    def __init__(self, jump_m: float = 0.1, smooth_m: float = 0.03) -> None:
        if not (math.isfinite(jump_m) and jump_m > 0 and math.isfinite(smooth_m) and smooth_m > 0):
            raise ValueError("jump_m, smooth_m: must be finite and positive")
        self.jump_m = float(jump_m)
        self.smooth_m = float(smooth_m)
        self.counters = ScanPlausibilityCounters()
        self._previous: Optional[np.ndarray] = None
        self._accepted: Optional[np.ndarray] = None

    def reset(self) -> None:
        self._previous = self._accepted = None

    def check(self, ranges_m: np.ndarray, status: int) -> Optional[str]:
        """``None`` when the scan is plausible, else the cause (``"status"``,
        ``"range_jump"``), counted. ``ranges_m``: NaN where a value is a code."""
        sev = status_severity(status)
        if sev >= 3:
            self.counters.status += 1
            return "status"
        r = np.asarray(ranges_m, dtype=np.float64)
        prev, acc = self._previous, self._accepted
        self._previous = r
        if (
            prev is not None
            and prev.shape == r.shape
            and self._jumps(r, prev)
            and (acc is prev or acc is None or acc.shape != r.shape or self._jumps(r, acc))
        ):
            self.counters.range_jump += 1
            return "range_jump"
        self._accepted = r
        return None

    def _jumps(self, r: np.ndarray, p: np.ndarray) -> bool:
        if r.size < 5:
            return False
        J, S = self.jump_m, self.smooth_m
        rv, pv = np.isfinite(r), np.isfinite(p)
        with np.errstate(invalid="ignore"):
            d = np.abs(r - p)
            changed = (rv != pv) | (rv & pv & (d > J))
            calm = (~rv & ~pv) | (rv & pv & (d <= J / 2))
            # previous scan smooth around beam i: within S of the line through i-1, i+1
            mid = 0.5 * (p[:-2] + p[2:])
            smooth = np.zeros(r.shape, bool)
            smooth[1:-1] = (np.abs(p[1:-1] - mid) <= S) | (~pv[1:-1] & ~pv[:-2] & ~pv[2:])
            # width 1: i changed, i-1 and i+1 calm
            one = changed[1:-1] & calm[:-2] & calm[2:] & smooth[1:-1]
            if one.any():
                return True
            # width 2: i and i+1 changed, i-1 and i+2 calm, the previous scan smooth
            # through i-1 … i+2
            a, b = p[:-3], p[3:]
            line1 = a + (b - a) / 3.0
            line2 = a + 2.0 * (b - a) / 3.0
            smooth2 = ((np.abs(p[1:-2] - line1) <= S) & (np.abs(p[2:-1] - line2) <= S)) | (
                ~pv[:-3] & ~pv[1:-2] & ~pv[2:-1] & ~pv[3:]
            )
            two = changed[1:-2] & changed[2:-1] & calm[:-3] & calm[3:] & smooth2
        return bool(two.any())
