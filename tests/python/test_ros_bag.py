"""`ptinav sim --bag` and `ptinav replay` (docs/ros.md, "Record and replay"): the bag is a
rosbag2 that rosbags reads without ROS; replaying it gives the recorded commands bit for
bit."""

import math
import os

import numpy as np
import pytest

if os.environ.get("PTINAV_TEST_ROS") != "1":
    pytest.importorskip("rosbags")

from ptinav.cli import main  # noqa: E402


@pytest.fixture(scope="module")
def fig7_bag(tmp_path_factory):
    d = tmp_path_factory.mktemp("bag")
    bag = d / "fig7"
    assert main(["sim", "fig7", "--out", str(d / "run"), "--no-plots", "--bag", str(bag)]) == 0
    return bag, d / "run"


def test_bag_holds_the_raw_streams_and_the_commands_as_rosbag2_mcap(fig7_bag):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    bag, run = fig7_bag
    assert any(p.suffix == ".mcap" for p in bag.iterdir()) and (bag / "metadata.yaml").exists()
    ts = get_typestore(Stores.ROS2_KILTED)
    with Reader(bag) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert types == {
            "/scan": "sensor_msgs/msg/LaserScan",
            "/imu": "sensor_msgs/msg/Imu",
            "/odom": "nav_msgs/msg/Odometry",
            "/cmd_vel": "geometry_msgs/msg/Twist",
            "/goal_pose": "geometry_msgs/msg/PoseStamped",
        }
        msgs = {t: [] for t in types}
        logs = []
        for conn, log_ns, data in reader.messages():
            msgs[conn.topic].append(ts.deserialize_cdr(data, conn.msgtype))
            logs.append(log_ns)
    assert all(len(msgs[t]) == counts[t] for t in types)
    assert np.all(np.diff(logs) > 0)  # log time: strictly the order the navigator used them
    cycles = len(np.loadtxt(run / "trajectory.csv", delimiter=",", skiprows=1, ndmin=2))
    assert counts["/cmd_vel"] == cycles  # one command per cycle
    assert 7 * cycles <= counts["/scan"] < 7 * (cycles + 1)
    sim_s = counts["/scan"] / 75.0  # 75 Hz scans; gyro 100 Hz, odometry 10 Hz
    assert counts["/imu"] == pytest.approx(100 * (sim_s + 5.0), rel=0.02)  # + the 5 s calibration
    assert counts["/odom"] == pytest.approx(10 * (sim_s + 5.0), rel=0.03)
    assert counts["/goal_pose"] == 1
    scan = msgs["/scan"][100]
    assert len(scan.ranges) == 181 and len(scan.intensities) == 181 and scan.header.frame_id == "laser"
    assert scan.angle_min == pytest.approx(-math.pi / 2) and scan.angle_increment == pytest.approx(
        math.pi / 180
    )
    assert np.any(scan.intensities > 0) and np.all(
        np.isfinite(scan.ranges[15:166]) | np.isinf(scan.ranges[15:166])
    )
    stamps = [s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for s in msgs["/scan"]]
    np.testing.assert_allclose(np.diff(stamps), 1.0 / 75.0, atol=2e-9)
    imu_t = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs["/imu"]]
    assert np.all(np.diff(imu_t) > 0)
    assert msgs["/odom"][-1].header.frame_id == "odom" and msgs["/odom"][-1].child_frame_id == "base_link"
    assert max(abs(m.linear.x) for m in msgs["/cmd_vel"]) > 0.1


def test_replay_of_a_recorded_run_gives_its_commands_bit_for_bit(fig7_bag, tmp_path, capsys):
    from ptinav.ros.replay import replay

    bag, _ = fig7_bag
    res = replay(bag)
    assert res.from_ptinav and res.reason == "reached"
    assert len(res.commands) == len(res.recorded) > 100
    assert [(float(v).hex(), float(w).hex()) for v, w in res.commands] == [
        (float(v).hex(), float(w).hex()) for v, w in res.recorded
    ]
    out = tmp_path / "replay"
    assert main(["replay", str(bag), "--out", str(out)]) == 0
    assert "reproduced bit for bit" in capsys.readouterr().out
    for name in ("trajectory.csv", "map.npz", "histograms.npz", "replay.json"):
        assert (out / name).exists()
    assert np.load(out / "histograms.npz")["histogram"].shape[0] == len(res.commands)


def test_replay_with_other_parameters_reports_the_difference(fig7_bag, tmp_path, capsys):
    bag, _ = fig7_bag
    cfg = tmp_path / "robot.toml"
    cfg.write_text("[steering]\nmax_speed_mps = 0.3\ngoal_tolerance_m = 0.21\n")
    assert main(["replay", str(bag), "--config", str(cfg), "--out", str(tmp_path / "r")]) == 1
    assert "NOT reproduced" in capsys.readouterr().out


def test_replay_of_what_is_not_a_bag_is_one_line(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert "no such bag" in err and err.count("\n") == 1


def test_replay_of_a_foreign_sqlite3_bag_with_other_topic_names(fig7_bag, tmp_path):
    """A rosbag2 not written by ptinav (sqlite3 storage, its own topic names, no
    ptinav metadata): the task starts at its first message, the goal comes from its goal
    message (odom frame), the defaults' parameters."""
    from dataclasses import replace

    from rosbags.rosbag2 import Reader, StoragePlugin, Writer

    from ptinav.core import NavigationParams
    from ptinav.ros import codec
    from ptinav.ros.replay import replay

    src, _ = fig7_bag
    dst = tmp_path / "foreign"
    rename = {
        "/scan": "/front/scan",
        "/imu": "/imu/data",
        "/odom": "/wheel/odom",
        "/goal_pose": "/goal_pose",
        "/cmd_vel": "/cmd_vel",
    }
    with Reader(src) as r, Writer(dst, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        conns = {
            c.id: w.add_connection(rename[c.topic], c.msgtype, typestore=codec.TYPESTORE)
            for c in r.connections
        }
        goal = [m for c, t, m in r.messages() if c.topic == "/goal_pose"]
        gconn = next(c for c in r.connections if c.topic == "/goal_pose")
        w.write(conns[gconn.id], 1, goal[0])  # first: the goal, as a planner sends it
        for c, t, data in r.messages():
            if c.topic != "/goal_pose":
                w.write(conns[c.id], t, data)
    assert any(p.suffix == ".db3" for p in dst.iterdir())
    params = NavigationParams()
    params = replace(params, steering=replace(params.steering, goal_tolerance_m=0.21))
    res = replay(
        dst, params=params, topics={"scan": "/front/scan", "imu": "/imu/data", "odom": "/wheel/odom"}
    )
    assert not res.from_ptinav
    assert res.counts["scan"] > 3000 and res.counts["imu"] > 5000 and res.counts["odom"] > 500
    assert res.goal_xy == pytest.approx((13.0, 0.0), abs=0.01)  # G1 from S1, facing +y
    # open loop, the recorded path: the navigator's own pose ends near the goal
    last = res.rows[-1]
    assert math.hypot(last[1] - 13.0, last[2]) < 0.5
    with pytest.raises(Exception, match="no scan"):
        replay(dst)  # the default topic names are not in it: one line naming the missing topic
