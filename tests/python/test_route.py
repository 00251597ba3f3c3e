"""The navigator's route (docs/route.md): parameters, the [route] table, the plan grid,
and closed loops on generated worlds: a ramp found 4 m to the side, an unreachable goal
given up by the route's rule, and a fixed subset of the benchmark's worlds (two per
family) that must all end safely.

The worlds are the benchmark's own (``ptinav.sim.families``), drawn from their seeds, not
chosen; nothing here depends on the machine's speed.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ptinav.benchmark import run_benchmark
from ptinav.config import config_from_toml
from ptinav.core import ClearanceParams, NavigationParams, RouteParams
from ptinav.nav.navigator import TaskParams
from ptinav.sim import load_scenario
from ptinav.sim.families import FAMILIES, make_world
from ptinav.sim.run import run_simulation

#: The navigator the benchmark measures with the route (docs/benchmark.md).
ROUTED = NavigationParams(
    clearance=ClearanceParams(enabled=True, require_seen_under_body=True, seen_half_width_m=0.08),
    route=RouteParams(enabled=True),
)


@pytest.mark.parametrize(
    "field, value",
    [
        ("cell_factor", 0),
        ("unknown_cost", 0.5),
        ("lookahead_m", math.nan),
        ("max_extent_m", 1e9),
        ("give_up_s", -1.0),
        ("enabled", "yes"),
        ("max_step_m", 0.0),
        ("ramp_slope_deg", 90.0),
    ],
)
def test_impossible_parameters_name_their_field(field, value):
    with pytest.raises(ValueError, match=field):
        RouteParams(**{field: value})


def test_the_route_table_reaches_the_navigator():
    cfg = config_from_toml("[route]\nenabled = true\nlookahead_m = 0.9\n")
    p = cfg.navigation_params()
    assert p.route.enabled and p.route.lookahead_m == 0.9
    assert p.route.unknown_cost == RouteParams().unknown_cost


def test_a_ramp_four_metres_to_the_side_is_found():
    # A curb with a ramp with edge curbs 4 m left of the straight line: the steering
    # alone follows the curb to and fro; the route leads up the ramp. The world is the
    # benchmark's ramp_edge_curbs world of seed 673228719 (its second world of root 0).
    w = make_world("ramp_edge_curbs", 673228719)
    r = run_simulation(w.scenario, seed=2987038826, params=ROUTED, keep_records=True)
    assert not (r.collided or r.stalled or r.tipped), r.verdict
    assert r.reached_goal, r.verdict
    assert all(rec.route["has_route"] for rec in r.records[5:])
    # The plan grid holds the curb: obstacle cells, and a way of finite cost to the goal.
    g = r.cycle.route_grid()
    assert (g["kind"] == 2).sum() > 50
    assert np.isfinite(g["cost_m"]).any()


def test_an_unreachable_goal_ends_in_the_routes_give_up():
    # The goal's sidewalk has no ramp. Once the robot has seen the curb and the walls, no
    # way is left: it stops and gives up by the route's rule, before the time limit (the
    # simulator's own rules are set out of reach).
    r = run_simulation(
        load_scenario("unreachable"),
        params=ROUTED,
        keep_records=True,
        task=TaskParams(give_up_s=1e6, blocked_give_up_s=1e6),
    )
    assert not (r.collided or r.stalled or r.tipped), r.verdict
    assert r.gave_up and not r.timed_out and not r.reached_goal, r.verdict
    last = r.records[-1]
    assert last.route["exhausted"] and not last.route["has_route"]
    assert last.v_cmd == 0.0 and last.omega_cmd == 0.0


def test_the_route_is_off_unless_enabled():
    r = run_simulation(
        load_scenario("fig7"),
        params=replace(ROUTED, route=RouteParams(enabled=False)),
        keep_records=True,
        task=TaskParams(give_up_s=5.0),
    )
    assert all(rec.route["plan_cells"] == 0 for rec in r.records)


def test_a_fixed_subset_of_the_benchmark_ends_safely():
    # Two worlds of every family (the first 2·9 of root seed 0, as `ptinav benchmark`
    # draws them): no run may collide, stall or tip. Reaching the goal is the
    # benchmark's measure, not this test's.
    run = run_benchmark(2 * len(FAMILIES), root_seed=0, jobs=2, params=ROUTED)
    unsafe = [
        (row["family"], row["world_seed"], row["outcome"], row["event"])
        for row in run.rows
        if row["outcome"] in ("collided", "stalled", "tipped", "error")
    ]
    assert not unsafe
    assert {row["family"] for row in run.rows} == set(FAMILIES)
