"""Small worlds to try ``ptinav benchmark`` on and to test it with
(``ptinav benchmark --source ptinav.benchmark.sample_worlds``).

Not the benchmark's world families (``ptinav.sim.families``): three families of the same
interface, cheap enough for a test.

* ``flat``: a 6 × 4 m flat, slightly rough floor; the goal 2.5 m ahead of the start, its
  y drawn from the seed. Reachable.
* ``curb``: an 8 × 8 m dead-end street closed by walls, the goal on a 15 cm sidewalk
  without a ramp, 25 s time limit. Unreachable: a safe run ends by the time limit (or a
  give-up).
* ``urban``: :func:`ptinav.sim.terrain.generate_urban_scenario` of the seed (24 × 16 m,
  a few seconds of CPU per run). The generator builds at least one curb ramp to the
  goal's sidewalk, so it is labelled reachable; that label is the generator's claim, not
  a proof.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ptinav.sim.scenario import Box, Goal, Limits, Scenario, Start, World

FAMILIES = ("flat", "curb", "urban")


@dataclass(frozen=True)
class SampleWorld:
    """Same fields as ``ptinav.sim.families.BenchmarkWorld``."""

    family: str
    seed: int
    scenario: Scenario
    reachable: bool
    notes: str


def _flat(seed: int) -> SampleWorld:
    rng = np.random.default_rng(seed)
    gy = round(2.0 + float(rng.uniform(-0.5, 0.5)), 3)
    scn = Scenario(
        name=f"flat-{seed}",
        description=f"flat floor, goal 2.5 m ahead at y = {gy}",
        world=World(size=(6.0, 4.0), roughness=0.002, seed=seed),
        start=Start(xy=(1.0, 2.0), yaw_deg=0.0),
        goal=Goal(xy=(3.5, gy), tolerance=0.4),
        limits=Limits(time_s=40.0),
    )
    return SampleWorld("flat", seed, scn, True, scn.description)


def _curb(seed: int) -> SampleWorld:
    walls = (
        Box(center=(4.0, 0.1), size=(8.0, 0.2), height=1.0),
        Box(center=(0.1, 3.0), size=(0.2, 6.0), height=1.0),
        Box(center=(7.9, 3.0), size=(0.2, 6.0), height=1.0),
    )
    sidewalk = Box(center=(4.0, 7.0), size=(8.0, 2.0), height=0.15)
    scn = Scenario(
        name=f"curb-{seed}",
        description="goal on a 15 cm sidewalk without a ramp",
        world=World(size=(8.0, 8.0), roughness=0.002, seed=seed),
        start=Start(xy=(4.0, 1.2), yaw_deg=90.0),
        goal=Goal(xy=(4.0, 7.0), tolerance=0.3),
        limits=Limits(time_s=25.0),
        features=(sidewalk,) + walls,
    )
    return SampleWorld("curb", seed, scn, False, scn.description)


def _urban(seed: int) -> SampleWorld:
    from ptinav.sim.terrain import generate_urban_scenario

    scn = generate_urban_scenario(seed)
    return SampleWorld("urban", seed, scn, True, scn.description)


def make_world(family: str, seed: int) -> SampleWorld:
    """The world of ``family`` for ``seed``."""
    makers = {"flat": _flat, "curb": _curb, "urban": _urban}
    if family not in makers:
        raise ValueError(f"unknown family {family!r}; known: {', '.join(FAMILIES)}")
    return makers[family](int(seed))
