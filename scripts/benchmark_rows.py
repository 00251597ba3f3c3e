"""Run chosen rows of an earlier benchmark again (polar TI), with a navigator
configuration, and print one line per row and the count of outcomes: how a change to the
navigator fares on the worlds where it failed before, in minutes rather than an hour.

    python scripts/benchmark_rows.py runs/benchmark/results.csv unsafe --config robot.toml
    python scripts/benchmark_rows.py results.csv 72,171,702 --jobs 1

ROWS is ``unsafe`` (collided, stalled, tipped or error), ``failed`` (anything but
reached) or a comma-separated list of world indices. The worlds come from the default
world source (docs/benchmark.md), with the seeds of the file.
"""

from __future__ import annotations

import argparse
import collections
import csv
import sys

from ptinav.benchmark.runner import Task, WorldSource, run_pool, run_serial

UNSAFE = ("collided", "stalled", "tipped", "error")


def select(rows: list, which: str) -> list:
    if which == "unsafe":
        return [r for r in rows if r["outcome"] in UNSAFE]
    if which == "failed":
        return [r for r in rows if r["outcome"] != "reached"]
    try:
        want = {int(x) for x in which.split(",")}
    except ValueError:
        raise SystemExit(f"benchmark_rows: ROWS must be unsafe, failed or indices like 3,17 (got {which!r})")
    return [r for r in rows if int(r["index"]) in want]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="results.csv of an earlier benchmark")
    ap.add_argument("rows", help="unsafe, failed, or world indices 3,17,…")
    ap.add_argument("--config", help="robot configuration TOML of the navigator (docs/configuration.md)")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    try:
        with open(a.results, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.DictReader(fh) if r.get("ti") == "polar"]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise SystemExit(f"benchmark_rows: {a.results}: {exc}")
    params = None
    if a.config:
        from ptinav.config import ConfigError, load_config

        try:
            params = load_config(a.config).navigation_params()
        except ConfigError as exc:
            raise SystemExit(f"benchmark_rows: {exc}")
    src = WorldSource()
    tasks = [
        Task(
            position=k,
            index=int(r["index"]),
            family=r["family"],
            world_seed=int(r["world_seed"]),
            run_seed=int(r["run_seed"]),
            ti="polar",
            make_world=src.make_world,
            params=params,
        )
        for k, r in enumerate(select(rows, a.rows))
    ]

    def show(out: dict) -> None:
        r = out["row"]
        t = f"{r['time_s']:.1f} s" if r["time_s"] != "" else ""
        print(r["index"], r["family"], r["world_seed"], r["outcome"], t, r["event"], flush=True)

    done = run_pool(tasks, a.jobs, on_result=show) if a.jobs > 1 else run_serial(tasks, on_result=show)
    counts = collections.Counter(o["row"]["outcome"] for o in done)
    print(", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "no rows")
    return 0


if __name__ == "__main__":
    sys.exit(main())
