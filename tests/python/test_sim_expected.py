"""The closed loop's arithmetic is pinned: fig7, seed 1, its first 12 simulated seconds
give the values below (docs/simulator.md, "Speed").

The values were computed by the simulator before its speed work (ray caster with separate
height and material rasters, the encoder increments taken with NumPy, a Pose object per
beam subset): every change made for speed since keeps the same floating-point operations,
so the run is the same. A change to the models, the loop or the navigator that alters a
single range millimetre or encoder increment moves the robot and the estimate in the 9th
digit or more, and this test reports it; such a change must recompute the values and say
why in docs/simulator.md.

Recomputed once: the first cycle's steering step became K scan periods (93.33 ms) instead
of K × 13.3 ms (docs/navigation-cycle.md, "Decisions"); the path moved by 7 µm.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from ptinav.sim import load_scenario
from ptinav.sim.run import run_simulation
from ptinav.sim.scenario import Limits

# (time_s, cycles, path_length_m, true x, y, z, roll, pitch, yaw, estimated x, y, yaw,
#  v_cmd, omega_cmd) after the last cycle.
FIG7_SEED1_12S = (
    12.466666666666846,
    75,
    2.284449406052713,
    8.00813712274472,
    3.7841449354731003,
    0.09174067249987794,
    -0.006952362620511631,
    0.03635245925879621,
    1.4455138091725812,
    8.008021639972501,
    3.7856937161212345,
    1.4473829936834635,
    0.1469322964211846,
    -0.14212923508178843,
)


def test_fig7_first_12_s_match_the_values_computed_before_the_speed_work():
    scn = load_scenario("fig7")
    r = run_simulation(replace(scn, limits=Limits(time_s=12.0)), seed=1, keep_records=True)
    last = r.records[-1]
    p, e = last.true_pose, last.estimated_pose
    got = (
        r.time_s,
        r.cycles,
        r.path_length_m,
        p.x,
        p.y,
        p.z,
        p.roll,
        p.pitch,
        p.yaw,
        e.x,
        e.y,
        e.yaw,
        last.v_cmd,
        last.omega_cmd,
    )
    # A relative 1e-9: room for another platform's last-bit rounding in its maths library,
    # far below what one changed millimetre of range does to the estimate.
    assert got == pytest.approx(FIG7_SEED1_12S, rel=1e-9, abs=1e-12)
