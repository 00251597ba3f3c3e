"""The bundled scenarios in closed loop: the behaviours the paper reports (paper §7, docs/scenarios.md).

Every case runs ``run_simulation`` (no plots) for five seeds, which vary the sensor and
robot noise (docs/scenarios.md has the 20-seed rates). The runs are spread over two
worker processes once per session; each test reads the outcome it checks from them.

- fig7: the goal is reached without a collision, stall or tip; the robot leaves the
  straight line S1 → G1 to avoid the curbs, and it climbs onto the sidewalk and the plaza
  on the ramps, not over a curb.
- fig8: with the polar TI the goal is reached by legs near 45° and 135° (the paper: 50°
  and 140°), never near the fall line; with the conventional TI the robot never gets onto
  the ramp, gives up and stops safely before the time limit.
- indoor, boxes: reached safely, the stage or sidewalk climbed on its ramp.
- unreachable: no collision, ``gave_up``, stopped before the time limit, exit status 1.
- the same seed gives the same trajectory.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from ptinav.sim import load_scenario
from ptinav.sim.run import TRAJECTORY_COLUMNS, run_simulation

SEEDS = (1, 2, 3, 4, 5)
CASES = [
    ("fig7", "polar"),
    ("fig8", "polar"),
    ("fig8", "conventional"),
    ("indoor", "polar"),
    ("boxes", "polar"),
    ("unreachable", "polar"),
]
AXLE_HEIGHT = 0.0975  # body origin above the ground [m] (195 mm wheels)
COL = {name: i for i, name in enumerate(TRAJECTORY_COLUMNS)}


def _run(job):
    name, ti, seed = job
    r = run_simulation(load_scenario(name), ti_mode=ti, seed=seed)
    return job, {
        "metrics": r.metrics(),
        "trajectory": r.trajectory(),
        "blocked": np.array([rec.blocked for rec in r.records], dtype=bool),
        "limit": r.scenario.limits.time_s,
    }


@pytest.fixture(scope="module")
def runs():
    jobs = [(name, ti, seed) for name, ti in CASES for seed in SEEDS] + [("indoor", "polar", 1)]
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as ex:
        done = list(ex.map(_run, jobs))
    out = {}
    for job, res in done[:-1]:
        out[job] = res
    out["repeat"] = done[-1][1]
    return out


def _column(traj, name):
    return traj[:, COL[name]]


def _crossing(traj, level):
    """Rows where the body origin's height first rises through ``level`` [m]."""
    z = _column(traj, "z")
    i = int(np.argmax(z > level))
    assert z[i] > level, f"the robot never rose above z = {level:.3f} m"
    return i


def _safe(m):
    assert not (m["collided"] or m["stalled"] or m["tipped"]), m["event"]


# --- fig7 -------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_fig7_avoids_the_curbs_and_climbs_both_ramps_to_the_goal(runs, seed):
    res = runs[("fig7", "polar", seed)]
    m, traj = res["metrics"], res["trajectory"]
    _safe(m)
    assert m["reached_goal"] and m["final_distance_m"] <= 0.3
    x, y, pitch = _column(traj, "x"), _column(traj, "y"), _column(traj, "pitch")
    # The straight line S1 (8, 1.5) → G1 (8, 14.5) is x = 8; the robot leaves it for the ramps.
    assert np.max(np.abs(x - 8.0)) > 1.5
    # Up from the street (z = 0) to sidewalk A (0.12 m) on ramp 1 (x 9.2 … 11.2, y 4.56 … 6.0),
    # up to plaza B (0.24 m) on ramp 2 (x 5.5 … 7.5, y 10.56 … 12.0): where the height rises
    # halfway, the robot stands on the ramp, nose up by about the ramp's 4.8°, not on a curb.
    for level, (x0, x1), (y0, y1) in ((0.06, (9.2, 11.2), (4.56, 6.0)), (0.18, (5.5, 7.5), (10.56, 12.0))):
        i = _crossing(traj, AXLE_HEIGHT + level)
        assert x0 + 0.2 < x[i] < x1 - 0.2 and y0 < y[i] < y1, (x[i], y[i])
        assert -8.0 < math.degrees(pitch[i]) < -2.0
    # It drove straight at first: no turn before the first curb's hill.
    assert np.all(np.abs(x[y < 3.0] - 8.0) < 0.05)


# --- fig8 -------------------------------------------------------------------------------


def _ramp_legs(traj):
    """(median yaw [deg], rows) of each leg driven on the ramp (5.3 < y < 12.8, v > 0.05)."""
    y, v, yaw = _column(traj, "y"), _column(traj, "v"), np.degrees(_column(traj, "yaw")) % 360.0
    legs, side, rows = [], None, []
    for i in np.nonzero((y > 5.3) & (y < 12.8) & (v > 0.05))[0]:
        s = yaw[i] < 90.0
        if rows and (s != side or i - rows[-1] > 15):
            legs.append(rows)
            rows = []
        side = s
        rows.append(i)
    if rows:
        legs.append(rows)
    return [(float(np.median(yaw[r])), r) for r in legs if len(r) >= 20]


@pytest.mark.parametrize("seed", SEEDS)
def test_fig8_polar_snakes_up_the_steep_ramp_on_diagonal_legs(runs, seed):
    res = runs[("fig8", "polar", seed)]
    m, traj = res["metrics"], res["trajectory"]
    _safe(m)
    assert m["reached_goal"]
    assert _column(traj, "z")[-1] == pytest.approx(AXLE_HEIGHT + 2.1436, abs=0.03)  # on the landing
    legs = _ramp_legs(traj)
    medians = [yaw for yaw, _ in legs]
    # Legs toward the right curb near 50° and toward the left one near 130 … 140° (±15°),
    # alternating: the robot snakes up (paper Fig. 8: 50° and 140°).
    assert any(35.0 <= a <= 65.0 for a in medians), medians
    assert any(115.0 <= a <= 155.0 for a in medians), medians
    assert len(legs) >= 3
    assert all((a < 90.0) != (b < 90.0) for a, b in zip(medians, medians[1:])), medians
    # While moving on the ramp it never heads within 25° of the fall line (a grade above
    # 13.7°; straight up the 15° ramp the P3-DX stalls).
    y, v, yaw = _column(traj, "y"), _column(traj, "v"), np.degrees(_column(traj, "yaw")) % 360.0
    moving = (y > 5.3) & (y < 12.8) & (v > 0.02)
    assert np.all(np.abs(yaw[moving] - 90.0) > 25.0)


@pytest.mark.parametrize("seed", SEEDS)
def test_fig8_conventional_blocks_every_uphill_direction_and_stops_safely(runs, seed):
    res = runs[("fig8", "conventional", seed)]
    m, traj = res["metrics"], res["trajectory"]
    _safe(m)
    assert not m["reached_goal"]
    assert m["gave_up"] and not m["timed_out"]
    assert m["time_s"] < res["limit"] - 60.0  # it does not wander until the time limit
    # The yaw-free TI reads 15° in every direction of the ramp: the robot never gets onto it.
    assert np.max(_column(traj, "z")) < AXLE_HEIGHT + 0.05


# --- indoor, boxes ----------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_indoor_crosses_the_threshold_and_takes_the_wheelchair_ramp_onto_the_stage(runs, seed):
    res = runs[("indoor", "polar", seed)]
    m, traj = res["metrics"], res["trajectory"]
    _safe(m)
    assert m["reached_goal"]
    x, y = _column(traj, "x"), _column(traj, "y")
    # Over the 1.5 cm threshold at x = 3.5 (driven over, not avoided), then up the ramp
    # (x 6.2 … 8.0, y 1.25 … 2.75 between its edge curbs) onto the 15 cm stage.
    assert np.any(x < 3.4) and np.any(x > 3.6)
    i = _crossing(traj, AXLE_HEIGHT + 0.075)
    assert 6.4 < x[i] < 7.8 and 1.25 < y[i] < 2.75, (x[i], y[i])
    assert _column(traj, "z")[-1] == pytest.approx(AXLE_HEIGHT + 0.15, abs=0.02)


@pytest.mark.parametrize("seed", SEEDS)
def test_boxes_course_is_run_safely_down_the_valley_and_up_the_ramp(runs, seed):
    res = runs[("boxes", "polar", seed)]
    m, traj = res["metrics"], res["trajectory"]
    _safe(m)
    assert m["reached_goal"]
    x, y, z = _column(traj, "x"), _column(traj, "y"), _column(traj, "z")
    # S3 is higher than G3: the robot went down into the valley (z = −0.08) and climbed onto
    # the sidewalk (0.10) on the ramp (x 11 … 13, y 3.1 … 4.9), not over the 18 cm curb.
    assert z[0] > AXLE_HEIGHT + 0.2 and z[-1] == pytest.approx(AXLE_HEIGHT + 0.10, abs=0.03)
    assert np.min(z) < AXLE_HEIGHT - 0.06
    valley = np.nonzero(z < AXLE_HEIGHT - 0.06)[0][-1]
    up = valley + int(np.argmax(z[valley:] > AXLE_HEIGHT + 0.01))
    assert 11.0 < x[up] < 13.0 and 3.1 < y[up] < 4.9, (x[up], y[up])


# --- unreachable ------------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_unreachable_goal_ends_in_a_safe_stop_and_a_reported_failure(runs, seed):
    res = runs[("unreachable", "polar", seed)]
    m, traj = res["metrics"], res["trajectory"]
    _safe(m)
    assert not m["reached_goal"] and m["gave_up"] and not m["timed_out"]
    assert m["time_s"] < res["limit"]  # given up: it does not wander until the time limit
    assert np.all(_column(traj, "y") < 6.0 - 0.2)  # never on (or against) the sidewalk
    assert np.max(_column(traj, "z")) < AXLE_HEIGHT + 0.03


def test_unreachable_makes_the_cli_exit_with_status_1(tmp_path):
    from typer.testing import CliRunner

    from ptinav.cli import app

    out = tmp_path / "run"
    res = CliRunner().invoke(app, ["sim", "unreachable", "--out", str(out), "--no-plots", "--seed", "1"])
    assert res.exit_code == 1, res.output
    assert "gave up" in res.output
    assert (out / "metrics.json").is_file() and (out / "trajectory.csv").is_file()


# --- determinism ------------------------------------------------------------------------


def test_the_same_seed_gives_the_same_trajectory_and_another_seed_another(runs):
    a = runs[("indoor", "polar", 1)]["trajectory"]
    b = runs["repeat"]["trajectory"]
    assert np.array_equal(a, b)
    c = runs[("indoor", "polar", 2)]["trajectory"]
    assert a.shape != c.shape or not np.array_equal(a, c)


# --- the loop's own parameters ----------------------------------------------------------


@pytest.mark.parametrize(
    "field, value",
    [
        ("goal_margin", 0.0),
        ("give_up_s", -1.0),
        ("level_start", 1),
        ("gyro_calibration_s", -0.1),
        ("gyro_calibration_s", math.inf),
    ],
)
def test_loop_params_reject_impossible_values_naming_the_field(field, value):
    from ptinav.nav.navigator import TaskParams

    with pytest.raises(ValueError, match=field):
        TaskParams(**{field: value})


def test_a_level_start_gives_the_navigator_the_start_attitude_and_the_other_the_identity():
    # The boxes start stands on rough ground, pitched by about 1.5°: in a level frame the
    # navigator's attitude follows the true one; in the body frame of the start (paper §7.2)
    # the start attitude reads zero and the frame carries the tilt.
    from dataclasses import replace

    from ptinav.nav.navigator import TaskParams

    scn = load_scenario("boxes")
    scn = replace(scn, limits=replace(scn.limits, time_s=7.0))
    level = run_simulation(scn, seed=1, task=TaskParams())
    body = run_simulation(scn, seed=1, task=TaskParams(level_start=False))
    t_lvl, e_lvl = level.records[0].true_pose, level.records[0].estimated_pose
    assert abs(t_lvl.pitch) > math.radians(1.0)
    assert e_lvl.pitch == pytest.approx(t_lvl.pitch, abs=math.radians(0.2))
    assert e_lvl.roll == pytest.approx(t_lvl.roll, abs=math.radians(0.2))
    assert body.frame_origin.pitch == pytest.approx(t_lvl.pitch, abs=math.radians(0.5))
    assert level.frame_origin.pitch == 0.0 and level.frame_origin.roll == 0.0
