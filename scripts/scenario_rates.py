#!/usr/bin/env python3
"""Success rates of the bundled scenarios over many seeds (docs/scenarios.md).

    python scripts/scenario_rates.py --seeds 20 --jobs 2 [--markdown]

Each (scenario, TI mode, seed) runs the closed loop once (ptinav.sim.run.run_simulation,
no plots). A run succeeds when it ends the way docs/scenarios.md expects: at the goal for
fig7, fig8 (polar), indoor and boxes; given up without a collision before the time limit
for unreachable and for fig8 with the conventional TI. Prints one row per case: outcomes
counted, median simulated and wall time, and the ratio of simulated to wall time.
"""

from __future__ import annotations

import argparse
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

CASES = (
    ("fig7", "polar", "goal"),
    ("fig8", "polar", "goal"),
    ("fig8", "conventional", "give_up"),
    ("indoor", "polar", "goal"),
    ("boxes", "polar", "goal"),
    ("unreachable", "polar", "give_up"),
)


def _run(job):
    name, ti, seed = job
    from ptinav.sim import load_scenario
    from ptinav.sim.run import run_simulation

    cpu0 = time.process_time()
    r = run_simulation(load_scenario(name), ti_mode=ti, seed=seed, keep_records=False)
    cpu = time.process_time() - cpu0
    if r.reached_goal:
        outcome = "goal"
    elif r.collided or r.stalled or r.tipped:
        outcome = "collided" if r.collided else ("stalled" if r.stalled else "tipped")
    elif r.gave_up:
        outcome = "give_up"
    elif r.stopped_at_goal:
        outcome = "short"
    else:
        outcome = "time_limit"
    return name, ti, seed, outcome, r.time_s, r.wall_s, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="seeds 1 … N per case")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    a = ap.parse_args()
    jobs = [(n, ti, s) for n, ti, _ in CASES for s in range(1, a.seeds + 1)]
    with ProcessPoolExecutor(a.jobs) as ex:
        results = list(ex.map(_run, jobs))
    if a.markdown:
        print(
            "| scenario | TI | expected | success | outcomes | median sim [s] | median wall [s] | sim/wall | sim/CPU |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
    for name, ti, expected in CASES:
        rs = [r for r in results if r[0] == name and r[1] == ti]
        counts = {}
        for r in rs:
            counts[r[3]] = counts.get(r[3], 0) + 1
        ok = counts.get(expected, 0)
        sim = statistics.median(r[4] for r in rs)
        wall = statistics.median(r[5] for r in rs)
        ratio = statistics.median(r[4] / r[5] for r in rs)
        cpu_ratio = statistics.median(r[4] / r[6] for r in rs)
        outcomes = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
        failed = [r[2] for r in rs if r[3] != expected]
        if a.markdown:
            print(
                f"| {name} | {ti} | {expected} | {ok}/{len(rs)} | {outcomes} | {sim:.1f} | {wall:.2f} | {ratio:.0f}× | {cpu_ratio:.0f}× |"
            )
        else:
            print(
                f"{name:12s} {ti:12s} expected {expected:8s} {ok:2d}/{len(rs)}  [{outcomes}]  "
                f"sim {sim:6.1f} s  wall {wall:5.2f} s  sim/wall {ratio:4.0f}x  sim/cpu {cpu_ratio:4.0f}x"
                + (f"  failed seeds {failed}" if failed else "")
            )


if __name__ == "__main__":
    main()
