"""'ptinav sim' writes the viewer's files and figures, records the live view on request,
and turns a bad live-view address into one line and exit status 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ptinav import cli
from ptinav.sim import scenario_from_dict

SHORT = {
    "name": "short",
    "world": {"size": [7.0, 4.0], "resolution": 0.02, "roughness": 0.002, "seed": 2},
    "start": {"xy": [0.5, 2.0], "yaw": 0.0},
    "goal": {"xy": [6.5, 2.0], "tolerance": 0.3},
    "limits": {"time": 9.0},
    "features": [{"kind": "box", "center": [5.65, 2.0], "size": [2.7, 4.0], "height": 0.12}],
}


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scn") / "short.toml"
    path.write_text(scenario_from_dict(SHORT).to_toml())
    return path


def test_sim_writes_the_viewer_files_and_the_figures(scenario_file, tmp_path, capsys):
    pytest.importorskip("foxglove", reason="foxglove-sdk (extra 'viz') is not installed")
    out = tmp_path / "run"
    rec = tmp_path / "short.mcap"
    code = cli.main(["sim", str(scenario_file), "--out", str(out), "--no-animation", "--record", str(rec)])
    assert code == 1  # too short to reach the goal: exit 1
    text = capsys.readouterr().out
    assert f"recording the live view to {rec}" in text
    assert "items published, 0 dropped" in text
    for name in (
        "metrics.json",
        "trajectory.csv",
        "cycles.npz",
        "map.npz",
        "scene.json",
        "points.npz",
        "terrain.png",
        "maps.png",
    ):
        assert (out / name).is_file(), name
    assert not (out / "animation.gif").exists()
    m = json.loads((out / "metrics.json").read_text())
    with np.load(out / "points.npz") as z:
        assert z["xyz"].shape[0] > 1000
    assert rec.is_file() and rec.read_bytes()[:8] == b"\x89MCAP0\r\n"  # MCAP magic
    try:
        import open3d  # noqa: F401
    except ImportError:
        assert "cloud.png skipped" in text
    else:
        assert (out / "cloud.png").is_file()
    assert m["cycles"] > 10


def test_a_bad_live_address_is_one_line_and_exit_2(scenario_file, tmp_path, capsys):
    pytest.importorskip("foxglove", reason="foxglove-sdk (extra 'viz') is not installed")
    code = cli.main(
        [
            "sim",
            str(scenario_file),
            "--out",
            str(tmp_path / "r"),
            "--no-plots",
            "--live-address",
            "127.0.0.1:port",
        ]
    )
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ptinav: error: live view: --live: port must be") and "\n" not in err
    assert not (tmp_path / "r").exists()


def test_a_missing_foxglove_names_the_pip_command(scenario_file, tmp_path, capsys, monkeypatch):
    import importlib

    real = importlib.import_module

    def no_foxglove(name, *a, **k):
        if name == "foxglove" or name.startswith("foxglove."):
            raise ImportError("No module named 'foxglove'")
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", no_foxglove)
    code = cli.main(["sim", str(scenario_file), "--out", str(tmp_path / "r"), "--no-plots", "--live"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "pip install 'ptinav[viz]'" in err and "\n" not in err and "Traceback" not in err


def test_sim_with_open3d_missing_a_system_library_names_the_debian_packages(
    scenario_file, tmp_path, capsys, monkeypatch
):
    # Open3D installed, libusb absent: the import fails in the loader, not in pip's domain.
    import importlib

    real = importlib.import_module

    def open3d_without_libusb(name, *a, **k):
        if name == "open3d" or name.startswith("open3d."):
            raise ImportError("libusb-1.0.so.0: cannot open shared object file: No such file or directory")
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", open3d_without_libusb)
    out = tmp_path / "r"
    assert cli.main(["sim", str(scenario_file), "--out", str(out), "--no-animation"]) == 1
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "cloud.png skipped" in ln]
    assert len(lines) == 1, lines
    assert "libusb-1.0.so.0" in lines[0]
    assert "apt install libusb-1.0-0 libegl1 libegl-mesa0 libgl1-mesa-dri" in lines[0]
    assert "pip install" not in lines[0]
    assert (out / "terrain.png").is_file() and not (out / "cloud.png").exists()
