"""The closed loop: simulated LMS 200, gyro and encoders → the C++ navigation cycle →
(v, ω) → the simulated P3-DX (paper §7.1; docs/simulator.md).

Every 7 scans (93.3 ms) one :class:`ptinav.core.NavigationCycle` call turns the scans and
the odometry samples since the last cycle into a command, exactly as on the robot. The
navigator sees only what the sensors measure: the pose it registers scans at is its own
dead reckoning from the simulated gyro and encoders, never the true pose.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Optional

import numpy as np

from ptinav.core import NavigationCycle, NavigationParams, Pose
from ptinav.frames import wrap_2pi
from ptinav.nav.navigator import Navigator, TaskParams
from ptinav.sim.lidar import Lms200Model
from ptinav.sim.robot import P3dxModel
from ptinav.sim.scenario import Scenario
from ptinav.sim.terrain import Terrain

TRAJECTORY_COLUMNS = ("t", "x", "y", "z", "roll", "pitch", "yaw", "v", "omega", "heading_cmd")


@dataclass
class CycleRecord:
    """One navigation cycle as the plots need it (world frame unless said otherwise)."""

    t: float
    true_pose: Pose
    estimated_pose: Pose  # world frame, from the navigator's dead reckoning
    v_cmd: float
    omega_cmd: float
    heading_cmd: float  # world frame [rad]
    target_direction: float  # world frame [rad]
    histogram: np.ndarray
    blocked_sectors: np.ndarray
    valleys: tuple
    winning_valley: int
    threshold_low: float
    threshold_high: float
    blocked: bool
    counts: dict
    timings: dict
    clearance: dict = field(default_factory=dict)  # the corridor check per sector (docs/clearance.md)
    search: dict = field(default_factory=dict)  # the search's mode, side and legs (docs/search.md)
    route: dict = field(default_factory=dict)  # the route's target and state (docs/route.md)
    free_distance_m: float = -1.0  # its free distance along the yaw [m]


@dataclass
class SimResult:
    """Outcome of one simulated run (the metrics of docs/run-format.md)."""

    scenario: Scenario
    ti_mode: str
    seed: int
    reached_goal: bool
    collided: bool
    stalled: bool
    tipped: bool
    gave_up: bool
    timed_out: bool
    final_distance_m: float
    time_s: float
    wall_s: float
    path_length_m: float
    max_roll_deg: float
    max_pitch_deg: float
    cycles: int
    event: Optional[str]
    nav_yaw_offset: float
    stopped_at_goal: bool = False  # the navigator stopped where it believed the goal was
    records: list = field(default_factory=list)
    cycle: Optional[NavigationCycle] = None
    terrain: Optional[Terrain] = None
    frame_origin: Optional[Pose] = None

    @property
    def verdict(self) -> str:
        """One line: success or the reason of the failure."""
        if self.reached_goal:
            how = "reached the goal"
        elif self.collided or self.stalled or self.tipped:
            how = "FAILED: " + (self.event or "collided/stalled/tipped")
        elif self.gave_up:
            how = "FAILED: gave up (no progress toward the goal); stopped safely"
        elif self.stopped_at_goal:
            how = "FAILED: stopped at the dead-reckoned goal, outside the tolerance of the true one"
        else:
            how = "FAILED: time limit"
        return (
            f"{self.scenario.name} [{self.ti_mode}, seed {self.seed}]: {how} — "
            f"{self.final_distance_m:.2f} m from the goal after {self.time_s:.1f} s simulated "
            f"({self.wall_s:.1f} s wall), path {self.path_length_m:.1f} m, "
            f"max roll {self.max_roll_deg:.1f}°, max pitch {self.max_pitch_deg:.1f}°"
        )

    def metrics(self) -> dict:
        """metrics.json (docs/run-format.md), plus the failure reason."""
        return {
            "scenario": self.scenario.name,
            "ti_mode": self.ti_mode,
            "seed": self.seed,
            "reached_goal": self.reached_goal,
            "collided": self.collided,
            "stalled": self.stalled,
            "tipped": self.tipped,
            "gave_up": self.gave_up,
            "timed_out": self.timed_out,
            "final_distance_m": self.final_distance_m,
            "time_s": self.time_s,
            "wall_s": self.wall_s,
            "path_length_m": self.path_length_m,
            "max_roll_deg": self.max_roll_deg,
            "max_pitch_deg": self.max_pitch_deg,
            "cycles": self.cycles,
            "event": self.event,
            "stopped_at_goal": self.stopped_at_goal,
        }

    def trajectory(self) -> np.ndarray:
        """One row per cycle: the columns of TRAJECTORY_COLUMNS (true pose, SI units)."""
        rows = [
            (
                r.t,
                r.true_pose.x,
                r.true_pose.y,
                r.true_pose.z,
                r.true_pose.roll,
                r.true_pose.pitch,
                r.true_pose.yaw,
                r.v_cmd,
                r.omega_cmd,
                r.heading_cmd,
            )
            for r in self.records
        ]
        return np.array(rows, dtype=float).reshape(-1, len(TRAJECTORY_COLUMNS))


def run_simulation(
    scenario: Scenario,
    *,
    ti_mode: str = "polar",
    seed: Optional[int] = None,
    params: Optional[NavigationParams] = None,
    task: TaskParams = TaskParams(),
    on_cycle: Optional[Callable[[CycleRecord], None]] = None,
    keep_records: bool = True,
    on_scans: Optional[Callable[..., None]] = None,
    tap=None,
) -> SimResult:
    """Run a scenario in closed loop until the goal, a failure, or the time limit.

    Parameters
    ----------
    scenario : Scenario
        The world, start, goal and time limit.
    ti_mode : {"polar", "conventional"}
        Traversability index of the navigator (docs/traversability.md).
    seed : int, optional
        Seed of every random source (terrain noise stays the scenario's own
        ``world.seed``); default: the scenario's seed.
    params : NavigationParams, optional
        Navigator parameters (default: ``NavigationParams()``).
    task : TaskParams
        Goal margin, level start, gyro calibration and give-up rules.
    on_cycle : callable, optional
        Called with every :class:`CycleRecord` (progress bars, live views).
    keep_records : bool
        Keep every cycle's record in the result (plots need them).
    on_scans : callable, optional
        Recording hook (ptinav.viz): called after every cycle as
        ``on_scans(times, ranges, reflectivity, valid, cycle, frame)`` with the cycle's K
        scans (arrays reused by the next cycle: copy what you keep), the
        :class:`NavigationCycle` (its pose history registers them) and the
        navigation frame's :class:`~ptinav.sim.robot.NavFrame`. It only observes.
    tap : object, optional
        Recorder of the sensor streams and commands (``ptinav sim --bag``,
        :class:`ptinav.ros.bag.SimRecorder`): ``calibration(step)``, ``sensors(t0, step,
        scan, t_mid, enc_t, enc_inc)``, ``start(t, pose, navigator)`` and
        ``command(t, v, omega)``. ``calibration`` and ``sensors`` return the samples as
        recorded, and the navigator gets those, so that a replay of the recording
        (``ptinav replay``) gives the same commands bit for bit.
    """
    seed = scenario.world.seed if seed is None else int(seed)
    seeds = np.random.SeedSequence(seed).spawn(2)
    terrain = Terrain.from_scenario(scenario)
    robot = P3dxModel.from_scenario(terrain, scenario, seed=np.random.default_rng(seeds[0]))
    nav = Navigator(
        replace(params or NavigationParams(), ti_mode=ti_mode), task, goal_tolerance_m=scenario.goal.tolerance
    )
    nav_params = nav.params
    # Only the beams the navigator uses are cast (the others read "no echo").
    lidar = Lms200Model(
        terrain,
        params=scenario.lidar_params(),
        seed=np.random.default_rng(seeds[1]),
        cast_beams=(nav_params.scan.first_used_beam, nav_params.scan.last_used_beam),
    )
    dt = lidar.params.scan_period_s

    # Standstill before the task (TaskParams.gyro_calibration_s): the gyro's bias. Its
    # roll and pitch are the true ones, as an ideal inclinometer would give them.
    if task.gyro_calibration_s > 0.0:
        steps = (robot.step(0.0, 0.0, dt) for _ in range(math.ceil(task.gyro_calibration_s / dt)))
        rates = [st.gyro.rates if tap is None else tap.calibration(st) for st in steps]
        nav.calibrate(np.concatenate(rates), duration_s=task.gyro_calibration_s)

    start = robot.true_pose
    gx, gy = scenario.goal.xy
    # In a level frame the navigator starts with the true roll and pitch; in the body
    # frame of the start (paper §7.2) its start pose is the identity.
    start_n = nav.start(robot.t, (gx, gy), start)
    frame = nav.frame
    origin = frame.origin
    if tap is not None:
        tap.start(robot.t, start_n, nav)
    ticks_per_m = robot.params.ticks_per_m
    beams = nav_params.scan.beams
    # Encoder travel since the last sample [m]: tick differences over ticks per metre, in
    # Python floats (the samples come a few per cycle).
    last_l, last_r = (float(v) for v in robot.encoder_ticks)

    v_cmd = omega_cmd = 0.0
    records: list = []
    path = 0.0
    prev_xy = (origin.x, origin.y)
    max_roll = max_pitch = 0.0
    gave_up = reached = False
    wall0 = time.perf_counter()

    pose0 = robot.true_pose
    while robot.t < scenario.limits.time_s:
        t0 = robot.t
        step = robot.step(v_cmd, omega_cmd, dt)
        scan = lidar.scan(pose0, t0, pose_end=step.pose)
        pose0 = step.pose  # the robot's true pose until the next step
        # The scan is stamped at its middle beam, where its pose is interpolated.
        t_mid = t0 + 0.5 * (beams - 1) * scan.beam_interval_s
        enc = step.encoders
        inc = []
        if enc.t.size:
            for left, right in zip(enc.left.tolist(), enc.right.tolist()):
                left, right = float(left), float(right)
                inc.append(((left - last_l) / ticks_per_m, (right - last_r) / ticks_per_m))
                last_l, last_r = left, right
        if tap is None:
            nav.add_scan(t_mid, scan.ranges, scan.reflectivity, scan.valid)
            nav.add_gyro(step.gyro.t, step.gyro.rates)
            nav.add_encoders(enc.t.tolist(), inc)
        else:  # the navigator gets what was recorded
            s_t, s_r, s_f, s_v, g_t, g_w, e_t, e_lr = tap.sensors(
                t0, step, scan, t_mid, enc.t, np.array(inc, dtype=float).reshape(-1, 2)
            )
            nav.add_scan(s_t, s_r, s_f, s_v)
            nav.add_gyro(g_t, g_w)
            nav.add_encoders(e_t.tolist(), map(tuple, e_lr.tolist()))

        p = step.pose
        path += math.hypot(p.x - prev_xy[0], p.y - prev_xy[1])
        prev_xy = (p.x, p.y)
        max_roll = max(max_roll, abs(p.roll))
        max_pitch = max(max_pitch, abs(p.pitch))
        if robot.collided or robot.stalled or robot.tipped:
            break
        if not nav.ready:
            continue

        decision = nav.step(on_scans)  # on_scans (ptinav.viz) observes, changes nothing
        command, diag = decision.command, decision.diagnostics
        v_cmd, omega_cmd = decision.v, decision.omega  # zero once the task has ended
        if tap is not None:
            tap.command(robot.t, v_cmd, omega_cmd)

        if keep_records or on_cycle is not None:
            rec = CycleRecord(
                t=robot.t,
                true_pose=robot.true_pose,
                estimated_pose=frame.to_world(diag.pose),
                v_cmd=v_cmd,
                omega_cmd=omega_cmd,
                heading_cmd=wrap_2pi(command.heading_rad + origin.yaw),
                target_direction=wrap_2pi(command.target_direction_rad + origin.yaw),
                histogram=diag.histogram,
                blocked_sectors=command.blocked_sectors,
                valleys=command.valleys,
                winning_valley=command.winning_valley,
                threshold_low=command.threshold_low,
                threshold_high=command.threshold_high,
                blocked=command.blocked,
                counts=diag.counts,
                timings=diag.timings,
                clearance=diag.clearance,
                free_distance_m=command.free_distance_m,
                search=diag.search,
                route=diag.route,
            )
            if keep_records:
                records.append(rec)
            if on_cycle is not None:
                on_cycle(rec)

        if decision.ended == "reached":
            reached = True
            break
        if decision.ended == "gave_up":
            gave_up = True
            break

    # Bring the robot to rest (a stop is part of the task; its distance counts).
    if not (robot.collided or robot.stalled or robot.tipped):
        for _ in range(int(2.0 / dt)):
            if abs(robot.v) < 1e-3 and abs(robot.omega) < 1e-3:
                break
            robot.step(0.0, 0.0, dt)
    p = robot.true_pose
    final = math.hypot(gx - p.x, gy - p.y)
    return SimResult(
        scenario=scenario,
        ti_mode=ti_mode,
        seed=seed,
        reached_goal=bool(
            reached
            and final <= scenario.goal.tolerance
            and not robot.collided
            and not robot.stalled
            and not robot.tipped
        ),
        collided=robot.collided,
        stalled=robot.stalled,
        tipped=robot.tipped,
        gave_up=gave_up,
        timed_out=not (reached or gave_up or robot.collided or robot.stalled or robot.tipped),
        final_distance_m=final,
        time_s=robot.t,
        wall_s=time.perf_counter() - wall0,
        path_length_m=path,
        max_roll_deg=math.degrees(max_roll),
        max_pitch_deg=math.degrees(max_pitch),
        cycles=nav.cycles,
        event=robot.event,
        nav_yaw_offset=origin.yaw,
        stopped_at_goal=reached,
        records=records,
        cycle=nav.cycle,
        terrain=terrain,
        frame_origin=origin,
    )
