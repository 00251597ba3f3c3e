"""What a simulated run leaves on disk (docs/run-format.md).

``DIR/metrics.json``  the run's metrics (with ``seed``, ``gave_up``, ``timed_out``, ``event``).
``DIR/trajectory.csv`` one row per cycle: t, x, y, z, roll, pitch, yaw, v, omega,
                       heading_cmd — the true pose in the world frame, the commanded v and ω,
                       the commanded heading in the world frame; SI units, radians.
``DIR/cycles.npz``     per cycle: ``t``, ``true_pose`` (n, 6), ``estimated_pose`` (n, 6, world
                       frame), ``v_cmd``, ``omega_cmd``, ``heading_cmd``, ``target_direction``,
                       ``histogram`` (n, 72), ``blocked_sectors`` (n, 72), ``threshold_low``,
                       ``threshold_high``, ``winning_valley`` (n, 2: start/end sector, −1 none),
                       ``blocked``.
``DIR/map.npz``        the navigator's terrain map: ``i``, ``j``, ``elevation`` [m],
                       ``certainty``, ``cell_size``, and ``frame_origin`` (x, y, z, roll, pitch,
                       yaw: the navigation frame's world pose) to place it in the world.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ptinav.sim.run import TRAJECTORY_COLUMNS, SimResult


def _pose_row(p) -> tuple:
    return (p.x, p.y, p.z, p.roll, p.pitch, p.yaw)


def save_run(result: SimResult, out_dir) -> Path:
    """Write metrics.json, trajectory.csv, cycles.npz and map.npz into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result.metrics(), indent=2) + "\n", encoding="utf-8")
    with open(out / "trajectory.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(TRAJECTORY_COLUMNS)
        for row in result.trajectory():
            w.writerow([f"{v:.6f}" for v in row])
    recs = result.records
    sectors = recs[0].histogram.shape[0] if recs else 72

    def valley(r) -> tuple:
        if r.winning_valley < 0:
            return (-1, -1)
        return tuple(r.valleys[r.winning_valley])

    np.savez_compressed(
        out / "cycles.npz",
        t=np.array([r.t for r in recs]),
        true_pose=np.array([_pose_row(r.true_pose) for r in recs]).reshape(-1, 6),
        estimated_pose=np.array([_pose_row(r.estimated_pose) for r in recs]).reshape(-1, 6),
        v_cmd=np.array([r.v_cmd for r in recs]),
        omega_cmd=np.array([r.omega_cmd for r in recs]),
        heading_cmd=np.array([r.heading_cmd for r in recs]),
        target_direction=np.array([r.target_direction for r in recs]),
        histogram=np.array([r.histogram for r in recs]).reshape(-1, sectors),
        blocked_sectors=np.array([r.blocked_sectors for r in recs], dtype=bool).reshape(-1, sectors),
        threshold_low=np.array([r.threshold_low for r in recs]),
        threshold_high=np.array([r.threshold_high for r in recs]),
        winning_valley=np.array([valley(r) for r in recs], dtype=np.int32).reshape(-1, 2),
        blocked=np.array([r.blocked for r in recs], dtype=bool),
    )
    if result.cycle is not None:
        result.cycle.save_map(out / "map.npz", _pose_row(result.frame_origin))
    return out
