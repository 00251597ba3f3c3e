"""The navigator's search (docs/search.md): parameters, and a closed loop that gives up
by the search's rule, not the simulator's clock."""

import math

import pytest

from ptinav.core import NavigationParams, SearchParams
from ptinav.nav.navigator import TaskParams
from ptinav.sim import load_scenario
from ptinav.sim.run import run_simulation


@pytest.mark.parametrize(
    "field, value",
    [
        ("stall_s", 0.0),
        ("leg_m", -1.0),
        ("progress_m", math.inf),
        ("open_sector_rad", 4.0),
        ("enabled", "yes"),
    ],
)
def test_impossible_parameters_name_their_field(field, value):
    with pytest.raises(ValueError, match=field):
        SearchParams(**{field: value})


def test_an_unreachable_goal_ends_in_the_searchs_give_up():
    # The goal's sidewalk has no ramp: the robot searches both ways along the curb and
    # gives up when both legs have ended, standing still, before the time limit. The
    # simulator's own no-progress rule is set out of reach, so only the search can end it.
    params = NavigationParams(search=SearchParams(enabled=True, leg_m=4.0, stall_s=10.0))
    r = run_simulation(
        load_scenario("unreachable"),
        params=params,
        keep_records=True,
        task=TaskParams(give_up_s=1e6, blocked_give_up_s=1e6),
    )
    assert not (r.collided or r.stalled or r.tipped), r.verdict
    assert r.gave_up and not r.timed_out and not r.reached_goal
    last = r.records[-1]
    assert last.search["mode"] == 2 and last.search["legs"] == 2
    assert last.v_cmd == 0.0 and last.omega_cmd == 0.0
    sides = {rec.search["side"] for rec in r.records if rec.search["mode"] == 1}
    assert sides == {-1, 1}  # it searched both ways
