"""Open3D terrain cloud (docs/visualisation.md): headless renders of a run directory with a curb, the
colour layers, 'ptinav view --png', and the one-line message when the extra is missing.

Open3D renders offscreen through EGL here (Debian libegl1, libegl-mesa0,
libgl1-mesa-dri; scripts/test.sh installs them, and the package from the 'viz' extra).
"""

from __future__ import annotations

import csv
import importlib
import json

import numpy as np
import pytest
from PIL import Image

from ptinav import cli
from ptinav.viz import MissingExtra, load_run
from ptinav.viz.points import ScanPoints, save_points

o3d = pytest.importorskip("open3d", reason="Open3D (extra 'viz': pip install 'ptinav[viz]') is not installed")

from ptinav.viz.cloud import point_colors, render_png, robust_range  # noqa: E402

CURB_X = 3.0  # street (z = 0) for x < 3 m, sidewalk (z = 0.12 m) beyond
W, H = 400, 300


def make_run_dir(d):
    """A run directory by hand (docs/run-format.md): a 6 m × 4 m cloud with a 12 cm curb
    at x = 3 m, reflectivity 60 for y < 2 m and 200 beyond, a straight trajectory."""
    d.mkdir(parents=True, exist_ok=True)
    xs, ys = np.meshgrid(np.arange(0.0, 6.0, 0.03), np.arange(0.0, 4.0, 0.03))
    x, y = xs.ravel(), ys.ravel()
    z = np.where(x < CURB_X, 0.0, 0.12)
    refl = np.where(y < 2.0, 60, 200).astype(np.uint8)
    save_points(
        ScanPoints(np.column_stack([x, y, z]).astype(np.float32), refl, np.zeros(x.size, np.float32)),
        d / "points.npz",
        voxel_m=0.03,
    )
    (d / "metrics.json").write_text(json.dumps({"scenario": "hand-curb", "ti_mode": "polar"}))
    with open(d / "trajectory.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "x", "y", "z", "roll", "pitch", "yaw", "v", "omega", "heading_cmd"])
        for k in range(20):
            w.writerow([0.1 * k, 0.5 + 0.1 * k, 2.0, 0.0, 0, 0, 0, 0.3, 0, 0])
    cs = 0.08
    ii, jj = np.meshgrid(np.arange(0, 75), np.arange(0, 50))
    i, j = ii.ravel(), jj.ravel()
    elev = np.where((i + 0.5) * cs < CURB_X, 0.0, 0.12)
    np.savez_compressed(
        d / "map.npz",
        i=i.astype(np.int32),
        j=j.astype(np.int32),
        elevation=elev,
        certainty=np.full(i.size, 200, np.uint8),
        cell_size=cs,
        frame_origin=np.zeros(6),
    )
    np.savez_compressed(d / "cycles.npz", estimated_pose=np.zeros((1, 6)), t=np.zeros(1))
    (d / "scene.json").write_text(
        json.dumps(
            {
                "scenario": "hand-curb",
                "start": {"xyz": [0.5, 2.0, 0.0], "yaw": 0.0},
                "goal": {"xyz": [5.5, 2.0, 0.12], "tolerance_m": 0.3},
                "frame_origin": [0, 0, 0, 0, 0, 0],
            }
        )
    )
    return d


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return make_run_dir(tmp_path_factory.mktemp("hand-curb"))


def _rgb(path) -> np.ndarray:
    with Image.open(path) as im:
        assert im.size == (W, H)
        return np.asarray(im.convert("RGB"), dtype=float) / 255.0


def _drawn(rgb) -> np.ndarray:
    return np.any(rgb < 0.97, axis=-1)  # not the white background


def test_elevation_colouring_shows_the_curb_in_two_colours(run_dir, tmp_path):
    rgb = _rgb(render_png(load_run(run_dir), tmp_path / "e.png", "elevation", "points", W, H))
    drawn = _drawn(rgb)
    assert drawn.mean() > 0.15  # not blank
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    low = drawn & (b > r + 0.25) & (g < 0.3)  # plasma's low end: deep blue
    high = drawn & (r > 0.8) & (g > 0.7) & (b < 0.45)  # plasma's high end: yellow
    assert low.mean() > 0.04 and high.mean() > 0.04
    # Colour spread: many distinct colours are drawn, not one flat fill.
    assert len(np.unique((rgb[drawn] * 15).astype(int), axis=0)) >= 3


def test_reflectivity_colouring_follows_the_material_not_the_height(run_dir, tmp_path):
    run = load_run(run_dir)
    e = _rgb(render_png(run, tmp_path / "e.png", "elevation", "points", W, H))
    f = _rgb(render_png(run, tmp_path / "r.png", "reflectivity", "points", W, H))

    def yellow(rgb):
        return _drawn(rgb) & (rgb[..., 0] > 0.8) & (rgb[..., 1] > 0.7) & (rgb[..., 2] < 0.5)

    ye, yf = yellow(e), yellow(f)
    assert yf.mean() > 0.04
    # The bright half (y >= 2 m) and the high half (x >= 3 m) are different quarters of
    # the scene: their pixels overlap by about half.
    iou = (ye & yf).sum() / max((ye | yf).sum(), 1)
    assert iou < 0.7


def test_point_colours_map_the_robust_range_onto_plasma(run_dir):
    run = load_run(run_dir)
    lo, hi = robust_range(run.points.xyz[:, 2])
    assert (lo, hi) == (0.0, pytest.approx(0.12))
    c = point_colors(run, "elevation")
    street, walk = run.points.xyz[:, 0] < CURB_X, run.points.xyz[:, 0] >= CURB_X
    assert np.allclose(c[street], c[street][0]) and np.allclose(c[walk], c[walk][0])
    assert c[street][0, 2] > 0.5 and c[walk][0, 0] > 0.9  # blue low, yellow high
    with pytest.raises(ValueError, match="color"):
        point_colors(run, "height")


def test_map_layers_render_as_coloured_surfaces(run_dir, tmp_path):
    run = load_run(run_dir)
    rgb = _rgb(render_png(run, tmp_path / "t.png", "elevation", "traversability", W, H))
    drawn = _drawn(rgb)
    assert drawn.mean() > 0.15
    r, g = rgb[..., 0], rgb[..., 1]
    # Flat cells have τ ≈ 0 (green); patches over the curb have a large τ (red).
    assert (drawn & (g > r + 0.15)).mean() > 0.05
    assert (drawn & (r > g + 0.25)).mean() > 0.02  # well above the red trajectory line alone
    rgb2 = _rgb(render_png(run, tmp_path / "m.png", "elevation", "elevation", W, H))
    assert _drawn(rgb2).mean() > 0.15


def test_ptinav_view_png_writes_the_render(run_dir, tmp_path, capsys):
    out = tmp_path / "v.png"
    code = cli.main(
        [
            "view",
            str(run_dir),
            "--png",
            str(out),
            "--width",
            str(W),
            "--height",
            str(H),
            "--color",
            "reflectivity",
        ]
    )
    assert code == 0 and out.is_file()
    assert _rgb(out).shape == (H, W, 3)
    assert f"wrote {out}" in capsys.readouterr().out


def test_ptinav_view_bad_input_is_one_line_and_exit_2(run_dir, tmp_path, capsys):
    assert cli.main(["view", str(run_dir), "--png", str(tmp_path / "x.png"), "--layer", "voxels"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ptinav: error: --layer") and "\n" not in err
    assert cli.main(["view", str(tmp_path / "missing"), "--png", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert "no such run directory" in err and "Traceback" not in err


def test_missing_open3d_gives_the_pip_command_in_one_line(run_dir, tmp_path, monkeypatch, capsys):
    real = importlib.import_module

    def no_open3d(name, *a, **k):
        if name == "open3d" or name.startswith("open3d."):
            raise ImportError("No module named 'open3d'")
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", no_open3d)
    with pytest.raises(MissingExtra) as exc:
        render_png(load_run(run_dir), tmp_path / "x.png")
    msg = str(exc.value)
    assert "pip install 'ptinav[viz]'" in msg and "\n" not in msg
    assert cli.main(["view", str(run_dir), "--png", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "pip install 'ptinav[viz]'" in err and "Traceback" not in err
    assert not (tmp_path / "x.png").exists()


def test_open3d_missing_a_system_library_names_it_and_apt_in_one_line(run_dir, tmp_path, monkeypatch, capsys):
    real = importlib.import_module

    def open3d_without_libusb(name, *a, **k):
        if name == "open3d" or name.startswith("open3d."):
            raise ImportError("libusb-1.0.so.0: cannot open shared object file: No such file or directory")
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", open3d_without_libusb)
    assert cli.main(["view", str(run_dir), "--png", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert "libusb-1.0.so.0" in err and "apt install libusb-1.0-0 libegl1 libegl-mesa0 libgl1-mesa-dri" in err
    assert "pip install" not in err
    assert not (tmp_path / "x.png").exists()


def test_interactive_view_without_display_says_to_use_png(run_dir, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert cli.main(["view", str(run_dir)]) == 2
    assert "--png FILE" in capsys.readouterr().err
