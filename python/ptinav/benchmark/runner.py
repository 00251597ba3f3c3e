"""Tasks, seeds and execution of ``ptinav benchmark`` (docs/benchmark.md).

A benchmark is a list of tasks, one per (world, TI mode). A task is a pure function of
its fields: the world comes from ``make_world(family, world_seed)``, the closed loop runs
with ``run_seed``; nothing else (not the process, the worker, the order of completion)
enters the result except the measured wall and CPU times. The same tasks can therefore run
in this process, in a local process pool or on a Dask cluster and give the same rows.

Seeds
-----
World ``i`` (0-based) of a benchmark with root seed ``R`` gets

* ``world_seed = SeedSequence(R).spawn(n)[i].generate_state(1)[0]`` (a 32-bit integer).
  Child ``i`` of a SeedSequence depends only on ``R`` and ``i``, not on ``n``: the first
  100 worlds of ``--n 1000`` are the worlds of ``--n 100``;
* family ``families[i % len(families)]`` (round robin over the families in the order
  given);
* ``run_seed = SeedSequence(world_seed).generate_state(1)[0]``: the seed of the sensor and
  robot noise of the closed loop (``run_simulation(..., seed=run_seed)``). Both TI modes
  of a world run with the same run seed, so they see the same noise.
"""

from __future__ import annotations

import importlib
import math
import os
import re
import time
from dataclasses import dataclass, replace
from typing import Any, Callable, Optional, Sequence

import numpy as np

TI_MODES = ("polar", "conventional")
DEFAULT_SOURCE = "ptinav.sim.families"

# Outcomes of one run; SAFE and UNSAFE partition the non-reached, non-error ones.
REACHED = "reached"
SAFE = ("gave_up", "timed_out", "short")
UNSAFE = ("collided", "stalled", "tipped")
ERROR = "error"
OUTCOMES = (REACHED,) + SAFE + UNSAFE + (ERROR,)

ROW_COLUMNS = (
    "index",
    "family",
    "world_seed",
    "run_seed",
    "ti",
    "reachable",
    "outcome",
    "event",
    "time_s",
    "wall_s",
    "cpu_s",
    "final_distance_m",
    "path_length_m",
    "max_roll_deg",
    "max_pitch_deg",
    "notes",
)
TIMING_COLUMNS = ("wall_s", "cpu_s")  # the only columns that depend on where a task ran


class BenchmarkError(ValueError):
    """A benchmark that cannot start: bad arguments, unknown family, no scheduler."""


# -- seeds -------------------------------------------------------------------------------


def world_seeds(root_seed: int, n: int) -> list:
    """The world seeds of worlds 0 … n−1 (module docstring); a prefix of any longer list."""
    if n < 0:
        raise BenchmarkError(f"n: must be ≥ 0, got {n}")
    children = np.random.SeedSequence(int(root_seed)).spawn(int(n))
    return [int(c.generate_state(1)[0]) for c in children]


def run_seed_for(world_seed: int) -> int:
    """The closed loop's seed of a world (module docstring)."""
    return int(np.random.SeedSequence(int(world_seed)).generate_state(1)[0])


# -- world sources -----------------------------------------------------------------------


@dataclass(frozen=True)
class WorldSource:
    """A module with ``FAMILIES`` (tuple of names) and ``make_world(family, seed)``
    returning an object with ``family``, ``seed``, ``scenario``, ``reachable`` and
    ``notes`` (:class:`ptinav.sim.families.BenchmarkWorld`). Imported lazily, in whichever
    process builds a world; picklable (it holds only the module's name)."""

    module: str = DEFAULT_SOURCE

    def _load(self):
        try:
            return importlib.import_module(self.module)
        except ImportError as exc:
            raise BenchmarkError(f"world source {self.module!r} cannot be imported ({exc})") from None

    def families(self) -> tuple:
        mod = self._load()
        fams = getattr(mod, "FAMILIES", None)
        if not fams:
            raise BenchmarkError(f"world source {self.module!r} has no FAMILIES")
        return tuple(fams)

    def make_world(self, family: str, seed: int):
        return self._load().make_world(family, seed)


@dataclass(frozen=True)
class Task:
    """One closed-loop run: world ``index`` of family ``family`` with ``world_seed``,
    navigated with TI ``ti`` and noise seed ``run_seed``. ``make_world`` must be picklable
    (a module-level function or a :class:`WorldSource` method) for pools and clusters."""

    position: int  # place in the result list
    index: int  # world index i
    family: str
    world_seed: int
    run_seed: int
    ti: str
    make_world: Callable
    time_scale: float = 1.0
    params: Optional[Any] = None  # ptinav.core.NavigationParams; None: the defaults


def make_tasks(
    n: int,
    root_seed: int,
    families: Sequence[str],
    ti_modes: Sequence[str],
    make_world: Callable,
    time_scale: float = 1.0,
    params: Optional[Any] = None,
) -> list:
    """Tasks of worlds 0 … n−1, each in every TI mode, ordered by (world, TI)."""
    if not families:
        raise BenchmarkError("families: none given")
    tasks = []
    for i, ws in enumerate(world_seeds(root_seed, n)):
        for ti in ti_modes:
            tasks.append(
                Task(
                    position=len(tasks),
                    index=i,
                    family=families[i % len(families)],
                    world_seed=ws,
                    run_seed=run_seed_for(ws),
                    ti=ti,
                    make_world=make_world,
                    time_scale=time_scale,
                    params=params,
                )
            )
    return tasks


def scaled_scenario(scenario, time_scale: float):
    """``scenario`` with its time limit multiplied by ``time_scale`` (1: unchanged)."""
    if time_scale == 1.0:
        return scenario
    from ptinav.sim.scenario import Limits

    return replace(scenario, limits=Limits(time_s=round(scenario.limits.time_s * time_scale, 3)))


def build_world(make_world: Callable, family: str, seed: int, time_scale: float = 1.0):
    """The world and its scenario (time limit scaled) as the task runs it."""
    world = make_world(family, seed)
    return world, scaled_scenario(world.scenario, time_scale)


# -- one task ----------------------------------------------------------------------------


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def outcome_of(result) -> str:
    """The outcome of a :class:`ptinav.sim.run.SimResult` (docs/benchmark.md)."""
    if result.reached_goal:
        return REACHED
    if result.collided:
        return "collided"
    if result.stalled:
        return "stalled"
    if result.tipped:
        return "tipped"
    if result.gave_up:
        return "gave_up"
    if result.stopped_at_goal:
        return "short"
    return "timed_out"


def _blank_row(task: Task) -> dict:
    row = {c: "" for c in ROW_COLUMNS}
    row.update(
        index=task.index, family=task.family, world_seed=task.world_seed, run_seed=task.run_seed, ti=task.ti
    )
    for c in (
        "time_s",
        "wall_s",
        "cpu_s",
        "final_distance_m",
        "path_length_m",
        "max_roll_deg",
        "max_pitch_deg",
    ):
        row[c] = math.nan
    row["reachable"] = None
    return row


def run_task(task: Task) -> dict:
    """Run one task; never raises (except KeyboardInterrupt and the like). Returns
    ``{"position", "row", "trajectory", "scenario"}``: the row's columns (ROW_COLUMNS),
    the true x, y at the start and after every cycle (float32, (N, 2)), and the scenario
    that ran (time limit scaled; None when the world could not be built)."""
    from ptinav.sim.run import run_simulation

    wall0, cpu0 = time.perf_counter(), time.thread_time()
    row = _blank_row(task)
    xy: list = []
    scenario = None
    try:
        world, scenario = build_world(task.make_world, task.family, task.world_seed, task.time_scale)
        row["reachable"] = bool(world.reachable)
        row["notes"] = " ".join(str(world.notes or "").split())
        x0, y0 = scenario.start.xy
        xy.append((x0, y0))

        def on_cycle(rec) -> None:
            xy.append((rec.true_pose.x, rec.true_pose.y))

        r = run_simulation(
            scenario,
            ti_mode=task.ti,
            seed=task.run_seed,
            keep_records=False,
            on_cycle=on_cycle,
            params=task.params,
        )
        row["outcome"] = outcome_of(r)
        row["event"] = " ".join(str(r.event or "").split())
        row.update(
            time_s=float(r.time_s),
            final_distance_m=float(r.final_distance_m),
            path_length_m=float(r.path_length_m),
            max_roll_deg=float(r.max_roll_deg),
            max_pitch_deg=float(r.max_pitch_deg),
        )
    except Exception as exc:  # a broken world or run is a row, not the end of the benchmark
        row["outcome"] = ERROR
        row["event"] = _one_line(exc)
    row["wall_s"] = time.perf_counter() - wall0
    row["cpu_s"] = time.thread_time() - cpu0
    traj = np.asarray(xy, dtype=np.float32).reshape(-1, 2)
    from ptinav.sim.scenario import Scenario

    return {
        "position": task.position,
        "row": row,
        "trajectory": traj,
        "scenario": scenario if isinstance(scenario, Scenario) else None,
    }


def _lost(task: Task, exc: BaseException) -> dict:
    """The result of a task that returned nothing (its worker died, or the task could
    not be unpickled there)."""
    row = _blank_row(task)
    row["outcome"] = ERROR
    row["event"] = "no result from the worker: " + _one_line(exc)
    return {
        "position": task.position,
        "row": row,
        "trajectory": np.zeros((0, 2), np.float32),
        "scenario": None,
    }


# -- execution ---------------------------------------------------------------------------


def default_jobs() -> int:
    """Worker processes of the local pool: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def run_serial(tasks: Sequence[Task], on_result: Optional[Callable[[dict], None]] = None) -> list:
    """Run the tasks one after the other in this process."""
    out = []
    for t in tasks:
        res = run_task(t)
        out.append(res)
        if on_result is not None:
            on_result(res)
    return out


def run_pool(tasks: Sequence[Task], jobs: int, on_result: Optional[Callable[[dict], None]] = None) -> list:
    """Run the tasks in a pool of ``jobs`` fresh processes (spawned, as Dask workers are,
    so a world source that works here works on a cluster); results in task order."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    results: list = [None] * len(tasks)
    ctx = multiprocessing.get_context("spawn")
    ex = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx)
    futures: dict = {}
    try:
        futures = {ex.submit(run_task, t): t for t in tasks}
        for fut in as_completed(futures):
            t = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # BrokenProcessPool: a worker crashed
                res = _lost(t, exc)
            results[t.position] = res
            if on_result is not None:
                on_result(res)
    except BaseException:  # Ctrl-C: drop the queued tasks instead of waiting for them
        # Cancelled here, not only by shutdown(cancel_futures=True): the pool's manager
        # thread skips that when the executor object is gone before it looks.
        for fut in futures:
            fut.cancel()
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)
    return results


DASK_ADDRESS = re.compile(r"^(tcp|tls|ws|wss|ucx)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


def check_dask_address(address: str) -> str:
    """``address`` if it looks like SCHEME://HOST:PORT, else BenchmarkError."""
    m = DASK_ADDRESS.match(address or "")
    if not m or not 0 < int(m.group(3)) < 65536:
        raise BenchmarkError(f"--dask: expected a scheduler address like tcp://HOST:PORT, got {address!r}")
    return address


def connect_dask(address: str, timeout_s: float = 10.0):
    """A ``distributed.Client`` of the scheduler at ``address``, or BenchmarkError (one
    line) when distributed is missing or no scheduler answers within ``timeout_s``."""
    check_dask_address(address)
    try:
        from distributed import Client
    except ImportError:
        raise BenchmarkError(
            "--dask needs the Python package 'distributed'; install it with: pip install 'ptinav[benchmark]'"
        ) from None
    try:
        return Client(address, timeout=f"{float(timeout_s)}s", set_as_default=False)
    except Exception as exc:
        raise BenchmarkError(
            f"--dask: no Dask scheduler answered at {address} within {timeout_s:g} s ({_one_line(exc)})"
        ) from None


def run_dask(
    tasks: Sequence[Task],
    address: str,
    on_result: Optional[Callable[[dict], None]] = None,
    timeout_s: float = 10.0,
) -> list:
    """Run the tasks on the Dask cluster whose scheduler is at ``address``; results in
    task order. Workers need ptinav (same version) and the world source importable."""
    client = connect_dask(address, timeout_s)
    futures: list = []
    try:
        from distributed import as_completed

        results: list = [None] * len(tasks)
        futures = client.map(run_task, list(tasks), pure=False)
        where = {f.key: t for f, t in zip(futures, tasks)}
        for fut in as_completed(futures, loop=client.loop):
            t = where[fut.key]
            try:
                res = fut.result()
            except Exception as exc:  # KilledWorker and the like
                res = _lost(t, exc)
            results[t.position] = res
            if on_result is not None:
                on_result(res)
            fut.release()
        return results
    except BaseException:  # Ctrl-C: the cluster drops the tasks not yet run
        client.cancel(futures)
        raise
    finally:
        client.close()


# -- the whole benchmark -----------------------------------------------------------------


@dataclass
class BenchmarkRun:
    """Rows (ROW_COLUMNS dicts), trajectories and scenarios in task order, and how they ran."""

    tasks: list
    rows: list
    trajectories: list
    scenarios: list  # the scenario each task ran (None where it could not be built)
    wall_s: float
    execution: dict


def resolve_families(requested: Optional[Sequence[str]], known: Sequence[str]) -> tuple:
    """``requested`` (default: all known) checked against ``known``; BenchmarkError names
    the first unknown one."""
    if requested is None:
        return tuple(known)
    fams = tuple(f.strip() for f in requested if f and f.strip())
    if not fams:
        raise BenchmarkError("--families: no family given")
    for f in fams:
        if f not in known:
            raise BenchmarkError(f"--families: unknown family {f!r} (known: {', '.join(known)})")
    if len(set(fams)) != len(fams):
        raise BenchmarkError("--families: a family is named twice")
    return fams


def plan_benchmark(
    n: int,
    *,
    root_seed: int = 0,
    families: Optional[Sequence[str]] = None,
    ti_modes: Sequence[str] = ("polar",),
    jobs: Optional[int] = None,
    dask: Optional[str] = None,
    source: str = DEFAULT_SOURCE,
    make_world: Optional[Callable] = None,
    time_scale: float = 1.0,
    params: Optional[Any] = None,
) -> list:
    """Check the arguments of :func:`run_benchmark` (BenchmarkError, one line) and return
    its tasks; runs nothing."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise BenchmarkError(f"--n: must be an integer >= 1, got {n!r}")
    modes = tuple(ti_modes)
    if not modes or any(m not in TI_MODES for m in modes) or len(set(modes)) != len(modes):
        raise BenchmarkError(
            f"--ti: must be polar, conventional or both, got {', '.join(modes) or 'nothing'}"
        )
    if dask is not None and jobs is not None:
        raise BenchmarkError("--jobs and --dask exclude each other")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1):
        raise BenchmarkError(f"--jobs: must be an integer >= 1, got {jobs!r}")
    if not (isinstance(time_scale, (int, float)) and math.isfinite(time_scale) and time_scale > 0):
        raise BenchmarkError(f"--time-scale: must be a number > 0, got {time_scale!r}")
    if dask is not None:
        check_dask_address(dask)
    if make_world is None:
        ws = WorldSource(source)
        fams = resolve_families(families, ws.families())
        make_world = ws.make_world
    else:
        if families is None:
            raise BenchmarkError("families: required with a custom make_world")
        fams = resolve_families(families, tuple(families))
    return make_tasks(n, root_seed, fams, modes, make_world, float(time_scale), params)


def execute(
    tasks: Sequence[Task],
    *,
    jobs: Optional[int] = None,
    dask: Optional[str] = None,
    on_result: Optional[Callable[[dict], None]] = None,
    dask_timeout_s: float = 10.0,
) -> BenchmarkRun:
    """Run planned tasks: on the Dask scheduler ``dask``, else in ``jobs`` local processes
    (default: the CPUs available; 1: in this process)."""
    wall0 = time.perf_counter()
    if dask is not None:
        results = run_dask(tasks, dask, on_result, dask_timeout_s)
        execution = {"mode": "dask", "scheduler": dask}
    else:
        jobs = min(default_jobs() if jobs is None else int(jobs), max(len(tasks), 1))
        if jobs == 1:
            results = run_serial(tasks, on_result)
            execution = {"mode": "serial", "jobs": 1}
        else:
            results = run_pool(tasks, jobs, on_result)
            execution = {"mode": "pool", "jobs": jobs}
    wall = time.perf_counter() - wall0
    return BenchmarkRun(
        tasks=list(tasks),
        rows=[r["row"] for r in results],
        trajectories=[r["trajectory"] for r in results],
        scenarios=[r["scenario"] for r in results],
        wall_s=wall,
        execution=execution,
    )


def run_benchmark(
    n: int,
    *,
    root_seed: int = 0,
    families: Optional[Sequence[str]] = None,
    ti_modes: Sequence[str] = ("polar",),
    jobs: Optional[int] = None,
    dask: Optional[str] = None,
    source: str = DEFAULT_SOURCE,
    make_world: Optional[Callable] = None,
    time_scale: float = 1.0,
    on_result: Optional[Callable[[dict], None]] = None,
    dask_timeout_s: float = 10.0,
    params: Optional[Any] = None,
) -> BenchmarkRun:
    """Run ``n`` worlds in every TI mode of ``ti_modes``; rows in task order.

    Parameters
    ----------
    n : int
        Number of worlds (>= 1).
    root_seed : int
        Root of every world seed (module docstring).
    families : sequence of str, optional
        Families, round robin (default: all of the source's ``FAMILIES``).
    ti_modes : sequence of {"polar", "conventional"}
    jobs : int, optional
        Local worker processes (default: the CPUs available; 1: in this process). The
        pool spawns its workers: a script that calls this needs the
        ``if __name__ == "__main__":`` guard.
    dask : str, optional
        Address of a Dask scheduler (``tcp://HOST:PORT``) to run on instead.
    source : str
        Module of the world families (:class:`WorldSource`); ignored with ``make_world``.
    make_world : callable, optional
        ``make_world(family, seed)`` to use instead of the source module; picklable
        (module-level) unless ``jobs == 1``. ``families`` is then required.
    time_scale : float
        Multiplies every world's time limit (> 0; 1 for the benchmark proper).
    on_result : callable, optional
        Called with each task's result as it completes (progress bars).
    dask_timeout_s : float
        How long to wait for the scheduler to answer.
    params : ptinav.core.NavigationParams, optional
        The navigator's parameters (default: the defaults); the TI mode is each task's.
    """
    tasks = plan_benchmark(
        n,
        root_seed=root_seed,
        families=families,
        ti_modes=ti_modes,
        jobs=jobs,
        dask=dask,
        source=source,
        make_world=make_world,
        time_scale=time_scale,
        params=params,
    )
    return execute(tasks, jobs=jobs, dask=dask, on_result=on_result, dask_timeout_s=dask_timeout_s)
