"""The corridor check (docs/clearance.md): parameters, diagnostics, and closed-loop
safety on generated streets where the paper's method alone collides."""

import math

import numpy as np
import pytest

from ptinav.core import ClearanceParams, NavigationCycle, NavigationParams, Pose
from ptinav.sim.run import run_simulation
from ptinav.sim.terrain import generate_urban_scenario

SAFE = ClearanceParams(enabled=True, require_seen_under_body=True)


@pytest.mark.parametrize(
    "field, value",
    [
        ("lookahead_m", -1.0),
        ("min_free_m", 5.0),
        ("max_slope_deg", 95.0),
        ("max_roughness_mm2", math.nan),
        ("enabled", 1),
        ("start_clear_length_m", 1e9),
    ],
)
def test_impossible_parameters_name_their_field(field, value):
    with pytest.raises(ValueError, match=field):
        ClearanceParams(**{field: value})


def test_a_corridor_too_long_for_the_window_is_named():
    with pytest.raises(ValueError, match="clearance.lookahead_m"):
        NavigationCycle(NavigationParams(clearance=ClearanceParams(enabled=True, lookahead_m=2.5)))
    NavigationCycle(
        NavigationParams(clearance=ClearanceParams(enabled=False, lookahead_m=2.5))
    )  # off: unused


def test_each_cycle_reports_the_corridor_of_every_sector():
    params = NavigationParams(clearance=SAFE)
    cycle = NavigationCycle(params)
    cycle.reset(Pose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 0.0, (5.0, 0.0))
    k, beams = params.scans_per_cycle, params.scan.beams
    times = np.arange(1, k + 1) * 13.3e-3
    ranges = np.full((k, beams), 8.0)  # nothing hits the ground: no map at all
    command, diag = cycle.run(
        times,
        ranges,
        np.zeros((k, beams)),
        np.zeros((k, beams), dtype=bool),
        gyro_t=times,
        gyro_rates=np.zeros((k, 3)),
        encoder_t=times,
        encoder_lr=np.zeros((k, 2)),
    )
    c = diag.clearance
    assert c["free_m"].shape == c["blocked"].shape == c["reason"].shape == (params.histogram.sectors,)
    # Unseen everywhere but in the start's blind zone ahead: only the sectors straight ahead are free.
    ahead = [0, params.histogram.sectors - 1]
    assert not c["blocked"][ahead].any()
    assert c["blocked"][10:62].all() and (c["reason"][10:62] == 1).all()
    assert command.clearance_sectors > 0 and command.free_distance_m == pytest.approx(SAFE.lookahead_m)


@pytest.mark.parametrize("seed", [5, 8])
def test_streets_where_the_pti_alone_collides_end_safely(seed):
    # urban-5: the PTI alone drives off the edge of the world it never saw; urban-8: a
    # wheel clips a ramp's side face (docs/clearance.md, "Tests").
    scenario = generate_urban_scenario(seed)
    r = run_simulation(scenario, params=NavigationParams(clearance=SAFE), keep_records=False)
    assert not (r.collided or r.stalled or r.tipped), r.verdict
