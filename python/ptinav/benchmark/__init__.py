"""``ptinav benchmark``: the navigator over many generated worlds, on a local process
pool or a Dask cluster, with per-family rates, a verdict and a gallery of the failures
(docs/benchmark.md).

Typical use::

    from ptinav.benchmark import run_benchmark, write_report

    run = run_benchmark(20, root_seed=0, ti_modes=("polar",), jobs=2,
                        source="ptinav.benchmark.sample_worlds")
    summary = write_report(run.rows, run.trajectories, "runs/benchmark", scenarios=run.scenarios)
    print(summary["verdict"]["line"])
"""

from ptinav.benchmark.report import (
    PASS_RATE,
    SAVE_WORLDS,
    aggregate,
    is_failure,
    markdown_table,
    summarize,
    verdict_of,
    write_report,
)
from ptinav.benchmark.runner import (
    DEFAULT_SOURCE,
    OUTCOMES,
    ROW_COLUMNS,
    SAFE,
    TI_MODES,
    TIMING_COLUMNS,
    UNSAFE,
    BenchmarkError,
    BenchmarkRun,
    Task,
    WorldSource,
    build_world,
    execute,
    make_tasks,
    outcome_of,
    plan_benchmark,
    run_benchmark,
    run_seed_for,
    run_task,
    world_seeds,
)

__all__ = [
    "DEFAULT_SOURCE",
    "OUTCOMES",
    "PASS_RATE",
    "ROW_COLUMNS",
    "SAFE",
    "SAVE_WORLDS",
    "TIMING_COLUMNS",
    "TI_MODES",
    "UNSAFE",
    "BenchmarkError",
    "BenchmarkRun",
    "Task",
    "WorldSource",
    "aggregate",
    "build_world",
    "execute",
    "is_failure",
    "make_tasks",
    "plan_benchmark",
    "markdown_table",
    "outcome_of",
    "run_benchmark",
    "run_seed_for",
    "run_task",
    "summarize",
    "verdict_of",
    "world_seeds",
    "write_report",
]
