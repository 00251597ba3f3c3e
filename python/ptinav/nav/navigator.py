"""The navigator: one object that turns dated sensor samples into commands, the same in
``ptinav sim``, ``ptinav run``, ``ptinav ros`` and ``ptinav replay`` (docs/navigator.md).

It owns everything between the samples and the command that does not depend on where the
samples come from:

- the gyro calibration at standstill: the rate bias, and roll and pitch from gravity;
- the navigation frame n, level (z up) or the body frame at the start;
- the goal margin: it stops at ``goal_margin`` × the task's tolerance of its estimate;
- K-scan batching: it collects the scans and every odometry sample of a cycle and hands
  them to one :meth:`ptinav.core.NavigationCycle.run`;
- the give-up rules (no progress, no free sector), unless the navigator's own search or
  route decides when to give up.

What stays with the caller is how samples arrive: the simulator steps its models, the
robot loop reads its devices in threads and keeps the watchdogs, the replay reads a bag.
Each calls :meth:`Navigator.add_scan`, :meth:`~Navigator.add_gyro` and
:meth:`~Navigator.add_encoders`, and :meth:`~Navigator.step` once
:attr:`~Navigator.ready`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Optional, Tuple

import numpy as np

from ptinav.core import NavigationCycle, NavigationParams, Pose
from ptinav.frames import NavFrame, attitude_from_gravity


@dataclass(frozen=True)
class TaskParams:
    """How a task is started, ended and given up, on the robot as in the simulator
    (docs/navigator.md).

    Attributes
    ----------
    goal_margin : float
        The navigator stops at ``goal_margin`` × the goal's tolerance of its *estimated*
        goal, so that dead-reckoning drift of a few centimetres still leaves the true pose
        within the tolerance (0.7). The tolerance is the scenario's in the simulator and
        ``steering.goal_tolerance_m`` on the robot.
    give_up_s : float
        The robot gives up (stops, run failed) when its best estimated distance to the goal
        has not improved by ``progress_m`` for this long [s] (60). With the navigator's
        own search or route on (docs/search.md, docs/route.md) they decide when to give up
        instead, and this rule does not apply.
    progress_m : float
        Improvement that counts as progress [m] (0.5).
    blocked_give_up_s : float
        The robot also gives up after this long with no free sector at all [s] (20).
    level_start : bool
        The navigation frame n is level (z up, the start's position and heading) and the
        navigator starts with the roll and pitch measured at standstill: from gravity on
        the robot (the gyro's accelerometers), the true ones in the simulator (True).
        Slopes are then measured against gravity, not against the attitude the robot
        happened to start with. False: n is the body frame at the start (paper §7.2 to
        the letter).
    gyro_calibration_s : float
        Before the task the robot stands still this long [s]; the mean gyro rate is taken
        as the gyro's bias, subtracted from every sample the navigator gets, and the mean
        acceleration gives roll and pitch (5; 0: none, and a level start then assumes a
        level robot). A fibre-optic gyro's bias (the VG700M's is specified below 20°/h, and
        the earth's rotation adds up to 15°/h) would otherwise tilt the map by tenths of a
        degree within a minute.
    """

    goal_margin: float = 0.7
    give_up_s: float = 60.0
    progress_m: float = 0.5
    blocked_give_up_s: float = 20.0
    level_start: bool = True
    gyro_calibration_s: float = 5.0

    def __post_init__(self) -> None:
        if isinstance(self.goal_margin, bool) or not 0.0 < self.goal_margin <= 1.0:
            raise ValueError("TaskParams.goal_margin: must lie in (0, 1]")
        for name in ("give_up_s", "progress_m", "blocked_give_up_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (math.isfinite(v) and 0.0 < v <= 1e6):
                raise ValueError(f"TaskParams.{name}: must be a number in (0, 1e6]")
        if not isinstance(self.level_start, bool):
            raise ValueError("TaskParams.level_start: must be true or false")
        g = self.gyro_calibration_s
        if isinstance(g, bool) or not (math.isfinite(g) and 0.0 <= g <= 600.0):
            raise ValueError("TaskParams.gyro_calibration_s: must lie in [0, 600]")


def with_goal_margin(
    params: NavigationParams, task: TaskParams, goal_tolerance_m: Optional[float] = None
) -> NavigationParams:
    """``params`` with the steering's goal tolerance set to ``task.goal_margin`` × the
    task's tolerance (default ``params.steering.goal_tolerance_m``): what the navigator's
    cycle runs with."""
    tol = params.steering.goal_tolerance_m if goal_tolerance_m is None else float(goal_tolerance_m)
    if not (math.isfinite(tol) and tol > 0.0):
        raise ValueError("goal tolerance: must be a finite number > 0 [m]")
    return replace(params, steering=replace(params.steering, goal_tolerance_m=task.goal_margin * tol))


@dataclass
class Decision:
    """What one cycle decided: the ``command`` and ``diagnostics`` of
    :meth:`ptinav.core.NavigationCycle.run`, the command ``v``, ``omega`` [m/s, rad/s]
    (zero when the task ended), and ``ended``: None while the task goes on, else
    ``"reached"`` or ``"gave_up"`` (``reason`` says which rule)."""

    command: Any
    diagnostics: Any
    v: float
    omega: float
    ended: Optional[str] = None
    reason: str = ""


@dataclass
class Calibration:
    """The standstill calibration: gyro bias [rad/s], start roll and pitch [rad], the
    samples used, and whether the estimate was used (not if the robot moved or no gyro
    sample came)."""

    bias_radps: np.ndarray = field(default_factory=lambda: np.zeros(3))
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    samples: int = 0
    gravity_samples: int = 0
    robot_moved: bool = False
    used: bool = False
    duration_s: float = 0.0

    def summary(self) -> dict:
        return {
            "duration_s": self.duration_s,
            "samples": self.samples,
            "robot_moved": self.robot_moved,
            "used": self.used,
            "bias_radps": [float(b) for b in self.bias_radps],
            "gravity_samples": self.gravity_samples,
            "start_roll_deg": math.degrees(self.roll_rad),
            "start_pitch_deg": math.degrees(self.pitch_rad),
        }


class Navigator:
    """Samples in, commands out (docs/navigator.md).

    Parameters
    ----------
    params : NavigationParams
        Every algorithm parameter.
    task : TaskParams
        Goal margin, level start, calibration and give-up rules.
    goal_tolerance_m : float, optional
        The task's goal tolerance [m] (the scenario's); default
        ``params.steering.goal_tolerance_m``. The navigator stops at ``task.goal_margin``
        times it.
    cycle : object, optional
        Stand-in for :class:`ptinav.core.NavigationCycle` (``reset`` and ``run``), for
        tests and the ROS node; default: a new cycle with the navigator's parameters.
    """

    def __init__(
        self,
        params: Optional[NavigationParams] = None,
        task: TaskParams = TaskParams(),
        *,
        goal_tolerance_m: Optional[float] = None,
        cycle: Any = None,
    ) -> None:
        if not isinstance(task, TaskParams):
            raise ValueError("task: expected a TaskParams")
        params = params if params is not None else NavigationParams()
        self.goal_tolerance_m = (
            params.steering.goal_tolerance_m if goal_tolerance_m is None else float(goal_tolerance_m)
        )
        self.params = with_goal_margin(params, task, self.goal_tolerance_m)
        self.task = task
        self.cycle = cycle if cycle is not None else NavigationCycle(self.params)
        self.k_scans = int(self.params.scans_per_cycle)
        beams = int(self.params.scan.beams)
        self.beams = beams
        self.calibration = Calibration()
        self.frame: Optional[NavFrame] = None
        self.goal_n: Tuple[float, float] = (math.nan, math.nan)
        self._times = np.zeros(self.k_scans)
        self._ranges = np.zeros((self.k_scans, beams))
        self._refl = np.zeros((self.k_scans, beams))
        self._valid = np.zeros((self.k_scans, beams), dtype=bool)
        self._k = 0
        self._gyro_t: list = []
        self._gyro_w: list = []
        self._enc_t: list = []
        self._enc_lr: list = []
        self.cycles = 0
        self._best_dist, self._best_t = math.inf, -math.inf
        self._blocked_since: Optional[float] = None

    # -- before the task ---------------------------------------------------------------
    def calibrate(self, rates, gravity=None, *, moved: bool = False, duration_s: float = 0.0) -> Calibration:
        """The standstill calibration from the gyro ``rates`` (N × 3) [rad/s] and, if given,
        ``gravity`` (M × 3, body axes, any unit) taken while the robot stood still for
        ``duration_s``. If the robot ``moved`` or no rate came, nothing is used: bias 0,
        level attitude."""
        rates = np.asarray(rates, dtype=np.float64).reshape(-1, 3)
        cal = Calibration(samples=int(rates.shape[0]), robot_moved=bool(moved), duration_s=float(duration_s))
        cal.used = cal.samples > 0 and not cal.robot_moved
        if cal.used:
            cal.bias_radps = rates.mean(axis=0)
            if gravity is not None:
                g = np.asarray(gravity, dtype=np.float64).reshape(-1, 3)
                g = g[np.all(np.isfinite(g), axis=1)]
                g = g[np.linalg.norm(g, axis=1) > 0.0]  # a unit that sends no accelerations
                cal.gravity_samples = int(g.shape[0])
                if cal.gravity_samples:
                    cal.roll_rad, cal.pitch_rad = attitude_from_gravity(g.mean(axis=0))
        self.calibration = cal
        return cal

    def start(self, t: float, goal_xy, start: Optional[Pose] = None) -> Pose:
        """Start the task at time ``t`` [s] toward ``goal_xy`` [m].

        ``start`` is the robot's pose in a world frame W, and the goal is given in W. The
        simulator passes the true pose; on the robot W is the level frame at the start
        (position 0, heading 0), and the start pose is the calibrated roll and pitch (the
        default). Returns the start pose in the navigation frame."""
        if start is None:
            start = Pose(0.0, 0.0, 0.0, self.calibration.roll_rad, self.calibration.pitch_rad, 0.0)
        self.frame = NavFrame.from_start(start, level=self.task.level_start)
        origin = self.frame.origin
        gx, gy = (float(v) for v in goal_xy)
        goal_n = self.frame.to_nav(Pose(gx, gy, origin.z, 0.0, 0.0, 0.0))
        self.goal_n = (goal_n.x, goal_n.y)
        start_n = self.frame.to_nav(start)
        self.cycle.reset(start_n, t, self.goal_n)
        self._reset_task(t)
        return start_n

    def start_in_nav(self, t: float, start_n: Pose, goal_n) -> None:
        """Start the task at time ``t`` [s] with the start pose and the goal already in the
        navigation frame (a replay of a recorded task: the cycle gets exactly the recorded
        values)."""
        self.frame = NavFrame(Pose())
        self.goal_n = (float(goal_n[0]), float(goal_n[1]))
        self.cycle.reset(start_n, t, self.goal_n)
        self._reset_task(t)

    def _reset_task(self, t: float) -> None:
        self._k = 0
        self._gyro_t, self._gyro_w, self._enc_t, self._enc_lr = [], [], [], []
        self._best_dist, self._best_t = math.inf, float(t)
        self._blocked_since = None

    # -- samples -----------------------------------------------------------------------
    def add_scan(self, t: float, ranges, reflectivity, valid) -> None:
        """One scan, dated ``t`` [s] (its middle beam), for the next cycle."""
        k = self._k
        if k >= self.k_scans:
            raise RuntimeError("Navigator.add_scan: the batch is full; call step() first")
        self._times[k] = t
        self._ranges[k], self._refl[k], self._valid[k] = ranges, reflectivity, valid
        self._k = k + 1

    def add_gyro(self, t, rates) -> None:
        """Body rates ``rates`` (N × 3) [rad/s] at times ``t`` (N) [s], raw: the navigator
        subtracts the calibrated bias."""
        self._gyro_t.append(t)
        self._gyro_w.append(rates - self.calibration.bias_radps)

    def add_encoders(self, t, lr) -> None:
        """Wheel travel since the previous sample, ``lr`` (N × 2, left and right) [m], at
        times ``t`` (N) [s]."""
        self._enc_t.extend(t)
        self._enc_lr.extend(lr)

    @property
    def ready(self) -> bool:
        """Whether K scans are in: :meth:`step` may run."""
        return self._k >= self.k_scans

    # -- the cycle ---------------------------------------------------------------------
    def step(self, on_scans=None) -> Decision:
        """One navigation cycle on the K scans and every odometry sample since the last.
        ``on_scans(times, ranges, refl, valid, cycle, frame)`` observes the batch."""
        if self.frame is None:
            raise RuntimeError("Navigator.step: call start() first")
        if not self.ready:
            raise RuntimeError(f"Navigator.step: {self._k} of {self.k_scans} scans")
        gyro_t, gyro_w, enc_t, enc_lr = self._gyro_t, self._gyro_w, self._enc_t, self._enc_lr
        self._gyro_t, self._gyro_w, self._enc_t, self._enc_lr = [], [], [], []
        self._k = 0
        command, diag = self.cycle.run(
            self._times,
            self._ranges,
            self._refl,
            self._valid,
            gyro_t=np.concatenate(gyro_t) if gyro_t else None,
            gyro_rates=np.concatenate(gyro_w) if gyro_w else None,
            encoder_t=np.array(enc_t) if enc_t else None,
            encoder_lr=np.array(enc_lr) if enc_lr else None,
        )
        self.cycles += 1
        if on_scans is not None:
            on_scans(self._times, self._ranges, self._refl, self._valid, self.cycle, self.frame)
        t = float(self._times[-1])
        if command.reached:
            return Decision(command, diag, 0.0, 0.0, "reached", "the goal")
        if command.gave_up:
            return Decision(command, diag, 0.0, 0.0, "gave_up", "the search is exhausted")
        v, w = float(command.v_mps), float(command.omega_radps)
        task = self.task
        dist = float(command.distance_to_goal_m)
        if dist < self._best_dist - task.progress_m:
            self._best_dist, self._best_t = dist, t
        if command.blocked:
            self._blocked_since = t if self._blocked_since is None else self._blocked_since
        else:
            self._blocked_since = None
        own = self.params.search.enabled or self.params.route.enabled
        if not own and t - self._best_t > task.give_up_s:
            return Decision(
                command,
                diag,
                0.0,
                0.0,
                "gave_up",
                f"no progress of {task.progress_m:g} m for {task.give_up_s:g} s",
            )
        if self._blocked_since is not None and t - self._blocked_since > task.blocked_give_up_s:
            return Decision(
                command, diag, 0.0, 0.0, "gave_up", f"no free sector for {task.blocked_give_up_s:g} s"
            )
        return Decision(command, diag, v, w)
