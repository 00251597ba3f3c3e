"""Registered laser points of a run, in the world frame (docs/run-format.md, points.npz).

A cycle's scans are registered the way the navigator registers them (paper §7.2, Eq. 11):
each scan is segmented and its mixed pixels removed (Eqs. 1–10, §4.1), and its kept
returns are transformed at the scan's dead-reckoned pose (``NavigationCycle.pose_at`` at
the scan's timestamp). The simulator then expresses them in the world frame. What is
registered is what the robot *believes* it saw: drift of the dead reckoning shows in the
cloud, exactly as it does in the navigator's map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, List, Optional

import numpy as np

from ptinav.core import preprocess_scan, scan_to_points


@dataclass(frozen=True)
class ScanPoints:
    """Points in the world frame.

    Attributes
    ----------
    xyz : numpy.ndarray of float32, shape (n, 3)
        Positions [m]; z is the point's elevation.
    reflectivity : numpy.ndarray of uint8, shape (n,)
        Reflectivity [LMS device units, 0 … 255].
    t : numpy.ndarray of float32, shape (n,)
        Timestamp of the point's scan [s].
    """

    xyz: np.ndarray
    reflectivity: np.ndarray
    t: np.ndarray

    def __len__(self) -> int:
        return int(self.xyz.shape[0])

    @staticmethod
    def empty() -> "ScanPoints":
        return ScanPoints(np.zeros((0, 3), np.float32), np.zeros(0, np.uint8), np.zeros(0, np.float32))

    @staticmethod
    def concatenate(parts: List["ScanPoints"]) -> "ScanPoints":
        if not parts:
            return ScanPoints.empty()
        return ScanPoints(
            np.concatenate([p.xyz for p in parts]),
            np.concatenate([p.reflectivity for p in parts]),
            np.concatenate([p.t for p in parts]),
        )


def register_cycle_points(
    times, ranges, reflectivity, valid, cycle, frame=None, scan_stride: int = 1
) -> ScanPoints:
    """Register one cycle's scans as the navigator does, in the world frame.

    Parameters
    ----------
    times : array_like, shape (K,)
        Scan timestamps [s].
    ranges, reflectivity, valid : array_like, shape (K, beams)
        The scans, as given to ``NavigationCycle.run``.
    cycle : ptinav.core.NavigationCycle
        The cycle that has just run them (its pose history and parameters are used).
    frame : ptinav.sim.robot.NavFrame, optional
        World pose of the navigation frame; without it the points stay in that frame.
    scan_stride : int
        Register every ``scan_stride``-th scan of the cycle (1: all).

    Returns
    -------
    ScanPoints
    """
    if int(scan_stride) != scan_stride or scan_stride < 1:
        raise ValueError("scan_stride: must be an integer >= 1")
    ks = range(0, len(times), int(scan_stride))
    pts = register_scans(
        [ranges[k] for k in ks],
        [reflectivity[k] for k in ks],
        [valid[k] for k in ks],
        [cycle.pose_at(float(times[k])) for k in ks],
        cycle.params,
        [times[k] for k in ks],
    )
    if frame is not None and len(pts):
        pts = ScanPoints(
            frame.points_to_world(pts.xyz.astype(np.float64)).astype(np.float32), pts.reflectivity, pts.t
        )
    return pts


def register_scans(ranges, reflectivity, valid, poses, params, times=None) -> ScanPoints:
    """Register scans at given poses as the navigator does (§3, §4.1, Eq. 11).

    Parameters
    ----------
    ranges, reflectivity, valid : array_like, shape (K, beams)
        The scans.
    poses : sequence of ptinav.core.Pose
        Pose of each scan, in the frame the points are wanted in.
    params : ptinav.core.NavigationParams
        Scan layout, segmenter, mixed-pixel filter and mount.
    times : array_like, shape (K,), optional
        Scan timestamps [s] for the points' ``t`` (default 0).
    """
    lay = params.scan
    sl = slice(lay.first_used_beam, lay.last_used_beam + 1)
    bearings = lay.first_bearing_rad + lay.angular_step_rad * np.arange(lay.beams)[sl]
    parts = []
    for k, pose in enumerate(poses):
        r = np.asarray(ranges[k], dtype=np.float64)[sl]
        rho = np.asarray(reflectivity[k], dtype=np.float64)[sl]
        ok = np.asarray(valid[k], dtype=bool)[sl]
        keep = preprocess_scan(
            r, rho, ok, lay.angular_step_rad, segmenter=params.segmenter, mixed_pixel=params.mixed_pixel
        ).keep
        if not keep.any():
            continue
        pts = scan_to_points(r[keep], bearings[keep], pose, params.mount)
        t = 0.0 if times is None else float(times[k])
        parts.append(
            ScanPoints(
                pts.astype(np.float32),
                np.clip(np.rint(rho[keep]), 0, 255).astype(np.uint8),
                np.full(pts.shape[0], t, dtype=np.float32),
            )
        )
    return ScanPoints.concatenate(parts)


def voxel_subsample(points: ScanPoints, voxel_m: float) -> ScanPoints:
    """Keep the first point (in time order) of every ``voxel_m`` cube [m]."""
    if len(points) == 0:
        return points
    if not (math.isfinite(voxel_m) and voxel_m > 0.0):
        raise ValueError("voxel_m: must be a finite number > 0")
    q = np.floor(points.xyz.astype(np.float64) / voxel_m).astype(np.int64)
    _, first = np.unique(q, axis=0, return_index=True)
    first.sort()
    return ScanPoints(points.xyz[first], points.reflectivity[first], points.t[first])


class ScanPointRecorder:
    """The simulator's ``on_scans`` hook (``run_simulation(..., on_scans=recorder)``): keeps
    a subsampled cloud of the registered points of a run.

    Parameters
    ----------
    voxel_m : float
        Keep the first point of every cube of this side [m] (0.03): bounds the file by the
        area seen, not by the length of the run.
    max_points : int
        Hard cap; above it a seeded uniform subsample is kept (400 000).
    scan_stride : int
        Register every n-th scan of a cycle (1: all).
    listener : callable, optional
        Called with every cycle's full-resolution :class:`ScanPoints` (the live view).
    """

    def __init__(
        self,
        voxel_m: float = 0.03,
        max_points: int = 400_000,
        scan_stride: int = 1,
        listener: Optional[Callable[[ScanPoints], None]] = None,
    ) -> None:
        if not (math.isfinite(voxel_m) and voxel_m > 0.0):
            raise ValueError("voxel_m: must be a finite number > 0")
        if int(max_points) != max_points or max_points < 1:
            raise ValueError("max_points: must be an integer >= 1")
        self.voxel_m = float(voxel_m)
        self.max_points = int(max_points)
        self.scan_stride = int(scan_stride)
        self.listener = listener
        self._kept = ScanPoints.empty()
        self._pending: List[ScanPoints] = []
        self._pending_n = 0
        self.registered = 0  # every point registered, before subsampling

    def __call__(self, times, ranges, reflectivity, valid, cycle, frame=None) -> ScanPoints:
        """Register and keep one cycle's scans; returns them at full resolution."""
        pts = register_cycle_points(times, ranges, reflectivity, valid, cycle, frame, self.scan_stride)
        self.registered += len(pts)
        if self.listener is not None:
            self.listener(pts)
        self._pending.append(pts)
        self._pending_n += len(pts)
        if self._pending_n > 200_000:
            self._compact()
        return pts

    def _compact(self) -> None:
        self._kept = voxel_subsample(ScanPoints.concatenate([self._kept] + self._pending), self.voxel_m)
        self._pending, self._pending_n = [], 0

    def points(self) -> ScanPoints:
        """The recorded cloud: voxel-subsampled, at most ``max_points``."""
        self._compact()
        pts = self._kept
        if len(pts) > self.max_points:
            idx = np.sort(np.random.default_rng(0).choice(len(pts), self.max_points, replace=False))
            pts = ScanPoints(pts.xyz[idx], pts.reflectivity[idx], pts.t[idx])
        return pts

    def save(self, path) -> Path:
        """Write ``points.npz`` (docs/run-format.md)."""
        return save_points(self.points(), path, voxel_m=self.voxel_m, registered=self.registered)


def save_points(points: ScanPoints, path, voxel_m: float = 0.0, registered: int = -1) -> Path:
    """Write a cloud as ``points.npz``: ``xyz`` float32 (n, 3) [m, world], ``reflectivity``
    uint8 (n,), ``t`` float32 (n,) [s], ``voxel_m`` and ``registered`` (points before
    subsampling, −1 unknown)."""
    path = Path(path)
    np.savez_compressed(
        path,
        xyz=points.xyz.astype(np.float32).reshape(-1, 3),
        reflectivity=points.reflectivity.astype(np.uint8),
        t=points.t.astype(np.float32),
        voxel_m=np.float64(voxel_m),
        registered=np.int64(registered),
    )
    return path


def load_points(path) -> ScanPoints:
    """Read ``points.npz``."""
    with np.load(Path(path)) as z:
        return ScanPoints(
            np.asarray(z["xyz"], np.float32).reshape(-1, 3),
            np.asarray(z["reflectivity"], np.uint8),
            np.asarray(z["t"], np.float32),
        )
