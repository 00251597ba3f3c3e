"""The navigator (docs/navigator.md): one object between the samples and the command, the
same in ``ptinav sim``, ``ptinav run`` and ``ptinav replay``.

- its level start: roll and pitch from gravity, on the robot as in the simulator;
- its goal margin and give-up rules, with a stand-in cycle;
- the robot loop on the emulated robot: a start on a 10° slope reads the slope as 10° and
  the flat ground beside it as flat;
- the same recorded sensor stream through the robot loop (drivers on the emulators) and
  through the in-process path of the replay gives the same commands, bit for bit.
"""

import math
import os
from contextlib import ExitStack
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from ptinav.core import NavigationParams, Pose
from ptinav.frames import attitude_from_gravity, gravity_in_body, rotation_from_euler
from ptinav.nav import NavigationLoop, Navigator, TaskParams
from ptinav.nav.status import StatusLine
from ptinav.sim import scenario_from_dict

BEAMS = NavigationParams().scan.beams


@pytest.mark.parametrize("roll, pitch", [(0.0, 0.0), (0.2, -0.1), (-0.3, 0.25), (0.01, 1.2)])
def test_roll_and_pitch_from_gravity_invert_the_attitude(roll, pitch):
    # gravity (0, 0, -1) of the level frame seen from a body at (roll, pitch, any yaw)
    g_body = rotation_from_euler(roll, pitch, 0.7).T @ np.array([0.0, 0.0, -1.0])
    assert np.allclose(g_body, gravity_in_body(roll, pitch), atol=1e-12)
    r, p = attitude_from_gravity(3.0 * g_body)  # any length
    assert r == pytest.approx(roll, abs=1e-12) and p == pytest.approx(pitch, abs=1e-12)


def test_a_nose_down_robot_has_a_positive_pitch_rep_103():
    # nose down: gravity has a forward component in the body frame
    r, p = attitude_from_gravity((math.sin(0.1), 0.0, -math.cos(0.1)))
    assert p == pytest.approx(0.1) and r == pytest.approx(0.0)
    # a positive roll (about x forward) turns y toward z: gravity gains a −y component
    r, p = attitude_from_gravity(gravity_in_body(0.1, 0.0))
    assert gravity_in_body(0.1, 0.0)[1] < 0.0 and r == pytest.approx(0.1)


@pytest.mark.parametrize("gravity", [(0.0, 0.0, 0.0), (math.nan, 0.0, -1.0)])
def test_gravity_that_says_nothing_is_refused(gravity):
    with pytest.raises(ValueError, match="gravity"):
        attitude_from_gravity(gravity)


def test_calibration_uses_the_rates_and_gravity_unless_the_robot_moved():
    nav = Navigator()
    rates = np.array([[0.01, 0.0, -0.02]] * 10) + 1e-4 * np.arange(10)[:, None]
    g = np.array([gravity_in_body(0.05, -0.1)] * 9 + [(0.0, 0.0, 0.0)])  # one reading without accelerations
    cal = nav.calibrate(rates, g, duration_s=1.0)
    assert cal.used and cal.gravity_samples == 9
    assert np.allclose(cal.bias_radps, rates.mean(axis=0))
    assert cal.roll_rad == pytest.approx(0.05) and cal.pitch_rad == pytest.approx(-0.1)
    moved = nav.calibrate(rates, g, moved=True)
    assert not moved.used and np.all(moved.bias_radps == 0.0) and moved.pitch_rad == 0.0


def test_a_level_start_puts_the_measured_attitude_in_a_level_frame_and_the_goal_in_it():
    nav = Navigator(task=TaskParams())
    nav.calibrate(np.zeros((5, 3)), [gravity_in_body(0.0, math.radians(10.0))] * 5)
    start = nav.start(0.0, (3.0, 1.0))
    assert start.pitch == pytest.approx(math.radians(10.0)) and nav.goal_n == pytest.approx((3.0, 1.0))
    body = Navigator(task=TaskParams(level_start=False))
    body.calibrate(np.zeros((5, 3)), [gravity_in_body(0.0, math.radians(10.0))] * 5)
    start = body.start(0.0, (3.0, 1.0))
    assert start.pitch == pytest.approx(0.0, abs=1e-12)
    assert body.goal_n[0] == pytest.approx(3.0 * math.cos(math.radians(10.0)))  # x along the tilted body


@pytest.mark.parametrize(
    "field, value",
    [
        ("goal_margin", 0.0),
        ("goal_margin", 1.5),
        ("give_up_s", -1.0),
        ("progress_m", math.nan),
        ("blocked_give_up_s", True),
        ("level_start", 1),
        ("gyro_calibration_s", 601.0),
    ],
)
def test_impossible_task_parameters_are_refused(field, value):
    with pytest.raises(ValueError, match=f"TaskParams.{field}"):
        TaskParams(**{field: value})


def test_the_goal_margin_applies_to_the_given_tolerance():
    assert Navigator(goal_tolerance_m=0.5).params.steering.goal_tolerance_m == pytest.approx(0.35)
    assert Navigator().params.steering.goal_tolerance_m == pytest.approx(
        0.7 * NavigationParams().steering.goal_tolerance_m
    )


class StandInCycle:
    """A cycle whose commands say: blocked from ``blocked_from`` on, distance ``dist(i)``."""

    def __init__(self, dist=lambda i: 10.0, blocked_from=None):
        self.dist, self.blocked_from, self.i = dist, blocked_from, -1

    def reset(self, pose, t, goal):
        pass

    def run(self, times, ranges, refl, valid, **kw):
        self.i += 1
        blocked = self.blocked_from is not None and self.i >= self.blocked_from
        return (
            SimpleNamespace(
                v_mps=0.3,
                omega_radps=0.0,
                reached=False,
                gave_up=False,
                blocked=blocked,
                distance_to_goal_m=self.dist(self.i),
            ),
            SimpleNamespace(pose=Pose()),
        )


def drive(nav, cycles, dt=0.1):
    """Feed ``cycles`` batches of K scans, 1/75 s apart; the decisions."""
    out, t = [], 0.0
    for _ in range(cycles):
        for _ in range(nav.k_scans):
            t += dt / nav.k_scans
            nav.add_scan(t, np.ones(BEAMS), np.zeros(BEAMS), np.ones(BEAMS, bool))
        out.append(nav.step())
        if out[-1].ended:
            break
    return out


def test_no_progress_for_give_up_s_gives_up_and_progress_does_not():
    task = TaskParams(give_up_s=2.0, progress_m=0.5)
    stuck = Navigator(task=task, cycle=StandInCycle())
    stuck.start(0.0, (10.0, 0.0))
    d = drive(stuck, 100)
    assert d[-1].ended == "gave_up" and "no progress" in d[-1].reason and (d[-1].v, d[-1].omega) == (0.0, 0.0)
    assert 20 <= len(d) <= 23  # 2 s of 0.1-s cycles after the first
    going = Navigator(task=task, cycle=StandInCycle(dist=lambda i: 10.0 - 0.06 * i))
    going.start(0.0, (10.0, 0.0))
    assert all(x.ended is None for x in drive(going, 100))


def test_the_routes_own_give_up_replaces_the_progress_rule_not_the_blocked_one():
    params = NavigationParams()
    params = replace(params, route=replace(params.route, enabled=True))
    task = TaskParams(give_up_s=1.0, blocked_give_up_s=3.0)
    nav = Navigator(params, task, cycle=StandInCycle(blocked_from=50))
    nav.start(0.0, (10.0, 0.0))
    d = drive(nav, 200)
    assert d[-1].ended == "gave_up" and "no free sector" in d[-1].reason
    assert len(d) > 50 + 29  # no progress for 5 s before it was blocked: the route decides that


def test_a_full_batch_must_be_stepped_first():
    nav = Navigator(cycle=StandInCycle())
    nav.start(0.0, (1.0, 0.0))
    for k in range(nav.k_scans):
        nav.add_scan(0.01 * (k + 1), np.ones(BEAMS), np.zeros(BEAMS), np.ones(BEAMS, bool))
    with pytest.raises(RuntimeError, match="full"):
        nav.add_scan(1.0, np.ones(BEAMS), np.zeros(BEAMS), np.ones(BEAMS, bool))


# --- the robot loop on the emulated robot ------------------------------------------------

#: A 10° cross slope, 3 m wide, between a street (z = 0) and a plateau at its top; the robot
#: stands on it facing along it, so it starts rolled by 10°, and its scanner sees the slope
#: ahead and the street beside it.
RISE = 3.0 * math.tan(math.radians(10.0))
CROSS_SLOPE = {
    "name": "cross_slope",
    "description": "a 10° cross slope between a street and a plateau",
    "world": {"size": [9.0, 7.0], "resolution": 0.02, "roughness": 0.002, "seed": 4},
    "start": {"xy": [1.0, 3.5], "yaw": 0.0},
    "goal": {"xy": [7.0, 3.5], "tolerance": 0.3},
    "limits": {"time": 60.0},
    "features": [
        {"kind": "ramp", "center": [4.5, 3.5], "size": [3.0, 9.0], "yaw": 90.0, "base": 0.0, "rise": RISE},
        {"kind": "box", "center": [4.5, 6.0], "size": [9.0, 2.0], "height": RISE},
    ],
}


def emulated_run(tmp_path, scenario, seconds, recorder=None, **task):
    """The robot loop with the real drivers on the emulated robot, in this process, for
    ``seconds`` after a 1 s calibration; (loop, result)."""
    from ptinav.emulated_robot import EmulatedRobot
    from ptinav.nav.robot import open_devices

    with EmulatedRobot(scenario_from_dict(scenario), tmp_path / "ports", tcp_port=None) as world:
        cfg = world.robot_config().replace(
            loop={"time_limit_s": seconds, "status_rate_hz": 0.0}, task={"gyro_calibration_s": 1.0, **task}
        )
        with ExitStack() as stack:
            laser, gyro, robot = open_devices(cfg, stack)
            loop = NavigationLoop(
                laser,
                gyro,
                robot,
                world.goal_nav,
                params=cfg.navigation_params(),
                limits=cfg.robot_limits(),
                watchdog=cfg.watchdog_params(),
                loop=cfg.loop_params(),
                task=cfg.task_params(),
                status=StatusLine(0),
                recorder=recorder,
            )
            result = loop.run()
        world.raise_if_failed()
    return loop, result


def plane_slope_deg(cells, select):
    """The slope [°] of the plane fitted to the map cells that ``select(x, y)`` picks."""
    cs = NavigationParams().map.cell_size_m
    x, y = (cells["i"] + 0.5) * cs, (cells["j"] + 0.5) * cs
    sel = select(x, y)
    a = np.c_[x[sel], y[sel], np.ones(int(sel.sum()))]
    c, *_ = np.linalg.lstsq(a, cells["elevation"][sel], rcond=None)
    return math.degrees(math.atan(math.hypot(c[0], c[1]))), int(sel.sum())


def test_a_start_on_a_10_degree_slope_reads_the_slope_as_10_degrees_and_the_street_as_flat(tmp_path):
    loop, result = emulated_run(tmp_path, CROSS_SLOPE, 5.0)
    assert result.reason == "time_limit" and result.cycles > 10
    cal = result.gyro_calibration
    assert cal["used"] and cal["gravity_samples"] > 50
    assert cal["start_roll_deg"] == pytest.approx(10.0, abs=1.0)  # the model's wheels sit on the slope
    cells = loop.cycle.map_cells()
    slope, n_slope = plane_slope_deg(cells, lambda x, y: (x > 0.5) & (np.abs(y) < 1.2))
    flat, n_flat = plane_slope_deg(cells, lambda x, y: (x > 0.5) & (y < -1.7))
    assert n_slope > 150 and n_flat > 150
    # 9.98° and 0.15° on an idle machine; with both cores busy, gyro packets that arrive in
    # bunches tilt the attitude by up to about 2° (docs/visualisation.md, "Under load").
    # In the body frame of the start the two read about 1° and 10° (docs/navigator.md).
    assert slope == pytest.approx(10.0, abs=3.0)
    assert flat < 3.0


def test_the_robot_loop_and_the_replay_give_the_same_commands_from_the_same_stream(tmp_path):
    # The robot path (drivers on the emulators, threads, pseudo-terminals) records what its
    # navigator got; the in-process path of `ptinav replay` feeds that stream to a navigator
    # of the same class and must give the same commands, bit for bit.
    if os.environ.get("PTINAV_TEST_ROS") != "1":
        pytest.importorskip("rosbags")
    from ptinav.ros.bag import RunRecorder
    from ptinav.ros.replay import replay

    layout = NavigationParams().scan
    recorder = RunRecorder(tmp_path / "bag", layout, track_m=0.357, beam_interval_s=1.0 / (360.0 * 75.0))
    try:
        loop, result = emulated_run(tmp_path, CROSS_SLOPE, 4.0, recorder=recorder)
    finally:
        recorder.close()
    assert result.cycles > 10 and recorder.counts["scan"] == 7 * result.cycles
    res = replay(tmp_path / "bag")
    assert type(res.navigator) is type(loop.navigator) is Navigator
    assert len(res.commands) == result.cycles and res.reproduces_recording
    assert any(v > 0.05 for v, _ in res.commands)  # it drove
    # the replay's navigator started where the robot's did: the level start's attitude
    assert res.rows[0][4] == pytest.approx(loop.navigator.calibration.roll_rad, abs=0.02)
