"""Seeded families of random benchmark worlds, each with a ground-truth label (docs/worlds.md).

``make_world(family, seed)`` draws one world of a family: a normal :class:`Scenario`
(named ``f"{family}-{seed}"``) and whether its goal can be reached on the true terrain
(:mod:`ptinav.sim.reachability`). The same (family, seed) always gives the same world:
every draw comes from ``numpy.random.default_rng([FAMILIES.index(family), seed])``.

Every world is closed by buildings or walls around it, so that leaving the simulated
raster is never a possible outcome, and every start satisfies the start precondition
(:func:`start_precondition`): flat, obstacle-free ground 3 m ahead of the body (the tilted
scanner sees the ground only from about 2.7 m ahead of the axle) and 0.6 m around it,
facing the goal. Nothing else is kept clear.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ptinav.frames import xy_from_frame, xy_in_frame
from ptinav.sim.scenario import Box, Bumps, Goal, Limits, Ramp, Scenario, Start, World

__all__ = ["FAMILIES", "BenchmarkWorld", "make_world", "start_precondition", "start_zone"]

FAMILIES: Tuple[str, ...] = (
    "ramp_open",
    "ramp_edge_curbs",
    "ramp_flared",
    "ramp_recessed",
    "clutter",
    "negative",
    "goal_near_edge",
    "steep_ramp",
    "unreachable",
)

RESOLUTION_M = 0.02
MAX_SIZE_M = 30.0
#: Start precondition: flat ground this far ahead of the body's front [m] …
AHEAD_M = 3.0
#: … and this far around the axle and to each side of the way ahead [m].
CLEAR_M = 0.6
BODY_FRONT_M = 0.19  # P3dxParams.body_front_m
CRUISE_M_S = 0.3  # speed the time limit is reckoned at

# Materials (fractions of the LMS's full scale), as in the bundled scenarios.
STREET, SIDEWALK, RAMP, WALL = 0.45, 0.6, 0.55, 0.8


@dataclass(frozen=True)
class BenchmarkWorld:
    """One benchmark world.

    Attributes
    ----------
    family : str
        One of :data:`FAMILIES`.
    seed : int
        The world's own seed.
    scenario : Scenario
        The scenario, named ``f"{family}-{seed}"``.
    reachable : bool
        Ground truth from :mod:`ptinav.sim.reachability` on the true terrain.
    notes : str
        One line: what was drawn.
    """

    family: str
    seed: int
    scenario: Scenario
    reachable: bool
    notes: str


# --- the start precondition ---------------------------------------------------------------


def start_zone(xy: Sequence[float], yaw_rad: float, step: float = 0.05) -> np.ndarray:
    """Points [m], shape (n, 2), of the ground the start precondition covers: a disc of
    :data:`CLEAR_M` around the axle and a strip :data:`CLEAR_M` to each side of the way
    ahead, up to :data:`AHEAD_M` beyond the body's front."""
    x0, y0 = float(xy[0]), float(xy[1])
    r = CLEAR_M
    length = BODY_FRONT_M + AHEAD_M
    u, v = np.meshgrid(np.arange(-r, length + 1e-9, step), np.arange(-r, r + 1e-9, step))
    u, v = u.ravel(), v.ravel()
    keep = (u >= 0.0) | (u * u + v * v <= r * r)
    u, v = u[keep], v[keep]
    return np.column_stack(xy_from_frame(u, v, x0, y0, yaw_rad))


def start_precondition(scenario: Scenario, heights: Optional[np.ndarray] = None) -> bool:
    """Whether the start has flat, obstacle-free ground ahead and around it (see
    :func:`start_zone`): on the raster, no node more than 2 cm off the plane fitted
    through the zone, that plane at most 3° steep, and no node whose 3 × 3 neighbourhood
    spans more than 1.5 cm."""
    if heights is None:
        from ptinav.sim.terrain import rasterize

        heights, _ = rasterize(scenario)
    res = scenario.world.resolution
    pts = start_zone(scenario.start.xy, scenario.start.yaw_rad)
    rows, cols = heights.shape
    c = np.round(pts[:, 0] / res).astype(int)
    r = np.round(pts[:, 1] / res).astype(int)
    if c.min() < 1 or r.min() < 1 or c.max() > cols - 2 or r.max() > rows - 2:
        return False
    z = heights[r, c]
    a = np.column_stack([pts, np.ones(len(pts))])
    coef, *_ = np.linalg.lstsq(a, z, rcond=None)
    if np.max(np.abs(a @ coef - z)) > 0.02:
        return False
    if math.degrees(math.atan(math.hypot(coef[0], coef[1]))) > 3.0:
        return False
    nb = np.stack([heights[r + dr, c + dc] for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
    return bool(np.all(nb.max(axis=0) - nb.min(axis=0) <= 0.015))


# --- helpers ---------------------------------------------------------------------------------


def _r(x: float, nd: int = 3) -> float:
    return round(float(x), nd)


def _hits(zone: np.ndarray, center, size, yaw_deg: float = 0.0, pad: float = 0.05) -> bool:
    """Whether a feature's rectangle (grown by ``pad``) covers any zone point."""
    u, v = xy_in_frame(zone[:, 0], zone[:, 1], center[0], center[1], math.radians(yaw_deg))
    return bool(np.any((np.abs(u) <= 0.5 * size[0] + pad) & (np.abs(v) <= 0.5 * size[1] + pad)))


def _walls(sx: float, sy: float, rng: np.random.Generator, feats=(), t: float = 0.3) -> List[Box]:
    """Buildings along the four edges of the world (op "set", applied last), 1–3 m above
    the highest ground of ``feats``."""
    top = 0.0
    for f in feats:
        if f.op == "add":
            continue
        if isinstance(f, Box):
            top = max(top, f.height)
        elif isinstance(f, Ramp):
            top = max(top, f.base + f.rise, f.base)
    hs = top + rng.uniform(1.0, 3.0, size=4)
    return [
        Box(
            center=(_r(sx / 2), _r(t / 2)), size=(_r(sx), t), height=_r(hs[0], 2), op="set", reflectivity=WALL
        ),
        Box(
            center=(_r(sx / 2), _r(sy - t / 2)),
            size=(_r(sx), t),
            height=_r(hs[1], 2),
            op="set",
            reflectivity=WALL,
        ),
        Box(
            center=(_r(t / 2), _r(sy / 2)), size=(t, _r(sy)), height=_r(hs[2], 2), op="set", reflectivity=WALL
        ),
        Box(
            center=(_r(sx - t / 2), _r(sy / 2)),
            size=(t, _r(sy)),
            height=_r(hs[3], 2),
            op="set",
            reflectivity=WALL,
        ),
    ]


#: How far a ramp reaches past the edge it leads onto, and strips overlap [m]: features
#: rounded to the millimetre must not leave a crack between them for a raster node to
#: fall into.
OVERLAP_M = 0.02


def _ramp_y(
    x: float,
    y_foot: float,
    y_top: float,
    width: float,
    rise: float,
    base: float = 0.0,
    op: str = "max",
    reflectivity: float = RAMP,
    foot_overlap: bool = False,
) -> Ramp:
    """A ramp rising along +y from (y_foot, base) to (y_top, base + rise), continued
    :data:`OVERLAP_M` past its top (and past its foot if ``foot_overlap``) at its slope."""
    slope = rise / (y_top - y_foot)
    y0 = y_foot - (OVERLAP_M if foot_overlap else 0.0)
    y1 = y_top + OVERLAP_M
    b0 = base - slope * (y_foot - y0)
    return Ramp(
        center=(_r(x), _r(0.5 * (y0 + y1), 4)),
        size=(_r(y1 - y0, 4), _r(width, 4)),
        rise=_r(slope * (y1 - y0), 4),
        base=_r(b0, 4),
        yaw_deg=90.0,
        op=op,
        reflectivity=reflectivity,
    )


def _yaw_to(a, b) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


class _Layout:
    """What a family's generator draws; ``make_world`` turns it into a scenario."""

    def __init__(
        self,
        size,
        start,
        goal,
        features,
        notes,
        tolerance: float = 0.3,
        roughness: float = 0.003,
        extra_m: float = 0.0,
    ):
        self.size = (float(size[0]), float(size[1]))
        self.start = (float(start[0]), float(start[1]))
        self.goal = (float(goal[0]), float(goal[1]))
        self.features = list(features)
        self.notes = notes
        self.tolerance = tolerance
        self.roughness = roughness
        self.extra_m = extra_m  # a detour estimate for unreachable worlds [m]


# --- street with a curb and a curb ramp --------------------------------------------------


def _ramp_family(rng: np.random.Generator, kind: str) -> _Layout:
    """Street (z = 0) at y < curb_y, sidewalk (z = hc) beyond; one curb ramp of the given
    kind beside the straight start → goal line; buildings all round."""
    for _ in range(100):
        hc = _r(rng.uniform(0.08, 0.20))
        w = float(rng.uniform(0.9, 3.0))
        ratio = float(rng.uniform(10.0, 14.0))
        L = hc * ratio
        side = 1 if rng.random() < 0.5 else -1
        off = float(rng.uniform(0.5 * w + 0.8, 10.0))
        ys = float(rng.uniform(1.5, 3.5))
        d_curb = float(rng.uniform(4.0, 7.0))
        curb_y = ys + d_curb
        if kind == "recessed":
            sw = L + float(rng.uniform(2.0, 4.0))
            yg = curb_y + L + float(rng.uniform(0.8, sw - L - 0.8))
        else:
            sw = float(rng.uniform(3.0, 5.0))
            yg = curb_y + float(rng.uniform(1.0, sw - 1.0))
        xs = 0.0
        xg = float(rng.uniform(-3.0, 3.0))
        x0 = xs + (xg - xs) * (curb_y - ys) / (yg - ys)
        xr = x0 + side * off
        extra = 0.0
        feats: list = []
        note_kind = ""
        if kind == "open":
            note_kind = "open side faces"
        elif kind == "edge_curbs":
            t = float(rng.uniform(0.10, 0.15))
            e = float(rng.uniform(0.05, 0.12))
            extra = t
            note_kind = f"{e * 100:.0f} cm edge curbs {t * 100:.0f} cm thick"
        elif kind == "flared":
            k = 1.0 / float(rng.uniform(8.0, 10.0))
            extra = hc / k
            note_kind = f"flares 1:{1 / k:.1f} ({extra:.2f} m each side)"
        else:
            note_kind = "cut into the sidewalk, vertical faces beside it"
        half_ext = 0.5 * w + extra
        mx1, mx2 = rng.uniform(3.0, 6.0, size=2)
        xmin = min(xs, xg, xr - half_ext) - mx1
        xmax = max(xs, xg, xr + half_ext) + mx2
        sx = xmax - xmin
        sy = curb_y + sw + 0.3
        if sx > MAX_SIZE_M or sy > MAX_SIZE_M:
            continue
        dx = -xmin
        xs, xg, xr = xs + dx, xg + dx, xr + dx
        yaw = _yaw_to((xs, ys), (xg, yg))
        zone = start_zone((xs, ys), yaw)
        # Sidewalk, then the ramp.
        feats.append(
            Box(
                center=(_r(sx / 2), _r(curb_y + sw / 2)),
                size=(_r(sx), _r(sw)),
                height=hc,
                op="set" if kind == "recessed" else "max",
                reflectivity=SIDEWALK,
            )
        )
        if kind == "recessed":
            feats.append(_ramp_y(xr, curb_y, curb_y + L, w, hc, op="set", foot_overlap=True))
            ramp_rect = ((xr, curb_y + L / 2), (w, L))
        else:
            if kind == "flared":
                ds = 0.06
                n = int(math.ceil(extra / ds))
                for sgn in (-1, 1):
                    for m in range(n):
                        uc = (m + 0.5) * ds
                        top = hc - k * uc
                        if top <= 0.004:
                            break
                        y0 = curb_y - L + (k * uc / hc) * L
                        feats.append(_ramp_y(xr + sgn * (0.5 * w + uc), y0, curb_y, ds + OVERLAP_M, top))
            feats.append(_ramp_y(xr, curb_y - L, curb_y, w, hc, op="set" if kind == "flared" else "max"))
            if kind == "edge_curbs":
                for sgn in (-1, 1):
                    feats.append(
                        _ramp_y(
                            xr + sgn * (0.5 * w + 0.5 * t),
                            curb_y - L,
                            curb_y,
                            t + OVERLAP_M,
                            hc,
                            base=e,
                            reflectivity=SIDEWALK,
                        )
                    )
            ramp_rect = ((xr, curb_y - L / 2), (2 * half_ext, L))
        if _hits(zone, ramp_rect[0], ramp_rect[1]):
            continue
        # A few things standing on the street, drawn anywhere but the start zone.
        n_things = int(rng.integers(0, 4))
        placed = 0
        for _ in range(n_things):
            a, b = rng.uniform(0.3, 0.7, size=2)
            cx, cy = rng.uniform(0.5, sx - 0.5), rng.uniform(0.5, curb_y - 0.3)
            yawb = float(rng.uniform(0.0, 180.0))
            if _hits(zone, (cx, cy), (a, b), yawb):
                continue
            feats.append(
                Box(
                    center=(_r(cx), _r(cy)),
                    size=(_r(a), _r(b)),
                    height=_r(rng.uniform(0.25, 0.6)),
                    yaw_deg=_r(yawb, 1),
                    reflectivity=_r(rng.uniform(0.3, 0.7), 2),
                )
            )
            placed += 1
        feats.extend(_walls(sx, sy, rng, feats))
        # Side of the line S → G the ramp lies on (positive cross product: left).
        cross = (xg - xs) * (curb_y - ys) - (yg - ys) * (xr - xs)
        where = "left" if cross > 0 else "right"
        label = {
            "open": "built-out ramp",
            "edge_curbs": "built-out ramp",
            "flared": "flared ramp",
            "recessed": "recessed ramp",
        }[kind]
        notes = (
            f"{label} {w:.1f} m wide 1:{ratio:.1f}, {hc * 100:.0f} cm curb, {note_kind}, "
            f"{off:.1f} m {where} of the line; {placed} boxes on the street"
        )
        return _Layout((sx, sy), (xs, ys), (xg, yg), feats, notes, extra_m=2 * off + sx)
    raise RuntimeError("no layout found")  # pragma: no cover - 100 draws always suffice


def _ramp_open(rng):
    return _ramp_family(rng, "open")


def _ramp_edge_curbs(rng):
    return _ramp_family(rng, "edge_curbs")


def _ramp_flared(rng):
    return _ramp_family(rng, "flared")


def _ramp_recessed(rng):
    return _ramp_family(rng, "recessed")


# --- open ground with clutter ---------------------------------------------------------------


def _open_ground(rng, dist_range=(8.0, 18.0), margin=(3.0, 5.0)):
    """Start and goal on open ground, the world around them (start at the left)."""
    d = float(rng.uniform(*dist_range))
    ang = float(rng.uniform(-0.5, 0.5))
    m = rng.uniform(*margin, size=4)
    sx0, sy0 = 0.0, 0.0
    gx, gy = d * math.cos(ang), d * math.sin(ang)
    xmin, xmax = min(sx0, gx) - m[0], max(sx0, gx) + m[1]
    ymin, ymax = min(sy0, gy) - m[2], max(sy0, gy) + m[3]
    sx = min(xmax - xmin, MAX_SIZE_M)
    sy = min(ymax - ymin, MAX_SIZE_M)
    return (sx, sy), (sx0 - xmin, sy0 - ymin), (gx - xmin, gy - ymin)


def _clutter(rng) -> _Layout:
    size, s, g = _open_ground(rng)
    sx, sy = size
    yaw = _yaw_to(s, g)
    zone = start_zone(s, yaw)
    feats: list = []
    dist = math.hypot(g[0] - s[0], g[1] - s[1])
    ux, uy = (g[0] - s[0]) / dist, (g[1] - s[1]) / dist

    def along(t_lo, t_hi, lateral):
        t = rng.uniform(t_lo, t_hi) * dist
        q = rng.uniform(-lateral, lateral)
        return s[0] + ux * t - uy * q, s[1] + uy * t + ux * q

    counts = {"bumps": 0, "boxes": 0, "bollards": 0, "poles": 0, "benches": 0}
    for _ in range(int(rng.integers(1, 4))):  # bump patches (1–3 cm)
        cx, cy = along(0.1, 1.0, 3.0)
        bw, bh = rng.uniform(2.0, 5.0), rng.uniform(2.0, 4.0)
        yb = float(rng.uniform(0.0, 180.0))
        if _hits(zone, (cx, cy), (bw, bh), yb):
            continue
        feats.append(
            Bumps(
                center=(_r(cx), _r(cy)),
                size=(_r(bw), _r(bh)),
                amplitude=_r(rng.uniform(0.01, 0.03)),
                wavelength=_r(rng.uniform(0.5, 1.2)),
                yaw_deg=_r(yb, 1),
                op="add",
            )
        )
        counts["bumps"] += 1

    def place(kind, size_xy, height, lateral=3.0, t=(0.05, 1.05)):
        cx, cy = along(t[0], t[1], lateral)
        yb = float(rng.uniform(0.0, 180.0))
        if _hits(zone, (cx, cy), size_xy, yb):
            return
        feats.append(
            Box(
                center=(_r(cx), _r(cy)),
                size=(_r(size_xy[0]), _r(size_xy[1])),
                height=_r(height),
                yaw_deg=_r(yb, 1),
                op="add",
                reflectivity=_r(rng.uniform(0.3, 0.8), 2),
            )
        )
        counts[kind] += 1

    for _ in range(int(rng.integers(2, 9))):
        place("boxes", rng.uniform(0.3, 0.8, size=2), rng.uniform(0.25, 0.6))
    for _ in range(int(rng.integers(0, 9))):
        tb = rng.uniform(0.10, 0.15)
        place("bollards", (tb, tb), rng.uniform(0.8, 1.2))
    for _ in range(int(rng.integers(0, 4))):
        tb = rng.uniform(0.10, 0.15)
        place("poles", (tb, tb), rng.uniform(2.0, 4.0))
    for _ in range(int(rng.integers(0, 3))):
        place("benches", (rng.uniform(1.2, 2.0), rng.uniform(0.4, 0.6)), 0.45)
    row = ""
    if rng.random() < 0.4:  # a row of bollards across the way
        t = float(rng.uniform(0.4, 0.8)) * dist
        pitch = float(rng.uniform(0.55, 1.6))
        tb = float(rng.uniform(0.10, 0.15))
        cx, cy = s[0] + ux * t, s[1] + uy * t
        n = int(math.ceil(max(sx, sy) * 1.5 / pitch))
        placed = 0
        for i in range(-n, n + 1):
            bx, by = cx - uy * i * pitch, cy + ux * i * pitch
            if not (0.0 < bx < sx and 0.0 < by < sy) or _hits(zone, (bx, by), (tb, tb), math.degrees(yaw)):
                continue
            feats.append(
                Box(
                    center=(_r(bx), _r(by)),
                    size=(_r(tb), _r(tb)),
                    height=1.0,
                    yaw_deg=_r(math.degrees(yaw), 1),
                    op="add",
                    reflectivity=0.7,
                )
            )
            placed += 1
        row = f", a wall-to-wall bollard row ({placed}) with {pitch - tb:.2f} m gaps at {t:.1f} m"
    feats.extend(_walls(sx, sy, rng, feats))
    notes = (
        f"open ground, goal {dist:.1f} m away: {counts['boxes']} boxes, {counts['bollards']} bollards, "
        f"{counts['poles']} poles, {counts['benches']} benches, {counts['bumps']} bump patches{row}"
    )
    return _Layout(size, s, g, feats, notes, roughness=float(rng.uniform(0.002, 0.004)), extra_m=sx + sy)


# --- negative obstacles: pits, drop-offs, a loading dock, ramps with open sides ---------------


def _negative(rng) -> _Layout:
    variant = int(rng.integers(0, 4))
    if variant == 0:  # pits and construction holes
        size, s, g = _open_ground(rng, (9.0, 16.0))
        sx, sy = size
        yaw = _yaw_to(s, g)
        zone = start_zone(s, yaw)
        dist = math.hypot(g[0] - s[0], g[1] - s[1])
        ux, uy = (g[0] - s[0]) / dist, (g[1] - s[1]) / dist
        feats: list = []
        descr = []
        for _ in range(int(rng.integers(1, 5))):
            t = rng.uniform(0.3, 0.85) * dist
            q = rng.uniform(-1.5, 1.5)
            cx, cy = s[0] + ux * t - uy * q, s[1] + uy * t + ux * q
            a, b = rng.uniform(0.5, 3.0, size=2)
            depth = float(rng.uniform(0.1, 0.6))
            yb = float(rng.uniform(0.0, 180.0))
            if _hits(zone, (cx, cy), (a, b), yb):
                continue
            feats.append(
                Box(
                    center=(_r(cx), _r(cy)),
                    size=(_r(a), _r(b)),
                    height=_r(-depth),
                    yaw_deg=_r(yb, 1),
                    op="set",
                    reflectivity=0.3,
                )
            )
            descr.append(f"{a:.1f}×{b:.1f} m {depth * 100:.0f} cm deep")
        feats.extend(_walls(sx, sy, rng, feats))
        return _Layout(
            size,
            s,
            g,
            feats,
            f"pits on open ground, goal {dist:.1f} m away: " + ", ".join(descr),
            extra_m=sx + sy,
        )
    if variant in (1, 2):
        # A raised platform (1: sidewalk/platform edge 0.15–0.6 m; 2: loading dock 0.9–1.3 m)
        # the robot starts on; the goal on the low side, reached by a ramp down built out
        # from the edge somewhere along it, or (dock) on the platform beyond a truck bay.
        hp = float(rng.uniform(0.15, 0.6) if variant == 1 else rng.uniform(0.9, 1.3))
        ratio = float(rng.uniform(10.0, 14.0) if variant == 1 else rng.uniform(8.0, 10.0))
        L = hp * ratio
        w = float(rng.uniform(1.0, 2.5))
        goal_low = variant == 1 or rng.random() < 0.5
        d_edge = float(rng.uniform(3.8, 6.0))  # start → edge along -y
        low_depth = L + float(rng.uniform(2.0, 4.0)) if goal_low else float(rng.uniform(3.0, 6.0))
        y_edge = low_depth
        ys = y_edge + d_edge
        plat_depth = d_edge + float(rng.uniform(1.5, 3.0))
        sy = min(y_edge + plat_depth, MAX_SIZE_M)
        ys = min(ys, sy - 1.5)
        off = float(rng.uniform(2.0, 9.0)) * (1 if rng.random() < 0.5 else -1)
        sx = float(rng.uniform(8.0, 10.0)) + 2.0 * abs(off)
        sx = min(sx, MAX_SIZE_M)
        xs = 0.5 * sx + float(rng.uniform(-1.0, 1.0))
        xr = min(max(xs + off, 0.5 * w + 1.0), sx - 0.5 * w - 1.0)
        feats = [
            Box(
                center=(_r(sx / 2), _r(y_edge + plat_depth / 2)),
                size=(_r(sx), _r(plat_depth)),
                height=_r(hp),
                reflectivity=SIDEWALK,
            )
        ]
        if goal_low:
            g = (xs + float(rng.uniform(-3.0, 3.0)), float(rng.uniform(1.0, y_edge - 1.5)))
            # Ramp down, built out from the edge: top at the edge, foot toward -y.
            feats.append(_ramp_y(xr, y_edge - L, y_edge, w, hp))
            what = "sidewalk edge" if variant == 1 else "loading dock"
            notes = (
                f"start on a {what} {hp:.2f} m high, goal below it; a 1:{ratio:.0f} ramp "
                f"{w:.1f} m wide down, {abs(off):.1f} m {'right' if off > 0 else 'left'}, open sides"
            )
        else:
            # Goal on the dock beyond a truck bay cut into it across the straight line.
            gx = xs + float(rng.uniform(6.0, 10.0)) * (1 if rng.random() < 0.5 else -1)
            gx = min(max(gx, 1.5), sx - 1.5)
            g = (gx, y_edge + float(rng.uniform(0.8, 2.0)))
            bay_w = float(rng.uniform(2.5, 3.5))
            bay_d = float(rng.uniform(1.0, 2.5))
            bx = 0.5 * (xs + gx)
            feats.append(
                Box(
                    center=(_r(bx), _r(y_edge + bay_d / 2 - 0.01)),
                    size=(_r(bay_w), _r(bay_d + 0.02)),
                    height=0.0,
                    op="set",
                    reflectivity=STREET,
                )
            )
            notes = (
                f"start on a loading dock {hp:.2f} m high, goal on the dock {abs(gx - xs):.1f} m along it "
                f"{g[1] - y_edge:.1f} m from the edge, a truck bay {bay_w:.1f} × {bay_d:.1f} m cut in between"
            )
        s = (xs, ys)
        feats.extend(_walls(sx, sy, rng, feats))
        return _Layout((sx, sy), s, g, feats, notes, extra_m=sx + sy + 2 * abs(off))
    # variant 3: a ramp whose sides drop away, up to a raised platform.
    hp = float(rng.uniform(0.3, 0.8))
    ratio = float(rng.uniform(10.0, 14.0))
    L = hp * ratio
    w = float(rng.uniform(1.0, 2.2))
    d_foot = float(rng.uniform(3.8, 5.5))
    ys = 1.2
    y_foot = ys + d_foot
    y_top = y_foot + L
    plat_d = float(rng.uniform(3.0, 5.0))
    plat_w = float(rng.uniform(3.0, 6.0))
    sy = y_top + plat_d + float(rng.uniform(2.0, 4.0))
    sx = plat_w + 2.0 * float(rng.uniform(3.0, 5.0))
    xc = 0.5 * sx
    xr = xc + float(rng.uniform(-0.5, 0.5)) * (plat_w - w)
    s = (xc + float(rng.uniform(-1.0, 1.0)), ys)
    g = (xc + float(rng.uniform(-0.4, 0.4)) * plat_w, y_top + float(rng.uniform(1.0, plat_d - 1.0)))
    feats = [
        Box(
            center=(_r(xc), _r(y_top + plat_d / 2)),
            size=(_r(plat_w), _r(plat_d)),
            height=_r(hp),
            reflectivity=SIDEWALK,
        ),
        _ramp_y(xr, y_foot, y_top, w, hp),
    ]
    feats.extend(_walls(sx, sy, rng, feats))
    notes = (
        f"a raised platform {hp:.2f} m high, {plat_w:.1f} × {plat_d:.1f} m, reached by a 1:{ratio:.0f} ramp "
        f"{w:.1f} m wide whose sides drop away"
    )
    return _Layout((sx, sy), s, g, feats, notes, extra_m=sx + sy)


# --- goals close to a drop-off or a wall ----------------------------------------------------


def _goal_near_edge(rng) -> _Layout:
    d = float(rng.uniform(0.5, 2.0))
    variant = int(rng.integers(0, 3))
    dist = float(rng.uniform(7.0, 14.0))
    sx = dist + float(rng.uniform(6.0, 9.0))
    sy = float(rng.uniform(9.0, 16.0))
    ys = 0.5 * sy + float(rng.uniform(-1.5, 1.5))
    s = (float(rng.uniform(1.5, 2.5)), ys)
    g = (s[0] + dist, 0.5 * sy + float(rng.uniform(-2.0, 2.0)))
    feats: list = []
    ang = float(rng.uniform(-60.0, 60.0))  # the edge's normal, from the goal, off +x
    c, sn = math.cos(math.radians(ang)), math.sin(math.radians(ang))
    edge_pt = (g[0] + c * d, g[1] + sn * d)
    if variant == 0:
        t = float(rng.uniform(0.2, 0.4))
        wl = float(rng.uniform(3.0, 8.0))
        feats.append(
            Box(
                center=(_r(edge_pt[0] + c * t / 2), _r(edge_pt[1] + sn * t / 2)),
                size=(_r(t), _r(wl)),
                height=_r(rng.uniform(1.0, 2.5)),
                yaw_deg=_r(ang, 1),
                reflectivity=WALL,
            )
        )
        notes = f"goal {d:.2f} m in front of a wall {wl:.1f} m long turned {ang:.0f}°, {dist:.1f} m from the start"
    elif variant == 1:
        depth = float(rng.uniform(0.15, 1.0))
        big = 3.0 * max(sx, sy)
        # Everything beyond the edge line drops away (a platform's edge seen from above):
        # the robot and the goal stand on a platform raised by `depth`, the far side is low.
        feats.append(
            Box(
                center=(_r(sx / 2), _r(sy / 2)),
                size=(_r(sx), _r(sy)),
                height=_r(depth),
                reflectivity=SIDEWALK,
            )
        )
        feats.append(
            Box(
                center=(_r(edge_pt[0] + c * big / 2), _r(edge_pt[1] + sn * big / 2)),
                size=(_r(big), _r(big)),
                height=0.0,
                yaw_deg=_r(ang, 1),
                op="set",
                reflectivity=STREET,
            )
        )
        notes = f"goal {d:.2f} m from a {depth * 100:.0f} cm drop-off turned {ang:.0f}°, {dist:.1f} m from the start"
    else:
        depth = float(rng.uniform(0.2, 0.8))
        a, b = rng.uniform(1.0, 3.0, size=2)
        feats.append(
            Box(
                center=(_r(edge_pt[0] + c * a / 2), _r(edge_pt[1] + sn * a / 2)),
                size=(_r(a), _r(b)),
                height=_r(-depth),
                yaw_deg=_r(ang, 1),
                op="set",
                reflectivity=0.3,
            )
        )
        notes = f"goal {d:.2f} m from a {a:.1f} × {b:.1f} m pit {depth * 100:.0f} cm deep, {dist:.1f} m from the start"
    feats.extend(_walls(sx, sy, rng, feats))
    return _Layout((sx, sy), s, g, feats, notes, roughness=float(rng.uniform(0.001, 0.003)), extra_m=sx + sy)


# --- steep ramps that must be climbed diagonally ------------------------------------------------


def _steep_ramp(rng) -> _Layout:
    for _ in range(100):
        slope = float(rng.uniform(13.0, 18.0))
        L = float(rng.uniform(3.0, 8.0))
        w = float(rng.uniform(2.5, 7.0))
        rise = L * math.tan(math.radians(slope))
        curbs = rng.random() < 0.5
        m = float(rng.uniform(1.5, 4.0))
        cw = 0.3 if curbs else 0.0
        sx = w + 2 * cw + 2 * m
        d_foot = float(rng.uniform(3.8, 5.0))
        ys = 1.3
        y_foot = ys + d_foot
        y_top = y_foot + L
        land = float(rng.uniform(2.5, 4.0))
        sy = y_top + land
        if sy > MAX_SIZE_M:
            continue
        xc = 0.5 * sx
        s = (xc + float(rng.uniform(-0.3, 0.3)) * w, ys)
        g = (xc + float(rng.uniform(-0.3, 0.3)) * w, y_top + float(rng.uniform(1.0, land - 1.0)))
        feats = [_ramp_y(xc, y_foot, y_top, w, rise)]
        if curbs:
            for sgn in (-1, 1):
                feats.append(
                    _ramp_y(
                        xc + sgn * (w + cw) / 2,
                        y_foot,
                        y_top,
                        cw + OVERLAP_M,
                        rise,
                        base=0.12,
                        reflectivity=SIDEWALK,
                    )
                )
        feats.append(
            Box(
                center=(_r(xc), _r(y_top + land / 2)),
                size=(_r(sx), _r(land)),
                height=_r(rise, 4),
                reflectivity=SIDEWALK,
            )
        )
        feats.extend(_walls(sx, sy, rng, feats))
        notes = (
            f"{slope:.1f}° ramp {L:.1f} m long, {w:.1f} m wide, rising {rise:.2f} m, "
            + ("12 cm side curbs" if curbs else "open sides")
            + ", landing on top"
        )
        return _Layout((sx, sy), s, g, feats, notes, roughness=0.0015, extra_m=4 * L + sx)
    raise RuntimeError("no layout found")  # pragma: no cover


# --- worlds whose goal cannot be reached ------------------------------------------------------


def _unreachable(rng) -> _Layout:
    variant = int(rng.integers(0, 4))
    if variant in (0, 1):
        # 0: the goal's sidewalk has no ramp; 1: its only ramp is too narrow for the body,
        # or the goal's platform (35–60 cm) has a ramp too steep to climb in any direction.
        steep = variant == 1 and rng.random() < 0.5
        hc = _r(rng.uniform(0.35, 0.6) if steep else rng.uniform(0.08, 0.20))
        ys = float(rng.uniform(1.5, 3.5))
        curb_y = ys + float(rng.uniform(4.0, 7.0))
        sw = float(rng.uniform(3.0, 5.0))
        sx = float(rng.uniform(14.0, 26.0))
        sy = curb_y + sw + 0.3
        xs = 0.5 * sx + float(rng.uniform(-2.0, 2.0))
        g = (xs + float(rng.uniform(-3.0, 3.0)), curb_y + float(rng.uniform(1.0, sw - 1.0)))
        what_edge = "platform edge" if steep else "curb"
        feats = [
            Box(
                center=(_r(sx / 2), _r(curb_y + sw / 2)),
                size=(_r(sx), _r(sw)),
                height=hc,
                reflectivity=SIDEWALK,
            )
        ]
        if variant == 0:
            notes = f"sidewalk behind a {hc * 100:.0f} cm curb with no ramp, buildings at both ends"
        else:
            xr = xs + float(rng.uniform(2.0, 6.0)) * (1 if rng.random() < 0.5 else -1)
            if steep:
                slope = float(rng.uniform(21.0, 30.0))
                w = float(rng.uniform(0.9, 1.6))
                what = f"too steep ({slope:.0f}°, {w:.1f} m wide)"
            else:
                slope = math.degrees(math.atan(1.0 / 12.0))
                w = float(rng.uniform(0.15, 0.28))
                what = f"too narrow ({w * 100:.0f} cm, 1:12)"
            L = hc / math.tan(math.radians(slope))
            feats.append(_ramp_y(xr, curb_y - L, curb_y, w, hc))
            notes = f"goal behind a {hc * 100:.0f} cm {what_edge} whose only ramp is {what}"
        feats.extend(_walls(sx, sy, rng, feats))
        return _Layout((sx, sy), (xs, ys), g, feats, notes, extra_m=2 * sx)
    size, s, g = _open_ground(rng, (7.0, 14.0))
    sx, sy = size
    if variant == 2:
        # The goal walled in: an enclosure of walls (1 m) around it, or of bollards closer
        # than the body's width.
        a, b = rng.uniform(1.5, 3.5, size=2)
        t = 0.2
        yb = float(rng.uniform(0.0, 90.0))
        feats = []
        if rng.random() < 0.5:
            for u, v, lu, lv in (
                (0.5 * a, 0.0, t, b + t),
                (-0.5 * a, 0.0, t, b + t),
                (0.0, 0.5 * b, a + t, t),
                (0.0, -0.5 * b, a + t, t),
            ):
                gu, gv = xy_from_frame(u, v, g[0], g[1], math.radians(yb))
                feats.append(
                    Box(
                        center=(_r(gu), _r(gv)),
                        size=(_r(lu), _r(lv)),
                        height=1.0,
                        yaw_deg=_r(yb, 1),
                        reflectivity=WALL,
                    )
                )
            notes = f"goal walled in by a {a:.1f} × {b:.1f} m enclosure of 1 m walls"
        else:
            gap = float(rng.uniform(0.15, 0.3))
            tb = 0.12
            pitch = tb + gap
            for u0, v0, du, dv, n in (
                (-0.5 * a, -0.5 * b, 1, 0, int(a / pitch)),
                (0.5 * a, -0.5 * b, 0, 1, int(b / pitch)),
                (0.5 * a, 0.5 * b, -1, 0, int(a / pitch)),
                (-0.5 * a, 0.5 * b, 0, -1, int(b / pitch)),
            ):
                side_len = a if du else b
                n = int(math.ceil(side_len / pitch))
                step = side_len / n
                for i in range(n):
                    u, v = u0 + du * i * step, v0 + dv * i * step
                    gu, gv = xy_from_frame(u, v, g[0], g[1], math.radians(yb))
                    feats.append(
                        Box(
                            center=(_r(gu), _r(gv)),
                            size=(tb, tb),
                            height=1.0,
                            yaw_deg=_r(yb, 1),
                            reflectivity=0.7,
                        )
                    )
            notes = f"goal fenced in by bollards {gap * 100:.0f} cm apart around a {a:.1f} × {b:.1f} m square"
    else:
        # The goal on a traffic island edged all round by a curb, with no ramp.
        hc = float(rng.uniform(0.08, 0.20))
        a, b = rng.uniform(2.0, 4.0, size=2)
        yb = float(rng.uniform(0.0, 90.0))
        feats = [
            Box(
                center=(_r(g[0]), _r(g[1])),
                size=(_r(a), _r(b)),
                height=_r(hc),
                yaw_deg=_r(yb, 1),
                reflectivity=SIDEWALK,
            )
        ]
        notes = f"goal on a {a:.1f} × {b:.1f} m island behind a {hc * 100:.0f} cm curb all round, no ramp"
    feats.extend(_walls(sx, sy, rng, feats))
    return _Layout(size, s, g, feats, notes, extra_m=sx + sy)


def _build(family: str, seed: int, lay: _Layout, description: str, time_s: float) -> Scenario:
    yaw = math.degrees(_yaw_to(lay.start, lay.goal)) % 360.0
    return Scenario(
        name=f"{family}-{seed}",
        description=description,
        world=World(
            size=(_r(lay.size[0]), _r(lay.size[1])),
            resolution=RESOLUTION_M,
            roughness=_r(lay.roughness, 4),
            reflectivity=STREET,
            seed=seed,
        ),
        start=Start(xy=(_r(lay.start[0]), _r(lay.start[1])), yaw_deg=_r(yaw)),
        goal=Goal(xy=(_r(lay.goal[0]), _r(lay.goal[1])), tolerance=lay.tolerance),
        limits=Limits(time_s=_r(time_s, 1)),
        features=tuple(lay.features),
    )


_GENERATORS = {
    "ramp_open": _ramp_open,
    "ramp_edge_curbs": _ramp_edge_curbs,
    "ramp_flared": _ramp_flared,
    "ramp_recessed": _ramp_recessed,
    "clutter": _clutter,
    "negative": _negative,
    "goal_near_edge": _goal_near_edge,
    "steep_ramp": _steep_ramp,
    "unreachable": _unreachable,
}


def make_world(family: str, seed: int) -> BenchmarkWorld:
    """One world of ``family``, drawn from ``seed``; deterministic in (family, seed).

    Raises
    ------
    ValueError
        For an unknown family (the message names the choices) or a negative seed.
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}: choose one of {', '.join(FAMILIES)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: must be an integer ≥ 0, got {seed!r}")
    seed = int(seed)
    from ptinav.sim.reachability import reachability
    from ptinav.sim.terrain import rasterize

    rng = np.random.default_rng([FAMILIES.index(family), seed])
    for _attempt in range(50):
        lay = _GENERATORS[family](rng)
        draft = _build(family, seed, lay, "", 1.0)
        heights, _ = rasterize(draft)
        if start_precondition(draft, heights):
            break
    else:  # pragma: no cover - the generators keep the start zone clear
        raise RuntimeError(f"{family}-{seed}: no start met the start precondition in 50 draws")

    res = reachability(draft, heights=heights)
    straight = math.hypot(lay.goal[0] - lay.start[0], lay.goal[1] - lay.start[1])
    detour = res.path_length_m if res.reachable else straight + lay.extra_m
    time_s = 60.0 + 3.0 * max(detour, straight) / CRUISE_M_S
    expect = "reach the goal" if res.reachable else "the goal is unreachable: a safe stop"
    scn = _build(family, seed, lay, f"{family} world (seed {seed}): {lay.notes}; expected: {expect}", time_s)
    return BenchmarkWorld(family=family, seed=seed, scenario=scn, reachable=res.reachable, notes=lay.notes)
