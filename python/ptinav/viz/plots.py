"""Static figures of a simulated run (docs/visualisation.md): the terrain with
the trajectory, the navigator's maps, and the PTI histograms at the moments of the
paper's Fig. 7b/7c. matplotlib with the Agg backend: no display is needed.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Callable, Optional, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LightSource  # noqa: E402

from ptinav.frames import rotation_from_euler, sector_of, wrap_2pi, wrap_pi, xy_from_frame  # noqa: E402

HEADING_TO_GOAL_RAD = math.radians(15.0)  # "heading to the goal": |yaw − target| below this
ALIGNED_RAD = math.radians(10.0)  # "aligned with the chosen heading": |yaw − heading| below this
AWAY_RAD = math.radians(20.0)  # the winning valley's heading at least this far from Kt


def valley_contains(start: int, end: int, k: int, sectors: int) -> bool:
    """Whether sector ``k`` lies in the valley start … end (counter-clockwise, inclusive)."""
    return (k - start) % sectors <= (end - start) % sectors


# -- the two moments of Fig. 7 -----------------------------------------------------------


def find_avoidance_start(records: Sequence, yaw_offset: float) -> Optional[int]:
    """Index of the first cycle at which avoidance starts: the sector of the target
    direction is blocked while the robot heads to the goal (|yaw − Kt| ≤ 15°).

    Records hold world-frame angles; the histogram's sectors are in the navigation frame,
    ``yaw_offset`` [rad] (the navigation frame's world yaw) apart.
    """
    for idx, r in enumerate(records):
        n = len(r.blocked_sectors)
        kt = sector_of(r.target_direction - yaw_offset, n)
        heading_to_goal = abs(float(wrap_pi(r.true_pose.yaw - r.target_direction))) <= HEADING_TO_GOAL_RAD
        if heading_to_goal and bool(r.blocked_sectors[kt]):
            return idx
    return None


def find_winning_valley(records: Sequence, yaw_offset: float, after: int) -> Optional[int]:
    """Index of the first cycle after ``after`` whose winning valley does not contain the
    target direction, whose chosen heading lies at least 20° from it, and whose robot has
    aligned with that heading (|yaw − heading| ≤ 10°): the paper's Fig. 7c, "the robot
    aligns with the ramp"."""
    for idx in range(after + 1, len(records)):
        r = records[idx]
        if r.winning_valley < 0:
            continue
        n = len(r.blocked_sectors)
        s, e = r.valleys[r.winning_valley]
        kt = sector_of(r.target_direction - yaw_offset, n)
        aligned = abs(float(wrap_pi(r.true_pose.yaw - r.heading_cmd))) <= ALIGNED_RAD
        away = abs(float(wrap_pi(r.heading_cmd - r.target_direction))) >= AWAY_RAD
        if not valley_contains(s, e, kt, n) and aligned and away:
            return idx
    return None


# -- drawing helpers ---------------------------------------------------------------------


def shaded_terrain(ax, terrain, cmap: str = "gist_earth", shade: bool = True):
    """The height field, hill-shaded (``shade``) with 5 cm contours, or flat-coloured
    (smaller GIFs); returns the image."""
    h = terrain.heights
    ex, ey = terrain.extent_m
    lo, hi = float(np.min(h)), float(np.max(h))
    span = max(hi - lo, 1e-6)
    if not shade:
        im = ax.imshow(
            h,
            origin="lower",
            extent=(0, ex, 0, ey),
            cmap=cmap,
            vmin=lo - 0.15 * span,
            vmax=hi + 0.15 * span,
            interpolation="nearest",
        )
        ax.set_xlim(0, ex)
        ax.set_ylim(0, ey)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        return im
    ls = LightSource(azdeg=315, altdeg=35)
    rgb = ls.shade(
        h,
        cmap=plt.get_cmap(cmap),
        vert_exag=8.0 / span * min(ex, ey) / 10.0,
        blend_mode="soft",
        vmin=lo - 0.15 * span,
        vmax=hi + 0.15 * span,
    )
    ax.imshow(rgb, origin="lower", extent=(0, ex, 0, ey), interpolation="bilinear")
    if span > 0.01:
        step = 0.05 if span > 0.05 else span / 4.0
        ax.contour(
            np.linspace(0, ex, h.shape[1]),
            np.linspace(0, ey, h.shape[0]),
            h,
            levels=np.arange(lo + step / 2, hi, step),
            colors="k",
            linewidths=0.4,
            alpha=0.5,
        )
    im = ax.imshow(
        h,
        origin="lower",
        extent=(0, ex, 0, ey),
        cmap=cmap,
        vmin=lo - 0.15 * span,
        vmax=hi + 0.15 * span,
        alpha=0.0,
    )
    ax.set_xlim(0, ex)
    ax.set_ylim(0, ey)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return im


def footprint(pose, length: float, width: float, front: float) -> np.ndarray:
    """Corners (5, 2) of the body rectangle at ``pose`` (world frame), closed."""
    xs = np.array([front, front, front - length, front - length, front])
    ys = np.array([width / 2, -width / 2, -width / 2, width / 2, width / 2])
    return np.column_stack(xy_from_frame(xs, ys, pose.x, pose.y, pose.yaw))


def mark_start_goal(ax, scenario) -> None:
    sx, sy = scenario.start.xy
    gx, gy = scenario.goal.xy
    ax.plot([sx], [sy], "o", ms=8, mfc="white", mec="k", zorder=6)
    ax.annotate("S", (sx, sy), xytext=(6, 6), textcoords="offset points", fontweight="bold", zorder=6)
    ax.add_patch(plt.Circle((gx, gy), scenario.goal.tolerance, fill=False, ec="k", lw=1.0, zorder=6))
    ax.plot([gx], [gy], "*", ms=13, mfc="gold", mec="k", zorder=6)
    ax.annotate("G", (gx, gy), xytext=(6, 6), textcoords="offset points", fontweight="bold", zorder=6)


def _trajectory(records) -> tuple:
    tx = np.array([r.true_pose.x for r in records])
    ty = np.array([r.true_pose.y for r in records])
    ex = np.array([r.estimated_pose.x for r in records])
    ey = np.array([r.estimated_pose.y for r in records])
    return tx, ty, ex, ey


def failure_point(result):
    """(x, y, text) of a collision, stall or tip-over, or None."""
    if not (result.collided or result.stalled or result.tipped):
        return None
    text = result.event or ("collided" if result.collided else "stalled" if result.stalled else "tipped")
    p = result.records[-1].true_pose if result.records else None
    # The event names the touching point "(x, y)" when the simulator knows it.
    m = re.search(r"at \((-?[\d.]+), (-?[\d.]+)\)", text)
    if m:
        return float(m.group(1)), float(m.group(2)), text
    return (p.x, p.y, text) if p is not None else None


# -- terrain.png -------------------------------------------------------------------------


def plot_terrain(result, path: Path) -> Path:
    """terrain.png: shaded height field, true and dead-reckoned trajectories, S, G, and
    the collision (stall, tip-over) point if any."""
    terrain = result.terrain
    ex, ey = terrain.extent_m
    fig, ax = plt.subplots(figsize=(8.0, 8.0 * ey / ex + 0.6), dpi=110)
    im = shaded_terrain(ax, terrain)
    cb = fig.colorbar(im, ax=ax, shrink=0.8, pad=0.02)
    cb.set_label("terrain height [m]")
    cb.solids.set_alpha(1.0)
    if result.records:
        tx, ty, qx, qy = _trajectory(result.records)
        ax.plot(tx, ty, "-", color="crimson", lw=1.8, label="trajectory (true)", zorder=5)
        ax.plot(qx, qy, "--", color="navy", lw=1.0, label="dead reckoning", zorder=5)
        rp = result.scenario.robot_params()
        fp = footprint(result.records[-1].true_pose, rp.body_length_m, rp.body_width_m, rp.body_front_m)
        ax.plot(fp[:, 0], fp[:, 1], "-", color="crimson", lw=1.2, zorder=5)
    mark_start_goal(ax, result.scenario)
    fail = failure_point(result)
    if fail is not None:
        ax.plot([fail[0]], [fail[1]], "X", ms=12, mfc="red", mec="k", zorder=7, label="failure")
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    ax.set_title(result.verdict if len(result.verdict) < 90 else result.verdict[:88] + "…", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


# -- maps.png ----------------------------------------------------------------------------


def map_grids(result) -> dict:
    """The navigator's map as dense navigation-frame grids plus the map-wide TI.

    The traversability layer is ``ptinav.core.traversability`` (Eq. 16) on the whole map
    grid, every cell evaluated at one heading: the robot's final dead-reckoned yaw (the
    navigation-frame heading of the last cycle). NaN where the patch has too few seen
    cells.
    """
    from ptinav.core import traversability

    cells = result.cycle.map_cells()
    cs = result.cycle.params.map.cell_size_m
    if cells["i"].size == 0:
        raise ValueError("the map is empty")
    i, j = cells["i"].astype(np.int64), cells["j"].astype(np.int64)
    pad = result.cycle.params.histogram.traversability.patch_half_size
    i0, j0 = int(i.min()) - pad, int(j.min()) - pad
    cols, rows = int(i.max()) - i0 + 1 + pad, int(j.max()) - j0 + 1 + pad
    elev = np.full((rows, cols), np.nan)
    cert = np.zeros((rows, cols))
    elev[j - j0, i - i0] = cells["elevation"]
    cert[j - j0, i - i0] = cells["certainty"]
    seen = cert > 0
    yaw_n = result.records[-1].estimated_pose.yaw - result.nav_yaw_offset if result.records else 0.0
    yaw_n = wrap_2pi(yaw_n)
    ti = traversability(
        np.where(seen, elev, 0.0),
        seen,
        cs,
        yaw_n,
        conventional=result.ti_mode == "conventional",
        params=result.cycle.params.histogram.traversability,
    )
    return {
        "elevation": elev,
        "certainty": np.where(seen, cert, np.nan),
        "ti": ti,
        "i0": i0,
        "j0": j0,
        "cell_size": cs,
        "yaw_nav": yaw_n,
    }


def _cell_corners_world(result, g) -> tuple:
    """World x, y of the grid's cell corners (for pcolormesh; the grid is in frame n)."""
    rows, cols = g["elevation"].shape
    cs = g["cell_size"]
    xn = (g["i0"] + np.arange(cols + 1)) * cs
    yn = (g["j0"] + np.arange(rows + 1)) * cs
    xx, yy = np.meshgrid(xn, yn)
    o = result.frame_origin
    r = rotation_from_euler(o.roll, o.pitch, o.yaw)
    w = np.stack([xx, yy, np.zeros_like(xx)], axis=-1) @ r.T + np.array([o.x, o.y, o.z])
    return w[..., 0], w[..., 1]


def plot_maps(result, path: Path) -> Path:
    """maps.png: the navigator's elevation, certainty and traversability maps (world
    frame), with the trajectory."""
    g = map_grids(result)
    wx, wy = _cell_corners_world(result, g)
    ex, ey = result.terrain.extent_m
    fig, axes = plt.subplots(1, 3, figsize=(15.0, 5.2 * ey / ex + 1.0), dpi=100, sharex=True, sharey=True)
    ti = g["ti"]
    ti_hi = float(np.nanpercentile(ti, 99)) if np.isfinite(ti).any() else 1.0
    layers = (
        ("elevation [m] (navigation frame z)", g["elevation"], "viridis", None, None),
        ("certainty (Eq. 13; 0 = unseen, 255 max)", g["certainty"], "magma", 0, 255),
        (
            f"traversability index τ (Eq. 16) at ψ = {math.degrees(g['yaw_nav'] + result.nav_yaw_offset) % 360:.0f}°",
            ti,
            "RdYlGn_r",
            0.0,
            max(ti_hi, 1e-6),
        ),
    )
    tx, ty, _, _ = _trajectory(result.records) if result.records else ([], [], [], [])
    for ax, (title, data, cmap, lo, hi) in zip(axes, layers):
        ax.set_facecolor("#202020")
        m = ax.pcolormesh(wx, wy, np.ma.masked_invalid(data), cmap=cmap, vmin=lo, vmax=hi, shading="flat")
        fig.colorbar(m, ax=ax, shrink=0.8, pad=0.02)
        ax.plot(tx, ty, "-", color="white", lw=1.0)
        mark_start_goal(ax, result.scenario)
        ax.set_title(title, fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(0, ex)
        ax.set_ylim(0, ey)
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    fig.suptitle(
        f"{result.scenario.name}: the navigator's terrain map ({result.ti_mode} TI); dark = unseen or unknown",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


# -- PTI histograms ----------------------------------------------------------------------


def draw_histogram(ax, rec, yaw_offset: float, index: int):
    """Draw one cycle's PTI histogram the way the paper's Fig. 7b/7c does: bars over the
    direction (world frame, degrees), blocked sectors dark, the thresholds, Kt (target
    direction), Kh (robot heading), the chosen heading and the winning valley's borders
    L/R. Returns the bar container."""
    h = np.asarray(rec.histogram, dtype=float)
    n = h.shape[0]
    xi = 360.0 / n
    off = math.degrees(yaw_offset)
    left = (np.arange(n) * xi + off) % 360.0
    colors = np.where(np.asarray(rec.blocked_sectors, bool), "#8b1a1a", "#4a78b5")
    bars = ax.bar(left, h, width=xi, align="edge", color=colors, edgecolor="none")
    for v, name, ls in ((rec.threshold_low, "τ_low", ":"), (rec.threshold_high, "τ_high", "--")):
        ax.axhline(v, color="k", ls=ls, lw=0.9)
        ax.annotate(
            name,
            (359.0, v),
            xytext=(0, 2),
            textcoords="offset points",
            ha="right",
            fontsize=7,
            bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8},
        )
    top = max(3.0 * rec.threshold_high, float(np.max(h)) * 1.05 if h.size else 1.0)
    ax.set_ylim(0, top)

    def vline(
        angle_rad: float, label: str, color: str, ls: str = "-", dy: int = -12, left: bool = False
    ) -> None:
        d = math.degrees(angle_rad) % 360.0
        ax.axvline(d, color=color, ls=ls, lw=1.4)
        ax.annotate(
            label,
            (d, top),
            xytext=(-3 if left else 3, dy),
            textcoords="offset points",
            color=color,
            fontsize=9,
            fontweight="bold",
            ha="right" if left else "left",
        )

    # Kt and Kh labels on opposite sides of their lines so that close lines stay readable.
    kt_left = float(wrap_pi(rec.target_direction - rec.true_pose.yaw)) < 0.0
    vline(rec.target_direction, "Kt", "darkorange", left=kt_left)
    vline(rec.true_pose.yaw, "Kh", "green", left=not kt_left)
    vline(rec.heading_cmd, "chosen", "purple", "--", dy=-26, left=not kt_left)
    if rec.winning_valley >= 0:
        s, e = rec.valleys[rec.winning_valley]
        r_deg = (s * xi + off) % 360.0  # right border: the valley's clockwise end
        l_deg = ((e + 1) * xi + off) % 360.0  # left border: counter-clockwise end
        for d, name in ((r_deg, "R"), (l_deg, "L")):
            ax.axvline(d, color="k", lw=0.8)
            ax.annotate(name, (d, top * 0.8), xytext=(2, 0), textcoords="offset points", fontsize=9)
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 45))
    ax.set_xlabel("direction (world frame) [deg]")
    ax.set_ylabel("PTI h_k [TI²·m]")
    ax.set_title(
        f"t = {index} ({rec.t:.1f} s), Vel = {rec.v_cmd:.2f} m/s, "
        f"Yaw = {math.degrees(rec.true_pose.yaw) % 360:.0f}°",
        fontsize=10,
    )
    return bars


def plot_histogram(result, index: int, path: Path, what: str) -> Path:
    """One cycle's PTI histogram (the paper's Fig. 7b/7c) as a PNG."""
    rec = result.records[index]
    fig, ax = plt.subplots(figsize=(8.0, 3.6), dpi=110)
    draw_histogram(ax, rec, result.nav_yaw_offset, index)
    fig.text(0.01, 0.01, f"{result.scenario.name}: {what}", fontsize=8, color="0.3")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_static_figures(result, out: Path, log: Callable[[str], None] = print) -> list:
    """terrain.png, maps.png and the two histograms; returns the paths written."""
    written = [plot_terrain(result, out / "terrain.png")]
    if result.cycle is not None and result.cycle.map_cells()["i"].size:
        written.append(plot_maps(result, out / "maps.png"))
    else:
        log("maps.png skipped: the navigator's map is empty")
    recs = result.records
    ia = find_avoidance_start(recs, result.nav_yaw_offset)
    if ia is None:
        log(
            "histogram_avoidance.png skipped: avoidance never started (the target sector was never "
            "blocked while the robot headed to the goal)"
        )
        return written
    written.append(
        plot_histogram(
            result,
            ia,
            out / "histogram_avoidance.png",
            "avoidance starts (target sector blocked while heading to the goal)",
        )
    )
    iv = find_winning_valley(recs, result.nav_yaw_offset, ia)
    if iv is None:
        log(
            "histogram_valley.png skipped: no winning valley away from the target direction with the "
            "robot aligned to it after avoidance started"
        )
    else:
        written.append(
            plot_histogram(
                result,
                iv,
                out / "histogram_valley.png",
                "winning valley away from the target, robot aligned with it",
            )
        )
    return written
