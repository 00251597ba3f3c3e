"""An emulated Pioneer P3-DX ARCOS server, on a pseudo-terminal or TCP (127.0.0.1:8101).

It speaks the packets of :mod:`ptinav.protocols.arcos` (P3OM = Pioneer 3 Operations Manual,
ch. 6):

- handshake: SYNC0 and SYNC1 are echoed, SYNC2 is answered with name, type and subtype
  (NUL-terminated); a SYNC out of sequence restarts the handshake (as ARCOS does);
- after the handshake command numbers 0, 1, 2 mean PULSE, OPEN, CLOSE; OPEN starts a
  standard SIP every ``sip_period_s`` (100 ms); CLOSE stops it and the motors and waits
  for a new handshake;
- ENABLE, VEL, RVEL, VEL2, STOP, E_STOP, SETV, SETRV, SETO and ENCODER act on the
  robot: motion commands reach the simulator through ``on_command(v_mps, omega_radps)``;
  E_STOP ("emergency stop, overrides deceleration", P3OM ch. 6) also calls
  ``on_estop()``, so that the simulated robot brakes hard rather than at its
  deceleration; SETA and SETRA are accepted and ignored (the simulator's robot has its
  own acceleration limits);
  SIPs (and, after ENCODER 1, encoder packets) are built from ``state()``;
- a watchdog (``watchdog_s``, 2 s as ARCOS's default) stops the motors when no client
  packet arrives for that long (checked at every SIP, so up to one SIP period late);
  ``on_watchdog(t_last_packet)`` says so; the next motion command moves the robot again.
  ARCOS has no client command that sets the watchdog (it is a FLASH parameter; CONFIGpac
  reports it), so neither has the emulator: ``watchdog_s`` stands for the FLASH value.

Without callbacks a built-in unicycle model integrates the commands, so the emulator is
useful on its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional, Sequence, Tuple, Union

from ptinav import p3dx_geometry as geometry
from ptinav.emulators.pty import DeviceEmulator, FaultConfig, Link, PtyLink, TcpLink
from ptinav.frames import wrap_pi, xy_in_frame
from ptinav.protocols import arcos as ar


@dataclass
class P3DXState:
    """Robot state the emulator reports (REP-103, SI units).

    Attributes
    ----------
    x_m, y_m, theta_rad : float
        Odometric pose [m, m, rad].
    v_left_mps, v_right_mps : float
        Wheel velocities [m/s].
    battery_v : float
        Battery voltage [V].
    stall_left, stall_right : bool
        Wheel stalls.
    left_travel_m, right_travel_m : float or None
        Accumulated wheel travel [m] for the encoder packets; None: the emulator
        integrates the wheel velocities itself.
    sonar_m : sequence of float
        Sonar ranges [m], disc 0 first (empty: no sonar block readings).
    omega_radps : float or None
        Turn rate [rad/s] for the SIP's ROTVEL; None: from the wheel speeds,
        ω = (v_r − v_l)/2 · DiffConvFactor (the wheel speeds should follow the same
        kinematic track, :func:`ptinav.p3dx_geometry.wheel_speeds`).
    """

    x_m: float = 0.0
    y_m: float = 0.0
    theta_rad: float = 0.0
    v_left_mps: float = 0.0
    v_right_mps: float = 0.0
    battery_v: float = 12.5
    stall_left: bool = False
    stall_right: bool = False
    left_travel_m: Optional[float] = None
    right_travel_m: Optional[float] = None
    sonar_m: Sequence[float] = ()
    omega_radps: Optional[float] = None


StateLike = Union[P3DXState, Tuple[float, ...]]


class UnicycleModel:
    """A robot that follows (v, ω) at once and integrates its pose (the default model)."""

    def __init__(self, params: ar.P3DXParams = ar.P3DXParams()) -> None:
        self.params = params
        self.state = P3DXState(left_travel_m=0.0, right_travel_m=0.0)
        self.v = 0.0
        self.omega = 0.0
        self._t: Optional[float] = None

    @property
    def kinematic_track_m(self) -> float:
        """2 / DiffConvFactor [m]: ω = (v_r − v_l)/2 · DiffConvFactor with mm/s."""
        return 2.0 / (self.params.diff_conv_factor * 1000.0)

    def on_command(self, v_mps: float, omega_radps: float) -> None:
        self.v, self.omega = v_mps, omega_radps

    def advance(self, now: float) -> P3DXState:
        s = self.state
        dt = 0.0 if self._t is None else max(0.0, now - self._t)
        self._t = now
        th_mid = s.theta_rad + 0.5 * self.omega * dt
        s.x_m += self.v * math.cos(th_mid) * dt
        s.y_m += self.v * math.sin(th_mid) * dt
        s.theta_rad = wrap_pi(s.theta_rad + self.omega * dt)
        s.v_left_mps, s.v_right_mps = geometry.wheel_speeds(self.v, self.omega, self.kinematic_track_m)
        s.omega_radps = self.omega
        s.left_travel_m += s.v_left_mps * dt
        s.right_travel_m += s.v_right_mps * dt
        return s


class P3DXEmulator(DeviceEmulator):
    """Serve an emulated P3-DX.

    Parameters
    ----------
    on_command : callable, optional
        ``on_command(v_mps, omega_radps)`` whenever the commanded motion changes (also
        on STOP, E_STOP, CLOSE, ENABLE 0 and watchdog stops). Called from the emulator
        thread.
    on_estop : callable, optional
        ``on_estop()`` on every E_STOP, after ``on_command(0, 0)``; the emergency lasts
        until the next motion command that is not a stop.
    on_watchdog : callable, optional
        ``on_watchdog(t_last_packet)`` when the watchdog stops the motors, after
        ``on_command(0, 0)``; the argument is the monotonic time of the last client packet.
    state : callable, optional
        ``state() -> P3DXState`` (or a tuple ``(x_m, y_m, theta_rad, v_left_mps,
        v_right_mps)``), read for every SIP. Without both callbacks, a
        :class:`UnicycleModel` stands in.
    link : PtyLink or TcpLink, optional
        Default: TCP on ``tcp_address`` if given, else a new pseudo-terminal.
    tcp_address : tuple, optional
        ``(host, port)`` to listen on, e.g. ``("127.0.0.1", 8101)``.
    symlink : str or Path, optional
        Stable path of a new pseudo-terminal.
    baud : int
        Serial rate the emulator listens at (115200); ARCOS autobauds, so any of
        9600 … 115200 is understood when ``autobaud``.
    name, robot_type, subtype : str
        The SYNC2 strings ("ptinav", "Pioneer", "p3dx-sh").
    params : P3DXParams
        Conversion factors used to build SIPs.
    sip_period_s : float
        SIP interval [s] (0.1).
    watchdog_s : float
        Stop the motors after this long without a client packet [s] (2.0).
    max_v_mps, max_omega_radps : float
        The robot's top speeds (2.2 m/s and 500°/s, ``p3dx-sh.p``); SETV / SETRV lower them.
    accel_mps2, rot_accel_radps2 : float
        The accelerations CONFIGpac reports (the ARCOS defaults, 0.3 m/s² and 100°/s²,
        :mod:`ptinav.p3dx_geometry`); SETA / SETRA do not change them.
    serial_number : str
        CONFIGpac's serial number ("EMULATED").
    faults : FaultConfig, optional
        Injected transmission faults.
    """

    def __init__(
        self,
        on_command: Optional[Callable[[float, float], None]] = None,
        state: Optional[Callable[[], StateLike]] = None,
        *,
        link: Optional[Link] = None,
        tcp_address: Optional[Tuple[str, int]] = None,
        symlink=None,
        baud: int = 115200,
        autobaud: bool = True,
        name: str = "ptinav",
        robot_type: str = "Pioneer",
        subtype: str = "p3dx-sh",
        params: ar.P3DXParams = ar.P3DXParams(),
        sip_period_s: float = 0.1,
        watchdog_s: float = 2.0,
        max_v_mps: float = 2.2,
        max_omega_radps: float = math.radians(500.0),
        faults: Optional[FaultConfig] = None,
        on_estop: Optional[Callable[[], None]] = None,
        on_watchdog: Optional[Callable[[float], None]] = None,
        accel_mps2: float = geometry.TRANS_ACCEL_MPS2,
        rot_accel_radps2: float = geometry.ROT_ACCEL_RADPS2,
        serial_number: str = "EMULATED",
    ) -> None:
        if not sip_period_s > 0 or not watchdog_s > 0:
            raise ValueError("sip_period_s, watchdog_s: must be positive")
        for label, value in (
            ("max_v_mps", max_v_mps),
            ("max_omega_radps", max_omega_radps),
            ("accel_mps2", accel_mps2),
            ("rot_accel_radps2", rot_accel_radps2),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{label}: must be finite and positive, got {value!r}")
        for label, text in (
            ("name", name),
            ("robot_type", robot_type),
            ("subtype", subtype),
            ("serial_number", serial_number),
        ):
            if not (str(text).isascii() and "\x00" not in str(text)):
                raise ValueError(f"{label}: must be ASCII without NUL bytes, got {text!r}")
        if link is None:
            link = TcpLink(*tcp_address) if tcp_address is not None else PtyLink(symlink, baud=baud)
        tcp = isinstance(link, TcpLink)
        super().__init__(
            link, baud=None if tcp else baud, faults=faults, pace=not tcp, check_baud=not tcp and not autobaud
        )
        self.autobaud = autobaud
        self.params = params
        self.name, self.robot_type, self.subtype = name, robot_type, subtype
        self.sip_period_s = float(sip_period_s)
        self.watchdog_s = float(watchdog_s)
        self.top_v_mps = float(max_v_mps)
        self.top_omega_radps = float(max_omega_radps)
        self.accel_mps2 = float(accel_mps2)
        self.rot_accel_radps2 = float(rot_accel_radps2)
        self.serial_number = str(serial_number)
        self.config_packets_sent = 0
        self.model: Optional[UnicycleModel] = None
        if on_command is None and state is None:
            self.model = UnicycleModel(params)
            on_command, state = self.model.on_command, None
        self._on_command = on_command
        self._on_estop = on_estop
        self._on_watchdog = on_watchdog
        self._state = state
        self._parser = ar.ArcosParser()
        self._reset_session()
        self.watchdog_trips = 0
        self.estops = 0
        self.packets_received = 0
        self.sips_sent = 0
        self.encoder_packets_sent = 0
        self.sessions = 0

    # -- session state ------------------------------------------------------------------
    def _reset_session(self) -> None:
        self.sync = 0  # handshake step expected next; 3 = connected
        self.opened = False
        self.motors_enabled = False
        self.encoder_stream = False
        self.v_max_mps = self.top_v_mps
        self.omega_max_radps = self.top_omega_radps
        self.v_cmd = 0.0
        self.omega_cmd = 0.0
        self.watchdog_stopped = False
        self._last_packet = 0.0
        self._next_sip = 0.0
        self._odom_origin = (0.0, 0.0, 0.0)
        self._travel = [0.0, 0.0]
        self._travel_t: Optional[float] = None

    @property
    def connected(self) -> bool:
        return self.sync >= 3

    def on_link_reset(self) -> None:
        self._parser.reset()
        self._command(0.0, 0.0)
        self._reset_session()

    # -- input --------------------------------------------------------------------------
    def on_bytes(self, data: bytes, now: float) -> None:
        if self.model is not None:
            self.model.advance(now)  # integrate the old command up to now
        for pkt in self._parser.feed(data, now):
            self.packets_received += 1
            self._last_packet = now
            self._handle(pkt.payload, now)

    def _handle(self, p: bytes, now: float) -> None:
        cmd = p[0]
        if self.sync < 3:
            if cmd == self.sync and cmd in (ar.SYNC0, ar.SYNC1):
                self.send(ar.command(cmd))
                self.sync += 1
            elif cmd == ar.SYNC2 and self.sync == 2:
                self.send(ar.build_packet(ar.build_sync2_reply(self.name, self.robot_type, self.subtype)))
                self.sync = 3
                self.sessions += 1
            elif cmd == ar.SYNC0:
                self.send(ar.command(ar.SYNC0))
                self.sync = 1
            else:
                self.sync = 0  # out of sequence: start again from SYNC0
            return
        arg = ar.parse_int_argument(p)
        if cmd == ar.PULSE:
            pass
        elif cmd == ar.OPEN:
            self.opened = True
            self._next_sip = now
        elif cmd == ar.CLOSE:
            self._command(0.0, 0.0)
            self._reset_session()
        elif cmd == ar.ENABLE and arg is not None:
            self.motors_enabled = arg != 0
            if not self.motors_enabled:
                self._command(0.0, 0.0)
        elif cmd == ar.SETV and arg is not None:
            self.v_max_mps = min(self.top_v_mps, abs(arg) / 1000.0)
        elif cmd == ar.SETRV and arg is not None:
            self.omega_max_radps = min(self.top_omega_radps, math.radians(abs(arg)))
        elif cmd == ar.VEL and arg is not None:
            self._command(arg / 1000.0, self.omega_cmd)
        elif cmd == ar.RVEL and arg is not None:
            self._command(self.v_cmd, math.radians(arg))
        elif cmd == ar.VEL2 and len(p) >= 4 and p[1] in (ar.ARG_POSITIVE, ar.ARG_NEGATIVE):
            right = _s8(p[2]) * self.params.vel2_divisor
            left = _s8(p[3]) * self.params.vel2_divisor
            v = (left + right) / 2.0 / 1000.0
            w = (right - left) / 2.0 * self.params.diff_conv_factor
            self._command(v, w)
        elif cmd == ar.STOP:
            self._command(0.0, 0.0)
        elif cmd == ar.ESTOP:
            self._command(0.0, 0.0)
            self.estops += 1
            if self._on_estop is not None:
                self._on_estop()
        elif cmd == ar.ENCODER and arg is not None:
            self.encoder_stream = arg > 0
        elif cmd == ar.CONFIG:
            self.send(ar.build_packet(ar.build_config_packet(self.arcos_config())))
            self.config_packets_sent += 1
        elif cmd == ar.SETO:
            s = self._read_state(now)
            self._odom_origin = (s.x_m, s.y_m, s.theta_rad)

    def _command(self, v: float, w: float) -> None:
        v = max(-self.v_max_mps, min(self.v_max_mps, v))
        w = max(-self.omega_max_radps, min(self.omega_max_radps, w))
        if not self.motors_enabled:
            v = w = 0.0
        changed = (v, w) != (self.v_cmd, self.omega_cmd)
        self.v_cmd, self.omega_cmd = v, w
        if v or w:
            self.watchdog_stopped = False
        if changed and self._on_command is not None:
            self._on_command(v, w)

    # -- output -------------------------------------------------------------------------
    def arcos_config(self) -> ar.ArcosConfig:
        """The CONFIGpac this emulator sends now (P3OM ch. 6): its own configuration in
        ARCOS units; unmodelled fields (PID gains, PWM, sonar, gyro) are 0. ``autobaud``
        is 0 because HOSTBAUD is not emulated (a client stays at its connect rate)."""

        def u16(value: float) -> int:  # ARCOS's unsigned fields hold 0 … 65535
            return max(0, min(0xFFFF, round(value)))

        deg = math.degrees
        baud = self.baud if self.baud is not None else 115200
        rot_acc, trans_acc = u16(deg(self.rot_accel_radps2)), u16(self.accel_mps2 * 1000)
        return ar.ArcosConfig(
            robot_type=self.robot_type,
            subtype=self.subtype,
            serial_number=self.serial_number,
            rot_vel_top=u16(deg(self.top_omega_radps)),
            trans_vel_top=u16(self.top_v_mps * 1000),
            rot_accel_top=rot_acc,
            trans_accel_top=trans_acc,
            name=self.name,
            sip_cycle_ms=min(255, round(self.sip_period_s * 1000)),
            host_baud=ar.BAUD_CODES.get(baud, 4),
            watchdog_ms=u16(self.watchdog_s * 1000),
            rot_vel_max=u16(deg(self.omega_max_radps)),
            trans_vel_max=u16(self.v_max_mps * 1000),
            rot_accel=rot_acc,
            rot_decel=rot_acc,
            trans_accel=trans_acc,
            trans_decel=trans_acc,
            ticks_mm=u16(self.params.ticks_per_m / 1000.0),
            firmware_version="ptinav",
        )

    def _read_state(self, now: float) -> P3DXState:
        if self.model is not None:
            return self.model.advance(now)
        s = self._state() if self._state is not None else P3DXState()
        if isinstance(s, P3DXState):
            return s
        return P3DXState(*s)

    def on_tick(self, now: float) -> float:
        if self.model is not None:
            self.model.advance(now)
        if not self.opened:
            return now + 0.05
        if (self.v_cmd or self.omega_cmd) and now - self._last_packet > self.watchdog_s:
            self._command(0.0, 0.0)  # ARCOS watchdog: no client packet in time
            self.watchdog_stopped = True
            self.watchdog_trips += 1
            if self._on_watchdog is not None:
                self._on_watchdog(self._last_packet)
        if now < self._next_sip:
            return self._next_sip
        self._next_sip = max(self._next_sip + self.sip_period_s, now)
        s = self._read_state(now)
        self.send(ar.build_packet(ar.build_sip(self._sip(s), self.params)))
        self.sips_sent += 1
        if self.encoder_stream:
            left, right = self._encoder_counts(s, now)
            self.send(ar.build_packet(ar.build_encoder_packet(left, right)))
            self.encoder_packets_sent += 1
        return self._next_sip

    def _sip(self, s: P3DXState) -> ar.Sip:
        ox, oy, oth = self._odom_origin
        x, y = xy_in_frame(s.x_m, s.y_m, ox, oy, oth)
        th = wrap_pi(s.theta_rad - oth)
        mm = 1000.0 / self.params.dist_conv_factor
        moving = abs(s.v_left_mps) + abs(s.v_right_mps) > 0.0005
        # ROTVEL (P3OM ch. 6, standard SIP): the turn rate; from the wheel speeds and
        # DiffConvFactor when the state does not give it, as ARIA computes it without ROTVEL
        rot = (
            s.omega_radps
            if s.omega_radps is not None
            else (s.v_right_mps - s.v_left_mps) * 1000.0 / 2.0 * self.params.diff_conv_factor
        )
        return ar.Sip(
            t_monotonic=0.0,
            moving=moving,
            x_raw=int(round(x * mm)) & 0x7FFF,
            y_raw=int(round(y * mm)) & 0x7FFF,
            x_m=x,
            y_m=y,
            theta_rad=th,
            v_left_mps=s.v_left_mps,
            v_right_mps=s.v_right_mps,
            battery_v=s.battery_v,
            stall_left=s.stall_left,
            stall_right=s.stall_right,
            flags=(0x01 if self.motors_enabled else 0),
            sonar=tuple((i, r) for i, r in enumerate(s.sonar_m)),
            grip_state=0,
            anport=0,
            analog=0,
            digin=0,
            digout=0,
            battery_x10_v=s.battery_v,
            charge_state=0,
            rot_vel_radps=rot,
            fault_flags=0,
        )

    def _encoder_counts(self, s: P3DXState, now: float) -> Tuple[int, int]:
        if s.left_travel_m is not None and s.right_travel_m is not None:
            left, right = s.left_travel_m, s.right_travel_m
        else:
            dt = 0.0 if self._travel_t is None else now - self._travel_t
            self._travel[0] += s.v_left_mps * dt
            self._travel[1] += s.v_right_mps * dt
            left, right = self._travel
        self._travel_t = now
        k = self.params.ticks_per_m
        return int(round(left * k)), int(round(right * k))


DEFAULT_TCP_ADDRESS = ("127.0.0.1", 8101)  #: where Pioneer simulators listen


def serve_tcp(
    host: str = DEFAULT_TCP_ADDRESS[0], port: int = DEFAULT_TCP_ADDRESS[1], **kwargs
) -> P3DXEmulator:
    """A :class:`P3DXEmulator` listening on TCP (127.0.0.1:8101 by default)."""
    return P3DXEmulator(tcp_address=(host, port), **kwargs)


def _s8(b: int) -> int:
    return b - 256 if b > 127 else b
