"""Per-cycle timing and the run's record: ``run_metrics.json`` and ``trajectory.csv``
(docs/robot.md, "Metrics").

- **Latency** of a cycle: from the arrival of its last scan's last byte (that scan's
  ``t_monotonic``) to the return of the write of the command it produced [s].
- **Cycle period**: time between the command writes of consecutive cycles [s], counted
  only between cycles of one fault-free stretch (the first cycle after a stop or a
  resumption starts a new stretch). **Jitter** is period − nominal period, the nominal
  period being K scans at the nominal scan rate (7 / 75 Hz = 93.3 ms).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

#: Columns of trajectory.csv: time since the task start [s], the estimated pose in the
#: navigation frame [m, rad], the command sent [m/s, rad/s], the chosen heading [rad], and
#: the cycle's latency [s].
TRAJECTORY_COLUMNS = ("t", "x", "y", "z", "roll", "pitch", "yaw", "v", "omega", "heading_cmd", "latency_s")


def summary_stats(values: Sequence[float]) -> Dict[str, Optional[float]]:
    """count, mean, std, min, median, p99 and max of ``values`` (None when empty)."""
    a = np.asarray(values, dtype=np.float64)
    if a.size == 0:
        return {"count": 0, "mean": None, "std": None, "min": None, "median": None, "p99": None, "max": None}
    return {
        "count": int(a.size),
        "mean": float(a.mean()),
        "std": float(a.std()),
        "min": float(a.min()),
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }


class RunMetrics:
    """Collects one row per navigation cycle and summarises the run.

    Parameters
    ----------
    nominal_period_s : float
        K scans at the nominal scan rate [s].
    """

    def __init__(self, nominal_period_s: float) -> None:
        self.nominal_period_s = float(nominal_period_s)
        self.rows: List[tuple] = []
        self.latencies_s: List[float] = []
        self.periods_s: List[float] = []
        self.compute_s: List[float] = []
        self._last_write: Optional[float] = None

    def break_stretch(self) -> None:
        """The next cycle starts a new fault-free stretch (no period across the gap)."""
        self._last_write = None

    def add_cycle(
        self,
        t_rel: float,
        pose,
        v: float,
        omega: float,
        heading: float,
        t_last_scan: float,
        t_write: float,
        compute_s: float,
    ) -> None:
        """Record one cycle.

        Parameters
        ----------
        t_rel : float
            Time since the task start [s].
        pose : Pose
            Estimated pose in the navigation frame.
        v, omega, heading : float
            Command sent [m/s, rad/s] and chosen heading [rad].
        t_last_scan : float
            Arrival of the cycle's last scan's last byte [s].
        t_write : float
            ``time.monotonic()`` after the command write returned [s].
        compute_s : float
            Wall time of the navigation cycle call [s].
        """
        latency = t_write - t_last_scan
        self.latencies_s.append(latency)
        self.compute_s.append(compute_s)
        if self._last_write is not None:
            self.periods_s.append(t_write - self._last_write)
        self._last_write = t_write
        self.rows.append(
            (t_rel, pose.x, pose.y, pose.z, pose.roll, pose.pitch, pose.yaw, v, omega, heading, latency)
        )

    def summary(self) -> dict:
        """Latency, period, jitter and compute-time statistics [s]."""
        periods = np.asarray(self.periods_s, dtype=np.float64)
        jitter = periods - self.nominal_period_s
        return {
            "cycles": len(self.rows),
            "nominal_period_s": self.nominal_period_s,
            "latency_s": summary_stats(self.latencies_s),
            "period_s": summary_stats(periods),
            "jitter_s": summary_stats(jitter),
            "abs_jitter_s": summary_stats(np.abs(jitter)),
            "cycle_compute_s": summary_stats(self.compute_s),
        }

    def write(self, out_dir, extra: Optional[dict] = None) -> Dict[str, Path]:
        """Write ``run_metrics.json`` (the summary, then ``extra``) and ``trajectory.csv``
        into ``out_dir`` (created if needed); returns both paths."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        data = self.summary()
        if extra:
            data.update(extra)
        metrics_path = out / "run_metrics.json"
        metrics_path.write_text(json.dumps(_finite(data), indent=2) + "\n", encoding="utf-8")
        traj_path = out / "trajectory.csv"
        with traj_path.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(TRAJECTORY_COLUMNS)
            for row in self.rows:
                w.writerow([repr(float(x)) for x in row])
        return {"metrics": metrics_path, "trajectory": traj_path}


def _finite(obj):
    """JSON has no NaN or infinity: such values become null."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    return obj
