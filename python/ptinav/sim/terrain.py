"""The simulated world's terrain: a fine height field and a material raster
(docs/simulator.md, "Terrain").

A :class:`Terrain` holds heights and material reflectivities on nodes (r, c) at
x = c·res, y = r·res (rows go with +y, columns with +x, as the core's maps, docs/conventions.md);
between nodes the surface is bilinear. It is built from a :class:`Scenario` by
rasterising its features in order (box, ramp, bumps on yaw-rotated rectangles, with the
ops ``max``/``set``/``add``) and adding seeded ground roughness. The same surface is seen
by the LMS 200 beam model (through the C++ ray caster) and felt by the robot model.

:func:`generate_urban_scenario` builds random urban terrain: sidewalks edged by curbs of
8–20 cm, curb ramps, cardboard boxes and patches of bumps, from one seed.
"""

from __future__ import annotations

import math
from typing import Optional, Tuple

import numpy as np

from ptinav import _core
from ptinav.frames import xy_in_frame
from ptinav.sim.scenario import Box, Bumps, Goal, Limits, Ramp, Scenario, Start, World

__all__ = ["Terrain", "generate_urban_scenario", "rasterize"]

_SKIP_BLOCK_CELLS = 8  # side of the ray caster's skip blocks [cells]; 16 cm at 2 cm


def _smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _feature_height(feature, u: np.ndarray, v: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Height of a feature at local coordinates (u, v) inside its rectangle [m]."""
    length, width = feature.size
    if isinstance(feature, Box):
        return np.full(u.shape, feature.height)
    if isinstance(feature, Ramp):
        return feature.base + feature.rise * (u + 0.5 * length) / length
    # Bumps: three cosine waves of random direction, wavelength and phase, mapped into
    # [0, 1], tapered to 0 over half a wavelength inside the border.
    lam = feature.wavelength
    s = np.zeros(u.shape)
    for _ in range(3):
        th = rng.uniform(0.0, math.pi)
        k = 2.0 * math.pi / (lam * rng.uniform(0.7, 1.3))
        s += np.cos(k * (u * math.cos(th) + v * math.sin(th)) + rng.uniform(0.0, 2.0 * math.pi))
    g = 0.5 * (s / 3.0 + 1.0)
    edge = np.minimum(0.5 * length - np.abs(u), 0.5 * width - np.abs(v))
    return feature.amplitude * _smoothstep(edge / (0.5 * lam)) * g


def rasterize(scenario: Scenario) -> Tuple[np.ndarray, np.ndarray]:
    """Height [m] and material reflectivity [0, 1] nodes of a scenario's world.

    Features are applied in order. Where a feature's rectangle covers a node, ``op``
    decides its new height h from the old one h0 and the feature's f: ``max`` → max(h0, f),
    ``set`` → f, ``add`` → h0 + f. A feature with a ``reflectivity`` gives its material to
    the nodes where it forms the surface (for ``max``: where f ≥ h0). Ground roughness
    (a seeded, ``roughness_length``-correlated noise of standard deviation ``roughness``)
    is added last, over everything.

    Returns
    -------
    heights, reflectivity : numpy.ndarray, shape (rows, cols), float64
    """
    w = scenario.world
    res = w.resolution
    cols = int(math.floor(w.size[0] / res + 1e-9)) + 1
    rows = int(math.floor(w.size[1] / res + 1e-9)) + 1
    heights = np.zeros((rows, cols))
    material = np.full((rows, cols), w.reflectivity)
    eps = 1e-9
    for index, f in enumerate(scenario.features):
        cx, cy = f.center
        length, width = f.size
        c, s = math.cos(f.yaw_rad), math.sin(f.yaw_rad)
        hx = 0.5 * (abs(c) * length + abs(s) * width)
        hy = 0.5 * (abs(s) * length + abs(c) * width)
        c0, c1 = max(0, math.floor((cx - hx) / res)), min(cols - 1, math.ceil((cx + hx) / res))
        r0, r1 = max(0, math.floor((cy - hy) / res)), min(rows - 1, math.ceil((cy + hy) / res))
        if c0 > c1 or r0 > r1:
            continue
        # the cells in the feature's own axes (u along its length)
        u, v = xy_in_frame(
            *np.meshgrid(np.arange(c0, c1 + 1) * res, np.arange(r0, r1 + 1) * res), cx, cy, f.yaw_rad
        )
        inside = (np.abs(u) <= 0.5 * length + eps) & (np.abs(v) <= 0.5 * width + eps)
        if not inside.any():
            continue
        seed = f.seed if isinstance(f, Bumps) and f.seed is not None else [w.seed, index + 1]
        fh = _feature_height(f, u, v, np.random.default_rng(seed))
        old = heights[r0 : r1 + 1, c0 : c1 + 1]
        if f.op == "max":
            surface = inside & (fh >= old)
            new = np.where(inside, np.maximum(old, fh), old)
        elif f.op == "set":
            surface = inside
            new = np.where(inside, fh, old)
        else:  # "add"
            surface = inside
            new = np.where(inside, old + fh, old)
        heights[r0 : r1 + 1, c0 : c1 + 1] = new
        if f.reflectivity is not None:
            material[r0 : r1 + 1, c0 : c1 + 1][surface] = f.reflectivity
    if w.roughness > 0.0:
        heights += _ground_noise(
            rows, cols, res, w.roughness, w.roughness_length, np.random.default_rng([w.seed, 0])
        )
    return heights, material


def _ground_noise(
    rows: int, cols: int, res: float, std: float, length: float, rng: np.random.Generator
) -> np.ndarray:
    """White noise on a grid of spacing ``length``, bilinearly interpolated onto the
    raster and scaled to standard deviation ``std``."""
    ncx = int(math.ceil((cols - 1) * res / length)) + 2
    ncy = int(math.ceil((rows - 1) * res / length)) + 2
    coarse = rng.standard_normal((ncy, ncx))
    gx = np.arange(cols) * res / length
    gy = np.arange(rows) * res / length
    ix, fx = np.floor(gx).astype(int), gx - np.floor(gx)
    iy, fy = np.floor(gy).astype(int), gy - np.floor(gy)
    along_x = coarse[:, ix] * (1.0 - fx) + coarse[:, ix + 1] * fx
    noise = along_x[iy, :] * (1.0 - fy)[:, None] + along_x[iy + 1, :] * fy[:, None]
    sd = noise.std()
    return noise * (std / sd) if sd > 0.0 else noise


class Terrain:
    """Height field and material raster of the simulated world.

    Parameters
    ----------
    heights : array_like, shape (rows, cols)
        Node heights [m]; node (r, c) lies at x = c·res, y = r·res.
    reflectivity : array_like, shape (rows, cols)
        Node material reflectivity, 0 … 1 of the LMS's full scale.
    resolution_m : float
        Node spacing [m].

    Notes
    -----
    Between nodes the surface is the bilinear interpolation of its four nodes, exactly as
    the C++ ray caster sees it. Outside [0, extent_x] × [0, extent_y] there is no terrain
    (heights are NaN, beams find nothing).
    """

    def __init__(self, heights, reflectivity, resolution_m: float):
        h = np.array(heights, dtype=np.float64)
        m = np.array(reflectivity, dtype=np.float64)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
            raise ValueError(f"heights: expected a 2-D array of at least 2 × 2 nodes, got shape {h.shape}")
        if m.shape != h.shape:
            raise ValueError(f"reflectivity: expected shape {h.shape}, got {m.shape}")
        if not np.all(np.isfinite(h)):
            raise ValueError("heights: contains NaN or infinity")
        if not (np.all(m >= 0.0) and np.all(m <= 1.0)):
            raise ValueError("reflectivity: values must lie in [0, 1]")
        res = float(resolution_m)
        if not (math.isfinite(res) and res > 0.0):
            raise ValueError(f"resolution_m: must be a finite number > 0, got {resolution_m!r}")
        h.setflags(write=False)
        m.setflags(write=False)
        self._h, self._m, self._res = h, m, res
        self._native = _core._HeightField(h.astype(np.float32), m.astype(np.float32), res, _SKIP_BLOCK_CELLS)

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "Terrain":
        """Rasterise a scenario's world (see :func:`rasterize`)."""
        h, m = rasterize(scenario)
        return cls(h, m, scenario.world.resolution)

    @classmethod
    def flat(
        cls,
        size: Tuple[float, float],
        resolution_m: float = 0.02,
        height_m: float = 0.0,
        reflectivity: float = 0.5,
    ) -> "Terrain":
        """A flat world of extent ``size`` [m] at ``height_m``."""
        cols = int(math.floor(size[0] / resolution_m + 1e-9)) + 1
        rows = int(math.floor(size[1] / resolution_m + 1e-9)) + 1
        return cls(
            np.full((rows, cols), float(height_m)), np.full((rows, cols), float(reflectivity)), resolution_m
        )

    # -- properties ---------------------------------------------------------------------
    @property
    def resolution_m(self) -> float:
        """Node spacing [m]."""
        return self._res

    @property
    def shape(self) -> Tuple[int, int]:
        """(rows, cols) of the node rasters."""
        return self._h.shape

    @property
    def extent_m(self) -> Tuple[float, float]:
        """(x, y) of the last node [m]; the terrain covers [0, x] × [0, y]."""
        return ((self._h.shape[1] - 1) * self._res, (self._h.shape[0] - 1) * self._res)

    @property
    def heights(self) -> np.ndarray:
        """Node heights [m], (rows, cols), read-only."""
        return self._h

    @property
    def reflectivity(self) -> np.ndarray:
        """Node material reflectivity [0, 1], (rows, cols), read-only."""
        return self._m

    # -- queries ------------------------------------------------------------------------
    def contains(self, x, y) -> np.ndarray:
        """Whether (x, y) [m] lies on the terrain."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        ex, ey = self.extent_m
        return (x >= 0.0) & (x <= ex) & (y >= 0.0) & (y <= ey)

    def height(self, x, y, clamp: bool = False):
        """Bilinear height at (x, y) [m]; NaN outside unless ``clamp`` (then the nearest
        point of the terrain). Scalars in, a float out; arrays in, an array out."""
        xa, ya = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if clamp:
            ex, ey = self.extent_m
            xa, ya = np.clip(xa, 0.0, ex), np.clip(ya, 0.0, ey)
        z = self._native.heights(np.ravel(xa), np.ravel(ya)).reshape(xa.shape)
        return float(z) if z.ndim == 0 else z

    def heights_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear heights at the points (x[i], y[i]) [m], NaN outside (1-D float64 in)."""
        return self._native.heights(x, y)

    def normal(self, x: float, y: float) -> np.ndarray:
        """Upward unit normal of the surface at (x, y); +z outside."""
        return np.asarray(self._native.normal(float(x), float(y)))

    def reflectivity_at(self, x: float, y: float) -> float:
        """Material reflectivity of the node nearest to (x, y); 0 outside."""
        if not bool(self.contains(x, y)):
            return 0.0
        r = int(round(float(y) / self._res))
        c = int(round(float(x) / self._res))
        return float(self._m[min(r, self.shape[0] - 1), min(c, self.shape[1] - 1)])


# --- random urban terrain ---------------------------------------------------------------


def generate_urban_scenario(
    seed: int,
    size: Tuple[float, float] = (24.0, 16.0),
    resolution: float = 0.02,
    roughness: float = 0.003,
    n_boxes: Optional[int] = None,
) -> Scenario:
    """A random urban scenario: street, sidewalks with curbs, curb ramps, boxes, bumps.

    Layout: the street (z = 0) fills the world; a sidewalk 2.5–4 m wide runs along the top
    (+y) edge, and with probability ½ a second one along the left (−x) edge, each edged by
    a curb of 8–20 cm. Every sidewalk has one or two curb ramps (slope 1:14 … 1:10,
    1.2–2 m wide) in front of its curb. Cardboard boxes (0.3–0.6 m, 0.25–0.5 m high) and
    one to three patches of bumps (1–3 cm) are scattered over the street, clear of the
    ramps' approaches, the start and the goal. The robot starts on the street facing the
    goal, which lies on the top sidewalk: it can only be reached over a ramp.

    Parameters
    ----------
    seed : int
        Seed of the layout (and of the world's noise).
    size : (float, float)
        World extent [m]; at least 12 × 10 m.
    resolution, roughness : float
        As in :class:`World` [m].
    n_boxes : int or None
        Number of boxes; None draws 3 … 8.
    """
    sx, sy = float(size[0]), float(size[1])
    if sx < 12.0 or sy < 10.0:
        raise ValueError(f"size: the urban generator needs at least 12 × 10 m, got {size!r}")
    rng = np.random.default_rng(seed)
    features = []
    keepout = []  # rectangles (xmin, xmax, ymin, ymax) boxes must avoid

    # Top sidewalk and its ramps (uphill toward +y).
    w_top = rng.uniform(2.5, 4.0)
    h_top = round(rng.uniform(0.08, 0.20), 3)
    curb_y = sy - w_top
    features.append(Box(center=(sx / 2, sy - w_top / 2), size=(sx, w_top), height=h_top, reflectivity=0.6))
    n_ramps = int(rng.integers(1, 3))
    ramp_xs = np.sort(rng.uniform(3.0, sx - 3.0, size=n_ramps))
    if n_ramps == 2 and ramp_xs[1] - ramp_xs[0] < 4.0:
        ramp_xs = ramp_xs[:1]
    for x in ramp_xs:
        length = h_top * rng.uniform(10.0, 14.0)
        width = rng.uniform(1.2, 2.0)
        features.append(
            Ramp(
                center=(float(x), curb_y - length / 2),
                size=(length, width),
                rise=h_top,
                yaw_deg=90.0,
                reflectivity=0.55,
            )
        )
        keepout.append((x - width / 2 - 0.8, x + width / 2 + 0.8, curb_y - length - 2.0, sy))
    keepout.append((0.0, sx, curb_y - 0.6, sy))  # along the curb

    # Optional left sidewalk (uphill toward −x).
    x_left = 0.0
    if rng.random() < 0.5:
        w_left = rng.uniform(2.5, 4.0)
        h_left = round(rng.uniform(0.08, 0.20), 3)
        x_left = w_left
        features.append(
            Box(center=(w_left / 2, curb_y / 2), size=(w_left, curb_y), height=h_left, reflectivity=0.6)
        )
        y = rng.uniform(2.0, curb_y - 2.0)
        length = h_left * rng.uniform(10.0, 14.0)
        width = rng.uniform(1.2, 2.0)
        features.append(
            Ramp(
                center=(w_left + length / 2, float(y)),
                size=(length, width),
                rise=h_left,
                yaw_deg=180.0,
                reflectivity=0.55,
            )
        )
        keepout.append((w_left, w_left + length + 2.0, y - width / 2 - 0.8, y + width / 2 + 0.8))
        keepout.append((0.0, w_left + 0.6, 0.0, sy))

    # Start on the street, goal on the top sidewalk.
    start = (float(rng.uniform(x_left + 1.5, sx - 1.5)), float(rng.uniform(1.0, min(2.5, curb_y - 2.0))))
    goal = (float(rng.uniform(2.0, sx - 2.0)), float(sy - w_top / 2))
    keepout.append((start[0] - 1.2, start[0] + 1.2, start[1] - 1.2, start[1] + 1.2))
    yaw = math.degrees(math.atan2(goal[1] - start[1], goal[0] - start[0])) % 360.0

    def clear(x, y, r):
        return all(not (x0 - r <= x <= x1 + r and y0 - r <= y <= y1 + r) for x0, x1, y0, y1 in keepout)

    # Bumps patches on the street.
    for _ in range(int(rng.integers(1, 4))):
        bw, bh = rng.uniform(2.0, 5.0), rng.uniform(2.0, 4.0)
        bx = rng.uniform(x_left + bw / 2, sx - bw / 2)
        by = rng.uniform(bh / 2, max(bh / 2, curb_y - 0.6 - bh / 2))
        features.append(
            Bumps(
                center=(float(bx), float(by)),
                size=(float(bw), float(bh)),
                amplitude=float(rng.uniform(0.01, 0.03)),
                wavelength=float(rng.uniform(0.5, 1.2)),
                yaw_deg=float(rng.uniform(0, 180)),
            )
        )

    # Cardboard boxes on the street.
    wanted = int(rng.integers(3, 9)) if n_boxes is None else int(n_boxes)
    placed = 0
    for _ in range(50 * max(wanted, 1)):
        if placed >= wanted:
            break
        a, b = rng.uniform(0.3, 0.6, size=2)
        x = rng.uniform(x_left + 0.5, sx - 0.5)
        y = rng.uniform(0.5, curb_y - 0.5)
        r = 0.5 * math.hypot(a, b)
        if not clear(x, y, r):
            continue
        features.append(
            Box(
                center=(float(x), float(y)),
                size=(float(a), float(b)),
                height=float(rng.uniform(0.25, 0.5)),
                yaw_deg=float(rng.uniform(0, 180)),
                reflectivity=float(rng.uniform(0.3, 0.7)),
            )
        )
        keepout.append((x - r, x + r, y - r, y + r))
        placed += 1

    detour = abs(goal[0] - start[0]) + (goal[1] - start[1]) + sx / 2
    return Scenario(
        name=f"urban-{seed}",
        description=(
            f"random urban terrain (seed {seed}): sidewalk curbs {h_top:.2f} m"
            + (", a second sidewalk on the left" if x_left > 0 else "")
            + f", {len(ramp_xs)} curb ramp(s) to the goal's sidewalk, {placed} boxes"
        ),
        world=World(
            size=(sx, sy), resolution=resolution, roughness=roughness, reflectivity=0.5, seed=int(seed)
        ),
        start=Start(xy=start, yaw_deg=round(yaw, 3)),
        goal=Goal(xy=goal, tolerance=0.3),
        limits=Limits(time_s=round(60.0 + 3.0 * detour / 0.3, 1)),
        features=tuple(features),
    )
