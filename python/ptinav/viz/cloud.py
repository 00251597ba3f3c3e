"""The terrain cloud of a run in Open3D (docs/visualisation.md).

The registered laser points (``points.npz``) coloured by elevation or by reflectivity,
or the navigator's map as a coloured height surface (elevation, or the traversability
index at the final heading); the true trajectory as a line set; S and G as spheres.
:func:`render_png` renders with Open3D itself, offscreen through EGL where no display
exists; :func:`show` opens an interactive window with keys to switch colour and layer.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator, List, Optional

import numpy as np

from ptinav.frames import wrap_2pi
from ptinav.viz import OPEN3D_DEBIAN_PACKAGES, MissingExtra, require
from ptinav.viz.rundata import RunData

COLORS = ("elevation", "reflectivity")
LAYERS = ("points", "elevation", "traversability")
BACKGROUND = (1.0, 1.0, 1.0)
UNKNOWN_RGB = (0.55, 0.55, 0.55)


def _o3d():
    o3d = require("open3d", "the terrain cloud (Open3D)", OPEN3D_DEBIAN_PACKAGES)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    return o3d


def _colormap(name: str, values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    import matplotlib

    cmap = matplotlib.colormaps[name]
    span = hi - lo if hi > lo else 1.0
    return np.asarray(cmap(np.clip((values - lo) / span, 0.0, 1.0)))[:, :3]


def robust_range(values: np.ndarray) -> tuple:
    """The 1st and 99th percentiles of finite ``values`` (colour limits that a few
    outliers cannot flatten); (0, 1) for none."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return 0.0, 1.0
    lo, hi = np.percentile(v, [1.0, 99.0])
    return float(lo), float(max(hi, lo + 1e-6))


def point_colors(run: RunData, color: str) -> np.ndarray:
    """RGB (n, 3) in [0, 1] of the run's points: elevation (plasma, robust range, as the
    paper's Fig. 9b: blue low, yellow high) or reflectivity (grey, 0 … 255)."""
    if color not in COLORS:
        raise ValueError(f"color: must be one of {COLORS}, got {color!r}")
    pts = run.points
    if color == "elevation":
        z = pts.xyz[:, 2].astype(float)
        return _colormap("plasma", z, *robust_range(z))
    r = pts.reflectivity.astype(float)
    return _colormap("cividis", r, *robust_range(r))


def map_surface_arrays(run: RunData, layer: str) -> tuple:
    """The map as a height surface: vertices (world frame, one per seen cell centre),
    triangles (two per 2 × 2 block of seen cells) and vertex colours for ``layer``
    ("elevation": viridis; "traversability": τ of Eq. 16 at the final heading,
    green low → red high, grey unknown)."""
    from ptinav.core import traversability

    g = run.map_grid(margin=4)
    elev, seen, cs = g["elevation"], g["seen"], g["cell_size"]
    rows, cols = elev.shape
    jj, ii = np.nonzero(seen)
    index = -np.ones((rows, cols), dtype=np.int64)
    index[jj, ii] = np.arange(jj.size)
    nav = np.column_stack([(g["i0"] + ii + 0.5) * cs, (g["j0"] + jj + 0.5) * cs, elev[jj, ii]])
    verts = run.nav_to_world(nav)
    a, b = index[:-1, :-1], index[:-1, 1:]
    c, d = index[1:, :-1], index[1:, 1:]
    ok = (a >= 0) & (b >= 0) & (c >= 0) & (d >= 0)
    tris = np.concatenate([np.column_stack([a[ok], b[ok], d[ok]]), np.column_stack([a[ok], d[ok], c[ok]])])
    if layer == "elevation":
        colors = _colormap("viridis", verts[:, 2], *robust_range(verts[:, 2]))
    elif layer == "traversability":
        yaw_n = _final_nav_yaw(run)
        mode = run.metrics.get("ti_mode", "polar")
        ti = traversability(np.where(seen, elev, 0.0), seen, cs, yaw_n, conventional=mode == "conventional")
        t = ti[jj, ii]
        known = np.isfinite(t)
        colors = np.tile(np.array(UNKNOWN_RGB), (t.size, 1))
        if known.any():
            colors[known] = _colormap("RdYlGn_r", t[known], 0.0, robust_range(t[known])[1])
    else:
        raise ValueError(f"layer: must be 'elevation' or 'traversability' for a surface, got {layer!r}")
    return verts, tris, colors


def _final_nav_yaw(run: RunData) -> float:
    """The robot's last dead-reckoned yaw in the navigation frame [rad]."""
    est = run.cycles.get("estimated_pose")
    if est is None or len(est) == 0:
        return 0.0
    o = run.map["frame_origin"]
    return float(wrap_2pi(float(est[-1, 5] - o[5])))


def build_geometries(run: RunData, color: str = "elevation", layer: str = "points") -> list:
    """Open3D geometries of a run: the chosen layer, the trajectory, S and G."""
    if color not in COLORS:
        raise ValueError(f"color: must be one of {COLORS}, got {color!r}")
    if layer not in LAYERS:
        raise ValueError(f"layer: must be one of {LAYERS}, got {layer!r}")
    o3d = _o3d()
    geoms = []
    if layer == "points":
        if run.points is None or len(run.points) == 0:
            raise ValueError(f"{run.directory}: no registered points (points.npz missing or empty)")
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(run.points.xyz.astype(np.float64)))
        pc.colors = o3d.utility.Vector3dVector(point_colors(run, color))
        geoms.append(pc)
    else:
        verts, tris, cols = map_surface_arrays(run, layer)
        mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(verts), o3d.utility.Vector3iVector(tris))
        mesh.vertex_colors = o3d.utility.Vector3dVector(cols)
        mesh.compute_vertex_normals()
        geoms.append(mesh)
    geoms += _trajectory_and_marks(run, o3d)
    return geoms


def _trajectory_and_marks(run: RunData, o3d) -> list:
    out = []
    tr = run.trajectory
    if tr["x"].size >= 2:
        xyz = np.column_stack([tr["x"], tr["y"], tr["z"] + 0.05])
        lines = np.column_stack([np.arange(len(xyz) - 1), np.arange(1, len(xyz))])
        ls = o3d.geometry.LineSet(o3d.utility.Vector3dVector(xyz), o3d.utility.Vector2iVector(lines))
        ls.colors = o3d.utility.Vector3dVector(np.tile([0.85, 0.05, 0.15], (len(lines), 1)))
        out.append(ls)
    if run.scene is not None:
        for key, rgb in (("start", (0.1, 0.7, 0.2)), ("goal", (1.0, 0.75, 0.0))):
            s = o3d.geometry.TriangleMesh.create_sphere(radius=0.15, resolution=16)
            s.translate(np.asarray(run.scene[key]["xyz"], float) + [0.0, 0.0, 0.15])
            s.paint_uniform_color(rgb)
            s.compute_vertex_normals()
            out.append(s)
    return out


def _bounds(geoms) -> tuple:
    lo = np.min([np.asarray(g.get_min_bound()) for g in geoms], axis=0)
    hi = np.max([np.asarray(g.get_max_bound()) for g in geoms], axis=0)
    return lo, hi


def _set_view(vis, geoms) -> None:
    """An oblique view from the south-west, above the scene, z up."""
    lo, hi = _bounds(geoms)
    ctl = vis.get_view_control()
    ctl.set_lookat(0.5 * (lo + hi))
    ctl.set_front(np.array([-0.30, -0.80, 0.75]) / np.linalg.norm([-0.30, -0.80, 0.75]))
    ctl.set_up([0.0, 0.0, 1.0])
    ctl.set_zoom(0.5)


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[list]:
    """Silence the C-level stderr (GLFW's "no display" notes) while a headless window is
    made; what was written is handed back for error messages."""
    captured: List[str] = []
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        saved = os.dup(2)
        os.dup2(tmp.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            captured.append(tmp.read().decode(errors="replace"))


def render_png(
    run: RunData,
    path,
    color: str = "elevation",
    layer: str = "points",
    width: int = 1280,
    height: int = 800,
    point_size: float = 2.0,
) -> Path:
    """Render the run's cloud into a PNG with Open3D (offscreen EGL without a display).

    Raises
    ------
    MissingExtra
        Open3D is not installed (:class:`~ptinav.viz.MissingSystemLibrary`: it is, but a
        shared library it loads is missing).
    RuntimeError
        Open3D could not make a rendering context (the message says why).
    """
    o3d = _o3d()
    geoms = build_geometries(run, color, layer)
    path = Path(path)
    if int(width) < 16 or int(height) < 16:
        raise ValueError("width, height: must be >= 16 pixels")
    vis = o3d.visualization.Visualizer()
    with _quiet_stderr() as notes:
        ok = vis.create_window(window_name="ptinav", width=int(width), height=int(height), visible=False)
    if not ok:
        raise RuntimeError(
            "Open3D could not create an offscreen window (on Debian: apt install "
            f"{' '.join(OPEN3D_DEBIAN_PACKAGES)}): {' '.join(notes).strip()[:200]}"
        )
    try:
        for g in geoms:
            vis.add_geometry(g)
        opt = vis.get_render_option()
        opt.background_color = np.asarray(BACKGROUND)
        opt.point_size = float(point_size)
        opt.line_width = 3.0
        opt.mesh_show_back_face = True
        _set_view(vis, geoms)
        vis.poll_events()
        vis.update_renderer()
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.exists():
            path.unlink()
        vis.capture_screen_image(str(path), do_render=True)  # returns nothing; check the file
        if not path.is_file():
            raise RuntimeError(f"Open3D could not write {path}")
    finally:
        vis.destroy_window()
    return path


def has_display() -> bool:
    """Whether an X11 or Wayland display is named in the environment."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def show(run: RunData, color: str = "elevation", layer: str = "points") -> None:
    """Open an interactive Open3D window. Keys: C switches the point colour (elevation /
    reflectivity), L cycles the layer (points, elevation map, traversability map), R
    resets the view; the mouse turns, pans and zooms."""
    o3d = _o3d()
    if not has_display():
        raise RuntimeError(
            "no display for an interactive window (DISPLAY is not set); render a PNG instead with --png FILE"
        )
    state = {"color": color, "layer": layer}
    layers = [x for x in LAYERS if x != "points" or (run.points is not None and len(run.points))]
    if run.map is None:
        layers = [x for x in layers if x == "points"]
    if state["layer"] not in layers:
        raise ValueError(f"layer {layer!r}: the run has no data for it")
    vis = o3d.visualization.VisualizerWithKeyCallback()
    if not vis.create_window(window_name=f"ptinav view: {run.directory}", width=1280, height=800):
        raise RuntimeError("Open3D could not open a window on this display")
    geoms: list = []

    def load(reset_view: bool) -> None:
        for g in geoms:
            vis.remove_geometry(g, reset_bounding_box=False)
        geoms[:] = build_geometries(run, state["color"], state["layer"])
        for g in geoms:
            vis.add_geometry(g, reset_bounding_box=reset_view)
        if reset_view:
            _set_view(vis, geoms)
        print(f"ptinav view: layer {state['layer']}, colour {state['color']}")

    def switch_color(_vis) -> bool:
        state["color"] = COLORS[(COLORS.index(state["color"]) + 1) % len(COLORS)]
        load(False)
        return True

    def switch_layer(_vis) -> bool:
        state["layer"] = layers[(layers.index(state["layer"]) + 1) % len(layers)]
        load(False)
        return True

    def reset(_vis) -> bool:
        _set_view(vis, geoms)
        return True

    vis.register_key_callback(ord("C"), switch_color)
    vis.register_key_callback(ord("L"), switch_layer)
    vis.register_key_callback(ord("R"), reset)
    load(True)
    opt = vis.get_render_option()
    opt.background_color = np.asarray(BACKGROUND)
    opt.point_size = 2.0
    opt.mesh_show_back_face = True
    try:
        vis.run()
    finally:
        vis.destroy_window()


def open3d_available() -> Optional[str]:
    """None when Open3D imports, else the one-line reason."""
    try:
        _o3d()
    except MissingExtra as exc:
        return str(exc)
    return None
