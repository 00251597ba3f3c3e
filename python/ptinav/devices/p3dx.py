"""Pioneer P3-DX driver: ARCOS handshake, keep-alive, velocity commands and the SIP and
encoder streams, over a serial port or TCP (docs/devices.md, "Driver (`P3DX`)").

The packets, checksum, SIP and encoder decoding and the conversion factors are the
codec's (:mod:`ptinav.protocols.arcos`, after the *Pioneer 3 Operations Manual*, P3OM,
ch. 6); this module does the I/O: it opens the port (:mod:`ptinav.devices.clock`), runs
the SYNC0–SYNC2 handshake, sends PULSE from a keep-alive thread within the server's
watchdog, clamps commands to the robot's :class:`VelocityLimits`, and stamps packets.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Deque, Optional, Sequence, Tuple

from ptinav.devices.clock import TimedPort, open_port
from ptinav.devices.errors import ConnectionLost, DeviceTimeout, ProtocolError, WrongDevice
from ptinav.protocols.arcos import (
    CLOSE,
    CONFIG,
    CONFIG_PACKET,
    ENABLE,
    ENCODER,
    ENCODER_PACKET,
    ESTOP,
    OPEN,
    PULSE,
    RVEL,
    SETRV,
    SETV,
    SIP_MOVING,
    SIP_STOPPED,
    STOP,
    SYNC0,
    SYNC1,
    SYNC2,
    VEL,
    ArcosConfig,
    ArcosParser,
    EncoderPlausibility,
    Odometry,
    P3DXParams,
    Packet,
    PacketCounters,
    Sip,
    command,
    command_int,
    encoder_increment,
    parse_config_packet,
    parse_encoder_packet,
    parse_sip,
    sync2_strings,
)


@dataclass(frozen=True)
class EncoderReading:
    """One encoder packet, with the increment since the previous one.

    Attributes
    ----------
    t_monotonic : float
        Arrival time [s].
    left_ticks, right_ticks : int
        Raw counts.
    d_left_ticks, d_right_ticks : int
        Increments since the previous packet (32-bit wrap handled; 0 for the first).
    d_left_m, d_right_m : float
        Increments as wheel travel [m] (ticks / ``ticks_per_m``).
    """

    t_monotonic: float
    left_ticks: int
    right_ticks: int
    d_left_ticks: int
    d_right_ticks: int
    d_left_m: float
    d_right_m: float


@dataclass(frozen=True)
class VelocityLimits:
    """Largest commands the driver sends (required: the robot's safe envelope).

    Attributes
    ----------
    max_v_mps : float
        Largest |linear velocity| [m/s].
    max_omega_radps : float
        Largest |rotation rate| [rad/s].
    """

    max_v_mps: float
    max_omega_radps: float

    def __post_init__(self) -> None:
        for name in ("max_v_mps", "max_omega_radps"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"VelocityLimits.{name}: must be finite and positive, got {v}")


@dataclass(frozen=True)
class P3DXCounters:
    """Link statistics of a :class:`P3DX`: parser counters, SIPs, encoder packets, other."""

    link: PacketCounters
    sips: int
    encoder_packets: int
    other_packets: int
    malformed: int
    implausible_encoder: int = 0  #: checksum-valid ENCODERpacs with a step no wheel can turn


# --------------------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------------------
#: Shortest keep-alive period the driver lowers PULSE to for a short server watchdog [s]
#: (at most 20 PULSEs a second).
MIN_PULSE_PERIOD_S = 0.05


class P3DX:
    """Driver of a Pioneer P3-DX running ARCOS, over a serial port or TCP (docs/devices.md).

    :meth:`open` runs the handshake (SYNC0, SYNC1, SYNC2 with their echoes; the SYNC2
    reply names the robot), checks the subtype, asks for the server's configuration
    (CONFIG 1, as ARIA does after SYNC2), sends OPEN, the speed limits (SETV, SETRV),
    ENABLE 1 and ENCODER 1, and waits for the first SIP (and up to ``config_timeout_s``
    more for the CONFIGpac). A keep-alive thread sends PULSE whenever nothing else was
    sent for ``pulse_period_s``, so the server's watchdog (2 s by default in ARCOS) does
    not stop the motors.

    The watchdog itself cannot be set by a client: ARCOS has no command for it (ARIA's
    command set, ``ArCommands``, has none; P3OM ch. 6 lists PULSE only to reset it); it
    is a FLASH parameter (P3OM ch. 7, the ARCOScf parameters) that CONFIGpac reports as
    ``Watchdog`` [ms]. The driver reads it (:attr:`watchdog_s`, :meth:`server_info`) and
    sends PULSE at most every half of it, so that a shorter FLASH watchdog never stops a
    client that is alive.

    Parameters
    ----------
    port : str
        Serial device path, or ``socket://127.0.0.1:8101`` for a TCP server.
    limits : VelocityLimits
        Commands beyond these are clamped; required.
    baudrate : int
        Serial rate [bit/s] (115200; ignored for TCP).
    params : P3DXParams
        Conversion factors (defaults for the P3-DX).
    accepted_subtypes : sequence of str
        Subtype prefixes accepted from the SYNC2 reply (case-insensitive; "p3dx").
    sync_timeout_s : float
        Wait for each handshake echo [s].
    sync_attempts : int
        Handshake attempts before :class:`DeviceTimeout`.
    pulse_period_s : float or None
        Keep-alive period [s]; None: no thread (call :meth:`pulse` yourself).
    encoders : bool
        Ask for encoder packets (ENCODER 1).
    max_queued : int
        SIPs / encoder readings kept for the ``read_*`` methods.
    config_timeout_s : float
        Wait for the CONFIGpac after the first SIP [s] (1.0, ARIA's wait); a server that
        sends none (an older ARCOS) leaves :attr:`server_config` None.
    """

    def __init__(
        self,
        port: str,
        limits: VelocityLimits,
        *,
        baudrate: int = 115200,
        params: P3DXParams = P3DXParams(),
        accepted_subtypes: Sequence[str] = ("p3dx",),
        sync_timeout_s: float = 0.5,
        sync_attempts: int = 5,
        pulse_period_s: Optional[float] = 0.5,
        encoders: bool = True,
        max_queued: int = 64,
        config_timeout_s: float = 1.0,
    ) -> None:
        if not isinstance(limits, VelocityLimits):
            raise ValueError("limits: expected a VelocityLimits (the robot's speed envelope)")
        if pulse_period_s is not None and not pulse_period_s > 0:
            raise ValueError("pulse_period_s: must be positive or None")
        if not sync_timeout_s > 0 or int(sync_attempts) < 1:
            raise ValueError("sync_timeout_s, sync_attempts: must be positive")
        if not (math.isfinite(config_timeout_s) and config_timeout_s >= 0):
            raise ValueError("config_timeout_s: must be finite and zero or positive")
        self.config_timeout_s = float(config_timeout_s)
        #: the server's CONFIGpac read at :meth:`open` (None: it sent none)
        self.server_config: Optional[ArcosConfig] = None
        self.port_name = port
        self.limits = limits
        self.baudrate = int(baudrate)
        self.params = params
        self.accepted_subtypes = tuple(s.lower() for s in accepted_subtypes)
        self.sync_timeout_s = float(sync_timeout_s)
        self.sync_attempts = int(sync_attempts)
        self.pulse_period_s = pulse_period_s
        self.encoders = bool(encoders)
        self._port: Optional[TimedPort] = None
        self._parser = ArcosParser()
        self._packets: Deque[Packet] = deque()
        self._sips: Deque[Sip] = deque(maxlen=int(max_queued))
        self._encoder: Deque[EncoderReading] = deque(maxlen=int(max_queued))
        self._last_enc: Optional[Tuple[int, int]] = None
        self._enc_check = EncoderPlausibility(self.params)
        self.odometry = Odometry()
        self._n_sips = self._n_enc = self._n_other = self._n_bad = 0
        self._write_lock = threading.Lock()
        self._last_write = 0.0
        self._pulse_stop = threading.Event()
        self._pulse_thread: Optional[threading.Thread] = None
        self.pulse_error: Optional[BaseException] = None
        self.robot_name = self.robot_type = self.robot_subtype = ""
        self.is_open = False
        self.last_command: Tuple[float, float] = (0.0, 0.0)

    def __enter__(self) -> "P3DX":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- connection ------------------------------------------------------------------
    def open(self) -> "P3DX":
        """Connect, handshake and start the robot's SIP (and encoder) stream.

        Raises
        ------
        PortNotFound
            The port or address does not exist.
        DeviceTimeout
            No handshake echo, or no SIP after OPEN.
        WrongDevice
            The robot's subtype is not an accepted one (e.g. not a P3-DX).
        """
        self.close()
        self._port = open_port(self.port_name, self.baudrate)
        self._parser.byte_time_s = 0.0 if "://" in self.port_name else 10.0 / self.baudrate
        self.server_config = None
        try:
            self._handshake()
            self._write(command_int(CONFIG, 1))
            self._write(command(OPEN))
            self._write(command_int(SETV, int(round(self.limits.max_v_mps * 1000.0))))
            self._write(command_int(SETRV, int(round(math.degrees(self.limits.max_omega_radps)))))
            self._write(command_int(ENABLE, 1))
            if self.encoders:
                self._write(command_int(ENCODER, 1))
            self.read_sip(timeout_s=2.0)
            deadline = time.monotonic() + self.config_timeout_s
            while self.server_config is None and self._next_packet(deadline) is not None:
                pass
        except BaseException:
            self._port.close()
            self._port = None
            raise
        self.is_open = True
        if self.pulse_period_s is not None:
            self._pulse_stop.clear()
            self._pulse_thread = threading.Thread(
                target=self._pulse_loop, args=(self.effective_pulse_period_s,), name="P3DX-pulse", daemon=True
            )
            self._pulse_thread.start()
        return self

    def _handshake(self) -> None:
        for attempt in range(self.sync_attempts):
            got = self._sync_step(SYNC0)
            if got is None:
                if self._saw_sips():
                    # a previous client left the robot open: close it first (as ARIA does)
                    self._write(command(CLOSE))
                    time.sleep(0.1)
                continue
            if self._sync_step(SYNC1) is None:
                continue
            reply = self._sync_step(SYNC2)
            if reply is None:
                continue
            self.robot_name, self.robot_type, self.robot_subtype = sync2_strings(reply.payload)
            sub = self.robot_subtype.lower()
            if not any(sub.startswith(a) for a in self.accepted_subtypes):
                self._write(command(CLOSE))
                raise WrongDevice(
                    f"{self.port_name}: the robot reports {self.robot_type!r} "
                    f"subtype {self.robot_subtype!r}, not one of "
                    f"{list(self.accepted_subtypes)}"
                )
            return
        c = self._parser.counters
        raise DeviceTimeout(
            f"{self.port_name}: no ARCOS handshake echo after "
            f"{self.sync_attempts} attempts ({c.packets} packets, "
            f"{c.discarded_bytes} stray bytes)"
        )

    def _saw_sips(self) -> bool:
        return self._n_sips > 0

    def _sync_step(self, n: int) -> Optional[Packet]:
        self._write(command(n))
        deadline = time.monotonic() + self.sync_timeout_s
        while True:
            pkt = self._next_packet(deadline)
            if pkt is None:
                return None
            if pkt.payload[0] == n and (n == SYNC2 or len(pkt.payload) == 1):
                return pkt

    def close(self) -> None:
        """Stop the motors, stop the encoder stream, send CLOSE, close the port."""
        self._pulse_stop.set()
        if self._pulse_thread is not None:
            self._pulse_thread.join(2.0)
            self._pulse_thread = None
        if self._port is not None:
            if self.is_open:
                try:
                    self._write(command(STOP))
                    self._write(command_int(ENCODER, 0))
                    self._write(command(CLOSE))
                except ConnectionLost:
                    pass
            self._port.close()
            self._port = None
        self.is_open = False

    # -- commands --------------------------------------------------------------------
    def set_velocity(self, v_mps: float, omega_radps: float) -> Tuple[float, float]:
        """Command linear and rotational velocity (VEL [mm/s] and RVEL [deg/s]).

        Values are clamped to ``limits`` and rounded to the protocol's units.

        Returns
        -------
        tuple of float
            The (v [m/s], ω [rad/s]) actually sent.
        """
        v, w = float(v_mps), float(omega_radps)
        if not (math.isfinite(v) and math.isfinite(w)):
            raise ValueError(f"v_mps, omega_radps: must be finite, got {v_mps}, {omega_radps}")
        lim = self.limits
        v = max(-lim.max_v_mps, min(lim.max_v_mps, v))
        w = max(-lim.max_omega_radps, min(lim.max_omega_radps, w))
        v_mm = int(round(v * 1000.0))
        w_deg = int(round(math.degrees(w)))
        # rounding to whole deg/s must not step over the limit
        while abs(math.radians(w_deg)) > lim.max_omega_radps + 1e-12:
            w_deg -= 1 if w_deg > 0 else -1
        self._write(command_int(VEL, v_mm) + command_int(RVEL, w_deg))
        self.last_command = (v_mm / 1000.0, math.radians(w_deg))
        return self.last_command

    def stop(self) -> None:
        """STOP: both wheels to zero at the robot's configured deceleration; the motors
        stay enabled."""
        self._write(command(STOP))
        self.last_command = (0.0, 0.0)

    def emergency_stop(self) -> None:
        """E_STOP: both wheels to zero as abruptly as the controller can (it "overrides
        deceleration", P3OM ch. 6). The motors stay enabled and the next VEL / RVEL
        moves the robot again."""
        self._write(command(ESTOP))
        self.last_command = (0.0, 0.0)

    def pulse(self) -> None:
        """PULSE: keep the server's watchdog from stopping the robot."""
        self._write(command(PULSE))

    @property
    def watchdog_s(self) -> Optional[float]:
        """The server's communication watchdog from its CONFIGpac [s] (None: unknown)."""
        if self.server_config is None:
            return None
        return self.server_config.watchdog_ms / 1000.0

    @property
    def effective_pulse_period_s(self) -> Optional[float]:
        """The keep-alive period used: ``pulse_period_s``, but at most half the server's
        watchdog when it reports one, and never below :data:`MIN_PULSE_PERIOD_S` (a
        CONFIGpac claiming a watchdog of a few ms must not turn PULSE into a flood) [s]."""
        if self.pulse_period_s is None:
            return None
        period = float(self.pulse_period_s)
        wd = self.watchdog_s
        if wd is not None and wd > 0:
            period = max(min(period, wd / 2.0), min(period, MIN_PULSE_PERIOD_S))
        return period

    def server_info(self) -> dict:
        """What the server reported of itself at :meth:`open` (for the run's metrics):
        robot name, type and subtype, and from its CONFIGpac (None without one) the
        watchdog [s], SIP period [s], serial number and firmware version; and the
        keep-alive period in use [s]."""
        c = self.server_config
        return {
            "name": self.robot_name,
            "type": self.robot_type,
            "subtype": self.robot_subtype,
            "watchdog_s": self.watchdog_s,
            "sip_cycle_s": None if c is None else c.sip_cycle_ms / 1000.0,
            "serial_number": None if c is None else c.serial_number,
            "firmware_version": None if c is None else c.firmware_version,
            "pulse_period_s": self.effective_pulse_period_s,
        }

    def _pulse_loop(self, period: float) -> None:
        try:
            while not self._pulse_stop.wait(period / 4.0):
                if time.monotonic() - self._last_write >= period:
                    self.pulse()
        except BaseException as exc:  # the port went away; reads will report it
            self.pulse_error = exc

    def _write(self, data: bytes) -> None:
        if self._port is None:
            raise ProtocolError(f"{self.port_name}: not open")
        with self._write_lock:
            self._port.write(data)
            self._last_write = time.monotonic()

    # -- input -----------------------------------------------------------------------
    def read_sip(self, timeout_s: float = 0.2) -> Sip:
        """The oldest SIP not yet read, waiting up to ``timeout_s`` [s]."""
        deadline = time.monotonic() + max(0.0, float(timeout_s))
        while not self._sips:
            if self._next_packet(deadline) is None:
                raise DeviceTimeout(f"{self.port_name}: no SIP within {timeout_s:g} s")
        return self._sips.popleft()

    def read_encoders(self, timeout_s: float = 0.2) -> EncoderReading:
        """The oldest encoder reading not yet read, waiting up to ``timeout_s`` [s]."""
        deadline = time.monotonic() + max(0.0, float(timeout_s))
        while not self._encoder:
            if self._next_packet(deadline) is None:
                raise DeviceTimeout(f"{self.port_name}: no encoder packet within {timeout_s:g} s")
        return self._encoder.popleft()

    def poll(self, timeout_s: float = 0.0) -> None:
        """Read and decode whatever arrives within ``timeout_s`` [s]."""
        deadline = time.monotonic() + max(0.0, float(timeout_s))
        while self._next_packet(deadline) is not None:
            pass

    @property
    def counters(self) -> P3DXCounters:
        return P3DXCounters(
            self._parser.counters.snapshot(),
            self._n_sips,
            self._n_enc,
            self._n_other,
            self._n_bad,
            self._enc_check.rejected,
        )

    def _next_packet(self, deadline: float) -> Optional[Packet]:
        if self._port is None:
            raise ProtocolError(f"{self.port_name}: not open")
        while True:
            if self._packets:
                pkt = self._packets.popleft()
                self._dispatch(pkt)
                return pkt
            now = time.monotonic()
            if now >= deadline:
                return None
            data, t = self._port.read(min(deadline - now, 0.02))
            if data:
                self._packets.extend(self._parser.feed(data, t))
            elif self._parser.pending_since is not None and t - self._parser.pending_since > 0.1:
                self._packets.extend(self._parser.expire())

    def _dispatch(self, pkt: Packet) -> None:
        kind = pkt.payload[0]
        try:
            if kind in (SIP_STOPPED, SIP_MOVING):
                sip = parse_sip(pkt.payload, pkt.t_monotonic, self.params)
                self.odometry.update(sip, self.params)
                self._sips.append(sip)
                self._n_sips += 1
            elif kind == CONFIG_PACKET:
                self.server_config = parse_config_packet(pkt.payload)
                self._n_other += 1
            elif kind == ENCODER_PACKET:
                left, right = parse_encoder_packet(pkt.payload)
                ref = self._enc_check.check(left, right, pkt.t_monotonic)
                if ref is None:
                    return  # implausible: counted by the check
                dl = encoder_increment(ref[0], left)
                dr = encoder_increment(ref[1], right)
                self._last_enc = (left, right)
                k = self.params.ticks_per_m
                self._encoder.append(EncoderReading(pkt.t_monotonic, left, right, dl, dr, dl / k, dr / k))
                self._n_enc += 1
            else:
                self._n_other += 1
        except ProtocolError:
            self._n_bad += 1
