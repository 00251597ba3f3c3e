"""The real-time navigation loop on the robot (paper §7.2; docs/robot.md).

Three reader threads (:mod:`ptinav.nav.readers`) push timestamped samples: scans from the
laser, body rates from the gyro, encoder increments from the base. The main thread
collects K = 7 scans (93.3 ms at 75 Hz), hands them with every odometry sample since the
last cycle to :meth:`ptinav.core.NavigationCycle.run` (one call; the core releases the
GIL) and writes the resulting command to the base, bounded by :class:`CommandLimiter`.

Safety rules, checked every ≤ 10 ms:

- no valid scan for ``scan_timeout_s`` (200 ms), no gyro sample for ``gyro_timeout_s``, or
  no encoder packet for ``encoder_timeout_s``: an emergency stop (the base's
  ``emergency_stop``, the P3-DX's E_STOP, which overrides its deceleration) is sent at
  once and no cycle runs until every stream is live again (the base driver keeps sending
  PULSE); then the loop collects K fresh scans and drives on;
- a cycle that rejects its input: an emergency stop, the batch is dropped;
- Ctrl-C (SIGINT), SIGTERM, the time limit or an exception while moving: an emergency
  stop at once, then the devices are closed (the P3-DX driver sends STOP, ENCODER 0,
  CLOSE);
- a stream silent for longer than ``WatchdogParams.device_lost_s`` (its port gone and
  not reopened in time, or nothing valid arriving): the device is lost and the run ends
  (reason ``"device_lost"``, exit status 3) with the motors stopped where the base still
  answers, the devices closed and a one-line message naming the device and what
  happened (:attr:`LoopResult.lost`); a reopen within that time resumes as above;
- goal reached (the steering says so): v = ω = 0 (a plain stop), devices closed, exit
  status 0;
- the navigator's search exhausted (docs/search.md; the command says ``gave_up``): a
  plain stop, devices closed, exit status 1.

Everything between the samples and the command is the :class:`ptinav.nav.Navigator`'s, the
same object ``ptinav sim`` drives: the gyro calibration and the level start (roll and pitch
from the accelerometers at standstill), the navigation frame, K-scan batching, the goal
margin and the give-up rules (docs/navigator.md). The navigation frame is level, at the
robot's position and heading at the task start, and the goal is given in it.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections import deque
from dataclasses import asdict, dataclass, field, is_dataclass
from typing import Any, Callable, Deque, List, Optional, Tuple

import numpy as np

from ptinav.core import NavigationParams, Pose
from ptinav.nav.interfaces import (
    EncoderSample,
    RateSample,
    ScanSample,
    encoder_sample,
    rate_sample,
    scan_sample,
)
from ptinav.nav.limits import CommandLimiter
from ptinav.nav.metrics import RunMetrics
from ptinav.nav.navigator import Navigator, TaskParams
from ptinav.nav.params import LoopParams, RobotLimits, WatchdogParams
from ptinav.nav.readers import DeviceReader, RateMeter
from ptinav.nav.status import Status, StatusLine

#: Exit status of ``ptinav run`` per way the loop ended.
EXIT_CODES = {
    "reached": 0,
    "stopped": 0,
    "gave_up": 1,
    "time_limit": 1,
    "device_lost": 3,
    "interrupted": 130,
    "terminated": 143,
}

#: Longest the main thread sleeps between two checks of the watchdogs [s].
WAKE_PERIOD_S = 0.01

STREAMS = ("scan", "gyro", "encoder")

#: Per stream: the reader (device) that feeds it, how messages name that device, its key
#: in the configuration, and what the stream carries.
DEVICE_OF = {
    "scan": ("lms", "laser (LMS 200)", "lms.port", "valid scan"),
    "gyro": ("gyro", "gyro (VG700M)", "gyro.port", "gyro sample"),
    "encoder": ("robot", "robot (P3-DX)", "robot.port", "encoder packet"),
}


@dataclass
class LoopResult:
    """How a run ended.

    Attributes
    ----------
    reason : str
        ``"reached"``, ``"gave_up"`` (the search is exhausted), ``"time_limit"``,
        ``"device_lost"``, ``"interrupted"`` (SIGINT), ``"terminated"``
        (SIGTERM) or ``"stopped"`` (:meth:`NavigationLoop.request_stop`).
    exit_code : int
        Exit status for the command line (:data:`EXIT_CODES`).
    cycles : int
        Navigation cycles run.
    pose : Pose
        Last estimated pose in the navigation frame.
    distance_to_goal_m : float
        From the last cycle's steering (NaN before the first cycle) [m].
    duration_s : float
        Task time [s].
    faults : dict
        Fault counters (see :meth:`NavigationLoop.fault_counters`).
    events : list of dict
        Stops and resumptions: ``{"t": s since start, "event": "stop" | "resume",
        "streams": [...]}``.
    metrics : RunMetrics
        Per-cycle latency, period and trajectory.
    devices : dict
        Reader and driver counters per device.
    gyro_calibration : dict
        The standstill gyro calibration before the task: ``duration_s``, ``samples``,
        ``robot_moved``, ``used`` and ``bias_radps`` (x, y, z) (empty: none was made).
    lost : dict or None
        After ``"device_lost"``: ``device`` (``"lms"``, ``"gyro"``, ``"robot"``),
        ``stream``, ``silent_s``, ``cause`` (the reader's last error, or that the port is
        open but nothing valid arrives), ``also_silent`` (other streams then silent) and
        ``message`` (one line naming the device, its port and what happened).
    """

    reason: str
    exit_code: int
    cycles: int
    pose: Pose
    distance_to_goal_m: float
    duration_s: float
    faults: dict
    events: list
    metrics: RunMetrics
    devices: dict = field(default_factory=dict)
    gyro_calibration: dict = field(default_factory=dict)
    lost: Optional[dict] = None

    @property
    def reached_goal(self) -> bool:
        return self.reason == "reached"

    def summary(self, goal_xy: Tuple[float, float]) -> dict:
        """Everything of ``run_metrics.json`` but the timing statistics."""
        p = self.pose
        return {
            "reason": self.reason,
            "reached_goal": self.reached_goal,
            "exit_code": self.exit_code,
            "goal_xy": list(goal_xy),
            "duration_s": self.duration_s,
            "distance_to_goal_m": self.distance_to_goal_m,
            "final_pose": {"x": p.x, "y": p.y, "z": p.z, "roll": p.roll, "pitch": p.pitch, "yaw": p.yaw},
            "faults": self.faults,
            "events": self.events,
            "devices": self.devices,
            "gyro_calibration": self.gyro_calibration,
            "device_lost": self.lost,
        }


class NavigationLoop:
    """Drive the robot to a goal with the navigation cycle, safely.

    Parameters
    ----------
    laser, gyro, base : Laser, Gyro, Base
        Opened devices (:mod:`ptinav.nav.interfaces`); :meth:`run` closes them at the end.
    goal_xy : (float, float)
        Goal in the navigation frame (level, at the robot's position and heading at the
        task start) [m].
    params : NavigationParams, optional
        Every algorithm parameter (defaults: ``NavigationParams()``).
    limits : RobotLimits
        Bounds of every command sent.
    watchdog : WatchdogParams
        Stream silences that stop the robot.
    loop : LoopParams
        Status rate, reconnect delay, read timeout, time limit.
    task : TaskParams
        Level start, gyro calibration, goal margin and give-up rules (the simulator's).
    cycle : object, optional
        Stand-in for :class:`ptinav.core.NavigationCycle` (``reset`` and ``run``), for
        tests; default: a new cycle with ``params``.
    status : StatusLine, optional
        Where the status goes (default: standard error at ``loop.status_rate_hz``).
    clock : callable
        ``time.monotonic`` or a stand-in [s]; must be the devices' clock.
    recorder : object, optional
        Records what the navigator gets (``ptinav run --bag``,
        :class:`ptinav.ros.bag.RunRecorder`): ``gyro(samples)``, ``encoders(samples)``
        and ``scans(samples)`` return the samples as recorded, and the navigator gets
        those; ``start(t, pose, navigator)`` and ``command(t, v, omega)``.
    """

    def __init__(
        self,
        laser: Any,
        gyro: Any,
        base: Any,
        goal_xy,
        *,
        params: Optional[NavigationParams] = None,
        limits: RobotLimits = RobotLimits(),
        watchdog: WatchdogParams = WatchdogParams(),
        loop: LoopParams = LoopParams(),
        task: TaskParams = TaskParams(),
        cycle: Any = None,
        status: Optional[StatusLine] = None,
        clock: Callable[[], float] = time.monotonic,
        recorder: Any = None,
    ) -> None:
        gx, gy = (float(v) for v in goal_xy)
        if not (math.isfinite(gx) and math.isfinite(gy)):
            raise ValueError("goal_xy: must be two finite numbers [m]")
        for name, value, cls in (
            ("limits", limits, RobotLimits),
            ("watchdog", watchdog, WatchdogParams),
            ("loop", loop, LoopParams),
            ("task", task, TaskParams),
        ):
            if not isinstance(value, cls):
                raise ValueError(f"{name}: expected a {cls.__name__}")
        self.laser, self.gyro, self.base = laser, gyro, base
        self.goal_xy = (gx, gy)
        self.navigator = Navigator(params if params is not None else NavigationParams(), task, cycle=cycle)
        self.params = self.navigator.params
        self.cycle = self.navigator.cycle
        self.limits, self.watchdog, self.loop_params, self.task = limits, watchdog, loop, task
        self.status = status if status is not None else StatusLine(loop.status_rate_hz)
        self._clock = clock
        self.recorder = recorder
        k = self.navigator.k_scans
        self.scans_per_cycle = k
        self.nominal_period_s = k / self.params.scan.scan_rate_hz
        self.limiter = CommandLimiter(limits, max_dt_s=self.nominal_period_s)
        self.metrics = RunMetrics(self.nominal_period_s)
        self.readers: List[DeviceReader] = []

        # inputs (filled by the reader threads; deque appends are atomic)
        self._scans_in: Deque[ScanSample] = deque()
        self._gyro_in: Deque[RateSample] = deque()
        self._enc_in: Deque[EncoderSample] = deque()
        self._wake = threading.Event()
        self._stop_reason: Optional[str] = None
        self.rates = {s: RateMeter() for s in STREAMS}

        # state of the main thread
        self.t_start: Optional[float] = None
        self._batch: List[ScanSample] = []
        self._gyro: List[RateSample] = []
        self._enc: List[EncoderSample] = []
        self._last = {s: -math.inf for s in STREAMS}  # newest sample time, for ordering
        self._heard = {s: -math.inf for s in STREAMS}  # newest arrival, for the watchdogs
        self._faulted: frozenset = frozenset()
        self.trips = {s: 0 for s in STREAMS}
        self.events: list = []
        self.cycles = 0
        self.stops = 0
        self.resumes = 0
        self.cycle_errors = 0
        self.command_errors = 0
        self.unusable_scans = 0
        self.rejected_scans = 0
        self.stale_samples = 0
        self.backlog_dropped = 0
        self.last_error: Optional[str] = None
        self.last_command: Tuple[float, float] = (0.0, 0.0)
        self.pose = Pose()
        self.distance_to_goal_m = math.nan
        self._last_cycle_s = math.nan
        self._last_latency_s = math.nan
        self._finished: Optional[str] = None
        self.lost: Optional[dict] = None
        self._send_ok = True  # whether the last command reached the base
        self.gyro_calibration: dict = {}
        self._t_calibration: Optional[float] = None

    # -- inputs (any thread) ---------------------------------------------------------
    def push_scan(self, s: ScanSample) -> None:
        self._scans_in.append(s)
        self.rates["scan"].tick(s.arrived)
        self._wake.set()

    def push_gyro(self, s: RateSample) -> None:
        self._gyro_in.append(s)
        self.rates["gyro"].tick(s.t)

    def push_encoder(self, s: EncoderSample) -> None:
        self._enc_in.append(s)
        self.rates["encoder"].tick(s.t)

    def request_stop(self, reason: str = "stopped") -> None:
        """End the run at the next check (from any thread or a signal handler)."""
        if self._stop_reason is None:
            self._stop_reason = reason
        self._wake.set()

    # -- the loop --------------------------------------------------------------------
    @property
    def gyro_bias(self) -> np.ndarray:
        """The calibrated gyro bias, subtracted from every sample [rad/s]."""
        return self.navigator.calibration.bias_radps

    def start(self, now: float) -> None:
        """Start the task at time ``now`` [s]: the navigation frame is level (or the body
        frame, ``TaskParams.level_start``), at the robot's position and heading now."""
        self.t_start = float(now)
        self.pose = self.navigator.start(self.t_start, self.goal_xy)
        if self.recorder is not None:
            self.recorder.start(self.t_start, self.pose, self.navigator)
        for s in STREAMS:
            self._last[s] = self._heard[s] = self.t_start
        self._send_stop(self.t_start)

    def step(self, now: float) -> Optional[str]:
        """One pass of the main thread at time ``now`` [s]: take the new samples, apply
        the watchdogs, run a cycle if K scans are ready. Returns why the run ends, or None."""
        if self.t_start is None:
            raise RuntimeError("NavigationLoop.step: call start() first")
        if self._stop_reason is not None:
            return self._stop_reason
        self._drain()
        if self._check_lost(now):
            return "device_lost"
        faults = frozenset(
            s
            for s, timeout in (
                ("scan", self.watchdog.scan_timeout_s),
                ("gyro", self.watchdog.gyro_timeout_s),
                ("encoder", self.watchdog.encoder_timeout_s),
            )
            if now - self._heard[s] > timeout
        )
        if faults:
            for s in faults - self._faulted:
                self.trips[s] += 1
            if not self._faulted:
                self.stops += 1
                self._send_stop(self._clock(), emergency=True)  # driving blind: brake hard
                self.metrics.break_stretch()
                self.events.append({"t": now - self.t_start, "event": "stop", "streams": sorted(faults)})
            elif self.last_command != (0.0, 0.0):  # the stop did not get through: again
                self._send_stop(self._clock(), emergency=True)
            self._faulted = faults
            self._batch.clear()
        elif self._faulted:
            self._faulted = frozenset()
            self.resumes += 1
            self.events.append({"t": now - self.t_start, "event": "resume", "streams": []})
        else:
            k = self.scans_per_cycle
            while len(self._batch) >= 2 * k:  # fell behind: keep the newest scans
                del self._batch[:k]
                self.backlog_dropped += k
            if len(self._batch) >= k:
                scans = self._batch[:k]
                del self._batch[:k]
                ended = self._run_cycle(scans)
                if ended:
                    return ended
        limit = self.loop_params.time_limit_s
        if limit > 0.0 and now - self.t_start > limit:
            return "time_limit"
        if self.status.due(now):
            self.status.show(now, self._status(now))
        return None

    def run(self) -> LoopResult:
        """Start the readers, drive until the goal, a signal or the time limit, then stop
        the motors and close the devices. Returns how the run ended."""
        self._install_signals()
        reason = "stopped"
        try:
            self._start_readers()
            self.calibrate_gyro()
            self.start(self._clock())
            while True:
                r = self.step(self._clock())
                if r is not None:
                    reason = r
                    break
                self._wake.wait(WAKE_PERIOD_S)
                self._wake.clear()
        except KeyboardInterrupt:
            reason = "interrupted"
        finally:
            self._shutdown()
            self._restore_signals()
        return self.result(reason)

    def calibrate_gyro(self) -> None:
        """Stand still for ``TaskParams.gyro_calibration_s``; the mean gyro rate is the
        bias and the mean acceleration gives roll and pitch (the readers must be running;
        :meth:`ptinav.nav.Navigator.calibrate`). Samples of that time are used up; scans
        are dropped. The estimate is not used if the encoders show motion (more than 1 mm
        of either wheel) or no gyro sample came; a stop request ends the wait early."""
        duration = self.task.gyro_calibration_s
        if duration <= 0.0:
            return
        t0 = self._clock()
        self._t_calibration = t0
        self._send_stop(t0)
        for s in STREAMS:
            self._heard[s] = t0
        rates, gravity, travel = [], [], np.zeros(2)
        while self._stop_reason is None:
            now = self._clock()
            while self._gyro_in:
                g = self._gyro_in.popleft()
                if g.t > t0:
                    if self.recorder is not None:
                        (g,) = self.recorder.gyro([g])
                    rates.append(g.rates)
                    if g.gravity is not None:
                        gravity.append(g.gravity)
                    self._heard["gyro"] = max(self._heard["gyro"], g.arrived)
            while self._enc_in:
                e = self._enc_in.popleft()
                if e.t > t0:
                    if self.recorder is not None:
                        self.recorder.encoders([e])
                    travel += np.abs((e.d_left_m, e.d_right_m))
                    self._heard["encoder"] = max(self._heard["encoder"], e.t)
            while self._scans_in:
                sc = self._scans_in.popleft()
                if sc.t > t0 and sc.usable:
                    self._heard["scan"] = max(self._heard["scan"], sc.arrived)
            if self._check_lost(now):
                self.request_stop("device_lost")
                break
            if now - t0 >= duration:
                break
            if self.status.due(now):
                self.status.show(now, self._status(now))
            self._wake.wait(WAKE_PERIOD_S)
            self._wake.clear()
        moved = bool(np.any(travel > 1e-3))
        cal = self.navigator.calibrate(
            rates, gravity if gravity else None, moved=moved, duration_s=self._clock() - t0
        )
        self.gyro_calibration = cal.summary()
        used = cal.used
        if not used:
            self.last_error = (
                "gyro calibration: "
                + ("the robot moved" if moved else "no gyro sample")
                + "; the bias is taken as 0"
            )

    def result(self, reason: str) -> LoopResult:
        now = self._clock()
        return LoopResult(
            reason=reason,
            exit_code=EXIT_CODES.get(reason, 1),
            cycles=self.cycles,
            pose=self.pose,
            distance_to_goal_m=self.distance_to_goal_m,
            duration_s=(now - self.t_start) if self.t_start is not None else 0.0,
            faults=self.fault_counters(),
            events=list(self.events),
            metrics=self.metrics,
            devices=self.device_counters(),
            gyro_calibration=dict(self.gyro_calibration),
            lost=dict(self.lost) if self.lost is not None else None,
        )

    def fault_counters(self) -> dict:
        """Watchdog trips per stream, stops, resumptions and error counters."""
        crc = reconnects = 0
        for r in self.readers:
            reconnects += r.reconnects
        link = _link_counters(self.laser)
        if link is not None:
            crc = link.get("crc_errors", 0)
        return {
            "scan_watchdog": self.trips["scan"],
            "gyro_watchdog": self.trips["gyro"],
            "encoder_watchdog": self.trips["encoder"],
            "stops": self.stops,
            "resumes": self.resumes,
            "cycle_errors": self.cycle_errors,
            "command_errors": self.command_errors,
            "unusable_scans": self.unusable_scans,
            "rejected_scans": self.rejected_scans,
            "stale_samples": self.stale_samples,
            "backlog_scans_dropped": self.backlog_dropped,
            "reconnects": reconnects,
            "lms_crc_errors": crc,
            "last_error": self.last_error,
        }

    def device_counters(self) -> dict:
        out = {}
        for name, dev in (("lms", self.laser), ("gyro", self.gyro), ("robot", self.base)):
            entry = {}
            reader = next((r for r in self.readers if r.name == name), None)
            if reader is not None:
                entry["reader"] = reader.counters()
            c = getattr(dev, "counters", None)
            if is_dataclass(c):
                entry["driver"] = asdict(c)
            info = getattr(dev, "server_info", None)
            if callable(info):
                entry["server"] = info()  # e.g. the P3-DX's watchdog from its CONFIGpac
            out[name] = entry
        return out

    # -- internals -------------------------------------------------------------------
    def _check_lost(self, now: float) -> bool:
        """Whether a stream has been silent beyond ``device_lost_s``; if so, record which
        device is lost and why (:attr:`lost`, :attr:`last_error`)."""
        limit = self.watchdog.device_lost_s
        silent = {s: now - self._heard[s] for s in STREAMS}
        lost = [s for s in STREAMS if silent[s] > limit]
        if not lost:
            return False
        stream = max(lost, key=lambda s: silent[s])
        name, what, key, carries = DEVICE_OF[stream]
        dev = {"scan": self.laser, "gyro": self.gyro, "encoder": self.base}[stream]
        reader = next((r for r in self.readers if r.name == name), None)
        if reader is not None and not reader.connected:
            cause = f"port failed and not reopened ({reader.reconnect_failures} attempts)"
            if reader.last_error:
                cause += f": {reader.last_error}"
        elif reader is not None and reader.last_error:
            cause = f"port open, nothing valid arrives (last error: {reader.last_error})"
        else:
            cause = "port open, nothing valid arrives"
        others = [DEVICE_OF[s][0] for s in STREAMS if s != stream and silent[s] > self._timeout(s)]
        port = getattr(dev, "port_name", None)
        where = f"{what}, {key} = {port}" if port else what
        message = " ".join(
            f"{where}: lost, no {carries} for {silent[stream]:.1f} s (limit {limit:g} s): {cause}".split()
        )
        if others:
            message += f"; also silent: {', '.join(others)}"
        self.lost = {
            "device": name,
            "stream": stream,
            "silent_s": silent[stream],
            "cause": cause,
            "also_silent": others,
            "message": message,
        }
        self.last_error = message
        self.events.append(
            {
                "t": now - (self.t_start if self.t_start is not None else now),
                "event": "lost",
                "streams": sorted(lost),
            }
        )
        return True

    def _timeout(self, stream: str) -> float:
        w = self.watchdog
        return {"scan": w.scan_timeout_s, "gyro": w.gyro_timeout_s, "encoder": w.encoder_timeout_s}[stream]

    def _drain(self) -> None:
        t0 = self.t_start
        beams = self.params.scan.beams
        while self._scans_in:
            s = self._scans_in.popleft()
            if s.t <= t0:
                self.stale_samples += 1
            elif (
                s.ranges_m.shape != (beams,) or s.valid.shape != (beams,) or s.reflectivity.shape != (beams,)
            ):
                self.rejected_scans += 1
            elif not s.usable:
                self.unusable_scans += 1
            elif s.t <= self._last["scan"]:
                self.stale_samples += 1
            else:
                self._last["scan"] = s.t
                self._heard["scan"] = max(self._heard["scan"], s.arrived)
                self._batch.append(s)
        for queue_in, pending, stream in (
            (self._gyro_in, self._gyro, "gyro"),
            (self._enc_in, self._enc, "encoder"),
        ):
            while queue_in:
                s = queue_in.popleft()
                if s.t <= self._last[stream]:  # before the start, or out of order
                    self.stale_samples += 1
                    continue
                pending.append(s)
                self._last[stream] = s.t
                # the watchdogs judge arrivals (a gyro packet's date may be earlier)
                self._heard[stream] = max(self._heard[stream], s.arrived)

    def _run_cycle(self, scans: List[ScanSample]) -> Optional[str]:
        """One navigation cycle; returns how the task ended (``"reached"``, ``"gave_up"``)
        or None while it goes on."""
        nav = self.navigator
        gyro, enc = self._gyro, self._enc
        self._gyro, self._enc = [], []
        if self.recorder is not None:  # the navigator gets what was recorded
            gyro, enc, scans = (
                self.recorder.gyro(gyro),
                self.recorder.encoders(enc),
                self.recorder.scans(scans),
            )
        for s in scans:
            nav.add_scan(s.t, s.ranges_m, s.reflectivity, s.valid)
        if gyro:
            nav.add_gyro(np.array([g.t for g in gyro]), np.array([g.rates for g in gyro]))
        if enc:
            nav.add_encoders([e.t for e in enc], [(e.d_left_m, e.d_right_m) for e in enc])
        t0 = time.perf_counter()
        try:
            decision = nav.step()
        except ValueError as exc:  # inconsistent input: skip the cycle, stand still
            self.cycle_errors += 1
            self.last_error = f"cycle: {exc}"
            self._send_stop(self._clock(), emergency=True)
            self.metrics.break_stretch()
            return None
        compute = time.perf_counter() - t0
        command, diag = decision.command, decision.diagnostics
        if self.recorder is not None:
            self.recorder.command(scans[-1].arrived, decision.v, decision.omega)
        self.cycles += 1
        self._last_cycle_s = compute
        self.pose = diag.pose
        self.distance_to_goal_m = float(command.distance_to_goal_m)
        if decision.ended:
            self.events.append(
                {
                    "t": self._clock() - self.t_start,
                    "event": decision.ended,
                    "streams": [],
                    "why": decision.reason,
                }
            )
            self._send_stop(self._clock())
            t_write = self._clock()
            v, w = 0.0, 0.0
        else:
            now = self._clock()
            v, w = self.limiter.limit(decision.v, decision.omega, now)
            self._send(v, w)
            t_write = self._clock()
        arrived = scans[-1].arrived  # latency: from the last scan's last byte
        self._last_latency_s = t_write - arrived
        self.metrics.add_cycle(
            t_write - self.t_start, diag.pose, v, w, float(command.heading_rad), arrived, t_write, compute
        )
        return decision.ended

    def _send(self, v: float, w: float, emergency: bool = False) -> bool:
        estop = getattr(self.base, "emergency_stop", None) if emergency else None
        try:
            if estop is not None:
                estop()
                sent = (0.0, 0.0)
            else:
                sent = self.base.set_velocity(v, w)
        except Exception as exc:  # a lost port (the reader reopens it) or a driver caught
            # between close and reopen: counted, never fatal; ARCOS stops the motors by
            # itself when no packet arrives for its watchdog time
            self.command_errors += 1
            self._send_ok = False
            if self.lost is None:  # the loss message stays the last word
                self.last_error = f"command: {type(exc).__name__}: {exc}"
            return False
        self._send_ok = True
        self.last_command = (float(sent[0]), float(sent[1])) if sent is not None else (v, w)
        return True

    def _send_stop(self, t: float, emergency: bool = False) -> None:
        """v = ω = 0 now; ``emergency``: as abruptly as the base can (docs/robot.md,
        "Safety")."""
        self.limiter.stop(t)
        self._send(0.0, 0.0, emergency)

    def _status(self, now: float) -> Status:
        t0 = self.t_start if self.t_start is not None else self._t_calibration
        silent = [(now - self._heard[s], s) for s in STREAMS if now - self._heard[s] > self._timeout(s)]
        if silent:  # the fault, and how long until the device counts as lost
            worst, stream = max(silent)
            state = (
                f"FAULT no {','.join(sorted(s for _, s in silent))}: {DEVICE_OF[stream][0]} "
                f"silent {worst:.1f}/{self.watchdog.device_lost_s:g} s"
            )
        elif self.t_start is None:
            state = "calibrating gyro"
        elif self._faulted:
            state = "stopped: " + ",".join(sorted(self._faulted))
        elif self.cycles == 0:
            state = "waiting"
        else:
            state = "driving"
        link = _link_counters(self.laser) or {}
        return Status(
            t=now - t0,
            state=state,
            scan_hz=self.rates["scan"].rate_hz(now),
            gyro_hz=self.rates["gyro"].rate_hz(now),
            encoder_hz=self.rates["encoder"].rate_hz(now),
            cycle_ms=1e3 * self._last_cycle_s,
            latency_ms=1e3 * self._last_latency_s,
            x=self.pose.x,
            y=self.pose.y,
            yaw=self.pose.yaw,
            distance_m=self.distance_to_goal_m,
            # a command that did not reach the base: what it does is unknown
            v=self.last_command[0] if self._send_ok else math.nan,
            omega=self.last_command[1] if self._send_ok else math.nan,
            roll=self.pose.roll if self.t_start is not None else math.nan,
            pitch=self.pose.pitch if self.t_start is not None else math.nan,
            faults={
                "scan": self.trips["scan"],
                "gyro": self.trips["gyro"],
                "encoder": self.trips["encoder"],
                "crc": link.get("crc_errors", 0),
                "reconnects": sum(r.reconnects for r in self.readers),
            },
        )

    def _start_readers(self) -> None:
        lp = self.loop_params
        specs = (
            ("lms", self.laser, "read_scan", scan_sample, self.push_scan),
            ("gyro", self.gyro, "read", rate_sample, self.push_gyro),
            ("robot", self.base, "read_encoders", encoder_sample, self.push_encoder),
        )
        for name, dev, method, convert, sink in specs:
            self.readers.append(
                DeviceReader(
                    name,
                    dev,
                    getattr(dev, method),
                    convert,
                    sink,
                    read_timeout_s=lp.read_timeout_s,
                    reconnect_delay_s=lp.reconnect_delay_s,
                ).start()
            )

    def _shutdown(self) -> None:
        # motors first: v = ω = 0 before anything else can go wrong; a signal, an
        # exception or the time limit ends the run with the robot perhaps still moving,
        # so it brakes hard; at the goal the last command was already a stop
        self._send_stop(self._clock(), emergency=self.last_command != (0.0, 0.0) or not self._send_ok)
        self.status.close()
        for r in self.readers:
            r._stop.set()
        for r in self.readers:
            r.stop(timeout_s=2.0)
        for dev in (self.base, self.laser, self.gyro):
            try:
                dev.close()  # the P3-DX driver sends STOP, ENCODER 0 and CLOSE
            except Exception as exc:  # keep closing the others
                self.last_error = f"close: {exc}"

    def _install_signals(self) -> None:
        self._old_handlers = {}
        if threading.current_thread() is not threading.main_thread():
            return

        def on_signal(signum, _frame):
            reason = "terminated" if signum == signal.SIGTERM else "interrupted"
            if self._stop_reason is not None and signum == signal.SIGINT:
                raise KeyboardInterrupt  # a second Ctrl-C: stop waiting for the shutdown
            self.request_stop(reason)

        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old_handlers[sig] = signal.signal(sig, on_signal)

    def _restore_signals(self) -> None:
        for sig, handler in self._old_handlers.items():
            signal.signal(sig, handler)
        self._old_handlers = {}


def _link_counters(device) -> Optional[dict]:
    c = getattr(device, "counters", None)
    link = getattr(c, "link", None)
    if is_dataclass(link):
        return asdict(link)
    return None
