"""A saved run read back from its directory (docs/run-format.md), and the two files the
viewer adds to what ``ptinav.sim.results.save_run`` writes: ``scene.json`` and
``points.npz``.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ptinav.frames import rotation_from_euler
from ptinav.viz.points import ScanPoints, load_points

SCENE_VERSION = 1
CYCLE_ARRAYS = {  # name: trailing shape (n cycles first); docs/run-format.md
    "t": (),
    "true_pose": (6,),
    "estimated_pose": (6,),
    "v_cmd": (),
    "omega_cmd": (),
    "heading_cmd": (),
    "target_direction": (),
    "histogram": ("sectors",),
    "blocked_sectors": ("sectors",),
    "threshold_low": (),
    "threshold_high": (),
    "winning_valley": (2,),
    "blocked": (),
}
MAP_ARRAYS = ("i", "j", "elevation", "certainty", "cell_size", "frame_origin")


def _pose_list(p) -> list:
    return [float(p.x), float(p.y), float(p.z), float(p.roll), float(p.pitch), float(p.yaw)]


def scene_of(result) -> dict:
    """The ``scene.json`` record of a simulated run: where S and G are, the robot's
    footprint and the world's extent (world frame, SI units, radians)."""
    scn = result.scenario
    rp = scn.robot_params()
    terrain = result.terrain
    sx, sy = scn.start.xy
    gx, gy = scn.goal.xy

    def z(x, y) -> float:
        return float(terrain.height(x, y, clamp=True)) if terrain is not None else 0.0

    return {
        "version": SCENE_VERSION,
        "scenario": scn.name,
        "description": scn.description,
        "world_size_m": [float(v) for v in scn.world.size],
        "start": {"xyz": [float(sx), float(sy), z(sx, sy)], "yaw": math.radians(scn.start.yaw_deg)},
        "goal": {"xyz": [float(gx), float(gy), z(gx, gy)], "tolerance_m": float(scn.goal.tolerance)},
        "robot": {"length_m": rp.body_length_m, "width_m": rp.body_width_m, "front_m": rp.body_front_m},
        "frame_origin": _pose_list(result.frame_origin) if result.frame_origin is not None else None,
        "ti_mode": result.ti_mode,
        "yaw_offset": float(result.nav_yaw_offset),
        "sectors": int(result.records[0].histogram.shape[0]) if result.records else 72,
    }


def save_view_data(result, out_dir, recorder=None) -> list:
    """Write ``scene.json`` and, with a :class:`~ptinav.viz.points.ScanPointRecorder`,
    ``points.npz`` into ``out_dir``; returns the paths written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "scene.json"]
    paths[0].write_text(json.dumps(scene_of(result), indent=2) + "\n", encoding="utf-8")
    if recorder is not None:
        paths.append(recorder.save(out / "points.npz"))
    return paths


@dataclass
class RunData:
    """Everything a run directory holds, as arrays (docs/run-format.md).

    Attributes
    ----------
    directory : Path
    metrics : dict
        metrics.json.
    trajectory : dict of numpy.ndarray
        trajectory.csv by column (``t``, ``x``, … ``heading_cmd``).
    cycles : dict of numpy.ndarray
        cycles.npz.
    map : dict or None
        map.npz.
    scene : dict or None
        scene.json.
    points : ScanPoints or None
        points.npz.
    """

    directory: Path
    metrics: dict
    trajectory: dict
    cycles: dict
    map: Optional[dict]
    scene: Optional[dict]
    points: Optional[ScanPoints]

    # -- the terrain map as grids ---------------------------------------------------------
    def map_grid(self, margin: int = 0) -> dict:
        """The map as dense grids in the navigation frame (docs/conventions.md layout: rows +y,
        columns +x): ``elevation`` [m] (NaN unseen), ``certainty`` (0 unseen), ``seen``,
        ``i0``, ``j0`` (cell of element [0, 0]) and ``cell_size`` [m]; ``margin`` unseen
        cells are added around the seen ones."""
        if self.map is None or self.map["i"].size == 0:
            raise ValueError(f"{self.directory}: the run has no terrain map (map.npz missing or empty)")
        i, j = self.map["i"].astype(np.int64), self.map["j"].astype(np.int64)
        i0, j0 = int(i.min()) - margin, int(j.min()) - margin
        cols, rows = int(i.max()) - i0 + 1 + margin, int(j.max()) - j0 + 1 + margin
        elev = np.full((rows, cols), np.nan)
        cert = np.zeros((rows, cols), np.uint8)
        elev[j - j0, i - i0] = self.map["elevation"]
        cert[j - j0, i - i0] = self.map["certainty"]
        return {
            "elevation": elev,
            "certainty": cert,
            "seen": cert > 0,
            "i0": i0,
            "j0": j0,
            "cell_size": float(self.map["cell_size"]),
        }

    def nav_to_world(self, xyz) -> np.ndarray:
        """Points (…, 3) of the navigation frame in the world (``map.npz`` frame_origin)."""
        o = np.asarray(
            self.map["frame_origin"] if self.map is not None else self.scene["frame_origin"], float
        )
        r = rotation_from_euler(o[3], o[4], o[5])
        return np.asarray(xyz, float) @ r.T + o[:3]

    def map_cells_world(self) -> np.ndarray:
        """Centres of the seen map cells with their elevation, in the world frame (n, 3)."""
        cs = float(self.map["cell_size"])
        nav = np.column_stack([(self.map["i"] + 0.5) * cs, (self.map["j"] + 0.5) * cs, self.map["elevation"]])
        return self.nav_to_world(nav)


def _read_trajectory(path: Path) -> dict:
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty file (expected a header line)")
    header = rows[0]
    data = np.array([[float(v) for v in r] for r in rows[1:]], dtype=float).reshape(-1, len(header))
    return {name: data[:, k] for k, name in enumerate(header)}


def load_run(run_dir) -> RunData:
    """Read a run directory written by ``ptinav sim --out DIR`` (docs/run-format.md).

    metrics.json and trajectory.csv are required; the other files are read when present.
    A missing directory or required file raises ``FileNotFoundError`` naming it.
    """
    d = Path(run_dir)
    if not d.is_dir():
        raise FileNotFoundError(f"{d}: no such run directory")
    for name in ("metrics.json", "trajectory.csv"):
        if not (d / name).is_file():
            raise FileNotFoundError(f"{d}: not a run directory ({name} is missing)")
    metrics = json.loads((d / "metrics.json").read_text(encoding="utf-8"))
    traj = _read_trajectory(d / "trajectory.csv")
    cycles = {}
    if (d / "cycles.npz").is_file():
        with np.load(d / "cycles.npz") as z:
            cycles = {k: np.asarray(z[k]) for k in z.files}
    mp = None
    if (d / "map.npz").is_file():
        with np.load(d / "map.npz") as z:
            mp = {k: np.asarray(z[k]) for k in z.files}
    scene = (
        json.loads((d / "scene.json").read_text(encoding="utf-8")) if (d / "scene.json").is_file() else None
    )
    pts = load_points(d / "points.npz") if (d / "points.npz").is_file() else None
    return RunData(d, metrics, traj, cycles, mp, scene, pts)
