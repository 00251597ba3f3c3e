"""`ptinav ros` in closed loop with the simulated robot, all through rclpy (docs/ros.md).

The simulator (ptinav.ros.simbridge) publishes LaserScan, Imu, Odometry and /clock and
follows cmd_vel; the node runs the navigator of `ptinav run` on them. Both run in this
process, on a domain of their own with discovery on this host only (conftest.py). The
simulation runs in lockstep on simulated time: it waits for each cycle's command, so
nothing here depends on how fast the machine is; the waits are bounded (20 s each).
"""

import math
import os
import threading

import numpy as np
import pytest

if os.environ.get("PTINAV_TEST_ROS") != "1":
    pytest.importorskip("rclpy")

from ptinav.ros import codec  # noqa: E402
from ptinav.sim import load_scenario, scenario_from_dict  # noqa: E402

K_PERIOD_S = 7.0 / 75.0

FLAT = {
    "name": "flat",
    "description": "flat ground, goal 8 m ahead",
    "world": {"size": [12.0, 5.0], "resolution": 0.02, "roughness": 0.003, "seed": 3},
    "start": {"xy": [1.0, 2.5], "yaw": 0.0},
    "goal": {"xy": [9.0, 2.5], "tolerance": 0.3},
    "limits": {"time": 60.0},
}


def _node_params(**loop):
    from ptinav.ros.params import node_params_from_dict

    return node_params_from_dict(
        {
            "use_sim_time": True,
            "ros": {"cmd_vel_stamped": True, "sensor_qos": "reliable", "map_period_s": 0.5},
            "steering": {"goal_tolerance_m": 0.3},  # the scenario's; the navigator stops at 0.7 × it
            "loop": {"status_rate_hz": 0.0, **loop},
        }
    )  # the gyro calibrates for 5 s, as in ptinav sim


class _Listener:
    """Keeps the newest message of each topic (raw; transient local where latched),
    spinning in a thread of its own."""

    def __init__(self, ctx, topics):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from ptinav.ros.node import message_class

        self.node = Node("ptinav_test_listener", context=ctx)
        self.latest, self.count, self.diagnostics = {}, {}, []
        for topic, (msgtype, latched) in topics.items():
            qos = QoSProfile(
                depth=1,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
            )
            self.count[topic] = 0
            self.node.create_subscription(
                message_class(msgtype),
                topic,
                lambda data, t=topic, m=msgtype: self._on(t, m, data),
                qos,
                raw=True,
            )
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self._run = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while self._run:
            self.ex.spin_once(timeout_sec=0.05)

    def _on(self, topic, msgtype, data):
        self.latest[topic] = codec.deserialize(data, msgtype)
        self.count[topic] += 1
        if msgtype == codec.DIAGNOSTIC_ARRAY:
            self.diagnostics.append(self.latest[topic])

    def wait(self, topic, timeout_s=20.0):
        import time

        end = time.monotonic() + timeout_s
        while topic not in self.latest and time.monotonic() < end:
            time.sleep(0.05)
        return self.latest.get(topic)

    def close(self):
        self._run = False
        self._thread.join(5.0)
        self.ex.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


def _start(ctx, scn, params):
    from ptinav.ros.node import PtinavNode
    from ptinav.ros.simbridge import SimRobotBridge, goal_in_odom

    node = PtinavNode(params, context=ctx, log=lambda line: None)
    bridge = SimRobotBridge(scn, context=ctx, params=node.nav_params)
    assert bridge.wait_for_peers(), "the node's topics were not discovered"
    assert bridge.publish_goal(*goal_in_odom(scn))  # on /goal_pose, as RViz sends it
    th = threading.Thread(target=node.run, kwargs={"max_tasks": 1}, daemon=True)
    th.start()
    return node, bridge, th


def _stop(node, bridge, th):
    node.request_stop()
    th.join(10.0)
    node.close()
    bridge.close()


def _cell_value(grid, xo, yo):
    """Value of the OccupancyGrid cell holding odom point (xo, yo) (None outside)."""
    info = grid.info
    yaw = codec.yaw_of(info.origin.orientation)
    dx, dy = xo - info.origin.position.x, yo - info.origin.position.y
    u = math.cos(yaw) * dx + math.sin(yaw) * dy
    v = -math.sin(yaw) * dx + math.cos(yaw) * dy
    c, r = int(math.floor(u / info.resolution)), int(math.floor(v / info.resolution))
    values = codec.decode_occupancy(grid)
    if 0 <= r < values.shape[0] and 0 <= c < values.shape[1]:
        return int(values[r, c])
    return None


def test_node_drives_the_simulated_robot_to_the_fig7_goal_and_maps_curbs_not_ramps(ros_context):
    scn = load_scenario("fig7")
    node, bridge, th = _start(ros_context, scn, _node_params())
    start = bridge.robot.true_pose  # at rest on the 3 mm roughness: tilted by about 1°
    out = _Listener(
        ros_context,
        {
            "traversability": (codec.OCCUPANCY_GRID, True),
            "elevation": (codec.POINT_CLOUD2, True),
            "pti_histogram": (codec.MARKER_ARRAY, False),
            "/diagnostics": (codec.DIAGNOSTIC_ARRAY, False),
        },
    )
    try:
        res = bridge.run(done=lambda: bool(node.results))
        th.join(10.0)
        g = out.wait("traversability")
        cloud = out.wait("elevation")
    finally:
        out.close()
        _stop(node, bridge, th)
    assert node.results and node.results[0].reason == "reached", node.results
    # the level start took roll and pitch from the Imu's linear acceleration
    cal = node.results[0].gyro_calibration
    assert cal["used"] and cal["gravity_samples"] > 100
    assert cal["start_roll_deg"] == pytest.approx(math.degrees(start.roll), abs=0.2)
    assert cal["start_pitch_deg"] == pytest.approx(math.degrees(start.pitch), abs=0.2)
    assert not (res.collided or res.stalled or res.tipped)
    p = res.final_pose
    assert math.hypot(p.x - scn.goal.xy[0], p.y - scn.goal.xy[1]) <= scn.goal.tolerance
    assert res.waits_timed_out == 0
    assert res.commands > 300  # one per cycle, through cmd_vel
    # it took the ramps: on the way the robot left the straight line by more than 1.5 m
    assert max(abs(x - 8.0) for _, x, _ in res.trajectory) > 1.5

    # the elevation map, in odom: the plaza before G1 above the sidewalk above the street
    # (the map is in the body frame at the start, which may be tilted a little, so the
    # heights are compared in order only)
    assert cloud is not None and cloud.header.frame_id == "odom"
    pts = codec.decode_cloud(cloud).astype(float)
    assert pts.shape[0] > 5000

    def level(xo, yo):
        near = np.hypot(pts[:, 0] - xo, pts[:, 1] - yo) < 0.4
        assert near.sum() > 10
        return float(np.median(pts[near, 2]))

    street, sidewalk, plaza = level(3.0, 0.0), level(7.5, 0.0), level(12.5, 0.0)  # world y 4.5, 9, 14
    assert street + 0.05 < sidewalk < plaza - 0.05, (street, sidewalk, plaza)
    # the PTI histogram, its valley and heading; the diagnostics
    markers = out.latest.get("pti_histogram")
    assert markers is not None and [m.ns for m in markers.markers][1:] == [
        "pti_histogram",
        "pti_valley",
        "pti_heading",
    ]
    assert len(markers.markers[1].points) == 2 * node.nav_params.histogram.sectors
    assert out.count["/diagnostics"] >= 10  # once a simulated second
    during = [d.status[0] for d in out.diagnostics if any(kv.key == "cycles" for kv in d.status[0].values)]
    assert len(during) >= 10
    diag = during[-1]
    keys = {kv.key: kv.value for kv in diag.values}
    assert diag.name == "ptinav: navigator" and int(keys["cycles"]) > 100 and keys["watchdog"] == "ok"
    assert float(keys["rate.scan_hz"]) == pytest.approx(75.0, abs=10.0)

    assert g is not None and g.header.frame_id == "odom"
    sx, sy = scn.start.xy

    def at(wx, wy):  # world → odom (the start pose: facing +y)
        return _cell_value(g, wy - sy, -(wx - sx))

    def worst_near(wx, wy, r=0.12):
        vals = [at(wx + dx, wy + dy) for dx in (-r, 0, r) for dy in (-r, 0, r)]
        vals = [v for v in vals if v is not None and v >= 0]
        return max(vals) if vals else None

    # curb 1 (y = 6) between the start line and ramp 1, curb 2 (y = 12) near ramp 2
    curbs = [worst_near(x, 6.0) for x in np.arange(7.6, 9.0, 0.16)]
    curbs += [worst_near(x, 12.0) for x in np.arange(7.7, 8.5, 0.16)]
    seen = [v for v in curbs if v is not None]
    assert len(seen) >= 8, curbs
    assert sum(v == 100 for v in seen) >= 0.9 * len(seen), curbs
    # the ramps' running surfaces (1:12, centred x = 10.2 and x = 6.5, 2 m wide): never lethal
    for cx, y0 in ((10.2, 4.6), (6.5, 10.6)):
        ramp = [at(cx + dx, y) for dx in (-0.3, 0.0, 0.3) for y in np.arange(y0 + 0.2, y0 + 1.3, 0.16)]
        known = [v for v in ramp if v is not None and v >= 0]
        assert len(known) >= 0.8 * len(ramp), ramp
        # As the curbs' test allows one cell in ten not lethal, this allows one cell in ten
        # of a ramp lethal: the node's map is not levelled at the start (docs/ros.md), and
        # which IMU and odometry samples a cycle sees varies with the machine's load.
        assert sum(v == 100 for v in known) <= 0.1 * len(known), ramp
        assert float(np.median(known)) < 50, ramp


def test_no_scan_for_200_ms_zeroes_cmd_vel_within_one_cycle(ros_context):
    scn = scenario_from_dict(FLAT)
    node, bridge, th = _start(ros_context, scn, _node_params())
    t_silent = 8.0  # calibration 5 s, then 3 s of driving
    last_scan_end = {"t": None}

    def silent(t):
        gone = t_silent <= t < t_silent + 0.5
        if not gone and t < t_silent:
            last_scan_end["t"] = t + bridge.lidar.params.scan_period_s  # when its step ends
        return gone

    timeout = 0.2
    try:
        # simulated time stands still, once the node could know the scan is late, until a
        # zero command comes: how soon the node answers in real time cannot matter
        res = bridge.run(
            time_s=t_silent + 3.0,
            silent_scans=silent,
            hold_for_stop=lambda t: (
                last_scan_end["t"] is not None and last_scan_end["t"] + timeout < t < t_silent + 0.5
            ),
        )
    finally:
        _stop(node, bridge, th)
    t_last = last_scan_end["t"]
    log = res.command_log
    before = [c for c in log if c[0] <= t_silent]
    assert before and any(v > 0.05 for _, _, v, _ in before), "the robot was not driving before"
    # the first zero command after the last scan, and when (simulated time) it came
    zeros = [c for c in log if c[0] >= t_last and c[2] == 0.0 and c[3] == 0.0]
    assert zeros, "no zero command after the scans stopped"
    assert zeros[0][0] <= t_last + timeout + K_PERIOD_S, (zeros[0], t_last)
    # nothing but zeros until the scans are back, then it drives on
    during = [c for c in log if zeros[0][0] <= c[0] < t_silent + 0.5]
    assert all(v == 0.0 and w == 0.0 for _, _, v, w in during)
    assert any(v > 0.0 for t, _, v, _ in log if t > t_silent + 1.0), "no drive after the scans came back"
    assert node.results and node.results[0].faults["scan_watchdog"] == 1


def test_node_publishes_zero_when_stopped_mid_run(ros_context):
    scn = scenario_from_dict(FLAT)
    node, bridge, th = _start(ros_context, scn, _node_params())
    try:
        res = bridge.run(time_s=8.0)
        assert any(v > 0.05 for _, _, v, _ in res.command_log)
        node.request_stop()
        th.join(10.0)
        bridge.spin(1.0)
    finally:
        _stop(node, bridge, th)
    assert (bridge.v_cmd, bridge.omega_cmd) == (0.0, 0.0)
    assert node.results[0].reason == "stopped"


def test_ptinav_ros_refuses_a_bad_parameter_file_in_one_line(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "p.yaml"
    bad.write_text("ptinav:\n  ros__parameters:\n    limits: {max_speed_mps: 9}\n")
    r = subprocess.run(
        [sys.executable, "-m", "ptinav.cli", "ros", "--params-file", str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    last = r.stderr.strip().splitlines()[-1]  # (an editable install may print its rebuild first)
    assert "Traceback" not in r.stderr
    assert last.startswith("ptinav: error: ") and "limits.max_speed_mps" in last and str(bad) in last


def test_ptinav_ros_process_sends_zero_when_terminated(ros_context, tmp_path):
    """`ptinav ros` as users start it: SIGTERM ends it with exit status 0 and a zero
    command on cmd_vel."""
    import signal
    import subprocess
    import sys
    import time

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from ptinav.ros.node import message_class

    got = []
    node = Node("ptinav_test_cmd", context=ros_context)
    sub = node.create_subscription(
        message_class(codec.TWIST),
        "cmd_vel",
        lambda d: got.append(codec.decode_twist(codec.deserialize(d, codec.TWIST))),
        10,
        raw=True,
    )
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    env = dict(os.environ)  # the fixture's domain and discovery range
    proc = subprocess.Popen(
        [sys.executable, "-m", "ptinav.cli", "ros"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        end = time.monotonic() + 60.0
        while time.monotonic() < end and not sub.get_publisher_count():
            ex.spin_once(timeout_sec=0.1)
        assert sub.get_publisher_count(), "ptinav ros did not come up"
        ex.spin_once(timeout_sec=0.5)
        n_before = len(got)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
        end = time.monotonic() + 5.0
        while time.monotonic() < end and len(got) == n_before:
            ex.spin_once(timeout_sec=0.1)
    finally:
        if proc.poll() is None:
            proc.kill()
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
    assert proc.returncode == 0, err
    assert "stopped" in err
    assert len(got) > n_before and got[-1] == (0.0, 0.0)


def test_a_signal_caught_while_a_task_ends_stops_the_node(ros_context, monkeypatch):
    """A SIGINT or SIGTERM that comes while a task is ending is caught by the loop's
    handler; the node must end on it too, not wait for the next goal."""
    import time

    from ptinav.ros import node as node_mod

    class EndsAsSignalled(node_mod.NavigationLoop):
        def run(self):
            self.request_stop("terminated")  # what the loop's handler does with the signal
            return self.result("reached")  # the task had reached its goal all the same

    monkeypatch.setattr(node_mod, "NavigationLoop", EndsAsSignalled)
    n = node_mod.PtinavNode(_node_params(), context=ros_context, log=lambda line: None)
    n.set_goal(1.0, 0.0)
    guard = threading.Timer(10.0, n.request_stop)
    guard.start()
    t0 = time.monotonic()
    try:
        n.run()
    finally:
        guard.cancel()
        n.close()
    assert time.monotonic() - t0 < 10.0, "the node went on waiting for a goal"
    assert [r.reason for r in n.results] == ["reached"]
