#!/usr/bin/env python3
"""How fast the closed loop runs, and where its CPU time goes (docs/simulator.md, "Speed").

    python scripts/sim_speed.py [--scenario fig7] [--seeds 1 2 3] [--stages]
    python scripts/sim_speed.py --worlds 9 [--config FILE] [--stages]

Runs the scenario once per seed (or the first N benchmark worlds, each with its own run
seed, as `ptinav benchmark` builds them; the world's build is not timed) (ptinav.sim.run.run_simulation, no records) and prints the
simulated time, the CPU time of the process (time.process_time) and the wall time, and
their ratios; CPU time is the figure to compare on a shared machine, wall time suffers from
every other job. With --stages each stage is timed around its calls with
time.process_time: casting the beams and the LMS device side (one native call per scan),
the P3-DX step (Python and its native contact), the navigation cycle's native run and its
Python wrapper (whose own timings split the native part into the navigation cycle's
stages); the rest is the loop in sim/run.py and the world's set-up. Timing a stage
adds a little overhead of its own (two clock reads per call). The outcome of each run
(reached, time, path length, final distance, attitude maxima, cycles) is printed to the
last digit so that two builds can be checked to give the same runs.
"""

from __future__ import annotations

import argparse
import time


def _timed(table: dict, key: str, fn):
    def wrapper(*args, **kwargs):
        c0 = time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            table[key] = table.get(key, 0.0) + time.process_time() - c0

    return wrapper


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="fig7")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--worlds", type=int, default=0, help="run the first N benchmark worlds instead")
    ap.add_argument("--config", default=None, help="navigator configuration (as ptinav benchmark --config)")
    ap.add_argument("--stages", action="store_true", help="time each stage (process_time)")
    args = ap.parse_args(argv)

    from ptinav import _core
    from ptinav.core import navigation_cycle
    from ptinav.sim import load_scenario, robot, run, terrain

    stages: dict = {}
    if args.stages:
        # Outermost first: a stage's own time is its total minus the stages it calls.
        navigation_cycle.NavigationCycle.run = _timed(
            stages, "nav_total", navigation_cycle.NavigationCycle.run
        )
        _core._NavigationCycle.run = _timed(stages, "nav_native", _core._NavigationCycle.run)
        robot.P3dxModel.step = _timed(stages, "robot", robot.P3dxModel.step)
        _core.sim_lms_scan = _timed(stages, "lms_native", _core.sim_lms_scan)
        run.Lms200Model.scan = _timed(stages, "lms_total", run.Lms200Model.scan)
        terrain.Terrain.from_scenario = _timed(stages, "terrain", terrain.Terrain.from_scenario)

    params = None
    if args.config:
        from ptinav.config import load_config

        params = load_config(args.config).navigation_params()
    if args.worlds:
        from ptinav.benchmark import runner
        from ptinav.sim import families

        tasks = runner.make_tasks(
            args.worlds, 0, families.FAMILIES, ("polar",), runner.WorldSource().make_world
        )
        jobs = [
            (f"{t.family}-{t.index}", t.make_world(t.family, t.world_seed).scenario, t.run_seed)
            for t in tasks
        ]
    else:
        scn = load_scenario(args.scenario)
        jobs = [(args.scenario, scn, seed) for seed in args.seeds]
    nav_stages: dict = {}

    def on_cycle(rec) -> None:
        for k, v in rec.timings.items():
            nav_stages[k] = nav_stages.get(k, 0.0) + v

    total_sim = total_cpu = 0.0
    for name, scn, seed in jobs:
        stages.clear()
        nav_stages.clear()
        c0, w0 = time.process_time(), time.perf_counter()
        r = run.run_simulation(
            scn, seed=seed, keep_records=False, params=params, on_cycle=on_cycle if args.stages else None
        )
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        total_sim += r.time_s
        total_cpu += cpu
        print(
            f"{name} seed {seed}: reached={r.reached_goal} sim={r.time_s!r} s path={r.path_length_m!r} m "
            f"final={r.final_distance_m!r} m roll={r.max_roll_deg!r} pitch={r.max_pitch_deg!r} "
            f"cycles={r.cycles} | cpu={cpu:.3f} s wall={wall:.3f} s "
            f"sim/cpu={r.time_s / cpu:.1f} sim/wall={r.time_s / wall:.1f}",
            flush=True,
        )
        if args.stages:
            s = dict(stages)
            rows = [
                ("casting + LMS device side (native)", s.get("lms_native", 0.0)),
                ("LMS model in Python", s.get("lms_total", 0.0) - s.get("lms_native", 0.0)),
                ("P3-DX step (Python + native contact)", s.get("robot", 0.0)),
                ("navigation cycle (native)", s.get("nav_native", 0.0)),
                ("navigation cycle wrapper (Python)", s.get("nav_total", 0.0) - s.get("nav_native", 0.0)),
                ("terrain rasterisation", s.get("terrain", 0.0)),
            ]
            rows.append(("loop in sim/run.py, set-up, rest", cpu - sum(v for _, v in rows)))
            for label, v in rows:
                print(f"    {label:40s} {v:6.3f} s {100.0 * v / cpu:5.1f} %")
            print(
                "    navigation cycle's own stage timings: "
                + ", ".join(f"{k} {v:.3f} s" for k, v in nav_stages.items())
            )
    print(f"all: sim={total_sim:.1f} s cpu={total_cpu:.2f} s sim/cpu={total_sim / total_cpu:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
