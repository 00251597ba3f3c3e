"""The simulated robot as a ROS 2 robot (docs/ros.md, "The simulated robot on ROS").

The world, the P3-DX and the LMS 200 of :mod:`ptinav.sim` are stepped one scan period at
a time, as ``ptinav sim`` steps them; each step publishes what a ROS driver of that robot
would: the step's gyro samples as sensor_msgs/Imu, its encoder samples as
nav_msgs/Odometry (planar wheel odometry, :class:`ptinav.ros.codec.WheelOdometry`), the
scan as sensor_msgs/LaserScan with the reflectivity as intensities, and, with simulated
time, the end of the step on ``/clock``. The robot follows the newest command on
``cmd_vel``. The navigator is not here: whatever listens to these topics drives.

**Lockstep** (``lockstep=True``; simulated time): a real-time closed loop through DDS on
a busy 2-core machine would make the run depend on how fast the machine is. In lockstep
the simulation waits, after each scan that completes a navigation cycle, for the command
of that cycle: a TwistStamped whose stamp is that scan's (the node stamps its commands
so, with ``ros.cmd_vel_stamped``). Which scans complete a cycle (every K-th after the
task started) is learnt from the first command that answers a scan; until then, and
again after a wait that timed out, each scan waits ``probe_s`` for one. Simulated time
does not advance while it waits, so the node's watchdogs see the stream rates of the real
robot whatever the machine's load.

**Real time** (``lockstep=False``): the steps are paced to the wall clock, stamped with
the system clock, and the newest command is applied whenever it comes; what the latency
script measures.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ptinav.core import NavigationParams
from ptinav.frames import gravity_in_body, xy_in_frame
from ptinav.ros import codec
from ptinav.ros.node import message_class
from ptinav.sim.lidar import Lms200Model
from ptinav.sim.robot import P3dxModel
from ptinav.sim.scenario import Scenario
from ptinav.sim.terrain import Terrain


@dataclass
class BridgeResult:
    """How a bridged run went: ``steps`` (scans published), ``commands`` received,
    ``waits_timed_out`` (lockstep), ``collided``/``stalled``/``tipped``, the true
    ``final_pose``, ``trajectory`` (t, x, y per step, world frame), ``command_log``
    (simulated time of arrival, stamp [ns], v, ω per command) and, in real time,
    ``latencies_s``: per answered scan, from its publication to its command's arrival."""

    steps: int = 0
    commands: int = 0
    waits_timed_out: int = 0
    timed_out_at: List[float] = field(default_factory=list)
    collided: bool = False
    stalled: bool = False
    tipped: bool = False
    final_pose: object = None
    trajectory: List[tuple] = field(default_factory=list)
    command_log: List[tuple] = field(default_factory=list)
    latencies_s: List[float] = field(default_factory=list)


class SimRobotBridge:
    """Publish a simulated robot's sensors on ROS 2 and follow its cmd_vel.

    Parameters
    ----------
    scenario : Scenario
        World and start.
    context : rclpy.context.Context, optional
    seed : int, optional
        Noise seed (default: the scenario's).
    lockstep : bool
        Simulated time and lockstep (see the module's text); False: real time.
    params : NavigationParams, optional
        Its scan layout and K (default: the defaults).
    topics : dict, optional
        ``scan``, ``imu``, ``odom``, ``cmd_vel`` (default: the node's defaults).
    timeout_s, probe_s : float
        Lockstep waits [s of wall time]: for a cycle's command, and for a command while
        the cycle's phase is unknown.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        context=None,
        seed: Optional[int] = None,
        lockstep: bool = True,
        params: Optional[NavigationParams] = None,
        topics: Optional[Dict[str, str]] = None,
        timeout_s: float = 20.0,
        probe_s: float = 0.01,
        name: str = "ptinav_sim",
    ) -> None:
        self.scenario = scenario
        self.lockstep = bool(lockstep)
        self.params = params if params is not None else NavigationParams()
        self.timeout_s, self.probe_s = float(timeout_s), float(probe_s)
        seed = scenario.world.seed if seed is None else int(seed)
        seeds = np.random.SeedSequence(seed).spawn(2)
        self.terrain = Terrain.from_scenario(scenario)
        self.robot = P3dxModel.from_scenario(self.terrain, scenario, seed=np.random.default_rng(seeds[0]))
        p = self.params.scan
        self.lidar = Lms200Model(
            self.terrain,
            params=scenario.lidar_params(),
            seed=np.random.default_rng(seeds[1]),
            cast_beams=(p.first_used_beam, p.last_used_beam),
        )
        self.odometry = codec.WheelOdometry(self.robot.params.kinematic_track_m)
        self._last_ticks = np.array(self.robot.encoder_ticks, dtype=float)
        self._last_enc_t = self.robot.t
        t = {"scan": "scan", "imu": "imu", "odom": "odom", "cmd_vel": "cmd_vel"}
        t.update(topics or {})
        reliable = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=200,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
        self.node = Node(name, context=context)
        self._scan_pub = self.node.create_publisher(message_class(codec.LASER_SCAN), t["scan"], reliable)
        self._imu_pub = self.node.create_publisher(message_class(codec.IMU), t["imu"], reliable)
        self._odom_pub = self.node.create_publisher(message_class(codec.ODOMETRY), t["odom"], reliable)
        self._clock_pub = self.node.create_publisher(message_class(codec.CLOCK), "/clock", reliable)
        self._cmds: List[tuple] = []
        self._cmd_sub = self.node.create_subscription(
            message_class(codec.TWIST_STAMPED), t["cmd_vel"], self._on_cmd, 50, raw=True
        )
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self.node)
        self.v_cmd = self.omega_cmd = 0.0
        self._goal_pub = None
        # real time: simulated t ↦ system-clock ns
        self._t0_ns = time.time_ns() if not lockstep else 1_000_000_000

    def _on_cmd(self, data: bytes) -> None:
        msg = codec.deserialize(data, codec.TWIST_STAMPED)
        self._cmds.append((codec.stamp_ns(msg.header), *codec.decode_twist(msg), time.perf_counter()))

    def ns(self, t: float) -> int:
        """The stamp [ns] of simulated time ``t`` [s]."""
        return self._t0_ns + codec.seconds_to_ns(t)

    def wait_for_peers(self, timeout_s: float = 30.0) -> bool:
        """Wait until the sensor topics and cmd_vel have a peer each (discovery)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self._executor.spin_once(timeout_sec=0.05)
            if (
                self._scan_pub.get_subscription_count()
                and self._imu_pub.get_subscription_count()
                and self._odom_pub.get_subscription_count()
                and self._cmd_sub.get_publisher_count() > 0
            ):
                return True
        return False

    def publish_goal(
        self, x: float, y: float, frame_id: str = "odom", topic: str = "/goal_pose", timeout_s: float = 30.0
    ) -> bool:
        """Publish a goal (PoseStamped) once its subscriber is there; False if none came."""
        if self._goal_pub is None:
            latched = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=1,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.VOLATILE,
            )
            self._goal_pub = self.node.create_publisher(message_class(codec.POSE_STAMPED), topic, latched)
        deadline = time.monotonic() + timeout_s
        while not self._goal_pub.get_subscription_count():
            if time.monotonic() > deadline:
                return False
            self._executor.spin_once(timeout_sec=0.05)
        self._goal_pub.publish(codec.serialize(codec.encode_goal(self.ns(self.robot.t), x, y, frame_id)))
        return True

    def publish_clock(self) -> None:
        if self.lockstep:
            self._clock_pub.publish(codec.serialize(codec.clock_msg(self.ns(self.robot.t))))

    def step(self, with_scan: bool = True) -> tuple:
        """One scan period: move under the current command, publish the step's IMU and
        odometry samples, the scan (unless ``with_scan`` is False: a laser gone silent)
        and the clock. Returns (scan stamp [ns], publication wall time)."""
        robot, lidar = self.robot, self.lidar
        dt = lidar.params.scan_period_s
        pose0, t0 = robot.true_pose, robot.t
        st = robot.step(self.v_cmd, self.omega_cmd, dt)
        # the IMU's accelerometers at the robot's attitude (its own acceleration left out)
        gravity = gravity_in_body(st.pose.roll, st.pose.pitch)
        for tg, w in zip(st.gyro.t, st.gyro.rates):
            self._imu_pub.publish(codec.serialize(codec.encode_imu(self.ns(tg), w, gravity=gravity)))
        if st.encoders.t.size:
            ticks = np.column_stack([st.encoders.left, st.encoders.right]).astype(float)
            inc = np.diff(np.vstack([self._last_ticks, ticks]), axis=0) / robot.params.ticks_per_m
            self._last_ticks = ticks[-1]
            for te, (dl, dr) in zip(st.encoders.t, inc):
                msg = self.odometry.step(self.ns(te), float(dl), float(dr), float(te - self._last_enc_t))
                self._last_enc_t = float(te)
                self._odom_pub.publish(codec.serialize(msg))
        ns = self.ns(t0)
        wall = time.perf_counter()
        if with_scan:
            scan = lidar.scan(pose0, t0, pose_end=st.pose)
            self._scan_pub.publish(
                codec.serialize(
                    codec.encode_scan(
                        ns,
                        scan.ranges,
                        scan.reflectivity,
                        scan.valid,
                        self.params.scan,
                        time_increment_s=scan.beam_interval_s,
                        scan_time_s=dt,
                        range_max_m=lidar.params.max_range_m,
                    )
                )
            )
            wall = time.perf_counter()
        self.publish_clock()
        return ns, wall

    def _apply_commands(self, want_ns: Optional[int], phase_known: bool) -> bool:
        """Apply the received commands; True when one answers the scan ``want_ns``."""
        hit = False
        for stamp, v, w, _ in self._cmds:
            self.v_cmd, self.omega_cmd = v, w
            self._result.command_log.append((self.robot.t, stamp, v, w))
            if want_ns is not None and stamp == want_ns and (phase_known or v != 0.0 or w != 0.0):
                hit = True
        self._result.commands += len(self._cmds)
        self._cmds.clear()
        return hit

    def run(
        self,
        *,
        time_s: Optional[float] = None,
        done: Optional[Callable[[], bool]] = None,
        silent_scans: Optional[Callable[[float], bool]] = None,
        hold_for_stop: Optional[Callable[[float], bool]] = None,
    ) -> BridgeResult:
        """Step until ``done()`` is true, the robot collides, stalls or tips, or ``time_s``
        of simulated time (default: the scenario's limit). ``silent_scans(t)`` true: the
        laser publishes nothing in the step that starts at simulated time t (to test the
        watchdog). ``hold_for_stop(t)`` true after a step that ended at t: simulated time
        stands still until a zero command comes (or ``timeout_s``; after one such wait in
        vain, no more)."""
        self._result = res = BridgeResult()
        if not self.lockstep:  # stamps on the system clock from now on
            self._t0_ns = time.time_ns() - codec.seconds_to_ns(self.robot.t)
        limit = self.scenario.limits.time_s if time_s is None else float(time_s)
        k = int(self.params.scans_per_cycle)
        phase: Optional[int] = None
        dt = self.lidar.params.scan_period_s
        wall0 = time.perf_counter()
        pending: Dict[int, float] = {}
        i = 0
        held_in_vain = False
        while self.robot.t < limit:
            t_now = self.robot.t
            with_scan = not (silent_scans is not None and silent_scans(t_now))
            if not with_scan:  # the node's watchdog restarts its batch: learn the phase anew
                phase = None
            ns, wall = self.step(with_scan)
            res.steps += 1
            res.trajectory.append((self.robot.t, self.robot.true_pose.x, self.robot.true_pose.y))
            if self.robot.collided or self.robot.stalled or self.robot.tipped:
                break
            if self.lockstep:
                if with_scan and (phase is None or i % k == phase):
                    deadline = time.perf_counter() + (self.timeout_s if phase is not None else self.probe_s)
                    while True:
                        self._executor.spin_once(timeout_sec=0.002)
                        if self._apply_commands(ns, phase is not None):
                            phase = i % k
                            break
                        if done is not None and done():  # the task ended: no command is due
                            break
                        if time.perf_counter() > deadline:
                            if phase is not None:
                                res.waits_timed_out += 1
                                res.timed_out_at.append(self.robot.t)
                                phase = None
                            break
                else:
                    self._executor.spin_once(timeout_sec=0.0)
                    self._apply_commands(None, True)
            else:
                if with_scan:
                    pending[ns] = wall
                ahead = wall0 + (i + 1) * dt - time.perf_counter()
                end = time.perf_counter() + max(ahead, 0.0)
                while True:
                    self._executor.spin_once(timeout_sec=max(0.0, min(0.002, end - time.perf_counter())))
                    for stamp, v, w, t_rx in self._cmds:
                        if stamp in pending:
                            res.latencies_s.append(t_rx - pending.pop(stamp))
                    self._apply_commands(None, True)
                    if time.perf_counter() >= end:
                        break
                if len(pending) > 1000:
                    pending.clear()
            if (
                hold_for_stop is not None
                and not held_in_vain
                and hold_for_stop(self.robot.t)
                and (self.v_cmd, self.omega_cmd) != (0.0, 0.0)
            ):
                deadline = time.perf_counter() + self.timeout_s
                while (self.v_cmd, self.omega_cmd) != (0.0, 0.0) and time.perf_counter() < deadline:
                    self._executor.spin_once(timeout_sec=0.005)
                    self._apply_commands(None, True)
                held_in_vain = (self.v_cmd, self.omega_cmd) != (0.0, 0.0)  # no stop came: hold no more
                res.waits_timed_out += held_in_vain
            if with_scan:
                i += 1
            if done is not None and done():
                break
        r = self.robot
        res.collided, res.stalled, res.tipped = r.collided, r.stalled, r.tipped
        res.final_pose = r.true_pose
        return res

    def spin(self, seconds: float) -> None:
        """Serve the subscriptions for ``seconds`` of wall time without stepping."""
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            self._executor.spin_once(timeout_sec=0.01)
            self._apply_commands(None, True)

    def close(self) -> None:
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


def goal_in_odom(scenario: Scenario) -> tuple:
    """The scenario's goal in the simulated robot's odom frame (its start pose)."""
    gx, gy = scenario.goal.xy
    sx, sy = scenario.start.xy
    yaw = scenario.start.yaw_rad
    return xy_in_frame(gx, gy, sx, sy, yaw)
