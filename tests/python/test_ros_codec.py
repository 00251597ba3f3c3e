"""The ROS side without ROS: the message codec, the node's parameter file and the
traversability grid (ptinav.ros.codec, .params, .grids; docs/ros.md). Needs rosbags (the
``ros`` extra)."""

import os

import numpy as np
import pytest

if os.environ.get("PTINAV_TEST_ROS") != "1":
    pytest.importorskip("rosbags")

from ptinav.config import ConfigError  # noqa: E402
from ptinav.core import NavigationParams  # noqa: E402
from ptinav.ros import codec, grids  # noqa: E402
from ptinav.ros.params import load_node_params  # noqa: E402

LAYOUT = NavigationParams().scan


def _scan_bytes(ns=1_500_000_123, n=181, **kw):
    ranges = np.linspace(0.5, 7.5, n)
    valid = np.arange(n) % 5 != 0
    refl = (np.arange(n) * 7) % 256
    args = dict(time_increment_s=1.0 / 75.0 / 360.0, scan_time_s=1.0 / 75.0)
    args.update(kw)
    layout = LAYOUT if n == LAYOUT.beams else type(LAYOUT)(beams=n, first_used_beam=1, last_used_beam=n - 2)
    return codec.serialize(codec.encode_scan(ns, ranges, refl, valid, layout, **args)), ranges, valid, refl


def test_laser_scan_round_trip_keeps_ranges_validity_reflectivity_and_times():
    data, ranges, valid, refl = _scan_bytes()
    s = codec.decode_scan(codec.deserialize(data, codec.LASER_SCAN), LAYOUT, t_arrival=12.5)
    assert s.stamp_ns == 1_500_000_123 and s.t_monotonic == 12.5
    inc = float(np.float32(1.0 / 75.0 / 360.0))
    assert s.t_scan == pytest.approx(1.500000123 + 90 * inc, abs=1e-12)
    np.testing.assert_array_equal(s.valid, valid)  # invalid went out as +inf (REP-117)
    np.testing.assert_allclose(s.ranges_m[valid], ranges[valid], rtol=1e-7)  # float32
    assert np.isnan(s.ranges_m[~valid]).all()
    np.testing.assert_array_equal(s.reflectivity, refl)  # 8-bit values survive float32


def test_laser_scan_that_does_not_fit_the_layout_is_refused_by_name():
    data, *_ = _scan_bytes(n=361)
    with pytest.raises(ValueError, match="361 ranges.*scan.beams = 181"):
        codec.decode_scan(codec.deserialize(data, codec.LASER_SCAN), LAYOUT)
    with pytest.raises(ValueError, match="not a sensor_msgs/msg/LaserScan"):
        codec.deserialize(_scan_bytes()[0][:40], codec.LASER_SCAN)


def test_out_of_range_values_are_no_return():
    data, ranges, valid, _ = _scan_bytes(range_min_m=1.0, range_max_m=5.0)
    s = codec.decode_scan(codec.deserialize(data, codec.LASER_SCAN), LAYOUT)
    np.testing.assert_array_equal(s.valid, valid & (ranges >= 1.0) & (ranges <= 5.0))


@pytest.mark.parametrize("left,right", [(0.004, 0.004), (0.003, 0.005), (-0.004, -0.002), (0.002, -0.002)])
def test_odometry_poses_give_back_the_mean_wheel_travel(left, right):
    wheels = codec.WheelOdometry(track_m=0.33)
    travel = codec.OdometryTravel()
    out = []
    for k in range(50):
        msg = wheels.step(k * 10_000_000, left, right, 0.01)
        out.append(travel.feed(codec.deserialize(codec.serialize(msg), codec.ODOMETRY)))
    assert out[0].d_left_m == 0.0  # the first message is the origin
    d = np.array([o.d_left_m for o in out[1:]])
    # a chord of the arc the midpoint rule drives: the mean travel to 1e-6 relative
    np.testing.assert_allclose(d, 0.5 * (left + right), rtol=1e-5, atol=1e-15)
    assert out[-1].t_monotonic == pytest.approx(0.49)


def test_twist_stamped_and_goal_round_trip():
    m = codec.deserialize(
        codec.serialize(codec.encode_twist(0.25, -0.5, stamped=True, ns=42)), codec.TWIST_STAMPED
    )
    assert codec.decode_twist(m) == (0.25, -0.5) and codec.stamp_ns(m.header) == 42
    g = codec.decode_goal(
        codec.deserialize(codec.serialize(codec.encode_goal(7, 3.0, -2.0, yaw=0.7)), codec.POSE_STAMPED)
    )
    assert (g.frame_id, g.x, g.y, g.stamp_ns) == ("odom", 3.0, -2.0, 7) and g.yaw == pytest.approx(0.7)


def _write(tmp_path, text):
    p = tmp_path / "ptinav.yaml"
    p.write_text(text)
    return p


def test_parameter_file_sets_the_robot_tables_and_the_node_table(tmp_path):
    p = load_node_params(
        _write(
            tmp_path,
            """
ptinav:
  ros__parameters:
    use_sim_time: true
    ros: {cmd_vel_stamped: true, scan_topic: /front/scan}
    steering:
      max_speed_mps: 0.3
    watchdog.scan_timeout_s: 0.25
""",
        )
    )
    assert p.use_sim_time and p.ros.cmd_vel_stamped and p.ros.scan_topic == "/front/scan"
    assert p.config.navigation_params().steering.max_speed_mps == 0.3
    assert p.config.watchdog_params().scan_timeout_s == 0.25
    assert load_node_params(None).ros.cmd_vel_stamped is False


@pytest.mark.parametrize(
    "body,message",
    [
        ("ptinav:\n  ros__parameters:\n    steering: {max_speed_mps: -1}\n", r"steering\.max_speed_mps"),
        ("ptinav:\n  ros__parameters:\n    steering: {no_such: 1}\n", r"steering\.no_such"),
        ("ptinav:\n  ros__parameters:\n    ros: {cmd_vel_topic: 'a b'}\n", r"ros\.cmd_vel_topic"),
        ("ptinav:\n  ros__parameters:\n    ros: {colour: red}\n", r"ros\.colour: unknown"),
        ("ptinav:\n  ros__parameters:\n    lms: {port: /dev/ttyUSB0}\n", r"lms: names a serial device"),
        ("other:\n  ros__parameters: {}\n", r"no entry for node 'ptinav'"),
        ("ptinav: [1, 2\n", r"not YAML"),
    ],
)
def test_bad_parameter_file_is_one_line_naming_file_and_key(tmp_path, body, message):
    path = _write(tmp_path, body)
    with pytest.raises(ConfigError, match=message) as info:
        load_node_params(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_traversability_grid_marks_a_curb_lethal_and_a_ramp_free():
    cs = 0.08
    params = NavigationParams()
    x = np.arange(80) * cs
    elev = np.zeros((60, 80))
    elev[:, 40:] = 0.12  # a 12 cm curb at x = 3.2 m
    ramp = (np.arange(60)[:, None] >= 30) & (np.arange(80)[None, :] < 40)
    elev[ramp] = (np.broadcast_to(x, (60, 80))[ramp]) / 12.0 * 0.5  # a 1:24 slope, rising with x
    cells = {
        "i": np.repeat(np.arange(80)[None, :], 60, 0).ravel(),
        "j": np.repeat(np.arange(60)[:, None], 80, 1).ravel(),
        "elevation": elev.ravel(),
        "certainty": np.full(4800, 10, np.uint8),
    }
    g = grids.map_grid(cells, cs, 4)
    v = grids.traversability_values(g, params)
    pad = 4
    assert v[pad + 10, pad + 40] == 100 and v[pad + 10, pad + 39] == 100  # the curb's cells
    assert 0 <= v[pad + 10, pad + 20] <= 5  # flat street
    assert 0 < v[pad + 45, pad + 20] < 100  # on the slope: a cost
    assert v[0, 0] == -1  # the margin: unknown
