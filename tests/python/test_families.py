"""Benchmark-world families and the reachability label (docs/worlds.md).

- make_world is deterministic in (family, seed) and rejects unknown families;
- every family gives valid, closed worlds whose start meets the start precondition;
- the reachability label on hand-built tiny cases (flat, a curb without a ramp, a 1:12
  ramp, a 17° ramp wide enough to climb diagonally and one too narrow, a gap narrower
  than the body);
- in the ramp families the path found crosses the curb on the ramp;
- the unreachable share over ~200 mixed worlds is roughly 5–20 %.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from ptinav.sim.families import FAMILIES, BenchmarkWorld, make_world, start_precondition
from ptinav.sim.reachability import ReachabilityResult, SearchGrid, is_reachable, reachability, reaches_border
from ptinav.sim.scenario import Box, Goal, Limits, Ramp, Scenario, Start, World, scenario_from_dict
from ptinav.sim.terrain import rasterize

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SEEDS = range(22)  # 9 families × 22 seeds = 198 mixed worlds


@pytest.fixture(scope="module")
def worlds():
    return {(fam, seed): make_world(fam, seed) for fam in FAMILIES for seed in SEEDS}


# --- API and determinism ----------------------------------------------------------------


def test_families_fixed_order():
    assert FAMILIES == (
        "ramp_open",
        "ramp_edge_curbs",
        "ramp_flared",
        "ramp_recessed",
        "clutter",
        "negative",
        "goal_near_edge",
        "steep_ramp",
        "unreachable",
    )


def test_unknown_family_names_the_choices():
    with pytest.raises(ValueError) as err:
        make_world("moon", 1)
    for fam in FAMILIES:
        assert fam in str(err.value)


def test_negative_seed_rejected():
    with pytest.raises(ValueError):
        make_world("clutter", -1)


@pytest.mark.parametrize("family", FAMILIES)
def test_deterministic(family):
    a, b = make_world(family, 7), make_world(family, 7)
    assert a.scenario.to_toml() == b.scenario.to_toml()
    assert (a.reachable, a.notes) == (b.reachable, b.notes)
    assert make_world(family, 8).scenario.to_toml() != a.scenario.to_toml()


def test_world_fields(worlds):
    for (fam, seed), w in worlds.items():
        assert isinstance(w, BenchmarkWorld)
        assert (w.family, w.seed) == (fam, seed)
        assert w.scenario.name == f"{fam}-{seed}"
        assert isinstance(w.reachable, bool)
        assert w.notes and "\n" not in w.notes


# --- validity -----------------------------------------------------------------------------


def test_worlds_valid(worlds):
    for (fam, seed), w in worlds.items():
        s = w.scenario
        again = scenario_from_dict(tomllib.loads(s.to_toml()))
        assert again == s, f"{s.name}: the TOML does not read back equal"
        assert s.world.resolution == 0.02
        assert s.world.size[0] <= 30.0 and s.world.size[1] <= 30.0, s.name
        assert s.limits.time_s >= 60.0
        dx = s.goal.xy[0] - s.start.xy[0]
        dy = s.goal.xy[1] - s.start.xy[1]
        yaw = math.degrees(math.atan2(dy, dx)) % 360.0
        assert abs((s.start.yaw_deg - yaw + 180.0) % 360.0 - 180.0) < 0.01, f"{s.name}: not facing the goal"
        assert math.hypot(dx, dy) > 3.0, s.name


def test_start_precondition_and_closed(worlds):
    for (fam, seed), w in worlds.items():
        s = w.scenario
        h, _ = rasterize(s)
        assert start_precondition(s, h), f"{s.name}: start precondition violated"
        # (reaches_border raises if the start pose itself is not allowed)
        assert not reaches_border(s, heights=h), f"{s.name}: the robot can drive off the raster"


def test_start_precondition_detects_an_obstacle_ahead():
    s = _flat()
    assert start_precondition(s)
    blocked = _with(s, Box(center=(3.0, 2.0), size=(0.3, 0.3), height=0.3))
    assert not start_precondition(blocked)
    far = _with(s, Box(center=(5.0, 2.0), size=(0.3, 0.3), height=0.3))
    assert start_precondition(far)


def test_reaches_border_needs_an_allowed_start():
    with pytest.raises(ValueError):
        reaches_border(_flat(features=[Box(center=(1.0, 3.0), size=(1.0, 2.0), height=0.2)]))


def test_open_bundled_worlds_are_detected():
    from ptinav.sim import load_scenario

    assert reaches_border(load_scenario("fig7"))  # its street runs off the raster
    assert not reaches_border(load_scenario("indoor"))  # walls all round


def test_labels_match_is_reachable(worlds):
    for key in list(worlds)[::17]:
        w = worlds[key]
        assert is_reachable(w.scenario) == w.reachable


def test_unreachable_family_labelled_unreachable(worlds):
    for seed in SEEDS:
        assert not worlds[("unreachable", seed)].reachable, worlds[("unreachable", seed)].notes


def test_unreachable_share(worlds):
    share = sum(not w.reachable for w in worlds.values()) / len(worlds)
    assert 0.05 <= share <= 0.20, share


@pytest.mark.parametrize("family", ["ramp_open", "ramp_edge_curbs", "ramp_flared", "ramp_recessed"])
def test_ramp_families_climb_on_the_ramp(worlds, family):
    for seed in range(10):
        s = worlds[(family, seed)].scenario
        r = reachability(s)
        if not r.reachable:
            continue
        sidewalk = s.features[0]
        curb_y = sidewalk.center[1] - 0.5 * sidewalk.size[1]
        ramps = [f for f in s.features if isinstance(f, Ramp)]
        lo = min(f.center[0] - 0.5 * f.size[1] for f in ramps)
        hi = max(f.center[0] + 0.5 * f.size[1] for f in ramps)
        p = r.path
        cross = np.where((p[:-1, 1] < curb_y) & (p[1:, 1] >= curb_y))[0]
        assert cross.size, s.name
        xs = p[cross, 0]
        assert np.all((xs >= lo - 0.1) & (xs <= hi + 0.1)), (
            f"{s.name}: crosses the curb at {xs}, ramp {lo}…{hi}"
        )


# --- the label on hand-built cases ----------------------------------------------------------


def _flat(size=(10.0, 4.0), start=(1.0, 2.0), goal=(8.0, 2.0), features=()):
    yaw = math.degrees(math.atan2(goal[1] - start[1], goal[0] - start[0]))
    return Scenario(
        name="tiny",
        world=World(size=size, resolution=0.02),
        start=Start(xy=start, yaw_deg=yaw),
        goal=Goal(xy=goal, tolerance=0.3),
        limits=Limits(time_s=100.0),
        features=tuple(features),
    )


def _with(s, *features):
    return Scenario(
        name=s.name,
        world=s.world,
        start=s.start,
        goal=s.goal,
        limits=s.limits,
        features=s.features + tuple(features),
    )


def test_flat_reachable():
    r = reachability(_flat())
    assert isinstance(r, ReachabilityResult)
    assert r.reachable and r.start_ok
    assert 6.5 <= r.path_length_m <= 8.0
    assert np.allclose(r.path[0], (1.0, 2.0), atol=0.07)
    assert math.hypot(*(r.path[-1] - (8.0, 2.0))) <= 0.3 + 1e-9


def test_goal_behind_a_curb_without_ramp_unreachable():
    island = Box(center=(8.0, 2.0), size=(2.0, 2.0), height=0.12)
    assert not is_reachable(_flat(features=[island]))
    low = Box(center=(8.0, 2.0), size=(2.0, 2.0), height=0.02)  # a 2 cm step is climbed
    assert is_reachable(_flat(features=[low]))


def _platform(ramp=None, h=0.12):
    feats = [Box(center=(8.0, 2.0), size=(4.0, 4.0), height=h)]  # x ≥ 6, the whole width
    if ramp is not None:
        feats.append(ramp)
    return _flat(goal=(8.0, 2.0), features=feats)


def test_curb_ramp_1_in_12_reachable():
    assert not is_reachable(_platform())
    ramp = Ramp(center=(6.0 - 0.72, 2.0), size=(1.44, 1.5), rise=0.12)
    r = reachability(_platform(ramp))
    assert r.reachable
    on_ramp = r.path[(r.path[:, 0] > 4.7) & (r.path[:, 0] < 5.9)]
    assert np.all(np.abs(on_ramp[:, 1] - 2.0) <= 0.75)


def _steep(width, slope_deg=17.0, rise=0.5):
    length = rise / math.tan(math.radians(slope_deg))
    x_top = 6.0
    feats = [
        Box(center=(8.0, 3.0), size=(4.0, 6.0), height=rise),
        Ramp(center=(x_top - length / 2, 3.0), size=(length, width), rise=rise),
    ]
    return _flat(size=(10.0, 6.0), start=(1.0, 3.0), goal=(8.0, 3.0), features=feats)


def test_steep_ramp_climbed_diagonally_when_wide():
    s = _steep(3.0)
    r = reachability(s)
    assert r.reachable
    # Straight up the fall line is too steep: that state may not drive.
    grid = SearchGrid(rasterize(s)[0], 0.02)
    i, j = grid.cell_of((5.2, 3.0))
    assert not grid.ok[0, i, j] and not grid.ok[8, i, j]
    assert grid.ok[2, i, j]  # 45° off the fall line: 12.2° pitch and roll
    # The path climbs the ramp off the fall line: it moves sideways while on it.
    on = r.path[(r.path[:, 0] > 4.5) & (r.path[:, 0] < 5.9)]
    assert np.ptp(on[:, 1]) > 0.8


def test_steep_ramp_too_narrow_unreachable():
    assert not is_reachable(_steep(0.6))


def test_moderate_ramp_straight_reachable():
    assert is_reachable(_steep(0.9, slope_deg=8.0))


def _gap(width):
    half = 0.5 * width
    wall_a = Box(center=(5.0, (2.0 - half) / 2), size=(0.2, 2.0 - half), height=1.0)
    wall_b = Box(center=(5.0, 2.0 + half + (2.0 - half) / 2), size=(0.2, 2.0 - half), height=1.0)
    return _flat(features=[wall_a, wall_b])


def test_gap_narrower_than_the_body_unreachable():
    assert not is_reachable(_gap(0.35))
    assert is_reachable(_gap(0.7))


def test_start_on_a_step_not_allowed():
    s = _flat(features=[Box(center=(1.0, 3.0), size=(1.0, 2.0), height=0.2)])
    r = reachability(s)
    assert not r.reachable and not r.start_ok


def test_search_is_fast_enough_to_label_many_worlds():
    """Not a timing test: the state grid stays coarse (≤ 6 cm) and small."""
    grid = SearchGrid(np.zeros((1501, 1501)), 0.02)
    assert grid.g == pytest.approx(0.06)
    assert grid.ok.shape == (16, 501, 501)


def test_no_crack_where_a_ramp_meets_its_platform(worlds):
    """Along every main ramp's centre line, from its foot to 10 cm past its top, no two
    neighbouring raster nodes differ by a step (features rounded to the millimetre once
    left a one-node slot between a ramp's top and its platform)."""
    checked = 0
    for (fam, seed), w in worlds.items():
        if seed >= 10:
            continue
        s = w.scenario
        h = None
        for f in s.features:
            if not (isinstance(f, Ramp) and f.yaw_deg == 90.0 and f.size[1] >= 0.9 and f.rise > 0.05):
                continue
            if h is None:
                h, _ = rasterize(s)
            res = s.world.resolution
            c = int(round(f.center[0] / res))
            r0 = int(round((f.center[1] - 0.5 * f.size[0]) / res)) + 2
            r1 = min(int(round((f.center[1] + 0.5 * f.size[0] + 0.1) / res)), h.shape[0] - 1)
            jumps = np.abs(np.diff(h[r0 : r1 + 1, c]))
            assert jumps.max() <= 0.025, (
                f"{s.name}: a step of {jumps.max():.3f} m on the ramp at x = {f.center[0]}"
            )
            checked += 1
    assert checked >= 40


def test_turns_on_a_steep_ramp_bounded_by_the_turn_tilt():
    """A 17° ramp 2 m wide and 4 m long needs several diagonal legs, so turns on the ramp:
    allowed up to the 20° turn tilt, not when turns are held to the 14° grade limit."""
    s = _steep(2.0, rise=4.0 * math.tan(math.radians(17.0)))
    s = Scenario(
        name=s.name,
        world=World(size=(14.0, 6.0), resolution=0.02),
        start=Start(xy=(1.0, 3.0)),
        goal=Goal(xy=(12.0, 3.0), tolerance=0.3),
        limits=s.limits,
        features=(
            Box(center=(11.0, 3.0), size=(6.0, 6.0), height=s.features[0].height),
            Ramp(center=(6.0, 3.0), size=(4.0, 2.0), rise=s.features[0].height),
        ),
    )
    assert reachability(s).reachable
    assert not reachability(s, turn_tilt_rad=math.atan(0.25)).reachable
