"""An emulated SICK LMS 2xx that speaks the telegrams of :mod:`ptinav.protocols.lms200`.

State machine (TL = SICK telegram listing LMS2xx):

- boots at 9600 baud in monitoring mode "values on request" (0x25), nothing streaming;
- answers every CRC-valid request with ACK (0x06) and then its reply; a telegram with a
  bad CRC or impossible length gets NAK (0x15) (TL §4.3);
- 0x20 switches mode (installation with password "SICK_LMS", 0x24 continuous 0xB0, 0x25
  stop, 0x50 continuous 0xC4 with a reflectivity subrange) and line rate (the 0xA0 reply
  still goes out at the old rate, then the emulator listens and talks only at the new
  one: on a pseudo-terminal it compares with the termios speed the driver set);
- 0x30 01 one scan of all values (0xB0), 0x31 status (0xB1), 0x32 errors (0xB2, none),
  0x3A type string (0xBA), 0x3B variant (0xBB), 0x74 / 0x77 configuration (0xF4 / 0xF7;
  writing needs installation mode);
- continuous output at 75 Hz (1°; 37.5 Hz at 0.5°, 18.75 Hz at 0.25°: TL p. 19) from a
  ``scan_source() -> (ranges_m, reflectivity)`` callback. At a line rate too slow for
  that, scans are skipped, as the device sends only complete scans.

- 0x20 0x26 n / 0x27 start stop / 0x28 n start stop: continuous mean values of every n
  scans (0xB6), the values start … stop (0xB7), or the means of n scans over start …
  stop (0xBF), in the layouts the SICK LMS toolbox reads;
- 0x10 reset: ACK and 0x91, then the device restarts: it is deaf and silent for
  ``boot_time_s``, comes back at ``boot_baud`` (9600) in mode 0x25 with its stored
  configuration and variant, and sends the power-on message 0x90;
- real-time indices: with availability bit 1 set (0x77, or ``availability`` at power-on)
  every measured-value telegram ends in the scan index and the telegram index.

Models (:data:`LMS_MODELS`, ``ptinav emulate --lms-variant``) give the type string of 0x3A
and whether 0x50 range + reflectivity output exists (the S14 variants).

Emulator choices where the documents are silent: a 0x20 mode the emulator does not
implement, or 0x50 on a model without reflectivity output, is answered with 0xA0 result
2 ("not possible"); an unknown command with 0x92 (TL §7.3.4) carrying that command byte.
The power-on message carries the type string (the clients known to wait for it, ARIA and
the SICK LMS toolbox, look only at its command byte). docs/devices.md, "Scope of the
emulators", lists every telegram and what the emulator does with it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from ptinav.emulators.pty import DeviceEmulator, FaultConfig, Link, PtyLink
from ptinav.protocols import lms200 as lms

ScanSource = Callable[[], Tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class LmsModel:
    """An LMS 2xx model as its clients tell it apart: the 0x3A type string, and whether it
    has the 0x50 range + reflectivity output (the S14 "LMS Fast" variants, as the SICK
    LMS toolbox decides from the type string)."""

    type_string: str
    reflectivity: bool


#: The models ``ptinav emulate --lms-variant`` offers (key: model-variant).
LMS_MODELS: Dict[str, LmsModel] = {
    "200-30106": LmsModel("LMS200;30106", False),
    "211-30106": LmsModel("LMS211;30106", False),
    "221-30106": LmsModel("LMS221;30106", False),
    "291-S05": LmsModel("LMS291;S05", False),
    "211-S14": LmsModel("LMS211;S14", True),
    "221-S14": LmsModel("LMS221;S14", True),
    "291-S14": LmsModel("LMS291;S14", True),
}


def lms_model(name: str) -> LmsModel:
    """The :data:`LMS_MODELS` entry ``name`` (e.g. "291-S14"); a clear error otherwise."""
    try:
        return LMS_MODELS[name]
    except KeyError:
        raise ValueError(f"LMS variant {name!r}: expected one of {', '.join(LMS_MODELS)}") from None


def flat_wall_source(range_m: float = 2.0, reflectivity: int = 120, n: int = 181) -> ScanSource:
    """A scan source that sees the same range and reflectivity on every beam."""
    ranges = np.full(n, float(range_m))
    refl = np.full(n, int(reflectivity), dtype=np.uint8)
    return lambda: (ranges, refl)


class LMS200Emulator(DeviceEmulator):
    """Serve an emulated LMS 2xx on a pseudo-terminal.

    Parameters
    ----------
    scan_source : callable, optional
        ``scan_source() -> (ranges_m, reflectivity)`` for each scan: arrays of the
        variant's value count (181 for 180°/1°), ranges [m] (NaN, inf or <= 0: no echo)
        and reflectivity in device units 0 … 255. Called from the emulator thread.
        Default: a flat 2 m wall.
    link : PtyLink, optional
        Where to serve (default: a new pseudo-terminal; see ``symlink``).
    symlink : str or Path, optional
        Stable path for a new pseudo-terminal (survives :meth:`reopen_port`).
    type_string : str
        Reply to 0x3A (default "LMS200;30106").
    supports_reflectivity : bool, optional
        Whether 0x50 range + reflectivity output is available; default: the type string
        names an S14 variant (e.g. "LMS291;S14"), as in the SICK LMS toolbox.
    model : str, optional
        A key of :data:`LMS_MODELS` ("200-30106", "291-S14", …): sets ``type_string``
        and ``supports_reflectivity`` together (then neither may be given).
    boot_time_s : float
        How long a reset keeps the device deaf and silent before the power-on message
        [s] (5.0; an assumption: the manuals at hand give no figure, the clients allow
        30 s (SICK LMS toolbox) and 65 s (ARIA)).
    availability : int
        Availability byte of the configuration at power-up (block C; bit 1: real-time
        indices in every measured-value telegram). Default 0.
    boot_baud : int
        Line rate after power-up (9600).
    units_mm : bool
        Configured measuring units at power-up (default cm, the factory setting; the
        driver switches to mm).
    variant : tuple of int
        (angle [deg], resolution [1/100 deg]) at power-up.
    status_byte : int
        Status byte of every reply (0x10 as in TL Table 7-20).
    scan_rate_hz : float, optional
        Override the complete-scan rate [Hz].
    faults : FaultConfig, optional
        Injected transmission faults.
    pace : bool
        Send at the emulated line rate.
    """

    def __init__(
        self,
        scan_source: Optional[ScanSource] = None,
        *,
        link: Optional[Link] = None,
        symlink=None,
        type_string: str = "LMS200;30106",
        supports_reflectivity: Optional[bool] = None,
        boot_baud: int = 9600,
        units_mm: bool = False,
        variant: Tuple[int, int] = (180, 100),
        status_byte: int = lms.STATUS_OK,
        scan_rate_hz: Optional[float] = None,
        faults: Optional[FaultConfig] = None,
        pace: bool = True,
        model: Optional[str] = None,
        boot_time_s: float = 5.0,
        availability: int = 0,
    ) -> None:
        if model is not None:
            if type_string != "LMS200;30106" or supports_reflectivity is not None:
                raise ValueError("model: give either model or type_string / supports_reflectivity")
            m = lms_model(model)
            type_string, supports_reflectivity = m.type_string, m.reflectivity
        if not (boot_time_s >= 0.0 and boot_time_s < 3600.0):
            raise ValueError(f"boot_time_s: must lie in [0, 3600) s, got {boot_time_s!r}")
        if not 0 <= int(availability) <= 0xFF:
            raise ValueError(f"availability: must be a byte, got {availability!r}")
        if boot_baud not in lms.BAUD_CODES:
            raise ValueError(f"boot_baud: expected one of {sorted(lms.BAUD_CODES)}, got {boot_baud}")
        if tuple(variant) not in lms.VARIANTS:
            raise ValueError(f"variant: {tuple(variant)} is not one of {sorted(lms.VARIANTS)}")
        if scan_rate_hz is not None and not scan_rate_hz > 0:
            raise ValueError("scan_rate_hz: must be positive")
        link = link if link is not None else PtyLink(symlink, baud=boot_baud)
        super().__init__(link, baud=boot_baud, faults=faults, pace=pace, check_baud=True)
        self.scan_source = scan_source
        self.type_string = type_string
        self.supports_reflectivity = (
            (";S14" in type_string) if supports_reflectivity is None else bool(supports_reflectivity)
        )
        self.status_byte = int(status_byte)
        self.scan_rate_override = scan_rate_hz
        self.angle_deg, self.resolution_cdeg = int(variant[0]), int(variant[1])
        self.config = lms.LmsConfig(units=1 if units_mm else 0, availability=int(availability))
        self.boot_baud = int(boot_baud)
        self.boot_time_s = float(boot_time_s)
        self.operating_mode = lms.MODE_ON_REQUEST
        #: continuous output: None, "b0", "c4", "b6" (means), "b7" (sub-range), "bf"
        self.streaming: Optional[str] = None
        self.reflectivity_range = (1, lms.value_count(*variant))
        self.subrange = (1, lms.value_count(*variant))
        self.mean_scans = 0
        self._mean_acc: List[np.ndarray] = []
        self.booting_until: Optional[float] = None
        self.resets = 0
        self.requests_while_booting = 0
        self.telegram_index = 0
        self.scan_index = 0  #: scans measured (mod 256), the real-time scan index
        self.scans_sent = 0
        self.scans_skipped = 0
        self.source_errors = 0
        self.last_source_error: Optional[BaseException] = None
        self.requests = 0
        self.naks_sent = 0
        self._parser = lms.TelegramParser((lms.LMS_ADDRESS,), controls=False)
        self._next_scan = 0.0
        self._now = 0.0

    # -- derived state ----------------------------------------------------------------
    @property
    def value_count(self) -> int:
        return lms.value_count(self.angle_deg, self.resolution_cdeg)

    @property
    def scan_rate_hz(self) -> float:
        if self.scan_rate_override is not None:
            return float(self.scan_rate_override)
        return lms.MIRROR_HZ / lms.ROTATIONS_PER_SCAN[self.resolution_cdeg]

    def status(self) -> lms.LmsStatus:
        """The status the 0xB1 reply reports now."""
        return lms.LmsStatus(
            operating_mode=self.operating_mode,
            measuring_mode=self.config.measuring_mode,
            scan_angle_deg=self.angle_deg,
            resolution_cdeg=self.resolution_cdeg,
            baudrate=self.baud or 0,
            units=self.config.units,
        )

    # -- protocol -----------------------------------------------------------------------
    def on_link_reset(self) -> None:
        self._parser.reset()

    def on_bytes(self, data: bytes, now: float) -> None:
        self._now = now
        if self.booting_until is not None:
            self.requests_while_booting += 1  # deaf while it restarts
            return
        c = self._parser.counters
        bad_before = c.crc_errors + c.framing_errors
        events = self._parser.feed(data, now)
        for _ in range(c.crc_errors + c.framing_errors - bad_before):
            self._nak()
        for ev in events:
            if isinstance(ev, lms.Telegram):
                self.requests += 1
                self._handle(ev)

    def _nak(self) -> None:
        self.naks_sent += 1
        self.send(bytes((lms.NAK,)))

    def _reply(self, command: int, data: bytes = b"") -> None:
        self.send(bytes((lms.ACK,)) + lms.reply(command, data, self.status_byte))

    def _handle(self, t: lms.Telegram) -> None:
        cmd, body = t.command, t.body
        if cmd == lms.CMD_MODE:
            if not body:
                self._nak()
                return
            self._mode(body[0], body[1:])
        elif cmd == lms.CMD_STATUS:
            self._reply(cmd, self.status().to_bytes())
        elif cmd == lms.CMD_ERRORS:
            self._reply(cmd, b"")  # no error entries
        elif cmd == lms.CMD_VALUES and body == b"\x01":
            self.send(bytes((lms.ACK,)))
            self._emit_scan("b0")
        elif cmd == lms.CMD_TYPE:
            self._reply(cmd, self.type_string.encode("ascii", "replace"))
        elif cmd == lms.CMD_VARIANT:
            if len(body) == 4 and tuple(struct.unpack("<HH", body)) in lms.VARIANTS:
                self.angle_deg, self.resolution_cdeg = struct.unpack("<HH", body)
                self.reflectivity_range = self.subrange = (1, self.value_count)
                self._reply(cmd, b"\x01" + body)
            else:
                self._reply(cmd, b"\x00" + struct.pack("<HH", self.angle_deg, self.resolution_cdeg))
        elif cmd == lms.CMD_CONFIG_READ:
            self._reply(cmd, self.config.to_bytes())
        elif cmd == lms.CMD_CONFIG_WRITE:
            if self.operating_mode == lms.MODE_INSTALLATION and len(body) in lms.CONFIG_LENS:
                self.config = lms.LmsConfig.from_bytes(body)
                self._reply(cmd, b"\x01" + self.config.to_bytes())
            else:
                self._reply(cmd, b"\x00" + self.config.to_bytes())
        elif cmd == lms.CMD_RESET and not body:
            # ACK and 0x91 (not command | 0x80) at the present rate, then the restart
            self.send(
                bytes((lms.ACK,))
                + lms.build_telegram(bytes((lms.REPLY_RESET, self.status_byte)), lms.HOST_ADDRESS)
            )
            self._restart(self._now)
        else:
            self.send(
                bytes((lms.ACK,))
                + lms.build_telegram(bytes((lms.REPLY_INCORRECT, cmd, self.status_byte)), lms.HOST_ADDRESS)
            )

    def _restart(self, now: float) -> None:
        """The device restarts: output stops, input is ignored, the line returns to the
        boot rate; the configuration and variant it stored are kept."""
        self.resets += 1
        self.streaming = None
        self.operating_mode = lms.MODE_ON_REQUEST
        self._mean_acc = []
        self._parser.reset()
        self.telegram_index = 0
        self.scan_index = 0
        self.booting_until = now + self.boot_time_s
        self.set_baud(self.boot_baud)  # the 0x91 reply above keeps the old rate

    def _mode(self, mode: int, args: bytes) -> None:
        result = 0
        new_baud = None
        if mode == lms.MODE_INSTALLATION:
            if args[:8] == lms.INSTALLATION_PASSWORD and len(args) == 8:
                self.operating_mode, self.streaming = mode, None
            else:
                result = 1  # wrong password
        elif mode == lms.MODE_ON_REQUEST:
            self.operating_mode, self.streaming = mode, None
        elif mode == lms.MODE_CONTINUOUS_ALL:
            self.operating_mode, self.streaming = mode, "b0"
        elif mode == lms.MODE_RANGE_REFLECTIVITY:
            ok = self.supports_reflectivity and len(args) == 4
            if ok:
                start, stop = struct.unpack("<HH", args)
                n = self.value_count
                size = 1 + 2 + 2 * n + 6 + (stop - start + 1) + 2 + 1
                ok = 1 <= start <= stop <= n and size <= lms.MAX_PAYLOAD
            if ok:
                self.operating_mode, self.streaming = mode, "c4"
                self.reflectivity_range = (start, stop)
            else:
                result = 2
        elif mode in (lms.MODE_MEAN, lms.MODE_SUBRANGE, lms.MODE_MEAN_SUBRANGE):
            result = self._continuous_subset(mode, args)
        elif mode in lms.BAUD_CODES.values():
            new_baud = {v: k for k, v in lms.BAUD_CODES.items()}[mode]
        else:
            result = 2
        self._reply(lms.CMD_MODE, bytes((result,)))
        if new_baud is not None:
            self.set_baud(new_baud)  # the reply above is still sent at the old rate
        if self.streaming:
            self._next_scan = 0.0

    def _continuous_subset(self, mode: int, args: bytes) -> int:
        """0x26 n, 0x27 start stop, 0x28 n start stop; the 0xA0 result (2: not possible)."""
        n_scans, rest = (args[0], args[1:]) if mode != lms.MODE_SUBRANGE and args else (0, args)
        if mode != lms.MODE_SUBRANGE and not lms.MEAN_SCANS[0] <= n_scans <= lms.MEAN_SCANS[1]:
            return 2
        if mode == lms.MODE_MEAN:
            if rest:
                return 2
            start, stop = 1, self.value_count
        else:
            if len(rest) != 4:
                return 2
            start, stop = struct.unpack("<HH", rest)
            if not 1 <= start <= stop <= self.value_count:
                return 2
        self.operating_mode = mode
        self.streaming = {lms.MODE_MEAN: "b6", lms.MODE_SUBRANGE: "b7", lms.MODE_MEAN_SUBRANGE: "bf"}[mode]
        self.mean_scans, self.subrange, self._mean_acc = n_scans, (start, stop), []
        return 0

    # -- continuous output ----------------------------------------------------------------
    def on_tick(self, now: float) -> float:
        self._now = now
        if self.booting_until is not None:
            if now < self.booting_until:
                return min(self.booting_until, now + 0.05)
            self.booting_until = None  # up again: the power-on message, at the boot rate
            self.send(
                lms.build_telegram(
                    bytes((lms.REPLY_POWER_ON,))
                    + self.type_string.encode("ascii", "replace")
                    + bytes((self.status_byte,)),
                    lms.HOST_ADDRESS,
                )
            )
        pend = self._parser.pending_since
        if pend is not None and now - pend > 0.2:
            for _ in self._parser.expire():
                pass
            self._nak()
        if not self.streaming:
            return now + 0.05
        period = 1.0 / self.scan_rate_hz
        if self._next_scan == 0.0 or now - self._next_scan > period:
            self._next_scan = now
        if now >= self._next_scan:
            self._next_scan += period
            self._scan_period()
        return self._next_scan

    def _scan_period(self) -> None:
        """One complete scan of the mirror: sent, averaged, or skipped while the line is
        still busy with the previous telegram (the device sends only complete scans)."""
        self.scan_index = (self.scan_index + 1) & 0xFF
        if self.streaming in ("b6", "bf"):
            try:
                ranges, _ = self._source()
            except Exception as exc:  # a broken source must not kill the device
                self.source_errors += 1
                self.last_source_error = exc
                return
            self._mean_acc.append(ranges)
            if len(self._mean_acc) < self.mean_scans:
                return
            scans, self._mean_acc = np.array(self._mean_acc), []
            ok = np.isfinite(scans) & (scans > 0)
            with np.errstate(invalid="ignore"):
                mean = np.where(ok, scans, 0.0).sum(axis=0) / ok.sum(axis=0)
            if self.output_pending > 8:
                self.scans_skipped += 1
                return
            self._emit_scan(ranges=np.where(ok.any(axis=0), mean, np.nan))
        elif self.output_pending > 8:
            self.scans_skipped += 1
        else:
            self._emit_scan()

    def _source(self) -> Tuple[np.ndarray, np.ndarray]:
        n = self.value_count
        if self.scan_source is None:
            ranges, refl = np.full(n, 2.0), np.full(n, 120)
        else:
            ranges, refl = self.scan_source()
        ranges = np.asarray(ranges, dtype=np.float64)
        if ranges.shape != (n,):
            raise ValueError(f"scan_source: ranges of shape {ranges.shape}, expected ({n},)")
        return ranges, refl

    def _emit_scan(self, kind: Optional[str] = None, ranges: Optional[np.ndarray] = None) -> None:
        kind = kind or self.streaming
        n = self.value_count
        try:
            if ranges is None:
                ranges, refl = self._source()
            mm = self.config.units == 1
            codes = lms.range_codes(ranges, units_mm=mm)
            # real-time indices (availability bit 1): the scan index, then the telegram index
            rt = bool(self.config.availability & 0x02)
            idx = dict(
                units_mm=mm,
                scan_index=self.scan_index if rt else None,
                telegram_index=self.telegram_index if rt else None,
            )
            start, stop = self.subrange
            if kind == "b0":
                data, command = lms.encode_b0(codes, **idx), lms.REPLY_VALUES
            elif kind == "b6":
                data, command = lms.encode_b6(self.mean_scans, codes, **idx), lms.REPLY_MEAN
            elif kind == "b7":
                data = lms.encode_b7(start, stop, codes[start - 1 : stop], **idx)
                command = lms.REPLY_SUBRANGE
            elif kind == "bf":
                data = lms.encode_bf(self.mean_scans, start, stop, codes[start - 1 : stop], **idx)
                command = lms.REPLY_MEAN_SUBRANGE
            else:
                refl = np.asarray(refl, dtype=np.float64)
                if refl.shape != (n,):
                    raise ValueError(f"scan_source: reflectivity of shape {refl.shape}, expected ({n},)")
                start, stop = self.reflectivity_range
                r = np.clip(np.rint(np.nan_to_num(refl[start - 1 : stop])), 0, 255)
                data = lms.encode_c4(
                    codes,
                    r,
                    start=start,
                    stop=stop,
                    scan_index=self.scan_index if rt else None,
                    telegram_index=self.telegram_index,
                )
                command = lms.REPLY_RANGE_REFLECTIVITY
        except Exception as exc:  # a broken source must not kill the device
            self.source_errors += 1
            self.last_source_error = exc
            return
        self.send(lms.build_telegram(bytes((command,)) + data + bytes((self.status_byte,)), lms.HOST_ADDRESS))
        self.telegram_index = (self.telegram_index + 1) & 0xFF
        self.scans_sent += 1
