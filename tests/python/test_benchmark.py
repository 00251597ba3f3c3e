"""ptinav benchmark: seeds, identical rows serially / in a process pool / on a Dask cluster,
the output files, the verdict's arithmetic, error rows, and one-line usage errors.

The closed-loop runs use ptinav.benchmark.sample_worlds' two small families (a flat
floor with a near goal, and a goal on a sidewalk without a ramp) with their time limits
halved: about a second of CPU per world. Nothing here depends on the machine's speed.
"""

from __future__ import annotations

import csv
import json
import math
import socket

import numpy as np
import pytest

from ptinav import cli
from ptinav.benchmark import (
    ROW_COLUMNS,
    TIMING_COLUMNS,
    aggregate,
    make_tasks,
    plan_benchmark,
    run_benchmark,
    run_seed_for,
    sample_worlds,
    summarize,
    verdict_of,
    world_seeds,
    write_report,
)
from ptinav.benchmark.report import is_failure, percent_floor, rerun_command
from ptinav.benchmark.runner import scaled_scenario
from ptinav.sim import load_scenario

SAMPLE = "ptinav.benchmark.sample_worlds"
# The slower world first: in the pool it tends to finish last, and the rows must still
# come back in task order.
SMALL = dict(root_seed=11, families=("curb", "flat"), ti_modes=("polar",), source=SAMPLE, time_scale=0.5)


def _without_timing(rows):
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def _same_run(a, b):
    assert _without_timing(a.rows) == _without_timing(b.rows)
    assert len(a.trajectories) == len(b.trajectories)
    for ta, tb in zip(a.trajectories, b.trajectories):
        np.testing.assert_array_equal(ta, tb)
    assert a.scenarios == b.scenarios


@pytest.fixture(scope="module")
def serial_run():
    return run_benchmark(2, jobs=1, **SMALL)


@pytest.fixture(scope="module")
def pool_run():
    return run_benchmark(2, jobs=2, **SMALL)


# -- seeds -------------------------------------------------------------------------------


def test_world_seeds_are_deterministic_and_do_not_depend_on_n():
    assert world_seeds(0, 5) == world_seeds(0, 5)
    assert world_seeds(0, 3) == world_seeds(0, 50)[:3]  # child i depends on (root, i) only
    assert world_seeds(1, 3) != world_seeds(0, 3)
    assert len(set(world_seeds(0, 200))) == 200
    assert all(0 <= s < 2**32 for s in world_seeds(7, 20))
    s = world_seeds(0, 1)[0]
    assert run_seed_for(s) == run_seed_for(s) != s


def test_tasks_round_robin_over_families_and_share_the_run_seed_between_ti_modes():
    tasks = make_tasks(7, 3, ("a", "b", "c"), ("polar", "conventional"), sample_worlds.make_world)
    assert [t.position for t in tasks] == list(range(14))
    assert [t.family for t in tasks[::2]] == ["a", "b", "c", "a", "b", "c", "a"]
    assert [t.ti for t in tasks[:2]] == ["polar", "conventional"]
    seeds = world_seeds(3, 7)
    for t in tasks:
        assert t.world_seed == seeds[t.index]
        assert t.run_seed == run_seed_for(t.world_seed)


# -- execution ---------------------------------------------------------------------------


def test_rows_are_well_formed(serial_run):
    rows = serial_run.rows
    assert [(r["index"], r["family"], r["ti"]) for r in rows] == [(0, "curb", "polar"), (1, "flat", "polar")]
    for r in rows:
        assert tuple(r) == ROW_COLUMNS
        assert r["outcome"] != "error", r["event"]
        assert r["reachable"] is (r["family"] == "flat")
        assert r["time_s"] > 0 and r["cpu_s"] > 0 and r["wall_s"] > 0
    for traj, task in zip(serial_run.trajectories, serial_run.tasks):
        world = sample_worlds.make_world(task.family, task.world_seed)
        assert traj.dtype == np.float32 and traj.shape[1] == 2 and len(traj) > 10
        np.testing.assert_allclose(traj[0], world.scenario.start.xy, atol=1e-6)
        assert np.ptp(traj, axis=0).max() > 0.1  # the robot moved
    for scn, task in zip(serial_run.scenarios, serial_run.tasks):
        assert scn == scaled_scenario(sample_worlds.make_world(task.family, task.world_seed).scenario, 0.5)


def test_the_pool_gives_the_serial_rows(serial_run, pool_run):
    assert pool_run.execution == {"mode": "pool", "jobs": 2}
    _same_run(pool_run, serial_run)


def test_dask_cluster_gives_the_pool_rows(pool_run):
    import distributed  # the 'test' extra installs it: this test runs, never skips

    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        run = run_benchmark(2, dask=cluster.scheduler_address, **SMALL)
    assert run.execution["mode"] == "dask"
    _same_run(run, pool_run)


def _broken(family, seed):
    """A world source for in-process runs: one family fails to build, one fails to run."""
    if family == "broken":
        raise RuntimeError(f"no world\nfor seed {seed}")
    return sample_worlds.SampleWorld(family, seed, scenario=None, reachable=True, notes="no scenario")


def test_a_world_that_fails_to_build_or_run_is_an_error_row(tmp_path):
    run = run_benchmark(2, families=("broken", "empty"), make_world=_broken, jobs=1)
    first, second = run.rows
    assert first["outcome"] == second["outcome"] == "error"
    assert first["event"].startswith("RuntimeError: no world for seed ") and "\n" not in first["event"]
    assert first["reachable"] is None and second["reachable"] is True
    assert second["event"].startswith("AttributeError")
    assert run.scenarios == [None, None]
    summary = write_report(run.rows, run.trajectories, tmp_path, scenarios=run.scenarios)
    assert summary["totals"]["polar"]["errors"] == 2
    assert summary["verdict"]["pass"] is False
    assert not list((tmp_path / "gallery").iterdir())
    with open(tmp_path / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["outcome"] for r in rows] == ["error", "error"] and rows[0]["time_s"] == ""


# -- outputs -----------------------------------------------------------------------------


def test_outputs_are_written_and_well_formed(serial_run, tmp_path):
    rows = [dict(r) for r in serial_run.rows]
    # A collision where the simulator names the point: drawn in the gallery, its world saved.
    rows[0].update(
        outcome="collided", event="t = 7.0 s: collided: the body touches the terrain at (2.50, 2.00)"
    )
    summary = write_report(
        rows,
        serial_run.trajectories,
        tmp_path,
        make_world=serial_run.tasks[0].make_world,
        meta={"command": "ptinav benchmark --n 2", "root_seed": 11},
        time_scale=0.5,
        source=SAMPLE,
    )
    with open(tmp_path / "results.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames) == ROW_COLUMNS
        csv_rows = list(reader)
    assert [r["outcome"] for r in csv_rows] == ["collided", rows[1]["outcome"]]
    assert csv_rows[0]["reachable"] == "false" and csv_rows[1]["reachable"] == "true"
    assert int(csv_rows[1]["world_seed"]) == rows[1]["world_seed"]

    on_disk = json.loads((tmp_path / "summary.json").read_text())
    for key in (
        "command",
        "root_seed",
        "worlds",
        "runs",
        "ti_modes",
        "families",
        "sim_s",
        "cpu_s",
        "sim_per_cpu",
        "criteria",
        "totals",
        "by_family",
        "verdict",
        "failures",
    ):
        assert key in on_disk, key
    assert on_disk["totals"]["polar"]["unsafe"]["collided"] == 1
    assert on_disk["by_family"]["flat"]["polar"]["n"] == on_disk["by_family"]["curb"]["polar"]["n"] == 1
    assert on_disk["verdict"]["pass"] is False and "1 unsafe" in on_disk["verdict"]["line"]
    assert summary["verdict"] == on_disk["verdict"]

    fail = on_disk["failures"][0]
    assert fail["outcome"] == "collided" and fail["index"] == 0
    png = tmp_path / fail["gallery"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list((tmp_path / "gallery").glob("*.png"))) == sum(map(is_failure, rows))
    world_file = tmp_path / fail["world_file"]
    ran = scaled_scenario(sample_worlds.make_world("curb", rows[0]["world_seed"]).scenario, 0.5)
    assert load_scenario(world_file) == ran
    assert fail["rerun"] == f"ptinav sim {world_file} --seed {rows[0]['run_seed']} --ti polar"

    table = (tmp_path / "table.md").read_text().splitlines()
    assert table[0].startswith("| family | worlds | reachable | reached / reachable (polar)")
    assert table[1].startswith("|---|") and len(table) == 2 + 2 + 1  # header, 2 families, total
    assert (tmp_path / "rates.png").read_bytes()[:4] == b"\x89PNG"


def test_a_saved_world_time_scale_included_is_what_ran(serial_run, tmp_path):
    write_report(
        serial_run.rows,
        serial_run.trajectories,
        tmp_path,
        make_world=serial_run.tasks[0].make_world,
        save_worlds="all",
        time_scale=0.5,
    )
    for row in serial_run.rows:
        scn = load_scenario(tmp_path / "worlds" / f"{row['family']}-{row['world_seed']}.toml")
        world = sample_worlds.make_world(row["family"], row["world_seed"])
        assert scn.limits.time_s == pytest.approx(0.5 * world.scenario.limits.time_s)
        assert scn.features == world.scenario.features and scn.goal == world.scenario.goal


# -- verdict -----------------------------------------------------------------------------


def _rows(reached=0, gave_up=0, collided=0, unreachable_safe=0, unreachable_reached=0, errors=0, ti="polar"):
    out = []

    def add(outcome, reachable, event=""):
        out.append(
            {
                "index": len(out),
                "family": "f",
                "world_seed": len(out),
                "run_seed": 0,
                "ti": ti,
                "reachable": reachable,
                "outcome": outcome,
                "event": event,
                "time_s": 10.0,
                "wall_s": 1.0,
                "cpu_s": 0.5,
                "final_distance_m": 0.1,
                "path_length_m": 3.0,
                "max_roll_deg": 1.0,
                "max_pitch_deg": 1.0,
                "notes": "",
            }
        )

    for _ in range(reached):
        add("reached", True)
    for _ in range(gave_up):
        add("gave_up", True)
    for _ in range(collided):
        add("collided", True, "collided: the body touches the terrain")
    for k in range(unreachable_safe):
        add(("gave_up", "timed_out", "short")[k % 3], False)
    for _ in range(unreachable_reached):
        add("reached", False)
    for _ in range(errors):
        add("error", True, "ValueError: bad")
    return out


@pytest.mark.parametrize(
    "counts, passed, reason",
    [
        (dict(reached=95, gave_up=5, unreachable_safe=6), True, None),
        (dict(reached=100, unreachable_safe=3), True, None),
        (dict(reached=99, collided=1, unreachable_safe=3), False, "1 unsafe (1 collided)"),
        (dict(reached=94, gave_up=6, unreachable_safe=3), False, "94.0 % of the reachable worlds reached"),
        (dict(reached=99, errors=1), False, "1 error"),
        (dict(reached=10, unreachable_safe=2, unreachable_reached=1), False, "contradicts the label"),
    ],
)
def test_verdict(counts, passed, reason):
    agg = aggregate(_rows(**counts))
    ok, reasons = verdict_of(agg)
    assert ok is passed
    if reason is not None:
        assert any(reason in r for r in reasons), reasons
    s = summarize(_rows(**counts))
    assert s["verdict"]["pass"] is passed
    assert s["verdict"]["line"].split(" — ")[1].startswith("PASS" if passed else "FAIL")


def test_verdict_counts_and_line():
    agg = aggregate(_rows(reached=946, gave_up=4, unreachable_safe=50))
    assert (agg["reachable"], agg["reached_reachable"], agg["unreachable_safe"], agg["unsafe_total"]) == (
        950,
        946,
        50,
        0,
    )
    assert agg["reached_rate"] == pytest.approx(946 / 950)
    line = summarize(_rows(reached=946, gave_up=4, unreachable_safe=50))["verdict"]["line"]
    assert line == (
        "benchmark: 1000 worlds, polar: 0 unsafe, 946/950 reachable reached (99.5 %), "
        "50/50 unreachable stopped safely — PASS"
    )
    assert percent_floor(0.94996) == "94.9 %" and percent_floor(1.0) == "100.0 %"
    # An unreachable world reached is not unsafe: it is reported by itself.
    agg = aggregate(_rows(reached=5, unreachable_reached=1))
    assert agg["unsafe_total"] == 0 and agg["unreachable_reached"] == 1


def test_polar_decides_when_both_ran():
    rows = _rows(reached=10, unreachable_safe=2) + _rows(
        reached=5, collided=5, unreachable_safe=2, ti="conventional"
    )
    s = summarize(rows)
    assert s["verdict"]["judged_ti"] == "polar" and s["verdict"]["pass"] is True
    assert s["verdict"]["by_ti"]["conventional"]["pass"] is False
    alone = summarize(_rows(reached=5, collided=5, ti="conventional"))
    assert alone["verdict"]["judged_ti"] == "conventional" and alone["verdict"]["pass"] is False


# -- the command line --------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--n", "0"], "--n"),
        (["--jobs", "0"], "--jobs"),
        (["--families", "flat,nowhere"], "unknown family 'nowhere'"),
        (["--ti", "pti"], "--ti"),
        (["--save-worlds", "some"], "--save-worlds"),
        (["--time-scale", "0"], "--time-scale"),
        (["--dask", "localhost:8786"], "tcp://HOST:PORT"),
        (["--dask", "tcp://127.0.0.1:1", "--jobs", "2"], "exclude each other"),
        (["--source", "ptinav.no_such_module"], "cannot be imported"),
        (["--world", "nowhere", "3"], "unknown family"),
        (["--config", "/nonexistent/robot.toml"], "robot.toml"),
    ],
)
def test_usage_errors_are_one_line_and_exit_2(args, needle, capsys, tmp_path):
    argv = ["benchmark", "--source", SAMPLE, "--n", "2", "--out", str(tmp_path / "out")]
    code = cli.main(argv + args)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert "\n" not in err and needle in err and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()


def test_a_config_reaches_every_task_and_the_rerun_commands(capsys, tmp_path):
    cfg = tmp_path / "robot.toml"
    cfg.write_text("[clearance]\nenabled = true\n\n[search]\nenabled = true\nstall_s = 7.5\n")
    tasks = plan_benchmark(2, families=["flat"], source=SAMPLE, params=cli._navigation_params(cfg))
    assert all(t.params.clearance.enabled and t.params.search.stall_s == 7.5 for t in tasks)
    bad = tmp_path / "bad.toml"
    bad.write_text("[clearance]\nmin_free_m = 9.0\n")
    code = cli.main(
        ["benchmark", "--source", SAMPLE, "--n", "1", "--config", str(bad), "--out", str(tmp_path / "o")]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "min_free_m" in err, err
    row = {"run_seed": 5, "ti": "polar", "family": "flat", "world_seed": 3}
    assert rerun_command(row, "w.toml", config=str(cfg)).endswith(f"--config {cfg}")


def test_a_scheduler_that_does_not_answer_is_a_usage_error(capsys, tmp_path):
    code = cli.main(
        [
            "benchmark",
            "--source",
            SAMPLE,
            "--n",
            "1",
            "--dask",
            f"tcp://127.0.0.1:{_free_port()}",
            "--dask-timeout",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "no Dask scheduler answered" in err, err


def test_cli_runs_writes_and_its_rows_rerun_with_ptinav_sim(serial_run, capsys, tmp_path):
    out = tmp_path / "bench"
    code = cli.main(
        [
            "benchmark",
            "--n",
            "2",
            "--root-seed",
            "11",
            "--families",
            "curb,flat",
            "--jobs",
            "1",
            "--time-scale",
            "0.5",
            "--source",
            SAMPLE,
            "--save-worlds",
            "all",
            "--out",
            str(out),
        ]
    )
    stdout = capsys.readouterr().out.strip().splitlines()
    summary = json.loads((out / "summary.json").read_text())
    assert code == (0 if summary["verdict"]["pass"] else 1)
    assert stdout[-1] == summary["verdict"]["line"]
    assert summary["command"].startswith("ptinav benchmark --n 2 --root-seed 11 --families curb,flat")
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(int(r["world_seed"]), r["outcome"]) for r in rows] == [
        (r["world_seed"], r["outcome"]) for r in serial_run.rows
    ]
    # Re-run row 1 the way docs/benchmark.md says: its world file, its run seed, its TI.
    row = rows[1]
    world = out / "worlds" / f"{row['family']}-{row['world_seed']}.toml"
    cli.main(
        [
            "sim",
            str(world),
            "--seed",
            row["run_seed"],
            "--ti",
            row["ti"],
            "--no-plots",
            "--out",
            str(tmp_path / "rerun"),
        ]
    )
    capsys.readouterr()
    metrics = json.loads((tmp_path / "rerun" / "metrics.json").read_text())
    for key in ("time_s", "final_distance_m", "path_length_m", "max_roll_deg", "max_pitch_deg"):
        assert metrics[key] == pytest.approx(float(row[key]), abs=1e-4), key
    assert metrics["reached_goal"] == (row["outcome"] == "reached")


def test_world_option_writes_a_world_and_runs_nothing(capsys, tmp_path):
    path = tmp_path / "w.toml"
    assert cli.main(["benchmark", "--world", "curb", "5", "--source", SAMPLE, "--write", str(path)]) == 0
    err = capsys.readouterr().err
    assert load_scenario(path) == sample_worlds.make_world("curb", 5).scenario
    assert f"--seed {run_seed_for(5)} --ti polar" in err and "unreachable" in err
    assert cli.main(["benchmark", "--world", "flat", "5", "--source", SAMPLE]) == 0
    assert capsys.readouterr().out.startswith('name = "flat-5"')


def test_plan_checks_everything_before_running():
    with pytest.raises(ValueError, match="--n"):
        plan_benchmark(0, source=SAMPLE)
    with pytest.raises(ValueError, match="families"):
        plan_benchmark(1, make_world=_broken)
    tasks = plan_benchmark(3, source=SAMPLE)
    assert [t.family for t in tasks] == list(sample_worlds.FAMILIES)
    assert math.isclose(tasks[0].time_scale, 1.0)
