"""``ptinav ros``: the navigator as a ROS 2 node (docs/ros.md). Needs the ``ros`` extra.

The node runs :class:`ptinav.nav.NavigationLoop`, the loop of ``ptinav run``, on the
devices of :mod:`ptinav.ros.devices`: its watchdogs, command limits, gyro calibration and
shutdown are those of the robot. rclpy only carries bytes (subscriptions and publishers
in raw mode); :mod:`ptinav.ros.codec` encodes and decodes them.

A task starts with a goal (geometry_msgs/PoseStamped on ``/goal_pose``, in the odom frame
or in base_link) and ends when the loop ends (goal reached, search exhausted, a device
lost, the time limit); the node then holds v = ω = 0 and waits for the next goal. A goal
that comes during a task moves the goal of that task (the map is kept). The navigation
frame of a task is the body frame when it starts (docs/robot.md); the node keeps the
odometry pose of that moment to bring goals and maps into the odom frame.

Threads: the ROS executor (callbacks: decode and queue; the diagnostics timer), the
loop's reader threads and its main thread (the caller of :meth:`PtinavNode.run`), and one
output thread that turns the map into an OccupancyGrid and a PointCloud2 and the PTI
histogram into markers, so that none of it delays a command.
"""

from __future__ import annotations

import importlib
import math
import queue
import signal
import threading
from typing import Callable, List, Optional, Tuple

import numpy as np
import rclpy
import rclpy.duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ptinav.core import NavigationCycle
from ptinav.frames import xy_from_frame, xy_in_frame
from ptinav.nav.loop import LoopResult, NavigationLoop
from ptinav.nav.navigator import with_goal_margin
from ptinav.nav.status import StatusLine
from ptinav.ros import codec, grids
from ptinav.ros.devices import RosBase, RosImu, RosLaser
from ptinav.ros.params import NodeParams


def message_class(msgtype: str):
    """The rclpy class of ``"pkg/msg/Name"`` (its type support; the bytes are ours)."""
    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _sensor_qos(depth: int, reliable: bool) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
    )


class _TaskCycle:
    """The navigation cycle of one task, as the loop sees it: forwards every call, and
    around them moves goals into the navigation frame, stamps the command and hands the
    outputs to the output thread."""

    def __init__(self, inner: NavigationCycle, node: "PtinavNode") -> None:
        self._inner, self._node = inner, node
        self.origin: Tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # odom pose at start
        self._goal_version = -1
        self._last_map = -math.inf

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def reset(self, start, t, goal_xy) -> None:
        node = self._node
        pose = node.base.pose
        self.origin = pose if pose is not None else (0.0, 0.0, 0.0, 0.0)
        version, goal = node.goal_in_odom()
        self._goal_version = version
        gx, gy = self.to_nav(goal)
        if node.loop is not None:
            node.loop.goal_xy = (gx, gy)
        self._inner.reset(start, t, (gx, gy))

    def to_nav(self, xy) -> Tuple[float, float]:
        x0, y0, _, yaw0 = self.origin
        return xy_in_frame(xy[0], xy[1], x0, y0, yaw0)

    def run(self, scan_times, ranges, reflectivity, valid, **kwargs):
        node = self._node
        version, goal = node.goal_in_odom()
        if version != self._goal_version:  # a new goal during the task: the map stays
            self._goal_version = version
            gxy = self.to_nav(goal)
            self._inner.set_goal(gxy)
            if node.loop is not None:
                node.loop.goal_xy = gxy
        command, diag = self._inner.run(scan_times, ranges, reflectivity, valid, **kwargs)
        node.base.next_stamp_ns = node.laser.stamp_of(float(scan_times[-1]))
        try:  # the outputs must never stop the robot
            now = node.now()
            node.offer_output(
                "markers",
                (
                    diag.histogram.copy(),
                    np.asarray(command.blocked_sectors).copy(),
                    tuple(command.valleys),
                    int(command.winning_valley),
                    float(command.heading_rad),
                    float(diag.pose.yaw),
                ),
            )
            if now - self._last_map >= node.params.ros.map_period_s:
                self._last_map = now
                node.offer_output("map", (self._inner.map_cells(), self.origin))
        except Exception as exc:  # noqa: BLE001 - counted, never raised into the loop
            node.output_errors += 1
            node.last_output_error = f"{type(exc).__name__}: {exc}"
        return command, diag


class PtinavNode:
    """The ROS 2 node.

    Parameters
    ----------
    params : NodeParams
        From :func:`ptinav.ros.params.load_node_params`.
    context : rclpy.context.Context, optional
        An initialised context (default: rclpy's global one, initialised by the caller).
    name : str
        The node's name.
    status : StatusLine, optional
        The loop's status line (default: none).
    log : callable, optional
        Where one-line messages go (default: the node's logger).
    """

    def __init__(
        self,
        params: NodeParams,
        *,
        context=None,
        name: str = "ptinav",
        status: Optional[StatusLine] = None,
        log: Optional[Callable[[str], None]] = None,
    ) -> None:
        self.params = params
        rp = params.ros
        self.node = Node(
            name, context=context, parameter_overrides=[Parameter("use_sim_time", value=params.use_sim_time)]
        )
        self._clock = self.node.get_clock()
        self._log = log if log is not None else (lambda line: self.node.get_logger().info(line))
        self.nav_params = params.config.navigation_params()
        self.laser = RosLaser(self.nav_params.scan, self.now, depth=rp.queue_depth)
        self.gyro = RosImu(self.now, depth=max(rp.queue_depth, 100))
        self.base = RosBase(self._publish_cmd, self.now, depth=max(rp.queue_depth, 100))
        self.status = status if status is not None else StatusLine(0.0)
        self.loop: Optional[NavigationLoop] = None
        self.results: List[LoopResult] = []
        self.output_errors = 0
        self.last_output_error: Optional[str] = None
        self._goal_lock = threading.Lock()
        self._goal: Optional[Tuple[float, float]] = None
        self._goal_version = 0
        self._goal_event = threading.Event()
        self._stop = threading.Event()
        self.goals_rejected = 0

        reliable = rp.sensor_qos == "reliable"
        n = self.node
        n.create_subscription(
            message_class(codec.LASER_SCAN),
            rp.scan_topic,
            self.laser.offer,
            _sensor_qos(rp.queue_depth, reliable),
            raw=True,
        )
        n.create_subscription(
            message_class(codec.IMU),
            rp.imu_topic,
            self.gyro.offer,
            _sensor_qos(max(rp.queue_depth, 100), reliable),
            raw=True,
        )
        n.create_subscription(
            message_class(codec.ODOMETRY),
            rp.odom_topic,
            self.base.offer_odometry,
            _sensor_qos(max(rp.queue_depth, 100), reliable),
            raw=True,
        )
        n.create_subscription(message_class(codec.POSE_STAMPED), rp.goal_topic, self._on_goal, 10, raw=True)
        cmd_type = codec.TWIST_STAMPED if rp.cmd_vel_stamped else codec.TWIST
        self._cmd_pub = n.create_publisher(message_class(cmd_type), rp.cmd_vel_topic, 10)
        latched = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self._grid_pub = n.create_publisher(
            message_class(codec.OCCUPANCY_GRID), rp.traversability_topic, latched
        )
        self._cloud_pub = n.create_publisher(message_class(codec.POINT_CLOUD2), rp.elevation_topic, latched)
        self._marker_pub = n.create_publisher(message_class(codec.MARKER_ARRAY), rp.markers_topic, 10)
        self._diag_pub = n.create_publisher(message_class(codec.DIAGNOSTIC_ARRAY), rp.diagnostics_topic, 10)
        n.create_timer(rp.diagnostics_period_s, self._publish_diagnostics)

        self._outputs: "queue.Queue" = queue.Queue(maxsize=4)
        self._output_thread = threading.Thread(
            target=self._output_worker, name="ptinav-ros-outputs", daemon=True
        )
        self._output_thread.start()
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(n)
        self._spin_thread = threading.Thread(target=self._spin, name="ptinav-ros-executor", daemon=True)
        self._spin_thread.start()

    # -- clock, goal, commands ----------------------------------------------------------
    def now(self) -> float:
        """The node's clock [s] (ROS time: the system clock, or /clock with use_sim_time)."""
        return self._clock.now().nanoseconds * 1e-9

    def goal_in_odom(self) -> Tuple[int, Tuple[float, float]]:
        with self._goal_lock:
            return self._goal_version, self._goal

    def set_goal(self, x: float, y: float) -> None:
        """A goal in the odom frame [m] (what a PoseStamped on the goal topic does)."""
        with self._goal_lock:
            self._goal = (float(x), float(y))
            self._goal_version += 1
        self._goal_event.set()

    def _on_goal(self, data: bytes) -> None:
        rp = self.params.ros
        try:
            goal = codec.decode_goal(codec.deserialize(data, codec.POSE_STAMPED))
        except ValueError as exc:
            self.goals_rejected += 1
            self._log(f"goal rejected: {exc}")
            return
        frame = goal.frame_id.lstrip("/")
        if frame in (rp.odom_frame, ""):
            self.set_goal(goal.x, goal.y)
        elif frame == rp.base_frame:
            pose = self.base.pose
            if pose is None:
                self.goals_rejected += 1
                self._log(f"goal rejected: in {rp.base_frame}, but no odometry has come yet")
                return
            x0, y0, _, yaw0 = pose
            self.set_goal(*xy_from_frame(goal.x, goal.y, x0, y0, yaw0))
        else:
            self.goals_rejected += 1
            self._log(
                f"goal rejected: frame {goal.frame_id!r}; ptinav takes goals in "
                f"{rp.odom_frame!r} or {rp.base_frame!r} (there is no TF here)"
            )

    def _publish_cmd(self, v: float, w: float, stamp_ns: Optional[int]) -> None:
        rp = self.params.ros
        ns = stamp_ns if stamp_ns is not None else self._clock.now().nanoseconds
        msg = codec.encode_twist(v, w, stamped=rp.cmd_vel_stamped, ns=ns, frame_id=rp.base_frame)
        self._cmd_pub.publish(codec.serialize(msg))

    # -- running --------------------------------------------------------------------------
    def request_stop(self) -> None:
        """End :meth:`run` (from any thread): the task in progress stops the robot."""
        self._stop.set()
        self._goal_event.set()
        loop = self.loop
        if loop is not None:
            loop.request_stop("stopped")

    def run(self, max_tasks: Optional[int] = None) -> List[LoopResult]:
        """Serve goals until :meth:`request_stop`, a signal (SIGINT, SIGTERM) or
        ``max_tasks`` tasks; every end publishes v = ω = 0. Returns the tasks' results."""
        cfg = self.params.config
        old = self._install_signals()
        try:
            self._publish_cmd(0.0, 0.0, None)
            while not self._stop.is_set():
                self._goal_event.wait(0.1)
                if self._stop.is_set():
                    break
                if not self._goal_event.is_set():
                    continue
                self._goal_event.clear()
                task = cfg.task_params()
                cycle = _TaskCycle(NavigationCycle(with_goal_margin(self.nav_params, task)), self)
                loop = NavigationLoop(
                    self.laser,
                    self.gyro,
                    self.base,
                    (0.0, 0.0),
                    params=self.nav_params,
                    limits=cfg.robot_limits(),
                    watchdog=cfg.watchdog_params(),
                    loop=cfg.loop_params(),
                    task=task,
                    status=self.status,
                    cycle=cycle,
                    clock=self.now,
                )
                for dev in (self.laser, self.gyro, self.base):
                    dev.open()
                self.loop = loop
                if self._stop.is_set():
                    loop.request_stop("stopped")
                result = loop.run()  # closes the devices, the motors stopped first
                self.loop = None
                self.results.append(result)
                self._log(
                    f"task ended: {result.reason} after {result.cycles} cycles, "
                    f"{result.distance_to_goal_m:.2f} m from the goal"
                )
                # a signal while the loop was ending (its handler caught it) ends the node too
                if result.reason in ("interrupted", "terminated") or getattr(loop, "_stop_reason", None) in (
                    "interrupted",
                    "terminated",
                ):
                    break
                if max_tasks is not None and len(self.results) >= max_tasks:
                    break
                with self._goal_lock:  # a goal that came during the task is that task's
                    if self._goal_version == getattr(cycle, "_goal_version", -1):
                        self._goal_event.clear()
        finally:
            self._publish_cmd(0.0, 0.0, None)  # a node that ends leaves the robot stopped
            self._restore_signals(old)
        return self.results

    def close(self) -> None:
        """Stop the threads and destroy the node (publishes v = ω = 0 first)."""
        self.request_stop()
        try:
            self._publish_cmd(0.0, 0.0, None)
            # delivered before the node goes (a reliable subscriber acknowledges it)
            self._cmd_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))
        except Exception:  # noqa: BLE001 - the context may be gone already
            pass
        self._outputs.put(None)
        self._output_thread.join(2.0)
        self._executor.shutdown(timeout_sec=1.0)
        self._spin_thread.join(2.0)
        self.node.destroy_node()

    def _spin(self) -> None:
        try:
            while self.node.context.ok() and not self._executor._is_shutdown:
                self._executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - the context was shut down under us
            pass

    def _install_signals(self):
        if threading.current_thread() is not threading.main_thread():
            return {}

        def on_signal(signum, _frame):
            self.request_stop()

        return {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}

    @staticmethod
    def _restore_signals(old) -> None:
        for sig, handler in old.items():
            signal.signal(sig, handler)

    # -- outputs ----------------------------------------------------------------------------
    def offer_output(self, kind: str, payload) -> None:
        try:
            self._outputs.put_nowait((kind, payload))
        except queue.Full:  # the output thread is behind: this one is skipped
            pass

    def _output_worker(self) -> None:
        rp = self.params.ros
        while True:
            job = self._outputs.get()
            if job is None:
                return
            kind, payload = job
            try:
                ns = self._clock.now().nanoseconds
                if kind == "markers":
                    hist, blocked, valleys, winning, heading, yaw = payload
                    msg = codec.encode_histogram_markers(
                        ns, hist, blocked, valleys, winning, heading, yaw, frame_id=rp.base_frame
                    )
                    self._marker_pub.publish(codec.serialize(msg))
                elif kind == "map":
                    cells, origin = payload
                    self._publish_map(ns, cells, origin)
            except Exception as exc:  # noqa: BLE001 - counted in the diagnostics
                self.output_errors += 1
                self.last_output_error = f"{type(exc).__name__}: {exc}"

    def _publish_map(self, ns: int, cells: dict, origin) -> None:
        rp, p = self.params.ros, self.nav_params
        grid = grids.map_grid(cells, p.map.cell_size_m, p.histogram.traversability.patch_half_size)
        values = grids.traversability_values(grid, p)
        x0, y0, z0, yaw0 = origin
        cs = grid["cell_m"]
        # the outer corner of cell (0, 0): half a cell before its centre
        cx, cy = (grid["i0"] - 0.5) * cs, (grid["j0"] - 0.5) * cs
        corner = xy_from_frame(cx, cy, x0, y0, yaw0)
        self._grid_pub.publish(
            codec.serialize(codec.encode_occupancy(ns, values, cs, corner, yaw0, frame_id=rp.odom_frame))
        )
        pts = grids.elevation_points(grid)
        xo, yo = xy_from_frame(pts[:, 0], pts[:, 1], x0, y0, yaw0)
        self._cloud_pub.publish(
            codec.serialize(
                codec.encode_cloud(ns, np.column_stack([xo, yo, pts[:, 2] + z0]), frame_id=rp.odom_frame)
            )
        )

    def _publish_diagnostics(self) -> None:
        try:
            now = self.now()
            loop = self.loop
            values = {}
            level, message = codec.OK, "waiting for a goal"
            for name, dev in (("scan", self.laser), ("imu", self.gyro), ("odom", self.base)):
                c = dev.counters
                values[f"{name}.received"] = c.received
                values[f"{name}.rejected"] = c.rejected
                values[f"{name}.dropped"] = c.dropped
                if c.last_error:
                    values[f"{name}.last_error"] = c.last_error
            if loop is not None and loop.t_start is not None:
                for s, meter in loop.rates.items():
                    values[f"rate.{s}_hz"] = meter.rate_hz(now)
                m = loop.metrics
                values["cycles"] = loop.cycles
                values["cycle_time_s"] = m.compute_s[-1] if m.compute_s else math.nan
                values["latency_s"] = m.latencies_s[-1] if m.latencies_s else math.nan
                for k, v in loop.fault_counters().items():
                    values[f"faults.{k}"] = v
                stopped = loop.events and loop.events[-1]["event"] == "stop"
                values["watchdog"] = ("stopped: " + ",".join(loop.events[-1]["streams"])) if stopped else "ok"
                values["distance_to_goal_m"] = loop.distance_to_goal_m
                if stopped:
                    level, message = codec.WARN, values["watchdog"]
                else:
                    message = "driving" if loop.cycles else "starting (gyro calibration, first scans)"
            values["output_errors"] = self.output_errors
            values["goals_rejected"] = self.goals_rejected
            self._diag_pub.publish(
                codec.serialize(
                    codec.encode_diagnostics(
                        self._clock.now().nanoseconds, "ptinav: navigator", level, message, values
                    )
                )
            )
        except Exception as exc:  # noqa: BLE001 - diagnostics must not take the node down
            self.output_errors += 1
            self.last_output_error = f"diagnostics: {type(exc).__name__}: {exc}"
