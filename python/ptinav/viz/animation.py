"""Animation of a simulated run (docs/visualisation.md): the robot's footprint driving over the shaded
terrain, beside its live PTI histogram. A GIF through Pillow always; an MP4 too where
ffmpeg is installed. At most ``max_frames`` frames (cycles are subsampled evenly), so a
long run still renders in seconds.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from ptinav.viz.plots import footprint, mark_start_goal, shaded_terrain  # noqa: E402

MAX_FRAMES = 200
FPS = 10


class _quantised:
    """The terrain's heights rounded to 1 cm (what the animation's background shows)."""

    def __init__(self, terrain) -> None:
        self.heights = np.round(np.asarray(terrain.heights) / 0.01) * 0.01
        self.extent_m = terrain.extent_m


def frame_indices(n_cycles: int, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Evenly spread cycle indices, the last cycle included, at most ``max_frames``."""
    if n_cycles <= 0:
        return np.zeros(0, dtype=int)
    if max_frames < 1:
        raise ValueError("max_frames: must be >= 1")
    if n_cycles <= max_frames:
        return np.arange(n_cycles)
    return np.unique(np.round(np.linspace(0, n_cycles - 1, max_frames)).astype(int))


def write_animation(
    result,
    out: Path,
    log: Callable[[str], None] = print,
    max_frames: int = MAX_FRAMES,
    fps: int = FPS,
    dpi: int = 72,
) -> list:
    """Write ``animation.gif`` (and ``animation.mp4`` with ffmpeg); returns the paths."""
    recs = result.records
    if not recs:
        log("animation skipped: the run has no navigation cycle")
        return []
    idx = frame_indices(len(recs), max_frames)
    terrain = result.terrain
    rp = result.scenario.robot_params()
    yaw0 = math.degrees(result.nav_yaw_offset)
    n = recs[0].histogram.shape[0]
    xi = 360.0 / n
    left = (np.arange(n) * xi + yaw0) % 360.0

    fig, (ax_map, ax_h) = plt.subplots(
        1, 2, figsize=(11.0, 4.6), dpi=dpi, gridspec_kw={"width_ratios": [1.15, 1.0]}
    )
    # Quantised heights, no hill shading: the ground noise would bloat every GIF frame.
    shaded_terrain(ax_map, _quantised(terrain), shade=False)
    mark_start_goal(ax_map, result.scenario)
    tx = np.array([r.true_pose.x for r in recs])
    ty = np.array([r.true_pose.y for r in recs])
    (path_line,) = ax_map.plot([], [], "-", color="crimson", lw=1.5)
    (body,) = ax_map.plot([], [], "-", color="crimson", lw=1.6)
    (to_goal,) = ax_map.plot([], [], "-", color="darkorange", lw=1.0)
    (chosen,) = ax_map.plot([], [], "--", color="purple", lw=1.2)
    title = ax_map.set_title("t = 0.0 s   v = 0.00 m/s   ω = +0°/s", fontsize=9)  # sized for tight_layout

    hmax = 3.0 * max(r.threshold_high for r in recs)  # hills above it are clipped
    bars = ax_h.bar(left, np.zeros(n), width=xi, align="edge", color="#4a78b5", edgecolor="none")
    ax_h.axhline(recs[0].threshold_low, color="k", ls=":", lw=0.8)
    ax_h.axhline(recs[0].threshold_high, color="k", ls="--", lw=0.8)
    kt = ax_h.axvline(0, color="darkorange", lw=1.3, label="Kt target")
    kh = ax_h.axvline(0, color="green", lw=1.3, label="Kh heading")
    kc = ax_h.axvline(0, color="purple", ls="--", lw=1.2, label="chosen")
    vl = ax_h.axvline(0, color="k", lw=0.7)
    vr = ax_h.axvline(0, color="k", lw=0.7)
    ax_h.set_xlim(0, 360)
    ax_h.set_ylim(0, hmax)
    ax_h.set_xticks(np.arange(0, 361, 90))
    ax_h.set_xlabel("direction (world frame) [deg]")
    ax_h.set_ylabel("PTI [TI²·m] (clipped)")
    ax_h.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    blocked_c, free_c = np.array([0.55, 0.1, 0.1, 1.0]), np.array([0.29, 0.47, 0.71, 1.0])

    def draw(frame: int):
        i = int(idx[frame])
        r = recs[i]
        p = r.true_pose
        path_line.set_data(tx[: i + 1], ty[: i + 1])
        fp = footprint(p, rp.body_length_m, rp.body_width_m, rp.body_front_m)
        body.set_data(fp[:, 0], fp[:, 1])
        for line, ang in ((to_goal, r.target_direction), (chosen, r.heading_cmd)):
            line.set_data([p.x, p.x + 1.0 * math.cos(ang)], [p.y, p.y + 1.0 * math.sin(ang)])
        title.set_text(f"t = {r.t:5.1f} s   v = {r.v_cmd:.2f} m/s   ω = {math.degrees(r.omega_cmd):+.0f}°/s")
        blocked = np.asarray(r.blocked_sectors, bool)
        for b, hk, blk in zip(bars, np.minimum(r.histogram, hmax), blocked):
            b.set_height(hk)
            b.set_color(blocked_c if blk else free_c)
        for line, ang in ((kt, r.target_direction), (kh, p.yaw), (kc, r.heading_cmd)):
            d = math.degrees(ang) % 360.0
            line.set_xdata([d, d])
        if r.winning_valley >= 0:
            s, e = r.valleys[r.winning_valley]
            for line, d in ((vr, (s * xi + yaw0) % 360.0), (vl, ((e + 1) * xi + yaw0) % 360.0)):
                line.set_xdata([d, d])
                line.set_visible(True)
        else:
            vl.set_visible(False)
            vr.set_visible(False)
        return []

    # Blitting by hand: the shaded terrain and the axes are drawn once; each frame
    # restores them and draws only the moving artists (about 20x faster than redrawing).
    moving = [path_line, body, to_goal, chosen, title, *bars, kt, kh, kc, vl, vr]
    for a in moving:
        a.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for f in range(len(idx)):
        canvas.restore_region(background)
        draw(f)
        for a in moving:
            fig.draw_artist(a)
        canvas.blit(fig.bbox)
        frames.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)

    written = []
    gif = out / "animation.gif"
    images = [Image.fromarray(a) for a in frames]
    palette = images[-1].quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    images = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    images[0].save(
        gif, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0, optimize=False
    )
    written.append(gif)
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg:
        mp4 = out / "animation.mp4"
        hgt, wid = frames[0].shape[0] // 2 * 2, frames[0].shape[1] // 2 * 2  # yuv420p: even sizes
        cmd = [
            ffmpeg,
            "-y",
            "-loglevel",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-s",
            f"{wid}x{hgt}",
            "-r",
            str(fps),
            "-i",
            "-",
            "-pix_fmt",
            "yuv420p",
            str(mp4),
        ]
        data = b"".join(np.ascontiguousarray(a[:hgt, :wid]).tobytes() for a in frames)
        done = subprocess.run(cmd, input=data, capture_output=True)
        if done.returncode == 0:
            written.append(mp4)
        else:
            log(
                f"animation.mp4 skipped: ffmpeg failed ({done.stderr.decode(errors='replace').strip()[:120]})"
            )
    else:
        log("animation.mp4 skipped: ffmpeg is not installed (animation.gif written)")
    return written
