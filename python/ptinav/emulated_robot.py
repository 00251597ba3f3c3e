"""A simulated robot behind the three emulated devices (``ptinav emulate``; docs/robot.md).

The world is the :class:`ptinav.sim.Terrain`, the :class:`ptinav.sim.P3dxModel` and the
:class:`ptinav.sim.Lms200Model`. Each simulation step advances the robot in real time
with the last velocity command the P3-DX emulator passed on, casts one LMS 200 scan whose
180° sweep ends at the step's end, and publishes the scan, the gyro's body rates and the
robot state. While the LMS streams, its emulator takes the steps itself, at each of its
75 Hz ticks, so that every telegram starts as its sweep ends, as the device's do (the
driver dates a scan from that: docs/devices.md); a simulation thread takes over whenever
the LMS has not stepped for 1.5 scan periods (before streaming starts, during a stall,
while its port is closed). The emulators read what was published last, under a lock:

- the LMS 200 emulator (pseudo-terminal, booting at 9600 baud) streams at 75 Hz;
- the VG700M emulator (pseudo-terminal, 38400 baud) sends the newest body rates at 100 Hz;
- the P3-DX emulator (a pseudo-terminal, and optionally TCP, by default 127.0.0.1:8101)
  builds SIPs and encoder packets from the newest state and hands the commands it
  receives to the simulation.

Faults (:class:`FaultPlan`) start when the robot first moves, i.e. after the navigator's
clean start-up: bit flips and dropped bytes on the chosen devices, a laser stall, the
laser port closing and reopening. Everything the robot was told and did is kept in
:class:`WorldLog` (monotonic time stamps, the clock of the drivers on this machine).

This module is the glue between two packages that know nothing of each other: the
simulator (:mod:`ptinav.sim`) and the emulated devices (:mod:`ptinav.emulators`, which
take their data from callbacks). It therefore lives beside them, not inside either
(docs/devices.md, "Layout").
"""

from __future__ import annotations

import csv
import json
import math
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import List, Optional, Tuple, Union

import numpy as np

from ptinav.core import Pose
from ptinav.emulators.gyro import VG700Emulator
from ptinav.emulators.lms200 import LMS200Emulator, lms_model
from ptinav.emulators.p3dx import P3DXEmulator, P3DXState
from ptinav.emulators.pty import FaultConfig
from ptinav.frames import gravity_in_body
from ptinav.p3dx_geometry import diff_conv_factor, wheel_speeds
from ptinav.protocols.arcos import P3DXParams
from ptinav.protocols.vg700 import R_FRD_TO_FLU
from ptinav.sim.lidar import LMS_N_BEAMS, Lms200Model, pose_between
from ptinav.sim.robot import NavFrame, P3dxModel
from ptinav.sim.scenario import Scenario
from ptinav.sim.terrain import Terrain

DEVICES = ("lms", "gyro", "robot")

#: The LMS model ``ptinav emulate`` presents by default: one with reflectivity output.
DEFAULT_LMS_VARIANT = "291-S14"

#: Longest step the simulation takes at once [s] (after a hiccup of the machine).
MAX_STEP_S = 0.1


@dataclass(frozen=True)
class FaultPlan:
    """Faults injected into the emulated devices; times count from the robot's first
    motion command [s].

    Attributes
    ----------
    bit_flip_rate : float
        Probability per sent byte of one flipped bit, on ``devices`` (0 … 1).
    drop_rate : float
        Probability per sent byte that it is lost, on ``devices`` (0 … 1).
    devices : tuple of str
        Which devices the bit flips and drops hit (``"lms"``, ``"gyro"``, ``"robot"``).
    laser_stall : (float, float) or None
        (start, duration) of a laser stall [s]: the LMS sends nothing, ignores input.
    laser_reopen_at_s : float or None
        When the laser's port closes (the driver's reads fail) [s].
    laser_reopen_downtime_s : float
        How long it stays closed before it reopens at the same path [s].
    seed : int
        Seed of the fault generators.
    """

    bit_flip_rate: float = 0.0
    drop_rate: float = 0.0
    devices: Tuple[str, ...] = DEVICES
    laser_stall: Optional[Tuple[float, float]] = None
    laser_reopen_at_s: Optional[float] = None
    laser_reopen_downtime_s: float = 0.3
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("bit_flip_rate", "drop_rate"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ValueError(f"FaultPlan.{name}: must lie in [0, 1], got {v!r}")
        object.__setattr__(self, "devices", tuple(self.devices))
        for d in self.devices:
            if d not in DEVICES:
                raise ValueError(f"FaultPlan.devices: unknown device {d!r} (known: {', '.join(DEVICES)})")
        if self.laser_stall is not None:
            start, length = (float(v) for v in self.laser_stall)
            if not (math.isfinite(start) and start >= 0.0 and math.isfinite(length) and length > 0.0):
                raise ValueError("FaultPlan.laser_stall: needs start >= 0 and duration > 0 [s]")
            object.__setattr__(self, "laser_stall", (start, length))
        if self.laser_reopen_at_s is not None and not (
            math.isfinite(self.laser_reopen_at_s) and self.laser_reopen_at_s >= 0.0
        ):
            raise ValueError("FaultPlan.laser_reopen_at_s: must be >= 0 [s]")
        if not (math.isfinite(self.laser_reopen_downtime_s) and self.laser_reopen_downtime_s > 0.0):
            raise ValueError("FaultPlan.laser_reopen_downtime_s: must be > 0 [s]")

    @property
    def any(self) -> bool:
        return bool(
            self.bit_flip_rate or self.drop_rate or self.laser_stall or self.laser_reopen_at_s is not None
        )


@dataclass
class WorldLog:
    """What the simulated robot was told and did (monotonic time, the drivers' clock).

    Attributes
    ----------
    commands : list of (t, v, omega)
        Every command the P3-DX emulator passed to the robot [s, m/s, rad/s].
    states : list of (t, t_sim, x, y, z, yaw, v, omega)
        The robot after every simulation step: true pose in the navigation frame
        [m, rad] and actual speed and turn rate [m/s, rad/s].
    events : list of dict
        ``first_motion``, ``faults_on``, ``laser_stall`` (``start``, ``end``),
        ``laser_reopen`` (``closed``, ``reopened``), ``estop`` (an E_STOP reached the
        robot, which brakes at ``P3dxParams.estop_decel_m_s2`` until the next motion
        command), ``watchdog`` (the P3-DX emulator's communication watchdog stopped the
        motors: no client packet since ``last_packet``), ``robot_event`` (collision,
        stall, tip-over).
    """

    commands: List[tuple] = field(default_factory=list)
    states: List[tuple] = field(default_factory=list)
    events: List[dict] = field(default_factory=list)

    def event(self, kind: str) -> Optional[dict]:
        """The first event of a kind, or None."""
        return next((e for e in self.events if e["event"] == kind), None)

    def write(self, out_dir: Union[str, Path]) -> List[Path]:
        """``emulator_commands.csv``, ``emulator_states.csv``, ``emulator_events.json``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        for name, header, rows in (
            ("emulator_commands.csv", ("t", "v", "omega"), self.commands),
            ("emulator_states.csv", ("t", "t_sim", "x", "y", "z", "yaw", "v", "omega"), self.states),
        ):
            p = out / name
            with p.open("w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh)
                w.writerow(header)
                w.writerows([[repr(float(x)) for x in row] for row in rows])
            paths.append(p)
        p = out / "emulator_events.json"
        p.write_text(json.dumps(self.events, indent=2) + "\n", encoding="utf-8")
        paths.append(p)
        return paths


class EmulatedRobot:
    """The LMS 200, VG700M and P3-DX emulators, fed by one simulation of a scenario.

    Parameters
    ----------
    scenario : Scenario
        The world, the start pose and the goal.
    port_dir : str or Path
        Directory for the stable symlinks ``lms``, ``gyro`` and ``robot`` to the
        pseudo-terminals (created if needed).
    tcp_port : int or None
        Also serve the P3-DX on TCP at this port (8101; 0 picks a free one; None: no TCP).
    tcp_host : str
        Address to listen on (loopback).
    faults : FaultPlan
        Faults to inject once the robot moves.
    seed : int, optional
        Seed of the sensor noise (default: the scenario's ``world.seed``).
    lms_variant : str
        Which LMS 2xx the laser presents itself as (:data:`ptinav.emulators.lms200.LMS_MODELS`):
        "291-S14" by default, a model with the range + reflectivity output the navigator
        asks for; "200-30106" sends ranges only.
    lms_real_time_indices : bool
        The laser powers up with real-time indices on (availability bit 1).
    """

    def __init__(
        self,
        scenario: Scenario,
        port_dir: Union[str, Path],
        *,
        tcp_port: Optional[int] = 8101,
        tcp_host: str = "127.0.0.1",
        faults: FaultPlan = FaultPlan(),
        seed: Optional[int] = None,
        lms_variant: str = DEFAULT_LMS_VARIANT,
        lms_real_time_indices: bool = False,
    ) -> None:
        lms_model(lms_variant)  # a clear error before anything is opened
        if not isinstance(scenario, Scenario):
            raise ValueError("scenario: expected a ptinav.sim.Scenario")
        if not isinstance(faults, FaultPlan):
            raise ValueError("faults: expected a FaultPlan")
        self.scenario = scenario
        self.fault_plan = faults
        self.seed = scenario.world.seed if seed is None else int(seed)
        seeds = np.random.SeedSequence(self.seed).spawn(2)
        self.terrain = Terrain.from_scenario(scenario)
        self.robot = P3dxModel.from_scenario(self.terrain, scenario, seed=np.random.default_rng(seeds[0]))
        self.lidar = Lms200Model(
            self.terrain, params=scenario.lidar_params(), seed=np.random.default_rng(seeds[1])
        )
        # the robot loop's navigation frame: level, at the start's position and heading
        # (TaskParams.level_start, docs/navigator.md); its roll and pitch it measures
        self.frame = NavFrame.from_start(self.robot.true_pose, level=True)
        self.log = WorldLog()
        self._lock = threading.Lock()
        self._step_lock = threading.Lock()  # one simulation step at a time (two threads step)
        self._t_step = math.inf  # wall time the world has been simulated up to (set by start)
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._cmd = (0.0, 0.0)
        self._emergency = False  # an E_STOP holds until the next motion command
        self._first_motion: Optional[float] = None
        self._faults_done = {"on": False, "stall": False, "reopen": False}
        self._robot_event_logged = False
        self._publish(self.robot.true_pose, self.robot.v, self.robot.omega, None)
        # the gyro's rotation integral [rad] (sum of rate × sample period) at the end of the
        # last simulation step, the rate then, and what the gyro emulator has reported
        self._gyro_integral = np.zeros(3)
        self._gyro_integral_t: Optional[float] = None
        self._gyro_rate = np.zeros(3)
        self._gyro_reported: Optional[tuple] = None
        self._scan = (np.full(LMS_N_BEAMS, np.nan), np.zeros(LMS_N_BEAMS, dtype=np.uint8))

        d = Path(port_dir)
        d.mkdir(parents=True, exist_ok=True)
        self.port_dir = d
        self.lms_variant = lms_variant
        self.lms = LMS200Emulator(
            self._scan_at_tick,
            symlink=d / "lms",
            model=lms_variant,
            availability=0x02 if lms_real_time_indices else 0,
        )
        self.gyro = VG700Emulator(self._rates_source, accel_source=self._accel_source, symlink=d / "gyro")
        # the P3-DX emulators describe the simulated robot: DiffConvFactor from its kinematic
        # track, and its speed and acceleration limits in SETV / SETRV clamping and CONFIGpac
        rp = self.robot.params
        robot_kw = dict(
            on_estop=self._on_estop,
            on_watchdog=self._on_watchdog,
            params=P3DXParams(diff_conv_factor=diff_conv_factor(rp.kinematic_track_m)),
            max_v_mps=rp.max_speed_m_s,
            max_omega_radps=rp.max_turn_rate_rad_s,
            accel_mps2=rp.accel_m_s2,
            rot_accel_radps2=rp.turn_accel_rad_s2,
        )
        self.p3dx = P3DXEmulator(self._on_command, self._state_source, symlink=d / "robot", **robot_kw)
        self.p3dx_tcp: Optional[P3DXEmulator] = None
        if tcp_port is not None:
            try:
                self.p3dx_tcp = P3DXEmulator(
                    self._on_command, self._state_source, tcp_address=(tcp_host, int(tcp_port)), **robot_kw
                )
            except OSError as exc:
                for emu in (self.lms, self.gyro, self.p3dx):
                    emu.stop()
                raise OSError(exc.errno, f"TCP {tcp_host}:{tcp_port}: {exc.strerror}") from None
        gx, gy = scenario.goal.xy
        origin = self.frame.origin
        g = self.frame.to_nav(Pose(gx, gy, origin.z, 0.0, 0.0, 0.0))
        self.goal_nav = (g.x, g.y)

    # -- life cycle ------------------------------------------------------------------
    @property
    def emulators(self) -> list:
        return [e for e in (self.lms, self.gyro, self.p3dx, self.p3dx_tcp) if e is not None]

    @property
    def ports(self) -> dict:
        """What the drivers open: ``lms``, ``gyro``, ``robot`` (paths) and ``robot_tcp``."""
        out = {"lms": self.lms.port, "gyro": self.gyro.port, "robot": self.p3dx.port}
        if self.p3dx_tcp is not None:
            out["robot_tcp"] = self.p3dx_tcp.port
        return out

    def start(self) -> "EmulatedRobot":
        if self._thread is None:
            self._t_step = time.monotonic()
            for emu in self.emulators:
                emu.start()
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="ptinav-simulation", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
        for emu in self.emulators:
            emu.stop()

    def __enter__(self) -> "EmulatedRobot":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def raise_if_failed(self) -> None:
        """Re-raise an exception that ended an emulator's thread."""
        for emu in self.emulators:
            emu.raise_if_failed()

    # -- what the navigator needs to know ---------------------------------------------
    def robot_config(self, base=None, via_tcp: bool = False):
        """A :class:`ptinav.config.Config` pointing at these devices (``base`` with the
        ports, the mount the simulated LMS uses, the encoder scale the P3-DX emulator
        reports in and the steering's goal tolerance set to the scenario's: the navigator
        stops at ``TaskParams.goal_margin`` of it)."""
        from ptinav.config import Config

        base = base if base is not None else Config()
        robot_port = self.p3dx_tcp.port if (via_tcp and self.p3dx_tcp is not None) else self.p3dx.port
        tolerance = self.scenario.goal.tolerance
        return base.replace(
            lms={"port": self.lms.port, "baud": 500000},
            gyro={"port": self.gyro.port},
            robot={"port": robot_port, "ticks_per_m": self.p3dx.params.ticks_per_m},
            mount=asdict(self.lidar.mount),
            steering={"goal_tolerance_m": tolerance},
        )

    def snapshot(self) -> dict:
        """The robot now: time, true pose in the navigation frame, actual speeds, command,
        distance to the goal, event."""
        with self._lock:
            s = self.log.states[-1] if self.log.states else None
            cmd = self._cmd
        gx, gy = self.scenario.goal.xy
        p = self.robot.true_pose
        return {
            "t_sim": s[1] if s else 0.0,
            "x": s[2] if s else 0.0,
            "y": s[3] if s else 0.0,
            "yaw": s[5] if s else 0.0,
            "v": s[6] if s else 0.0,
            "omega": s[7] if s else 0.0,
            "v_cmd": cmd[0],
            "omega_cmd": cmd[1],
            "distance_to_goal_m": math.hypot(gx - p.x, gy - p.y),
            "event": self.robot.event,
        }

    # -- emulator callbacks (emulator threads) ----------------------------------------
    def _scan_source(self):
        with self._lock:
            return self._scan

    def _accel_source(self):
        """What the VG700M's accelerometers read: gravity in its forward-right-down axes,
        (0, 0, 1) g level (VGM §3.1), at the robot's true attitude; the robot's own
        accelerations are left out (they are small at the P3-DX's 0.3 m/s², and zero at
        the standstill the level start measures)."""
        p = self.robot.true_pose
        g_body = gravity_in_body(p.roll, p.pitch)  # REP-103 body axes, down = gravity
        return R_FRD_TO_FLU.T @ g_body

    def _rates_source(self):
        """The mean body rate since the previous call (the gyro emulator's last packet).

        The simulated gyro samples at its own rate on simulated time; the VG700 emulator
        sends at 100 Hz of wall time. Handing it the latest sample would count some samples
        twice and drop others, and on rough ground, where the rate changes every step, the
        integrated attitude would walk by a degree within seconds (maps tilted, curbs
        misjudged). So each packet carries the increase of the rotation integral since the
        packet before, divided by the time between them; the integral is extrapolated
        with the last rate (at most one step) to the moment of the call, and since every
        packet starts where the previous one ended, the reported rotation adds up to the
        simulated one."""
        now = time.monotonic()
        with self._lock:
            if self._gyro_integral_t is None:
                return self._gyro_rate.copy()
            ahead = min(max(now - self._gyro_integral_t, 0.0), MAX_STEP_S)
            integral = self._gyro_integral + self._gyro_rate * ahead
            rate = self._gyro_rate.copy()
            if self._gyro_reported is not None:
                t_prev, i_prev = self._gyro_reported
                if now > t_prev:
                    rate = (integral - i_prev) / (now - t_prev)
            self._gyro_reported = (now, integral)
            return rate

    def _state_source(self) -> P3DXState:
        with self._lock:
            return self._state

    def _on_command(self, v: float, omega: float) -> None:
        now = time.monotonic()
        with self._lock:
            self._cmd = (float(v), float(omega))
            if v or omega:
                self._emergency = False
            self.log.commands.append((now, float(v), float(omega)))
            if self._first_motion is None and (v or omega):
                self._first_motion = now
                self.log.events.append({"event": "first_motion", "t": now})

    def _on_estop(self) -> None:
        now = time.monotonic()
        with self._lock:
            self._cmd = (0.0, 0.0)
            self._emergency = True
            self.log.events.append({"event": "estop", "t": now})

    def _on_watchdog(self, t_last_packet: float) -> None:
        now = time.monotonic()
        with self._lock:
            self.log.events.append({"event": "watchdog", "t": now, "last_packet": t_last_packet})

    # -- the simulation thread ----------------------------------------------------------
    def _publish(self, pose_w: Pose, v: float, omega: float, scan) -> None:
        """Publish the robot state for the SIPs: the wheel speeds follow the kinematic
        track the emulator's DiffConvFactor stands for, and ROTVEL is the turn rate, so
        heading, ROTVEL and wheel speeds agree (:mod:`ptinav.p3dx_geometry`)."""
        k = self.robot.params.ticks_per_m
        ticks_l, ticks_r = self.robot.encoder_ticks
        nav = self.frame.to_nav(pose_w)
        v_l, v_r = wheel_speeds(v, omega, self.robot.params.kinematic_track_m)
        state = P3DXState(
            x_m=nav.x,
            y_m=nav.y,
            theta_rad=nav.yaw,
            v_left_mps=v_l,
            v_right_mps=v_r,
            left_travel_m=ticks_l / k,
            right_travel_m=ticks_r / k,
            omega_radps=float(omega),
        )
        with self._lock:
            self._state = state
            if scan is not None:
                self._scan = scan

    def _run(self) -> None:
        """The simulation thread: advances the world whenever the LMS has not done so for
        1.5 scan periods (before it streams, during a stall, while its port is closed)."""
        period = self.lidar.params.scan_period_s
        while not self._stop.wait(period / 2.0):
            now = time.monotonic()
            if now - self._t_step >= 1.5 * period:
                self._advance(now)

    def _scan_at_tick(self):
        """The LMS emulator's scan source: advance the world to now and hand over the
        sweep that has just ended, so the telegram starts as the sweep ends (as the
        device's does), whatever the phase of the emulator's clock."""
        self._advance(time.monotonic())
        return self._scan_source()

    def _advance(self, now: float) -> None:
        """One simulation step up to wall time ``now``: the robot moves with the last
        command (braking hard after an E_STOP), one scan is cast whose 180° sweep ends at
        ``now``, and scan, gyro and robot state are published."""
        with self._step_lock:
            dt = min(now - self._t_step, MAX_STEP_S)
            if dt <= 1e-4:
                return
            self._t_step = now
            with self._lock:
                v_cmd, w_cmd = self._cmd
                emergency = self._emergency
            pose0 = self.robot.true_pose
            step = self.robot.step(v_cmd, w_cmd, dt, emergency=emergency)
            # the sweep: beam 0 fires 180 beam intervals (6.7 ms) before the step's end
            sweep = (LMS_N_BEAMS - 1) * self.lidar.params.beam_interval_s
            u = max(0.0, 1.0 - sweep / dt)
            first = pose_between(pose0, step.pose, u)
            scan = self.lidar.scan(first, step.t - min(sweep, dt), pose_end=step.pose)
            ranges = np.where(scan.valid, scan.ranges, np.nan)  # no echo: the device's code
            self._publish(step.pose, step.v, step.omega, (ranges, scan.reflectivity))
            if step.gyro.t.size:
                with self._lock:
                    self._gyro_integral = (
                        self._gyro_integral + step.gyro.rates.sum(axis=0) / self.robot.params.gyro_rate_hz
                    )
                    self._gyro_integral_t = now
                    self._gyro_rate = step.gyro.rates[-1].copy()
            nav = self.frame.to_nav(step.pose)
            with self._lock:
                self.log.states.append((now, step.t, nav.x, nav.y, nav.z, nav.yaw, step.v, step.omega))
            if self.robot.event and not self._robot_event_logged:
                self._robot_event_logged = True
                self.log.events.append({"event": "robot_event", "t": now, "what": self.robot.event})
            self._apply_faults(now)

    def _apply_faults(self, now: float) -> None:
        plan, t0 = self.fault_plan, self._first_motion
        if t0 is None or not plan.any:
            return
        done = self._faults_done
        if not done["on"]:
            done["on"] = True
            if plan.bit_flip_rate or plan.drop_rate:
                emus = {
                    "lms": [self.lms],
                    "gyro": [self.gyro],
                    "robot": [e for e in (self.p3dx, self.p3dx_tcp) if e is not None],
                }
                for i, name in enumerate(plan.devices):
                    for j, emu in enumerate(emus[name]):
                        emu.faults = FaultConfig(
                            bit_flip_rate=plan.bit_flip_rate,
                            drop_rate=plan.drop_rate,
                            seed=plan.seed + 10 * i + j,
                        )
                self.log.events.append(
                    {
                        "event": "faults_on",
                        "t": now,
                        "bit_flip_rate": plan.bit_flip_rate,
                        "drop_rate": plan.drop_rate,
                        "devices": list(plan.devices),
                    }
                )
        if plan.laser_stall is not None and not done["stall"] and now >= t0 + plan.laser_stall[0]:
            done["stall"] = True
            length = plan.laser_stall[1]
            self.lms.stall(length)
            self.log.events.append({"event": "laser_stall", "t": now, "start": now, "end": now + length})
        if plan.laser_reopen_at_s is not None and not done["reopen"] and now >= t0 + plan.laser_reopen_at_s:
            done["reopen"] = True
            down = plan.laser_reopen_downtime_s
            self.lms.reopen_port(down)
            self.log.events.append({"event": "laser_reopen", "t": now, "closed": now, "reopened": now + down})
