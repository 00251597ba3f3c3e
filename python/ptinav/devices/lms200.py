"""SICK LMS 2xx driver: start-up, request / reply with retries, scan stream and scan
dating on a serial port (docs/devices.md, "SICK LMS 2xx").

The telegrams, CRC and decoding are the codec's (:mod:`ptinav.protocols.lms200`); this
module does the I/O: it opens the port (:mod:`ptinav.devices.clock`), probes the line
rates, waits for ACK / NAK and replies with the timing of SICK, *Telegram listing LMS2xx*
(TL) §4.3, switches the line rate (TL §7.4), and stamps each scan.
"""

from __future__ import annotations

import math
import struct
import time
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Deque, Optional, Tuple, Union

from ptinav.devices.clock import TimedPort, open_port
from ptinav.devices.errors import ConnectionLost, DeviceRefused, DeviceTimeout, ProtocolError, WrongDevice
from ptinav.protocols.lms200 import (
    BAUD_CODES,
    CRC_LEN,
    HEADER_LEN,
    HOST_ADDRESS,
    MAX_PAYLOAD,
    MIRROR_HZ,
    REPLY_CONFIG_READ,
    REPLY_CONFIG_WRITE,
    REPLY_INCORRECT,
    REPLY_MODE,
    REPLY_RANGE_REFLECTIVITY,
    REPLY_STATUS,
    REPLY_TYPE,
    REPLY_VALUES,
    REPLY_VARIANT,
    VARIANTS,
    Control,
    LinkCounters,
    LmsConfig,
    LmsStatus,
    Scan,
    ScanPlausibility,
    ScanPlausibilityCounters,
    Telegram,
    TelegramParser,
    baud_request,
    config_read_request,
    config_write_request,
    continuous_all_request,
    decode_b0,
    decode_c4,
    installation_mode_request,
    range_reflectivity_request,
    scan_from_raw,
    status_request,
    status_severity,
    stop_continuous_request,
    type_request,
    value_count,
    variant_request,
)


@dataclass(frozen=True)
class LmsCounters:
    """Link and scan statistics of an :class:`LMS200` (snapshot).

    Attributes
    ----------
    link : LinkCounters
        Parser statistics (good telegrams, CRC and framing errors, dropped partial
        telegrams, discarded bytes, ACK/NAK).
    scans : int
        Complete scans delivered by :meth:`LMS200.read_scan` or queued for it.
    scans_rejected : int
        Measured-value telegrams that passed the CRC but could not be used (partial
        scans, wrong value count, malformed).
    scans_overrun : int
        Scans dropped because the queue was full (the caller read too slowly).
    status_errors : int
        Scans whose status byte reports an error or fatal severity (rejected, and also
        counted in ``implausible.status``).
    naks : int
        Requests the LMS answered with NAK.
    implausible : ScanPlausibilityCounters
        CRC-valid scans rejected as implausible, by cause (:class:`ScanPlausibility`).
    """

    link: LinkCounters
    scans: int
    scans_rejected: int
    scans_overrun: int
    status_errors: int
    naks: int
    implausible: ScanPlausibilityCounters = field(default_factory=ScanPlausibilityCounters)


class LMS200:
    """Driver of a SICK LMS 200/211/221/291 on a serial port (docs/devices.md).

    :meth:`open` runs the start-up: open at 9600 baud (probing the other rates if the
    scanner does not answer there), stop any output, request type and status, select the
    180°/1° variant and millimetre units, switch to ``baudrate`` and reopen the port at
    that rate, verify with a status request, then start continuous range + reflectivity
    output (0x50 → 0xC4), falling back to ranges only (0x24 → 0xB0) if the model refuses.

    Parameters
    ----------
    port : str
        Serial device path.
    baudrate : int
        Session rate, one of 9600, 19200, 38400, 500000 (default 500000, RS-422).
    reflectivity : {"auto", "required", "off"}
        Ask for reflectivity (0xC4); "required" makes a refusal a :class:`DeviceRefused`.
    variant : tuple of int
        (angle [deg], resolution [1/100 deg]); default (180, 100).
    ack_timeout_s : float
        Wait for ACK/NAK per attempt [s] (TL §4.3 promises 60 ms).
    retries : int
        Attempts per read request (status, type, configuration).
    baud_switch_settle_s : float
        Pause after reopening at the new rate before the verification request [s].
    max_queued_scans : int
        Scans kept for :meth:`read_scan`; older ones are dropped (counted).
    restore_baud_on_close : bool
        Switch the scanner back to 9600 baud in :meth:`close`.
    output_delay_s : float
        Time from the end of a sweep to the first byte of its telegram [s] (0: output
        starts as the sweep ends, as the emulator does). The manuals give no figure;
        measure it on the device (docs/devices.md, "When a scan was taken").
    """

    def __init__(
        self,
        port: str,
        *,
        baudrate: int = 500000,
        reflectivity: str = "auto",
        variant: Tuple[int, int] = (180, 100),
        ack_timeout_s: float = 0.3,
        retries: int = 3,
        baud_switch_settle_s: float = 0.25,
        max_queued_scans: int = 32,
        restore_baud_on_close: bool = True,
        output_delay_s: float = 0.0,
    ) -> None:
        if baudrate not in BAUD_CODES:
            raise ValueError(f"baudrate: the LMS 2xx supports {sorted(BAUD_CODES)}, got {baudrate}")
        if reflectivity not in ("auto", "required", "off"):
            raise ValueError(f"reflectivity: expected 'auto', 'required' or 'off', got {reflectivity!r}")
        if tuple(variant) not in VARIANTS:
            raise ValueError(f"variant: {tuple(variant)} is not one of {sorted(VARIANTS)}")
        if not ack_timeout_s > 0:
            raise ValueError("ack_timeout_s: must be positive")
        if int(retries) < 1:
            raise ValueError("retries: must be at least 1")
        if int(max_queued_scans) < 1:
            raise ValueError("max_queued_scans: must be at least 1")
        if not (math.isfinite(output_delay_s) and 0.0 <= output_delay_s < 1.0):
            raise ValueError(f"output_delay_s: must lie in [0, 1) s, got {output_delay_s!r}")
        self.port_name = port
        self.baudrate = int(baudrate)
        self.reflectivity_policy = reflectivity
        self.variant = (int(variant[0]), int(variant[1]))
        self.ack_timeout_s = float(ack_timeout_s)
        self.retries = int(retries)
        self.baud_switch_settle_s = float(baud_switch_settle_s)
        self.restore_baud_on_close = bool(restore_baud_on_close)
        self.output_delay_s = float(output_delay_s)
        self._port: Optional[TimedPort] = None
        self._line_baud = 0
        self._parser = TelegramParser((HOST_ADDRESS,), controls=False)  # see _transact
        self._events: Deque[Union[Telegram, Control]] = deque()
        self._scans: Deque[Scan] = deque(maxlen=int(max_queued_scans))
        self._scan_times: Deque[float] = deque(maxlen=76)
        self._n_scans = 0
        self._n_rejected = 0
        self._n_overrun = 0
        self._n_status_errors = 0
        self.plausibility = ScanPlausibility()
        self._n_naks = 0
        self.streaming = False
        self.reflectivity_enabled = False
        self.type_string = ""
        self.status: Optional[LmsStatus] = None
        self.config: Optional[LmsConfig] = None

    # -- public API --------------------------------------------------------------------
    def __enter__(self) -> "LMS200":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def open(self) -> "LMS200":
        """Run the start-up sequence; returns ``self`` streaming scans.

        Raises
        ------
        PortNotFound
            The port does not exist.
        DeviceTimeout
            Nothing answers at any LMS line rate.
        WrongDevice
            The type string is not an LMS 2xx.
        DeviceRefused, ProtocolError
            The scanner declined a step or answered nonsense.
        """
        self.close()
        self.plausibility.reset()  # the scene may have changed while the port was away
        try:
            self._connect()
            self._stop_output()
            self._identify()
            self._select_variant()
            self._select_mm_units()
            self._switch_baud()
            self._start_output()
        except BaseException:
            self._close_port()
            raise
        return self

    def read_scan(self, timeout_s: float = 0.1) -> Scan:
        """The oldest complete scan not yet read, waiting up to ``timeout_s`` [s].

        Raises
        ------
        DeviceTimeout
            No scan arrived in time.
        ConnectionLost
            The port went away.
        """
        if self._port is None:
            raise ProtocolError(f"{self.port_name}: read_scan() before open()")
        deadline = time.monotonic() + max(0.0, float(timeout_s))
        while not self._scans:
            ev = self._next_event(deadline)
            if ev is None:
                raise DeviceTimeout(
                    f"{self.port_name}: no scan within {timeout_s:g} s (streaming={self.streaming})"
                )
        return self._scans.popleft()

    @property
    def scan_rate_hz(self) -> float:
        """Rate of complete scans over the last ~1 s of arrivals [Hz] (0 before two)."""
        if len(self._scan_times) < 2 or self._scan_times[-1] <= self._scan_times[0]:
            return 0.0
        return (len(self._scan_times) - 1) / (self._scan_times[-1] - self._scan_times[0])

    @property
    def counters(self) -> LmsCounters:
        return LmsCounters(
            self._parser.counters.snapshot(),
            self._n_scans,
            self._n_rejected,
            self._n_overrun,
            self._n_status_errors,
            self._n_naks,
            replace(self.plausibility.counters),
        )

    def close(self) -> None:
        """Stop continuous output (and restore 9600 baud) if possible; close the port."""
        if self._port is not None:
            try:
                if self.streaming:
                    self._mode(stop_continuous_request(), "stop output", retries=1)
                self.streaming = False
                if self.restore_baud_on_close and self._line_baud != 9600:
                    self._mode(baud_request(9600), "restore 9600 baud", retries=1)
            except (DeviceTimeout, DeviceRefused, ProtocolError, ConnectionLost):
                pass
        self._close_port()

    # -- start-up steps ------------------------------------------------------------------
    def _connect(self) -> None:
        order = [9600] + [b for b in (self.baudrate, 38400, 19200, 500000) if b != 9600]
        tried = []
        for baud in dict.fromkeys(order):
            tried.append(baud)
            self._open_at(baud)
            reply = self._transact(
                status_request(), REPLY_STATUS, "status probe", retries=1, raise_timeout=False
            )
            if reply is not None:
                self.status = LmsStatus.from_bytes(reply.data)
                return
            self._close_port()
        c = self._parser.counters
        raise DeviceTimeout(
            f"{self.port_name}: no LMS answered a status request at "
            f"{', '.join(map(str, tried))} baud ({c.discarded_bytes} stray "
            f"bytes, {c.crc_errors} CRC errors)"
        )

    def _stop_output(self) -> None:
        self._mode(stop_continuous_request(), "stop output")
        self._events.clear()
        self._scans.clear()

    def _identify(self) -> None:
        t = self._transact(type_request(), REPLY_TYPE, "type request")
        self.type_string = t.data.decode("ascii", "replace").strip("\x00 \r\n")
        if not self.type_string.startswith("LMS2"):
            raise WrongDevice(
                f"{self.port_name}: the device reports type {self.type_string!r}, not an LMS 2xx"
            )
        s = self._transact(status_request(), REPLY_STATUS, "status request")
        self.status = LmsStatus.from_bytes(s.data)

    def _select_variant(self) -> None:
        st = self.status
        if (st.scan_angle_deg, st.resolution_cdeg) == self.variant:
            return
        r = self._transact(
            variant_request(*self.variant), REPLY_VARIANT, "variant", retries=1, reply_timeout_s=3.5
        )
        echo = struct.pack("<HH", *self.variant)
        if len(r.data) != 5 or r.data[0] != 1 or r.data[1:] != echo:
            raise DeviceRefused(
                f"{self.port_name}: variant {self.variant[0]}°/"
                f"{self.variant[1] / 100:g}° refused (reply {r.data.hex(' ')})"
            )
        self.status = replace(st, scan_angle_deg=self.variant[0], resolution_cdeg=self.variant[1])

    def _select_mm_units(self) -> None:
        r = self._transact(config_read_request(), REPLY_CONFIG_READ, "configuration read")
        cfg = LmsConfig.from_bytes(r.data)
        if cfg.units != 1:
            self._mode(installation_mode_request(), "installation mode")
            want = replace(cfg, units=1)
            w = self._transact(
                config_write_request(want),
                REPLY_CONFIG_WRITE,
                "configuration write",
                retries=1,
                reply_timeout_s=8.0,
            )
            if not w.data or w.data[0] != 1 or w.data[1:] != want.to_bytes():
                raise DeviceRefused(
                    f"{self.port_name}: configuration write (mm units) refused (reply {w.data[:8].hex(' ')}…)"
                )
            self._mode(stop_continuous_request(), "leave installation mode")
            cfg = want
        self.config = cfg

    def _switch_baud(self) -> None:
        if self._line_baud != self.baudrate:
            self._mode(baud_request(self.baudrate), f"switch to {self.baudrate} baud")
            self._open_at(self.baudrate)
            time.sleep(self.baud_switch_settle_s)
        s = self._transact(status_request(), REPLY_STATUS, f"status at {self.baudrate} baud")
        self.status = LmsStatus.from_bytes(s.data)
        if self.status.baudrate != self.baudrate:
            raise ProtocolError(
                f"{self.port_name}: the LMS reports {self.status.baudrate} baud "
                f"after the switch to {self.baudrate}"
            )

    def _start_output(self) -> None:
        n = value_count(*self.variant)
        if self.reflectivity_policy != "off":
            code = self._mode(range_reflectivity_request(1, n), "range + reflectivity output", check=False)
            if code == 0:
                self.reflectivity_enabled = True
                self.streaming = True
                return
            if self.reflectivity_policy == "required":
                raise DeviceRefused(
                    f"{self.port_name}: {self.type_string!r} refused range + "
                    f"reflectivity output (code {code})"
                )
        self._mode(continuous_all_request(), "continuous output")
        self.reflectivity_enabled = False
        self.streaming = True

    # -- request / reply -----------------------------------------------------------------
    def _open_at(self, baud: int) -> None:
        self._close_port()
        self._port = open_port(self.port_name, baud)
        self._line_baud = baud
        self._port.discard_input()
        self._parser.reset()
        self._parser.byte_time_s = 10.0 / baud
        self._events.clear()

    def _close_port(self) -> None:
        if self._port is not None:
            self._port.close()
        self._port = None
        self.streaming = False

    def _mode(self, telegram: bytes, what: str, *, retries: int = 1, check: bool = True) -> int:
        """Send a 0x20 request; return the A0 result byte (0 = accepted)."""
        r = self._transact(telegram, REPLY_MODE, what, retries=retries, reply_timeout_s=3.5)
        if not r.data:
            raise ProtocolError(f"{self.port_name}: {what}: empty 0xA0 reply")
        if check and r.data[0] != 0:
            raise DeviceRefused(f"{self.port_name}: {what} refused (0xA0 result {r.data[0]})")
        return r.data[0]

    def _transact(
        self,
        telegram: bytes,
        reply_command: int,
        what: str,
        *,
        retries: Optional[int] = None,
        reply_timeout_s: Optional[float] = None,
        raise_timeout: bool = True,
    ) -> Optional[Telegram]:
        """Send a request, wait for ACK, then for the reply with ``reply_command``."""
        if self._port is None:
            raise ProtocolError(f"{self.port_name}: not open")
        tries = self.retries if retries is None else retries
        # time to carry the largest telegram at this rate, plus the device's own delay
        line_s = (MAX_PAYLOAD + 6) * 10.0 / max(self._line_baud, 1)
        reply_timeout = (1.0 + line_s) if reply_timeout_s is None else reply_timeout_s + line_s
        nak_seen = False
        for attempt in range(tries):
            self._drain_events()
            self._port.write(telegram)
            self._parser.controls = True  # an ACK / NAK is due now, and only now
            try:
                got = self._await_ack(
                    time.monotonic() + self.ack_timeout_s + len(telegram) * 10.0 / max(self._line_baud, 1)
                )
            finally:
                self._parser.controls = False
            if got is None:
                continue
            if not got:
                nak_seen = True
                self._n_naks += 1
                time.sleep(0.03)  # TL §4.3: at least 30 ms after a NAK before resending
                continue
            r = self._await_reply(reply_command, time.monotonic() + reply_timeout)
            if r is not None:
                return r
            if not raise_timeout:
                return None
            raise DeviceTimeout(
                f"{self.port_name}: {what}: acknowledged, but no 0x"
                f"{reply_command:02X} reply within {reply_timeout:.1f} s"
            )
        if not raise_timeout:
            return None
        if nak_seen:
            raise DeviceRefused(f"{self.port_name}: {what}: the LMS answered NAK")
        raise DeviceTimeout(
            f"{self.port_name}: {what}: no ACK at {self._line_baud} baud after {tries} attempt(s)"
        )

    def _await_ack(self, deadline: float) -> Optional[bool]:
        while True:
            ev = self._next_event(deadline)
            if ev is None:
                return None
            if isinstance(ev, Control):
                return ev.is_ack

    def _await_reply(self, command: int, deadline: float) -> Optional[Telegram]:
        while True:
            ev = self._next_event(deadline)
            if ev is None:
                return None
            if isinstance(ev, Telegram):
                if ev.command == command:
                    return ev
                if ev.command == REPLY_INCORRECT:
                    raise DeviceRefused(
                        f"{self.port_name}: the LMS rejected the request as "
                        f"incorrect (0x92 {ev.data.hex(' ')})"
                    )

    def _drain_events(self) -> None:
        """Queue the scans among the buffered events and forget the rest (stale ACKs)."""
        while self._events:
            ev = self._events.popleft()
            if isinstance(ev, Telegram) and ev.command in (REPLY_VALUES, REPLY_RANGE_REFLECTIVITY):
                self._take_scan(ev)

    def _next_event(self, deadline: float) -> Optional[Union[Telegram, Control]]:
        """Next event (scans among them are also queued); ``None`` at the deadline."""
        while True:
            while self._events:
                ev = self._events.popleft()
                if isinstance(ev, Telegram) and ev.command in (REPLY_VALUES, REPLY_RANGE_REFLECTIVITY):
                    self._take_scan(ev)
                return ev
            now = time.monotonic()
            if now >= deadline:
                return None
            data, t = self._port.read(min(deadline - now, 0.02))
            if data:
                self._events.extend(self._parser.feed(data, t))
            else:
                pend = self._parser.pending_since
                if pend is not None:
                    stale = 0.05 + 1.5 * max(self._parser.pending_total, 16) * 10.0 / max(self._line_baud, 1)
                    if t - pend > stale:
                        self._events.extend(self._parser.expire())

    def scan_time(self, t_last_byte: float, telegram_bytes: int) -> float:
        """When the middle value of a scan was measured [s], from its telegram's arrival.

        The mirror turns at 75 Hz (TL p. 19) and sweeps the variant's field, the middle
        value half the field before the sweep ends; the telegram follows the sweep after
        ``output_delay_s`` and takes ``telegram_bytes`` · 10 bits at the line rate. For
        the 180° variant's 0xC4 telegram (560 bytes) at 500 kbaud: 3.3 + 11.2 ms before the last
        byte."""
        half_field_s = 0.5 * self.variant[0] / 360.0 / MIRROR_HZ
        line_s = telegram_bytes * 10.0 / max(self._line_baud, 1)
        return t_last_byte - line_s - self.output_delay_s - half_field_s

    def _take_scan(self, t: Telegram) -> None:
        try:
            raw = decode_b0(t.data, t.status) if t.command == REPLY_VALUES else decode_c4(t.data, t.status)
            n_bytes = HEADER_LEN + len(t.payload) + CRC_LEN
            scan = scan_from_raw(
                raw,
                t.t_monotonic,
                angle_deg=self.variant[0],
                resolution_cdeg=self.variant[1],
                units_mm=bool(self.config.units) if self.config else True,
                measuring_mode=self.config.measuring_mode if self.config else 0,
                t_scan=self.scan_time(t.t_monotonic, n_bytes),
            )
        except ProtocolError:
            self._n_rejected += 1
            return
        if status_severity(t.status) >= 3:
            self._n_status_errors += 1
        if self.plausibility.check(scan.ranges_m, scan.status) is not None:
            return  # counted by cause in plausibility.counters
        if len(self._scans) == self._scans.maxlen:
            self._n_overrun += 1
        self._scans.append(scan)
        self._scan_times.append(t.t_monotonic)
        self._n_scans += 1
