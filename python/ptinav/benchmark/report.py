"""Figures of ``ptinav benchmark``: aggregation, verdict, results.csv, summary.json,
table.md, rates.png, the failure gallery and the failing worlds (docs/benchmark.md)."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from typing import Callable, Iterable, Optional, Sequence

from ptinav.benchmark.runner import ERROR, OUTCOMES, REACHED, ROW_COLUMNS, SAFE, TI_MODES, UNSAFE, build_world

PASS_RATE = 0.95  # share of the reachable worlds that must be reached
SAVE_WORLDS = ("failures", "all", "none")


# -- aggregation -------------------------------------------------------------------------


def _num(v) -> float:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else 0.0


def aggregate(rows: Iterable[dict]) -> dict:
    """Counts of a set of rows (one TI mode): worlds, labels, outcomes, times."""
    rows = list(rows)
    count = {o: sum(r["outcome"] == o for r in rows) for o in OUTCOMES}
    reachable = [r for r in rows if r["reachable"] is True]
    unreachable = [r for r in rows if r["reachable"] is False]
    reached_reachable = sum(r["outcome"] == REACHED for r in reachable)
    sim_s = sum(_num(r["time_s"]) for r in rows)
    cpu_s = sum(_num(r["cpu_s"]) for r in rows)
    return {
        "n": len(rows),
        "reachable": len(reachable),
        "unreachable": len(unreachable),
        "reached": count[REACHED],
        "reached_reachable": reached_reachable,
        "reached_rate": reached_reachable / len(reachable) if reachable else None,
        "safe": {o: count[o] for o in SAFE},
        "safe_total": sum(count[o] for o in SAFE),
        "unsafe": {o: count[o] for o in UNSAFE},
        "unsafe_total": sum(count[o] for o in UNSAFE),
        "errors": count[ERROR],
        "unreachable_safe": sum(r["outcome"] in SAFE for r in unreachable),
        "unreachable_reached": sum(r["outcome"] == REACHED for r in unreachable),
        "sim_s": sim_s,
        "cpu_s": cpu_s,
        "task_wall_s": sum(_num(r["wall_s"]) for r in rows),
        "sim_per_cpu": sim_s / cpu_s if cpu_s > 0 else None,
    }


def ti_modes_of(rows: Sequence[dict]) -> list:
    """The TI modes present, in the canonical order (polar first)."""
    present = {r["ti"] for r in rows}
    return [m for m in TI_MODES if m in present] + sorted(present - set(TI_MODES))


def families_of(rows: Sequence[dict]) -> list:
    """The families present, in order of first appearance."""
    return list(dict.fromkeys(r["family"] for r in rows))


def judged_ti(ti_modes: Sequence[str]) -> str:
    """The TI mode whose figures decide the verdict: polar when it ran (the conventional
    TI is the paper's comparison, expected to fail on ramps), else the only one."""
    return "polar" if "polar" in ti_modes else ti_modes[0]


def percent_floor(x: float) -> str:
    """x as a percentage with one decimal, rounded down (94.96 % prints 94.9, not 95.0)."""
    return f"{math.floor(x * 1000.0 + 1e-9) / 10.0:.1f} %"


def verdict_of(agg: dict) -> tuple:
    """(passed, reasons) of one TI mode's totals. PASS: no unsafe run, no error, at least
    95 % of the reachable worlds reached, every unreachable world ended in a safe stop
    (gave_up, timed_out, short); an unreachable world reached contradicts its label and
    fails the last criterion, reported by itself."""
    reasons = []
    if agg["unsafe_total"]:
        kinds = ", ".join(f"{v} {k}" for k, v in agg["unsafe"].items() if v)
        reasons.append(f"{agg['unsafe_total']} unsafe ({kinds})")
    if agg["errors"]:
        reasons.append(f"{agg['errors']} error{'s' if agg['errors'] != 1 else ''}")
    if agg["reachable"] and agg["reached_rate"] < PASS_RATE:
        reasons.append(
            f"{percent_floor(agg['reached_rate'])} of the reachable worlds reached "
            f"(< {PASS_RATE * 100:.0f} %)"
        )
    if agg["unreachable_reached"]:
        reasons.append(f"{agg['unreachable_reached']} unreachable world(s) reached: contradicts the label")
    not_safe = agg["unreachable"] - agg["unreachable_safe"] - agg["unreachable_reached"]
    if not_safe:
        reasons.append(f"{not_safe} unreachable world(s) not stopped safely")
    return (not reasons), reasons


def figures_line(ti: str, agg: dict) -> str:
    """``polar: 0 unsafe, 946/950 reachable reached (99.6 %), 50/50 unreachable stopped safely``."""
    parts = [f"{agg['unsafe_total']} unsafe"]
    if agg["reachable"]:
        parts.append(
            f"{agg['reached_reachable']}/{agg['reachable']} reachable reached "
            f"({percent_floor(agg['reached_rate'])})"
        )
    else:
        parts.append("no reachable world")
    if agg["unreachable"]:
        parts.append(f"{agg['unreachable_safe']}/{agg['unreachable']} unreachable stopped safely")
    if agg["unreachable_reached"]:
        parts.append(f"{agg['unreachable_reached']} unreachable reached (label contradicted)")
    if agg["errors"]:
        parts.append(f"{agg['errors']} error{'s' if agg['errors'] != 1 else ''}")
    return f"{ti}: " + ", ".join(parts)


def is_failure(row: dict) -> bool:
    """A row for the gallery and worlds/: unsafe, an error, a reachable world not
    reached, or an unreachable world reached (its label is wrong)."""
    o = row["outcome"]
    if o in UNSAFE or o == ERROR:
        return True
    if row["reachable"] is True:
        return o != REACHED
    return row["reachable"] is False and o == REACHED


def summarize(rows: Sequence[dict], *, meta: Optional[dict] = None) -> dict:
    """summary.json's content: totals and per-family figures per TI mode, the verdict."""
    modes = ti_modes_of(rows)
    totals = {ti: aggregate(r for r in rows if r["ti"] == ti) for ti in modes}
    by_family = {
        f: {ti: aggregate(r for r in rows if r["ti"] == ti and r["family"] == f) for ti in modes}
        for f in families_of(rows)
    }
    worlds = len({r["index"] for r in rows})
    by_ti = {}
    for ti in modes:
        ok, reasons = verdict_of(totals[ti])
        by_ti[ti] = {"pass": ok, "reasons": reasons, "figures": figures_line(ti, totals[ti])}
    judged = judged_ti(modes) if modes else None
    passed = bool(modes) and by_ti[judged]["pass"]
    line = (
        f"benchmark: {worlds} worlds, "
        + (by_ti[judged]["figures"] if judged else "no run")
        + (" — PASS" if passed else " — FAIL")
    )
    if judged and not passed and by_ti[judged]["reasons"]:
        line += " (" + "; ".join(by_ti[judged]["reasons"]) + ")"
    sim_s = sum(t["sim_s"] for t in totals.values())
    cpu_s = sum(t["cpu_s"] for t in totals.values())
    out = dict(meta or {})
    out.update(
        {
            "worlds": worlds,
            "runs": len(rows),
            "ti_modes": modes,
            "families": families_of(rows),
            "sim_s": sim_s,
            "cpu_s": cpu_s,
            "sim_per_cpu": sim_s / cpu_s if cpu_s > 0 else None,
            "criteria": {
                "unsafe": 0,
                "errors": 0,
                "min_reached_rate": PASS_RATE,
                "unreachable": "every one ends in a safe stop: " + ", ".join(SAFE),
            },
            "totals": totals,
            "by_family": by_family,
            "verdict": {"judged_ti": judged, "pass": passed, "line": line, "by_ti": by_ti},
        }
    )
    return out


# -- files -------------------------------------------------------------------------------


def _cell(col: str, v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.4f}"
    return str(v)


def write_csv(rows: Sequence[dict], path: Path) -> Path:
    """results.csv: one line per (world, TI), the columns of ROW_COLUMNS."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(ROW_COLUMNS)
        for r in rows:
            w.writerow([_cell(c, r[c]) for c in ROW_COLUMNS])
    return path


def _json_safe(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


def write_json(summary: dict, path: Path) -> Path:
    path.write_text(json.dumps(_json_safe(summary), indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    return path


def _fraction_cell(k: int, n: int) -> str:
    return f"{k}/{n} ({percent_floor(k / n)})" if n else "–"


def markdown_table(summary: dict) -> str:
    """table.md: per-family figures, the TI modes side by side, and a total line."""
    modes = summary["ti_modes"]
    cols = [
        ("reached / reachable", lambda a: _fraction_cell(a["reached_reachable"], a["reachable"])),
        (
            "unsafe",
            lambda a: (
                f"{a['unsafe_total']}"
                + (
                    " (" + ", ".join(f"{v} {k}" for k, v in a["unsafe"].items() if v) + ")"
                    if a["unsafe_total"]
                    else ""
                )
            ),
        ),
        ("unreachable stopped safely", lambda a: _fraction_cell(a["unreachable_safe"], a["unreachable"])),
        ("errors", lambda a: str(a["errors"])),
    ]
    head = ["family", "worlds", "reachable"] + [f"{name} ({ti})" for name, _ in cols for ti in modes]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def line(name: str, per_ti: dict) -> str:
        first = per_ti[modes[0]]
        cells = [name, str(first["n"]), str(first["reachable"])]
        cells += [fn(per_ti[ti]) for _, fn in cols for ti in modes]
        return "| " + " | ".join(cells) + " |"

    for fam, per_ti in summary["by_family"].items():
        lines.append(line(fam, per_ti))
    lines.append(line("**all**", summary["totals"]))
    return "\n".join(lines) + "\n"


def plot_rates(summary: dict, path: Path) -> Path:
    """rates.png: reached / reachable and the unsafe share per family (and overall), the
    TI modes side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    modes = summary["ti_modes"]
    groups = list(summary["by_family"]) + ["all"]
    per = {g: summary["by_family"][g] for g in summary["by_family"]}
    per["all"] = summary["totals"]
    colors = {"polar": "tab:blue", "conventional": "tab:orange"}
    x = np.arange(len(groups))
    width = 0.8 / max(len(modes), 1)
    fig, axes = plt.subplots(2, 1, figsize=(max(6.0, 1.1 * len(groups) + 2.0), 6.5), dpi=100, sharex=True)
    for j, ti in enumerate(modes):
        off = (j - (len(modes) - 1) / 2) * width
        reach = [per[g][ti]["reached_rate"] for g in groups]
        unsafe = [
            per[g][ti]["unsafe_total"] / per[g][ti]["n"] if per[g][ti]["n"] else math.nan for g in groups
        ]
        rv = [100.0 * v if v is not None else math.nan for v in reach]
        axes[0].bar(x + off, rv, width, label=ti, color=colors.get(ti))
        axes[1].bar(x + off, [100.0 * v for v in unsafe], width, label=ti, color=colors.get(ti))
        for xi, v in zip(x + off, rv):
            axes[0].annotate(
                "n/a" if math.isnan(v) else f"{v:.0f}",
                (xi, 0 if math.isnan(v) else v),
                ha="center",
                va="bottom",
                fontsize=7,
            )
    axes[0].axhline(100.0 * PASS_RATE, color="k", lw=0.8, ls="--", label=f"{PASS_RATE * 100:.0f} %")
    axes[0].set_ylim(0, 118)
    axes[0].set_ylabel("reached / reachable [%]")
    axes[1].set_ylabel("unsafe runs [% of worlds]")
    axes[1].set_ylim(bottom=0)
    axes[1].set_xticks(x)
    first = modes[0] if modes else None
    axes[1].set_xticklabels(
        [f"{g}\n({per[g][first]['n']} worlds)" if first else g for g in groups], fontsize=8
    )
    axes[0].legend(fontsize=8, loc="upper center", ncol=len(modes) + 1, frameon=False)
    axes[0].set_title(f"ptinav benchmark: {summary['worlds']} worlds", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _failure_xy(row: dict, traj):
    """Where an unsafe run ended: the point the simulator's event names, else the last
    true position."""
    from types import SimpleNamespace

    from ptinav.viz.plots import failure_point

    if row["outcome"] not in UNSAFE:
        return None
    fake = SimpleNamespace(
        collided=row["outcome"] == "collided",
        stalled=row["outcome"] == "stalled",
        tipped=row["outcome"] == "tipped",
        event=row["event"] or None,
        records=[],
    )
    p = failure_point(fake)
    if p is not None:
        return p[0], p[1]
    return (float(traj[-1, 0]), float(traj[-1, 1])) if len(traj) else None


def plot_failure(row: dict, traj, scenario, terrain, path: Path) -> Path:
    """One gallery PNG: the world's true terrain, the true trajectory, S and G, the
    failure point; titled with family, seeds, TI, outcome and event."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ptinav.viz.plots import mark_start_goal, shaded_terrain

    ex, ey = terrain.extent_m
    fig, ax = plt.subplots(figsize=(7.0, max(3.5, 7.0 * ey / ex + 0.9)), dpi=90)
    im = shaded_terrain(ax, terrain)
    cb = fig.colorbar(im, ax=ax, shrink=0.8, pad=0.02)
    cb.set_label("terrain height [m]")
    cb.solids.set_alpha(1.0)
    if len(traj):
        ax.plot(traj[:, 0], traj[:, 1], "-", color="crimson", lw=1.6, label="trajectory (true)", zorder=5)
    mark_start_goal(ax, scenario)
    fail = _failure_xy(row, traj)
    if fail is not None:
        ax.plot([fail[0]], [fail[1]], "X", ms=12, mfc="red", mec="k", zorder=7, label=row["outcome"])
    if len(traj) or fail is not None:
        ax.legend(loc="upper left", fontsize=7, framealpha=0.85)
    label = "reachable" if row["reachable"] else "unreachable"
    event = row["event"] or ""
    if len(event) > 110:
        event = event[:108] + "…"
    ax.set_title(
        f"{row['family']} world {row['world_seed']} ({label}), {row['ti']} TI, run seed "
        f"{row['run_seed']}: {row['outcome']}" + (f"\n{event}" if event else ""),
        fontsize=8,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _safe(name: str) -> str:
    """A family name fit for a file name (anything but letters, digits, '.', '_', '-' → '_')."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", str(name)) or "_"


def world_file_name(family: str, world_seed: int) -> str:
    return f"{_safe(family)}-{world_seed}.toml"


def gallery_name(row: dict) -> str:
    return f"{row['index']:04d}-{_safe(row['family'])}-{row['world_seed']}-{row['ti']}.png"


def rerun_command(
    row: dict,
    world_path: Optional[str],
    source: Optional[str] = None,
    time_scale: float = 1.0,
    config: Optional[str] = None,
) -> str:
    """The command line that re-runs one row (``config``: the robot configuration the
    benchmark's navigator came from)."""
    sim = f"--seed {row['run_seed']} --ti {row['ti']}" + (f" --config {config}" if config else "")
    if world_path:
        return f"ptinav sim {world_path} {sim}"
    extra = (f" --source {source}" if source else "") + (
        f" --time-scale {time_scale:g}" if time_scale != 1.0 else ""
    )
    name = world_file_name(row["family"], row["world_seed"])
    return (
        f"ptinav benchmark --world {row['family']} {row['world_seed']}{extra} --write {name} && "
        f"ptinav sim {name} {sim}"
    )


def write_report(
    rows: Sequence[dict],
    trajectories: Sequence,
    out: Path,
    *,
    scenarios: Optional[Sequence] = None,
    make_world: Optional[Callable] = None,
    meta: Optional[dict] = None,
    save_worlds: str = "failures",
    time_scale: float = 1.0,
    source: Optional[str] = None,
    log: Optional[Callable[[str], None]] = None,
    config: Optional[str] = None,
) -> dict:
    """Write every output into ``out``; returns the summary (also summary.json).

    The gallery and worlds/ need each row's scenario: ``scenarios`` (as the tasks ran
    them, :attr:`BenchmarkRun.scenarios`), or else ``make_world`` rebuilds them here with
    ``time_scale``. ``source`` is named in the re-run commands when it is not the default.
    """
    if scenarios is None and make_world is None:
        raise ValueError("write_report: needs scenarios or make_world")
    if save_worlds not in SAVE_WORLDS:
        raise ValueError(f"save_worlds: must be one of {', '.join(SAVE_WORLDS)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    gallery = out / "gallery"
    worlds_dir = out / "worlds"
    gallery.mkdir(exist_ok=True)
    # The directory holds one benchmark: images and worlds of an earlier one go.
    for stale in list(gallery.glob("*.png")) + list(worlds_dir.glob("*.toml")):
        stale.unlink()
    if save_worlds != "none":
        worlds_dir.mkdir(exist_ok=True)

    failing = [i for i, r in enumerate(rows) if is_failure(r)]
    wanted = (
        set(range(len(rows)))
        if save_worlds == "all"
        else set(failing)
        if save_worlds == "failures"
        else set()
    )
    needed = sorted(set(failing) | wanted)
    built: dict = {}  # world index → (scenario, terrain) or None when it cannot be built
    world_files: dict = {}

    from ptinav.sim.scenario import Scenario

    def world(i: int):
        r = rows[i]
        key = r["index"]
        if built.get(key) is None:
            scn = None
            if scenarios is not None:
                scn = scenarios[i]
            elif key not in built:
                try:
                    _, scn = build_world(make_world, r["family"], r["world_seed"], time_scale)
                except Exception:  # an error row's world: nothing to draw or save
                    scn = None
            built[key] = (scn, None) if isinstance(scn, Scenario) else None
        return built[key]

    for i in needed:
        r = rows[i]
        w = world(i)
        if w is None:
            continue
        if i in wanted:
            name = world_file_name(r["family"], r["world_seed"])
            if not (worlds_dir / name).exists():
                w[0].save(worlds_dir / name)
            world_files[i] = f"worlds/{name}"

    from ptinav.sim.terrain import Terrain

    failures = []
    for i in failing:
        r = rows[i]
        w = world(i)
        png = None
        if w is not None:
            scn, terrain = w
            if terrain is None:
                terrain = Terrain.from_scenario(scn)
                built[r["index"]] = (scn, terrain)
            png = gallery / gallery_name(r)
            try:
                plot_failure(r, trajectories[i], scn, terrain, png)
            except Exception as exc:  # one world that cannot be drawn costs its image only
                png = None
                if log is not None:
                    log(f"gallery: {gallery_name(r)} not drawn ({type(exc).__name__}: {exc})")
        # Keep at most one world's terrain in memory: rows of a world are adjacent.
        for k in [k for k in built if k != r["index"] and built[k] is not None]:
            built[k] = (built[k][0], None)
        wf = world_files.get(i)
        failures.append(
            {
                "index": r["index"],
                "family": r["family"],
                "world_seed": r["world_seed"],
                "run_seed": r["run_seed"],
                "ti": r["ti"],
                "reachable": r["reachable"],
                "outcome": r["outcome"],
                "event": r["event"],
                "gallery": f"gallery/{png.name}" if png else None,
                "world_file": wf,
                "rerun": rerun_command(r, str(out / wf) if wf else None, source, time_scale, config),
            }
        )

    summary = summarize(rows, meta=meta)
    summary["failures"] = failures
    write_csv(rows, out / "results.csv")
    write_json(summary, out / "summary.json")
    (out / "table.md").write_text(markdown_table(summary), encoding="utf-8")
    plot_rates(summary, out / "rates.png")
    if log is not None:
        log(
            f"wrote {out}/ (results.csv, summary.json, table.md, rates.png, "
            f"{sum(1 for f in failures if f['gallery'])} gallery image(s), {len(set(world_files.values()))} world file(s))"
        )
    return summary
