"""``ptinav replay BAG``: the navigator re-run offline on a rosbag2 (docs/ros.md, "Record
and replay"). rosbags only: no ROS installation needed.

The messages are taken in log-time order, as they came to the robot. Scans are batched
K at a time (``scans_per_cycle``); each batch goes to one
:meth:`ptinav.core.NavigationCycle.run` with every Imu and Odometry message logged
before its last scan, which is what ``ptinav sim`` and the robot loop hand the cycle.
The run ends at the goal, when the search gives up, or at the end of the bag.

- A bag ``ptinav sim --bag`` wrote carries the task's start and the navigator's
  parameters (:mod:`ptinav.ros.bag`): the replay starts where the task started, with the
  same parameters, start pose, goal and gyro bias, and reproduces the recorded commands
  bit for bit.
- Any other rosbag2 with a LaserScan, an Imu and an Odometry topic (names are options):
  the task starts at the first message, in the body frame there (docs/robot.md), with the
  parameters of ``--config`` (or the defaults), no gyro bias, and the goal of ``--goal``
  (navigation frame) or else the first goal message (odom frame).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from ptinav.core import NavigationCycle, NavigationParams, Pose
from ptinav.frames import xy_in_frame
from ptinav.nav.navigator import Navigator, TaskParams
from ptinav.ros import codec
from ptinav.ros.bag import BagError, params_from_json, read_bag

DEFAULT_TOPICS = {
    "scan": "/scan",
    "imu": "/imu",
    "odom": "/odom",
    "cmd_vel": "/cmd_vel",
    "goal": "/goal_pose",
}


@dataclass
class ReplayResult:
    """``commands`` (v, ω) per cycle, as the navigator gave them; ``recorded`` the bag's
    cmd_vel in order; ``rows`` per cycle (t, pose x … yaw, v, ω, heading) in the
    navigation frame; ``histograms`` (cycles × sectors) and their times; ``reason``
    (``"reached"``, ``"gave_up"``, ``"end_of_bag"``); ``cycle`` (the NavigationCycle);
    ``counts`` of messages used per stream and scans rejected; ``goal_xy``."""

    commands: List[Tuple[float, float]] = field(default_factory=list)
    recorded: List[Tuple[float, float]] = field(default_factory=list)
    rows: List[tuple] = field(default_factory=list)
    histograms: List[np.ndarray] = field(default_factory=list)
    reason: str = "end_of_bag"
    cycle: Optional[NavigationCycle] = None
    counts: Dict[str, int] = field(default_factory=dict)
    goal_xy: Tuple[float, float] = (math.nan, math.nan)
    from_ptinav: bool = False
    navigator: Optional[Navigator] = None

    @property
    def reproduces_recording(self) -> bool:
        """The commands are the recorded ones, bit for bit."""
        return len(self.commands) == len(self.recorded) and all(
            a[0] == b[0] and a[1] == b[1] for a, b in zip(self.commands, self.recorded)
        )


def replay(
    path,
    *,
    params: Optional[NavigationParams] = None,
    goal_xy: Optional[Tuple[float, float]] = None,
    topics: Optional[Dict[str, str]] = None,
    on_scans=None,
) -> ReplayResult:
    """Re-run the navigator on the bag at ``path``.

    ``params``: the navigator's parameters (default: the bag's, else the defaults);
    ``goal_xy``: the goal in the navigation frame [m] (default: the bag's); ``topics``:
    topic names by role (:data:`DEFAULT_TOPICS`); ``on_scans``: the ``ptinav sim`` hook
    (``ptinav.viz.ScanPointRecorder``), called after every cycle.

    Raises BagError (one line) for a bag that cannot be read or lacks what is needed."""
    names = dict(DEFAULT_TOPICS)
    names.update({k: v for k, v in (topics or {}).items() if v})
    res = ReplayResult()
    with read_bag(path) as bag:
        missing = [
            f"{role} ({names[role]})" for role in ("scan", "imu", "odom") if names[role] not in bag.topics
        ]
        if missing:
            have = ", ".join(f"{t} [{m}]" for t, (m, _) in sorted(bag.topics.items())) or "none"
            raise BagError(f"{path}: no {', '.join(missing)} topic; the bag has: {have}")
        start = None
        task = TaskParams()
        if "ptinav.start" in bag.custom_data:
            start = json.loads(bag.custom_data["ptinav.start"])
            res.from_ptinav = True
            if params is None and "ptinav.params" in bag.custom_data:
                params = params_from_json(bag.custom_data["ptinav.params"])
            if "ptinav.task" in bag.custom_data:
                task = params_from_json(bag.custom_data["ptinav.task"], TaskParams)
            # the recorded parameters are the cycle's, its goal margin already applied
            task = replace(task, goal_margin=1.0)
        params = params if params is not None else NavigationParams()
        try:
            navigator = Navigator(params, task)
        except (TypeError, ValueError) as exc:
            raise BagError(f"{path}: the recorded parameters are refused: {exc}") from None
        _run(bag, names, navigator, start, goal_xy, res, on_scans)
    return res


def _run(bag, names, nav: Navigator, start, goal_xy, res, on_scans) -> None:
    layout = nav.params.scan
    res.cycle = nav.cycle
    res.navigator = nav
    travel = codec.OdometryTravel()
    counts = {"scan": 0, "imu": 0, "odom": 0, "rejected_scans": 0}
    res.counts = counts
    roles = {v: r for r, v in names.items()}
    started = False
    pending_goal = None
    if start is not None:
        t0 = float(start["t"])
        log_start = int(start["log_ns"])
        pose = Pose(*(float(v) for v in start["pose"]))
        goal = tuple(float(v) for v in start["goal"])
        if goal_xy is not None:
            goal = tuple(goal_xy)
        nav.calibration.bias_radps = np.array([float(v) for v in start["gyro_bias"]])

    def observe(times, ranges, refl, valid, cycle, _frame):  # the frame is n itself
        on_scans(times, ranges, refl, valid, cycle, None)

    for topic, log_ns, msg in bag.messages(set(names.values())):
        role = roles.get(topic)
        if role == "cmd_vel":
            continue
        if role == "goal":
            if pending_goal is None:
                pending_goal = codec.decode_goal(msg)
            continue
        tr = travel.feed(msg) if role == "odom" else None  # every pose: the travel's state
        if not started:
            if start is not None:
                if log_ns <= log_start:
                    continue
                nav.start_in_nav(t0, pose, goal)
            else:
                t0 = codec.ns_to_seconds(codec.stamp_ns(msg.header)) - 1e-6
                goal = _generic_goal(goal_xy, pending_goal, travel)
                nav.start_in_nav(t0, Pose(), goal)
            res.goal_xy = (float(goal[0]), float(goal[1]))
            started = True
        if role == "imu":
            r = codec.decode_imu(msg)
            nav.add_gyro(np.array([r.t_monotonic]), np.array([r.rates_radps], dtype=float))
            counts["imu"] += 1
        elif role == "odom":
            nav.add_encoders([tr.t_monotonic], [(tr.d_left_m, tr.d_right_m)])
            counts["odom"] += 1
        elif role == "scan":
            try:
                s = codec.decode_scan(msg, layout)
            except ValueError:
                counts["rejected_scans"] += 1
                continue
            counts["scan"] += 1
            nav.add_scan(s.t_scan, s.ranges_m, s.reflectivity, s.valid)
            if not nav.ready:
                continue
            decision = nav.step(observe if on_scans is not None else None)
            command, diag = decision.command, decision.diagnostics
            v, w = decision.v, decision.omega
            res.commands.append((v, w))
            p = diag.pose
            res.rows.append((float(diag.t), p.x, p.y, p.z, p.roll, p.pitch, p.yaw, v, w, command.heading_rad))
            res.histograms.append(np.asarray(diag.histogram, dtype=float))
            if decision.ended is not None:
                res.reason = decision.ended
                break
    if not started:
        raise BagError("the bag has no message of the scan, imu or odom topics after the task's start")
    if names["cmd_vel"] in bag.topics:  # the recorded commands, the one that ended the task too
        res.recorded = [
            codec.decode_twist(m)
            for _, log_ns, m in bag.messages({names["cmd_vel"]})
            if start is None or log_ns > log_start
        ]


def _generic_goal(goal_xy, goal_msg, travel) -> Tuple[float, float]:
    if goal_xy is not None:
        return float(goal_xy[0]), float(goal_xy[1])
    if goal_msg is None:
        raise BagError("no goal: the bag has no goal message before its sensor data; give --goal X Y")
    x0, y0, _, yaw0 = travel.pose if travel.pose is not None else (0.0, 0.0, 0.0, 0.0)
    return xy_in_frame(goal_msg.x, goal_msg.y, x0, y0, yaw0)


TRAJECTORY_COLUMNS = ("t", "x", "y", "z", "roll", "pitch", "yaw", "v", "omega", "heading_cmd")


def write_outputs(res: ReplayResult, out_dir, recorder=None) -> List[Path]:
    """``trajectory.csv`` (navigation frame), ``histograms.npz`` (t, PTI per cycle),
    ``map.npz`` (docs/run-format.md), ``replay.json`` and, with a ScanPointRecorder,
    ``points.npz`` into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "trajectory.csv", out / "histograms.npz", out / "map.npz", out / "replay.json"]
    with paths[0].open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(TRAJECTORY_COLUMNS)
        for row in res.rows:
            w.writerow([repr(float(x)) for x in row])
    t = np.array([r[0] for r in res.rows], dtype=float)
    h = np.stack(res.histograms) if res.histograms else np.zeros((0, 0))
    np.savez_compressed(paths[1], t=t, histogram=h)
    res.cycle.save_map(paths[2])
    summary = {
        "reason": res.reason,
        "cycles": len(res.commands),
        "goal_xy": list(res.goal_xy),
        "recorded_commands": len(res.recorded),
        "from_ptinav": res.from_ptinav,
        "reproduces_recording": res.reproduces_recording if res.recorded else None,
        "messages": res.counts,
    }
    paths[3].write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    if recorder is not None:
        paths.append(recorder.save(out / "points.npz"))
    return paths
