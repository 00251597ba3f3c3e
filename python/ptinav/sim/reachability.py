"""Ground-truth reachability of a scenario's goal on the TRUE terrain (docs/worlds.md).

A grid search over robot states (cell, heading) with the P3-DX's physical limits
(:class:`ptinav.sim.robot.P3dxParams`): a wheel climbs steps of at most ``max_step_m``
(0.025 m), the robot climbs grades of at most ``max_grade_rad`` (atan 0.25 ≈ 14°), and
its body (0.455 × 0.381 m) needs a corridor at least as wide as itself.

The slope test is directional, as the paper's polar traversability index is (C. Ye,
"Toward safe navigation in urban environments"; docs/traversability.md): the terrain
under the body is fitted with a plane, and the robot standing on it at heading θ has a
pitch atan(g∥) and a roll atan(g⊥ / √(1 + g∥²)) (g∥, g⊥: the plane's gradient along and
across θ); the pose is allowed when max(|roll|, |pitch|) ≤ the grade limit. So a ramp too
steep to climb straight can still be climbed diagonally.

States live on a coarse grid (default 6 cm) with 16 headings, the directions of the grid
moves (±2, 0), (±2, ±1), (±1, ±1), (±1, ±2), (0, ±2). A state is allowed when the body's
footprint (plus a margin) holds no step node and the plane under it passes the slope
test at that heading. Moves: forward or backward along the heading to the next cell
(both ends must pass the slope test), and a turn in place to the neighbouring heading bin
(so a turn is only possible where every heading it sweeps is allowed: the body fits and
the tilt stays within :data:`TURN_TILT_RAD`, 20°, inside the 25° tip-over angle; the
grade limit binds the robot's motion along its heading, not a turn on the spot). A breadth-first search from the start state, vectorised
over its frontier, finds whether any state within the goal tolerance is reached.

Precomputation is numpy only: a 3 × 3 height range marks step nodes, their coarse cells
are dilated with the rotated footprint for 8 orientations (a heading and its opposite
share a footprint, the footprint being centred on the body's centre), and box-window
moments give the plane's gradient at every cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from ptinav.frames import wrap_2pi, wrap_pi, xy_in_frame
from ptinav.sim.scenario import Scenario

__all__ = ["ReachabilityResult", "SearchGrid", "is_reachable", "reachability", "reaches_border"]

#: Moves of the 16 heading bins on the coarse grid (columns, rows), counter-clockwise from +x.
MOVES = (
    (2, 0),
    (2, 1),
    (1, 1),
    (1, 2),
    (0, 2),
    (-1, 2),
    (-1, 1),
    (-2, 1),
    (-2, 0),
    (-2, -1),
    (-1, -1),
    (-1, -2),
    (0, -2),
    (1, -2),
    (1, -1),
    (2, -1),
)
N_HEADINGS = len(MOVES)
HEADINGS_RAD = tuple(wrap_2pi(math.atan2(dy, dx)) for dx, dy in MOVES)

#: Default coarse cell [m] and the margin added to each side of the body [m].
CELL_M = 0.06
MARGIN_M = 0.03
#: Tilt up to which the robot may stand and turn in place [rad]: 20°, 5° inside the
#: P3-DX model's 25° tip-over angle (the 14° grade limit is a climbing limit: it binds
#: the moves along the heading, not a turn on the spot).
TURN_TILT_RAD = math.radians(20.0)


@dataclass(frozen=True)
class ReachabilityResult:
    """What the search found.

    Attributes
    ----------
    reachable : bool
        A state within the goal tolerance was reached from the start.
    path_length_m : float
        Length of the path found (forward and backward moves; turns in place count 0),
        NaN if unreachable.
    path : numpy.ndarray, shape (n, 2)
        The cells [m] of that path, start first (empty if unreachable).
    start_ok : bool
        Whether the start pose itself is allowed (on ground the robot can stand on).
    states_visited : int
        How many (cell, heading) states the search reached.
    reason : str
        One line: why the goal is or is not reachable.
    """

    reachable: bool
    path_length_m: float
    path: np.ndarray = field(repr=False)
    start_ok: bool
    states_visited: int
    reason: str


class SearchGrid:
    """Allowed (cell, heading) states of a height field, and the search over them.

    Parameters
    ----------
    heights : numpy.ndarray, shape (rows, cols)
        True node heights [m]; node (r, c) at x = c·res, y = r·res.
    resolution_m : float
        Node spacing [m].
    params : P3dxParams or None
        Robot limits (default :class:`ptinav.sim.robot.P3dxParams`).
    cell_m, margin_m : float
        Coarse cell [m] (rounded to a whole number of nodes) and the margin around the body.
    turn_tilt_rad : float
        Tilt limit for the headings a turn in place sweeps (default :data:`TURN_TILT_RAD`).
        Pass ``params.max_grade_rad`` to allow turns only where driving is allowed.
    """

    def __init__(
        self,
        heights: np.ndarray,
        resolution_m: float,
        params=None,
        *,
        cell_m: float = CELL_M,
        margin_m: float = MARGIN_M,
        turn_tilt_rad: Optional[float] = None,
    ):
        if params is None:
            from ptinav.sim.robot import P3dxParams

            params = P3dxParams()
        h = np.asarray(heights, dtype=np.float64)
        res = float(resolution_m)
        f = max(1, int(round(cell_m / res)))
        self.res, self.f, self.g = res, f, f * res
        rows, cols = h.shape
        self.extent = ((cols - 1) * res, (rows - 1) * res)
        nr, nc = (rows - 1) // f + 1, (cols - 1) // f + 1
        self.shape = (nr, nc)

        # Step nodes: the height range over a node's 3 x 3 neighbourhood exceeds the step
        # a wheel climbs. Off the raster counts as a step (no terrain there).
        p = np.pad(h, 1, mode="edge")
        hi = p[1:-1, 1:-1].copy()
        lo = hi.copy()
        for dr in (0, 1, 2):
            for dc in (0, 1, 2):
                s = p[dr : dr + rows, dc : dc + cols]
                np.maximum(hi, s, out=hi)
                np.minimum(lo, s, out=lo)
        step = (hi - lo) > params.max_step_m
        # Coarse cell (i, j) sits on node (i·f, j·f) and owns the nodes within f // 2.
        a = f // 2
        padded = np.ones((nr * f, nc * f), dtype=bool)
        sub = step[: nr * f - a, : nc * f - a]
        padded[a : a + sub.shape[0], a : a + sub.shape[1]] = sub
        blocked = padded.reshape(nr, f, nc, f).any(axis=(1, 3))

        # Footprint dilation per orientation (a heading and its opposite share one).
        half_l = 0.5 * params.body_length_m + margin_m
        half_w = 0.5 * params.body_width_m + margin_m
        reach = int(math.ceil(math.hypot(half_l, half_w) / self.g)) + 1
        bp = np.pad(blocked, reach, mode="constant", constant_values=True)
        ii, jj = np.mgrid[-reach : reach + 1, -reach : reach + 1]
        clear = np.empty((N_HEADINGS // 2, nr, nc), dtype=bool)
        for k in range(N_HEADINGS // 2):
            th = HEADINGS_RAD[k]
            u, v = xy_in_frame(jj, ii, 0, 0, th)  # cell offsets in the body's axes
            u, v = u * self.g, v * self.g
            inside = (np.abs(u) <= half_l) & (np.abs(v) <= half_w)
            hit = np.zeros((nr, nc), dtype=bool)
            for di, dj in zip(ii[inside], jj[inside]):
                hit |= bp[reach + di : reach + di + nr, reach + dj : reach + dj + nc]
            clear[k] = ~hit

        # Plane under the body: least-squares gradient over a square window of the body's
        # length (x and y moments separate on a full rectangle).
        w = max(1, int(round(0.5 * params.body_length_m / res)))
        gx, gy = _window_gradient(h, res, w, f, nr, nc)
        if turn_tilt_rad is None:
            turn_tilt_rad = TURN_TILT_RAD
        tilt_ok = np.empty_like(clear)
        turn_ok = np.empty_like(clear)
        for k in range(N_HEADINGS // 2):
            th = HEADINGS_RAD[k]
            g_par, g_perp = xy_in_frame(gx, gy, 0.0, 0.0, th)  # the gradient along and across
            pitch = np.arctan(np.abs(g_par))
            roll = np.arctan(np.abs(g_perp) / np.sqrt(1.0 + g_par * g_par))
            tilt = np.maximum(pitch, roll)
            tilt_ok[k] = tilt <= params.max_grade_rad
            turn_ok[k] = tilt <= max(turn_tilt_rad, params.max_grade_rad)
        drive8 = clear & tilt_ok
        turn8 = clear & turn_ok
        self.ok = np.concatenate([drive8, drive8], axis=0)  # (16, nr, nc): may drive
        self.ok_turn = np.concatenate([turn8, turn8], axis=0)  # may stand and turn

    # -- geometry ---------------------------------------------------------------------
    def cell_of(self, xy) -> Tuple[int, int]:
        """(row, col) of the coarse cell nearest to (x, y) [m], clipped to the grid."""
        i = int(round(float(xy[1]) / self.g))
        j = int(round(float(xy[0]) / self.g))
        return min(max(i, 0), self.shape[0] - 1), min(max(j, 0), self.shape[1] - 1)

    @staticmethod
    def heading_bin(yaw_rad: float) -> int:
        """Index of the heading bin nearest to ``yaw_rad``."""
        d = [abs(wrap_pi(yaw_rad - t)) for t in HEADINGS_RAD]
        return int(np.argmin(d))

    def disc(self, xy, radius: float) -> np.ndarray:
        """Cells whose centres lie within ``radius`` of (x, y)."""
        nr, nc = self.shape
        ys = np.arange(nr)[:, None] * self.g
        xs = np.arange(nc)[None, :] * self.g
        return (xs - xy[0]) ** 2 + (ys - xy[1]) ** 2 <= radius * radius

    def border(self, width: float) -> np.ndarray:
        """Cells within ``width`` of the raster's edge."""
        nr, nc = self.shape
        ys = np.arange(nr)[:, None] * self.g
        xs = np.arange(nc)[None, :] * self.g
        ex, ey = self.extent
        return (np.minimum(xs, ex - xs) <= width) | (np.minimum(ys, ey - ys) <= width)

    # -- search -----------------------------------------------------------------------
    def search(self, start_xy, start_yaw_rad: float, target: np.ndarray):
        """Breadth-first search from the start state to any state on a ``target`` cell.

        Returns (start_ok, found_state or -1, parent array, states visited).
        """
        nr, nc = self.shape
        n = nr * nc
        ok = self.ok.reshape(-1)
        ok_turn = self.ok_turn.reshape(-1)
        i0, j0 = self.cell_of(start_xy)
        k0 = self.heading_bin(start_yaw_rad)
        s0 = k0 * n + i0 * nc + j0
        parent = np.full(N_HEADINGS * n, -1, dtype=np.int64)
        if not ok[s0]:
            return False, -1, parent, 0
        target_flat = target.reshape(-1)
        visited = np.zeros(N_HEADINGS * n, dtype=bool)
        stamp = np.zeros(N_HEADINGS * n, dtype=np.int64)
        visited[s0] = True
        parent[s0] = s0
        if target_flat[s0 % n]:
            return True, s0, parent, 1
        mdi = np.array([m[1] for m in MOVES])
        mdj = np.array([m[0] for m in MOVES])
        frontier = np.array([s0], dtype=np.int64)
        count = 1
        while frontier.size:
            k = frontier // n
            cell = frontier - k * n
            i = cell // nc
            j = cell - i * nc
            turns = [((k + 1) % N_HEADINGS) * n + cell, ((k - 1) % N_HEADINGS) * n + cell]
            cand = [t[ok_turn[t]] for t in turns]
            srcs = [frontier[ok_turn[t]] for t in turns]
            drive = ok[frontier]
            fk, fi, fj, fs = k[drive], i[drive], j[drive], frontier[drive]
            for sgn in (1, -1):
                ni = fi + sgn * mdi[fk]
                nj = fj + sgn * mdj[fk]
                inb = (ni >= 0) & (ni < nr) & (nj >= 0) & (nj < nc)
                t = fk[inb] * n + ni[inb] * nc + nj[inb]
                good = ok[t]
                cand.append(t[good])
                srcs.append(fs[inb][good])
            c = np.concatenate(cand)
            src = np.concatenate(srcs)
            keep = ~visited[c]
            c, src = c[keep], src[keep]
            if c.size == 0:
                break
            # Deduplicate without sorting: the last writer of each state wins.
            idx = np.arange(c.size)
            stamp[c] = idx
            first = stamp[c] == idx
            c, src = c[first], src[first]
            visited[c] = True
            parent[c] = src
            count += c.size
            hit = target_flat[c % n]
            if hit.any():
                return True, int(c[np.argmax(hit)]), parent, count
            frontier = c
        return True, -1, parent, count

    def path_of(self, parent: np.ndarray, state: int) -> np.ndarray:
        """Cells [m] from the start to ``state`` along the search tree."""
        nr, nc = self.shape
        n = nr * nc
        cells = []
        s = state
        while True:
            cell = s % n
            if not cells or cells[-1] != cell:
                cells.append(cell)
            p = int(parent[s])
            if p == s or p < 0:
                break
            s = p
        cells = np.array(cells[::-1])
        return np.column_stack([(cells % nc) * self.g, (cells // nc) * self.g])


def _window_gradient(h: np.ndarray, res: float, w: int, f: int, nr: int, nc: int):
    """Least-squares plane gradient (dz/dx, dz/dy) over the (2w+1)² window (clipped at the
    raster's edge) around each coarse cell's node."""
    rows, cols = h.shape
    ci = np.arange(nr) * f
    cj = np.arange(nc) * f
    r0, r1 = np.clip(ci - w, 0, rows - 1), np.clip(ci + w, 0, rows - 1)
    c0, c1 = np.clip(cj - w, 0, cols - 1), np.clip(cj + w, 0, cols - 1)
    cidx = np.arange(cols, dtype=np.float64)
    ridx = np.arange(rows, dtype=np.float64)

    def integral(a):
        s = np.zeros((rows + 1, cols + 1))
        s[1:, 1:] = a.cumsum(0).cumsum(1)
        return s

    def box(s):
        return (
            s[r1[:, None] + 1, c1[None, :] + 1]
            - s[r0[:, None], c1[None, :] + 1]
            - s[r1[:, None] + 1, c0[None, :]]
            + s[r0[:, None], c0[None, :]]
        )

    sh = box(integral(h))
    sxh = box(integral(h * cidx[None, :]))
    syh = box(integral(h * ridx[:, None]))
    n_r = (r1 - r0 + 1).astype(np.float64)[:, None]
    n_c = (c1 - c0 + 1).astype(np.float64)[None, :]
    xbar = 0.5 * (c0 + c1)[None, :]
    ybar = 0.5 * (r0 + r1)[:, None]
    # Σ (x − x̄)² over a run of n consecutive integers is n(n² − 1)/12.
    sxx = n_r * n_c * (n_c * n_c - 1.0) / 12.0
    syy = n_c * n_r * (n_r * n_r - 1.0) / 12.0
    with np.errstate(invalid="ignore", divide="ignore"):
        gx = np.where(sxx > 0, (sxh - xbar * sh) / sxx, 0.0) / res
        gy = np.where(syy > 0, (syh - ybar * sh) / syy, 0.0) / res
    return gx, gy


def _grid(scenario: Scenario, heights: Optional[np.ndarray], **kw) -> SearchGrid:
    if heights is None:
        from ptinav.sim.terrain import rasterize

        heights, _ = rasterize(scenario)
    return SearchGrid(heights, scenario.world.resolution, scenario.robot_params(), **kw)


def reachability(
    scenario: Scenario,
    *,
    heights: Optional[np.ndarray] = None,
    cell_m: float = CELL_M,
    margin_m: float = MARGIN_M,
    turn_tilt_rad: Optional[float] = None,
) -> ReachabilityResult:
    """Whether the robot can drive from the scenario's start to within the goal tolerance
    on the true terrain, and the path found.

    Parameters
    ----------
    scenario : Scenario
    heights : numpy.ndarray or None
        The true node heights, if already rasterised (``Terrain.from_scenario(s).heights``).
    cell_m, margin_m : float
        Coarse cell and body margin [m].
    turn_tilt_rad : float or None
        Tilt limit of turns in place (default :data:`TURN_TILT_RAD`; the grade limit for
        the strict variant in which turns obey the same 14° as driving).
    """
    grid = _grid(scenario, heights, cell_m=cell_m, margin_m=margin_m, turn_tilt_rad=turn_tilt_rad)
    target = grid.disc(scenario.goal.xy, scenario.goal.tolerance)
    if not target.any():
        target[grid.cell_of(scenario.goal.xy)] = True
    start_ok, found, parent, count = grid.search(scenario.start.xy, scenario.start.yaw_rad, target)
    if not start_ok:
        return ReachabilityResult(
            False,
            math.nan,
            np.zeros((0, 2)),
            False,
            0,
            "the start pose is not allowed (step, narrow or too steep)",
        )
    if found < 0:
        return ReachabilityResult(
            False,
            math.nan,
            np.zeros((0, 2)),
            True,
            count,
            f"no path: {count} states reachable, none within {scenario.goal.tolerance} m of the goal",
        )
    path = grid.path_of(parent, found)
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T))) if len(path) > 1 else 0.0
    return ReachabilityResult(True, length, path, True, count, f"path of {length:.1f} m")


def is_reachable(scenario: Scenario) -> bool:
    """True when the goal can be reached on the true terrain (see :func:`reachability`)."""
    return reachability(scenario).reachable


def reaches_border(scenario: Scenario, *, heights: Optional[np.ndarray] = None) -> bool:
    """True when the robot could drive from the start off the edge of the simulated raster:
    the world is open (the closed-world check of docs/worlds.md).

    The raster is extended by 1 m of terrain continuing its edge heights (so that the edge
    itself does not stop the search), and the target is everything beyond the original
    edge by more than 0.3 m.

    Raises
    ------
    ValueError
        If the start pose itself is not allowed (then openness cannot be told).
    """
    if heights is None:
        from ptinav.sim.terrain import rasterize

        heights, _ = rasterize(scenario)
    res = scenario.world.resolution
    pad = int(math.ceil(1.0 / res))
    grid = SearchGrid(np.pad(heights, pad, mode="edge"), res, scenario.robot_params())
    off = pad * res
    inner = ~grid.border(off + 0.3)
    sx, sy = scenario.start.xy
    start_ok, found, _, _ = grid.search((sx + off, sy + off), scenario.start.yaw_rad, ~inner)
    if not start_ok:
        raise ValueError(f"{scenario.name}: the start pose is not allowed (step, narrow or too steep)")
    return found >= 0
