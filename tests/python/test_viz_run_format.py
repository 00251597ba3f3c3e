"""The saved run format (docs/run-format.md): a short simulated run is written the way
'ptinav sim' writes it, and every documented file is read back with its documented
columns, shapes and dtypes, and checked against the run it came from."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from ptinav.sim import scenario_from_dict
from ptinav.sim.results import save_run
from ptinav.sim.run import TRAJECTORY_COLUMNS, run_simulation
from ptinav.viz import ScanPointRecorder, load_run, save_view_data
from ptinav.viz.points import ScanPoints, load_points, save_points, voxel_subsample
from ptinav.viz.rundata import CYCLE_ARRAYS

# A 7 m × 4 m street with a 12 cm sidewalk beyond x = 4.3 m; 11 simulated seconds (the
# simulator may hold the robot still for its gyro calibration first). The tilted scanner
# first meets the ground about 2.7 m ahead of the axle.
TINY = {
    "name": "tiny-curb",
    "world": {"size": [7.0, 4.0], "resolution": 0.02, "roughness": 0.002, "reflectivity": 0.4, "seed": 3},
    "start": {"xy": [0.5, 2.0], "yaw": 0.0},
    "goal": {"xy": [6.5, 2.0], "tolerance": 0.3},
    "limits": {"time": 11.0},
    "features": [
        {"kind": "box", "center": [5.65, 2.0], "size": [2.7, 4.0], "height": 0.12, "reflectivity": 0.8}
    ],
}
CURB_X = 4.3


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    scn = scenario_from_dict(TINY)
    rec = ScanPointRecorder(voxel_m=0.03)
    result = run_simulation(scn, on_scans=rec)
    out = tmp_path_factory.mktemp("tiny-run")
    save_run(result, out)
    save_view_data(result, out, rec)
    return result, rec, out


def test_every_documented_file_is_written(tiny_run):
    _, _, out = tiny_run
    for name in ("metrics.json", "trajectory.csv", "cycles.npz", "map.npz", "scene.json", "points.npz"):
        assert (out / name).is_file(), name


def test_metrics_hold_the_spec_keys_with_the_run_values(tiny_run):
    result, _, out = tiny_run
    m = json.loads((out / "metrics.json").read_text())
    spec = (
        "scenario",
        "ti_mode",
        "reached_goal",
        "collided",
        "stalled",
        "tipped",
        "final_distance_m",
        "time_s",
        "wall_s",
        "path_length_m",
        "max_roll_deg",
        "max_pitch_deg",
        "cycles",
    )
    assert set(spec) <= set(m)
    assert m["scenario"] == "tiny-curb" and m["ti_mode"] == "polar"
    assert m["cycles"] == result.cycles == len(result.records)
    assert m["time_s"] == pytest.approx(result.time_s)


def test_trajectory_csv_has_the_documented_columns_and_one_row_per_cycle(tiny_run):
    result, _, out = tiny_run
    with open(out / "trajectory.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert (
        tuple(rows[0])
        == TRAJECTORY_COLUMNS
        == ("t", "x", "y", "z", "roll", "pitch", "yaw", "v", "omega", "heading_cmd")
    )
    assert len(rows) - 1 == result.cycles > 10
    run = load_run(out)
    last = result.records[-1]
    assert run.trajectory["x"][-1] == pytest.approx(last.true_pose.x, abs=1e-6)
    assert run.trajectory["yaw"][-1] == pytest.approx(last.true_pose.yaw, abs=1e-6)
    assert np.all(np.diff(run.trajectory["t"]) > 0)


def test_cycles_npz_arrays_have_the_documented_shapes(tiny_run):
    result, _, out = tiny_run
    run = load_run(out)
    n, sectors = result.cycles, 72
    assert set(run.cycles) == set(CYCLE_ARRAYS)
    for name, tail in CYCLE_ARRAYS.items():
        shape = (n,) + tuple(sectors if d == "sectors" else d for d in tail)
        assert run.cycles[name].shape == shape, name
    assert run.cycles["blocked_sectors"].dtype == bool and run.cycles["winning_valley"].dtype == np.int32
    np.testing.assert_allclose(run.cycles["histogram"][-1], result.records[-1].histogram)
    # The estimated pose is stored in the world frame: it starts at S.
    assert run.cycles["estimated_pose"][0, :2] == pytest.approx([0.5, 2.0], abs=0.05)


def test_map_npz_cells_place_the_sidewalk_where_the_terrain_has_it(tiny_run):
    result, _, out = tiny_run
    run = load_run(out)
    for name in ("i", "j", "elevation", "certainty", "cell_size", "frame_origin"):
        assert name in run.map, name
    assert float(run.map["cell_size"]) == pytest.approx(0.08)
    assert run.map["frame_origin"].shape == (6,)
    cells = run.map_cells_world()
    assert cells.shape == (run.map["i"].size, 3)
    # Map heights are in the navigation frame (z = 0 at the start's body origin); the
    # step between street and sidewalk cells is the curb's 12 cm.
    inside = (cells[:, 1] > 0.5) & (cells[:, 1] < 3.5)
    street = cells[inside & (cells[:, 0] < CURB_X - 0.3), 2]
    walk = cells[inside & (cells[:, 0] > CURB_X + 0.3), 2]
    assert street.size > 20 and walk.size > 20
    assert np.median(walk) - np.median(street) == pytest.approx(0.12, abs=0.02)
    # The dense grid puts cell (i, j) at element [j − j0, i − i0] (rows +y, columns +x).
    g = run.map_grid()
    k = int(np.argmax(run.map["certainty"]))
    i, j = int(run.map["i"][k]), int(run.map["j"][k])
    assert g["elevation"][j - g["j0"], i - g["i0"]] == run.map["elevation"][k]
    assert g["seen"].sum() == run.map["i"].size


def test_points_npz_holds_world_points_on_the_terrain(tiny_run):
    result, rec, out = tiny_run
    with np.load(out / "points.npz") as z:
        assert set(z.files) == {"xyz", "reflectivity", "t", "voxel_m", "registered"}
        assert z["xyz"].dtype == np.float32 and z["xyz"].ndim == 2 and z["xyz"].shape[1] == 3
        assert z["reflectivity"].dtype == np.uint8 and z["t"].dtype == np.float32
        assert z["reflectivity"].shape == z["t"].shape == (z["xyz"].shape[0],)
        assert float(z["voxel_m"]) == 0.03 and int(z["registered"]) == rec.registered
    pts = load_points(out / "points.npz")
    assert 1000 < len(pts) < rec.registered
    # Registered at the dead-reckoned pose and moved into the world, the points lie on the
    # simulated terrain (range noise 1 cm, a few centimetres of drift in a few seconds).
    h = result.terrain.height(pts.xyz[:, 0].astype(float), pts.xyz[:, 1].astype(float), clamp=True)
    err = np.abs(pts.xyz[:, 2] - h)
    assert np.median(err) < 0.02 and np.percentile(err, 90) < 0.05
    # Both the street and the sidewalk are in the cloud, 12 cm apart.
    on_walk = pts.xyz[:, 0] > CURB_X + 0.1
    on_street = pts.xyz[:, 0] < CURB_X - 0.1
    assert np.median(pts.xyz[on_walk, 2]) - np.median(pts.xyz[on_street, 2]) == pytest.approx(0.12, abs=0.01)
    assert pts.t.min() >= 0.0 and pts.t.max() <= result.time_s + 1e-3


def test_scene_json_places_start_and_goal(tiny_run):
    result, _, out = tiny_run
    scene = json.loads((out / "scene.json").read_text())
    assert scene["scenario"] == "tiny-curb"
    assert scene["start"]["xyz"][:2] == [0.5, 2.0] and scene["start"]["yaw"] == 0.0
    assert scene["goal"]["xyz"] == pytest.approx([6.5, 2.0, 0.12], abs=0.01)
    assert scene["goal"]["tolerance_m"] == 0.3
    assert scene["robot"] == {"length_m": 0.455, "width_m": 0.381, "front_m": 0.19}
    assert scene["world_size_m"] == [7.0, 4.0] and scene["sectors"] == 72
    assert len(scene["frame_origin"]) == 6


def test_voxel_subsample_keeps_the_first_point_of_each_cube():
    xyz = np.array([[0.01, 0.01, 0.0], [0.02, 0.02, 0.0], [0.5, 0.0, 0.0], [0.04, 0.0, 0.0]], np.float32)
    pts = ScanPoints(xyz, np.array([1, 2, 3, 4], np.uint8), np.array([0.0, 1.0, 2.0, 3.0], np.float32))
    kept = voxel_subsample(pts, 0.03)
    # Cubes of 3 cm: the first two share one, 0.04 lies in the next one.
    assert kept.reflectivity.tolist() == [1, 3, 4]
    with pytest.raises(ValueError, match="voxel_m"):
        voxel_subsample(pts, 0.0)


def test_points_survive_a_save_and_load_exactly(tmp_path):
    rng = np.random.default_rng(1)
    pts = ScanPoints(
        rng.normal(size=(50, 3)).astype(np.float32),
        rng.integers(0, 256, 50).astype(np.uint8),
        np.sort(rng.random(50)).astype(np.float32),
    )
    back = load_points(save_points(pts, tmp_path / "points.npz"))
    assert np.array_equal(back.xyz, pts.xyz) and np.array_equal(back.reflectivity, pts.reflectivity)
    assert np.array_equal(back.t, pts.t)


def test_recorder_cap_keeps_at_most_max_points(tiny_run):
    result, rec, _ = tiny_run
    capped = ScanPointRecorder(voxel_m=0.03, max_points=500)
    capped._kept = rec.points()
    assert len(capped.points()) == 500


def test_load_run_names_a_missing_directory_or_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such run directory"):
        load_run(tmp_path / "nope")
    (tmp_path / "metrics.json").write_text("{}")
    with pytest.raises(FileNotFoundError, match="trajectory.csv"):
        load_run(tmp_path)


def test_world_frame_angles_in_records_agree_with_the_navigation_frame(tiny_run):
    result, _, _ = tiny_run
    r = result.records[0]
    # The start yaw is 0, so the target direction from S (0.5, 2) to G (6.5, 2) is 0.
    assert math.cos(r.target_direction) == pytest.approx(1.0, abs=1e-3)
