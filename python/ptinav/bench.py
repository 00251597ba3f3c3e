"""``ptinav bench``: how fast the navigation core runs, against its NumPy reference.

Not a test: it measures and reports; nothing here asserts a time. Workload: the P3-DX
drives a fixed figure-of-eight over the Fig. 7 terrain (curbs and ramps) while its
simulated LMS 200, gyro and encoders are recorded cycle by cycle; the recorded cycles are
then replayed into fresh navigation cycles, so every configuration sees identical input.
Stage times come from the core's own steady-clock timings (CycleDiagnostics.timings).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ptinav.core import NavigationCycle, NavigationParams, Pose, reference


@dataclass
class RecordedCycle:
    """The inputs of one navigation cycle."""

    times: np.ndarray
    ranges: np.ndarray
    reflectivity: np.ndarray
    valid: np.ndarray
    gyro_t: np.ndarray
    gyro_rates: np.ndarray
    encoder_t: np.ndarray
    encoder_lr: np.ndarray


def record_drive(cycles: int, scenario: str = "fig7", seed: int = 1, progress=None) -> list:
    """Drive a fixed path (v = 0.3 m/s, ω = 0.25·sin(0.15 t) rad/s) on a bundled scenario
    with the robot's physical halts off, recording every cycle's sensor data."""
    from ptinav.sim import Lms200Model, P3dxModel, Terrain, load_scenario

    scn = load_scenario(scenario)
    terrain = Terrain.from_scenario(scn)
    robot = P3dxModel.from_scenario(terrain, scn, replace(scn.robot_params(), halt_on_event=False), seed=seed)
    lidar = Lms200Model(terrain, params=scn.lidar_params(), seed=seed + 1)
    dt = lidar.params.scan_period_s
    ticks_per_m = robot.params.ticks_per_m
    last = np.array(robot.encoder_ticks, dtype=float)
    out = []
    for _ in range(cycles):
        times, ranges, refl, valid, gt, gw, et, el = [], [], [], [], [], [], [], []
        for _ in range(7):
            p0, t0 = robot.true_pose, robot.t
            step = robot.step(0.3, 0.25 * math.sin(0.15 * t0), dt)
            s = lidar.scan(p0, t0, pose_end=step.pose)
            times.append(t0 + 90 * s.beam_interval_s)
            ranges.append(s.ranges)
            refl.append(s.reflectivity.astype(float))
            valid.append(s.valid)
            gt.append(step.gyro.t)
            gw.append(step.gyro.rates)
            if step.encoders.t.size:
                ticks = np.column_stack([step.encoders.left, step.encoders.right]).astype(float)
                el.append(np.diff(np.vstack([last, ticks]), axis=0) / ticks_per_m)
                last = ticks[-1]
                et.append(step.encoders.t)
        out.append(
            RecordedCycle(
                np.array(times),
                np.array(ranges),
                np.array(refl),
                np.array(valid),
                np.concatenate(gt),
                np.concatenate(gw),
                np.concatenate(et) if et else np.zeros(0),
                np.concatenate(el) if el else np.zeros((0, 2)),
            )
        )
        if progress is not None:
            progress()
    return out


def replay(recorded: list, params: NavigationParams, goal=(30.0, 0.0), keep_windows: int = 0):
    """Run recorded cycles through a fresh NavigationCycle; returns (timings per cycle,
    Python-call wall times, sampled windows with the C++ histogram)."""
    cycle = NavigationCycle(params)
    cycle.reset(Pose(), 0.0, goal)
    timings, calls, windows = [], [], []
    stride = max(1, len(recorded) // keep_windows) if keep_windows else 0
    for n, rc in enumerate(recorded):
        t0 = time.perf_counter()
        _, diag = cycle.run(
            rc.times,
            rc.ranges,
            rc.reflectivity,
            rc.valid,
            gyro_t=rc.gyro_t,
            gyro_rates=rc.gyro_rates,
            encoder_t=rc.encoder_t,
            encoder_lr=rc.encoder_lr,
        )
        calls.append(time.perf_counter() - t0)
        timings.append(diag.timings)
        if stride and n % stride == stride - 1 and len(windows) < keep_windows:
            w = cycle.window()
            windows.append((w["elevation"], w["seen"], diag.histogram, diag.timings["histogram"]))
    return timings, np.array(calls), windows


def _stats_us(values) -> dict:
    v = np.asarray(values, dtype=float) * 1e6
    return {"median_us": float(np.median(v)), "p99_us": float(np.percentile(v, 99)), "n": int(v.size)}


def stage_table(timings: list, calls: np.ndarray, scans_per_cycle: int = 7) -> dict:
    col = {k: [t[k] for t in timings] for k in timings[0]}
    return {
        "segment+filter one scan": _stats_us(np.array(col["preprocess"]) / scans_per_cycle),
        "register 7 scans": _stats_us(col["register"]),
        "extract window": _stats_us(col["window"]),
        "TI + PTI (55x55 window)": _stats_us(col["histogram"]),
        "plan (steering)": _stats_us(col["steering"]),
        "whole cycle (in C++)": _stats_us(col["total"]),
        "whole cycle (Python call)": _stats_us(calls),
    }


def reference_comparison(windows: list, params: NavigationParams) -> dict:
    """The NumPy reference (one numpy.linalg.svd per patch) against the core on the same
    windows. Both compute Eq. 20 as the reference implements it (the navigator's sector
    equalisation, no sector pooling, no known-weight floor); the core is timed through
    its Python face, argument checks included, so the ratio is a lower bound."""
    from ptinav.core import PolarHistogram

    hp = replace(params.histogram, pool_sectors=0, known_weight_floor=1.0)
    tp = hp.traversability
    conventional = params.ti_mode == "conventional"
    core = PolarHistogram(hp, conventional=conventional)
    cs = params.map.cell_size_m
    t_ref, t_cpp, worst = [], [], 0.0
    for elevation, seen, _h_cycle, _cycle_s in windows:
        core.compute(elevation, seen, cs)  # warm
        t0 = time.perf_counter()
        h_cpp = core.compute(elevation, seen, cs)
        t_cpp.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        h_ref = reference.polar_histogram(
            elevation,
            seen,
            cs,
            conventional=conventional,
            window_size=hp.window_size,
            sectors=hp.sectors,
            unknown_ti=hp.unknown_ti,
            equalize_sectors=hp.equalize_sectors,
            patch_half_size=tp.patch_half_size,
            f1=tp.f1,
            f2=tp.f2,
            min_seen_fraction=tp.min_seen_fraction,
        )
        t_ref.append(time.perf_counter() - t0)
        scale = max(1.0, float(np.max(np.abs(h_ref))))
        worst = max(worst, float(np.max(np.abs(h_ref - h_cpp))) / scale)
    ref, cpp = float(np.median(t_ref)), float(np.median(t_cpp))
    return {
        "windows": len(windows),
        "reference_median_us": ref * 1e6,
        "core_median_us": cpp * 1e6,
        "speedup": ref / cpp if cpp > 0 else math.inf,
        "max_relative_difference": worst,
    }


def window_sweep(recorded: list, sizes, base: NavigationParams) -> dict:
    out = {}
    for ws in sizes:
        params = replace(base, histogram=replace(base.histogram, window_size=int(ws)))
        timings, _, _ = replay(recorded, params)
        out[int(ws)] = {
            "cycle": _stats_us([t["total"] for t in timings]),
            "ti_pti": _stats_us([t["histogram"] for t in timings]),
        }
    return out


def map_growth(
    distance_m: float, checkpoints: int, base: NavigationParams, speed_mps: float = 0.4, progress=None
) -> list:
    """Drive straight over flat ground for ``distance_m``: cycle time and map memory at
    ``checkpoints`` points along the way. Every scan is the flat-ground scan of a level
    robot (the same ranges at every pose), so the workload is the registration and the
    window, and the map grows by the swept swath."""
    from ptinav.core import scan_to_points

    layout = base.scan
    bearings = layout.first_bearing_rad + np.arange(layout.beams) * layout.angular_step_rad
    ground = -0.0975
    lo, hi = np.full(layout.beams, 0.05), np.full(layout.beams, 8.0)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        above = scan_to_points(mid, bearings)[:, 2] > ground
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    ranges1 = 0.5 * (lo + hi)
    valid1 = ranges1 < 7.9
    k = base.scans_per_cycle
    ranges = np.tile(ranges1, (k, 1))
    valid = np.tile(valid1, (k, 1))
    refl = np.full_like(ranges, 100.0)
    cycle = NavigationCycle(base)
    cycle.reset(Pose(), 0.0, (distance_m + 10.0, 0.0))
    rate = base.scan.scan_rate_hz
    period = k / rate
    n_cycles = int(distance_m / (speed_mps * period))
    marks = set(np.linspace(0, n_cycles - 1, checkpoints).astype(int).tolist())
    out, recent = [], []
    t = 0.0
    odo_t = np.arange(1, 10) * (period / 9)
    for n in range(n_cycles):
        times = t + np.arange(1, k + 1) / rate
        step = speed_mps * period / 9
        _, diag = cycle.run(
            times,
            ranges,
            refl,
            valid,
            gyro_t=t + odo_t,
            gyro_rates=np.zeros((9, 3)),
            encoder_t=t + odo_t,
            encoder_lr=np.full((9, 2), step),
        )
        recent.append(diag.timings["total"])
        recent = recent[-50:]
        t += period
        if n in marks:
            out.append(
                {
                    "distance_m": n * speed_mps * period,
                    "cycle_median_us": float(np.median(recent)) * 1e6,
                    "map_bytes": cycle.map_memory_bytes,
                    "seen_cells": int(len(cycle.map_cells()["i"])),
                }
            )
        if progress is not None:
            progress()
    return out


def simulator_speed(scenario: str = "fig7", seeds=(1, 2, 3)) -> list:
    """Closed-loop simulator speed (docs/simulator.md, "Speed"): one run per seed, as
    simulated seconds per CPU second of this process and per wall second."""
    from ptinav.sim import load_scenario
    from ptinav.sim.run import run_simulation

    scn = load_scenario(scenario)
    out = []
    for seed in seeds:
        cpu, wall = time.process_time(), time.perf_counter()
        r = run_simulation(scn, seed=seed, keep_records=False)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        out.append(
            {
                "scenario": scenario,
                "seed": int(seed),
                "sim_s": r.time_s,
                "cpu_s": cpu,
                "wall_s": wall,
                "sim_per_cpu": r.time_s / cpu,
                "sim_per_wall": r.time_s / wall,
                "reached_goal": r.reached_goal,
            }
        )
    return out


def run_benchmark(
    cycles: int = 300,
    reference_windows: int = 20,
    windows=(31, 55, 101, 151, 201),
    distance_m: float = 1000.0,
    progress: bool = True,
    sim_seeds=(1, 2, 3),
) -> dict:
    """Every section of the benchmark; returns the machine-readable record."""
    from tqdm import tqdm

    base = NavigationParams()
    with tqdm(total=cycles, desc="recording the drive", disable=not progress, leave=False) as bar:
        recorded = record_drive(cycles, progress=bar.update)
    timings, calls, sampled = replay(recorded, base, keep_windows=reference_windows)
    record = {
        "workload": f"{cycles} cycles of 7 scans, fig7 terrain, fixed figure-of-eight at 0.3 m/s",
        "stages": stage_table(timings, calls, base.scans_per_cycle),
        "reference": reference_comparison(sampled, base),
        "window_sweep": window_sweep(recorded, windows, base),
    }
    n_growth = int(distance_m / (0.4 * base.scans_per_cycle / base.scan.scan_rate_hz))
    with tqdm(total=n_growth, desc="map growth drive", disable=not progress, leave=False) as bar:
        record["map_growth"] = map_growth(distance_m, 11, base, progress=bar.update)
    record["paper_cycle_budget_us"] = 7 * 13.3e3
    if sim_seeds:
        record["simulator"] = simulator_speed("fig7", sim_seeds)
    return record


def format_table(record: dict) -> str:
    """The record as text tables."""
    lines = [f"workload: {record['workload']}", "", f"{'stage':30s} {'median µs':>10s} {'p99 µs':>10s}"]
    for name, s in record["stages"].items():
        lines.append(f"{name:30s} {s['median_us']:10.1f} {s['p99_us']:10.1f}")
    whole = record["stages"]["whole cycle (in C++)"]["median_us"]
    lines.append(f"paper budget 93.3 ms / whole cycle: {record['paper_cycle_budget_us'] / whole:,.0f}x")
    r = record["reference"]
    lines += [
        "",
        f"TI + PTI (Eq. 20) vs NumPy reference ({r['windows']} windows): reference "
        f"{r['reference_median_us'] / 1e3:.1f} ms, core {r['core_median_us']:.1f} µs, "
        f"speed-up {r['speedup']:,.0f}x, max relative difference {r['max_relative_difference']:.1e}",
        "",
        f"{'window ws':>10s} {'cycle median µs':>16s} {'TI+PTI median µs':>18s}",
    ]
    for ws, s in record["window_sweep"].items():
        lines.append(f"{ws:>10} {s['cycle']['median_us']:16.1f} {s['ti_pti']['median_us']:18.1f}")
    lines += [
        "",
        f"{'distance m':>10s} {'cycle median µs':>16s} {'map KiB':>10s} {'seen cells':>11s} {'bytes/cell':>10s}",
    ]
    for g in record["map_growth"]:
        per = g["map_bytes"] / g["seen_cells"] if g["seen_cells"] else float("nan")
        lines.append(
            f"{g['distance_m']:10.0f} {g['cycle_median_us']:16.1f} {g['map_bytes'] / 1024:10.0f} "
            f"{g['seen_cells']:11d} {per:10.1f}"
        )
    if record.get("simulator"):
        lines += [
            "",
            f"{'simulator':>10s} {'seed':>5s} {'sim s':>7s} {'sim s / CPU s':>14s} {'sim s / wall s':>15s}",
        ]
        for r in record["simulator"]:
            lines.append(
                f"{r['scenario']:>10s} {r['seed']:5d} {r['sim_s']:7.1f} {r['sim_per_cpu']:14.1f} "
                f"{r['sim_per_wall']:15.1f}"
            )
    return "\n".join(lines)
