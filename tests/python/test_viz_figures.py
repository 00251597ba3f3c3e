"""Sim figures (docs/visualisation.md): the Fig. 7 moments found in hand-built cycle records, the
geometry helpers, and the files write_run_figures draws for a short run."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from PIL import Image

from ptinav.core import Pose
from ptinav.sim import scenario_from_dict
from ptinav.sim.results import save_run
from ptinav.sim.run import run_simulation
from ptinav.viz import ScanPointRecorder, save_view_data, write_run_figures
from ptinav.viz.animation import frame_indices
from ptinav.viz.plots import find_avoidance_start, find_winning_valley, footprint, valley_contains

D = math.radians


@dataclass
class Rec:
    """The fields of a CycleRecord the moment finders read."""

    yaw: float
    target_direction: float
    heading_cmd: float
    blocked: tuple = ()
    valleys: tuple = ()
    winning_valley: int = -1
    blocked_sectors: np.ndarray = field(default=None)
    true_pose: Pose = field(default=None)

    def __post_init__(self):
        b = np.zeros(72, bool)
        for k in self.blocked:
            b[k % 72] = True
        self.blocked_sectors = b
        self.true_pose = Pose(0.0, 0.0, 0.0, 0.0, 0.0, self.yaw)


def test_valley_contains_wraps_around_sector_zero():
    assert valley_contains(70, 2, 0, 72) and valley_contains(70, 2, 71, 72) and valley_contains(70, 2, 2, 72)
    assert not valley_contains(70, 2, 3, 72) and not valley_contains(70, 2, 69, 72)
    assert valley_contains(10, 10, 10, 72) and not valley_contains(10, 10, 11, 72)


def test_footprint_of_a_robot_facing_plus_y():
    # P3-DX body 0.455 × 0.381 m, 0.19 m ahead of the axle; yaw 90°: "ahead" is +y.
    fp = footprint(Pose(1.0, 2.0, 0.0, 0.0, 0.0, D(90)), 0.455, 0.381, 0.19)
    np.testing.assert_allclose(fp[0], [1.0 - 0.1905, 2.19], atol=1e-12)  # front left
    np.testing.assert_allclose(fp[2], [1.0 + 0.1905, 2.0 - 0.265], atol=1e-12)  # rear right
    np.testing.assert_allclose(fp[4], fp[0])


def test_avoidance_starts_when_the_target_sector_blocks_while_heading_to_the_goal():
    # Navigation frame turned by 90° in the world: world 90° is sector 0.
    off = D(90)
    recs = [
        Rec(yaw=D(90), target_direction=D(90), heading_cmd=D(90)),  # free
        Rec(yaw=D(130), target_direction=D(90), heading_cmd=D(130), blocked=(0,)),  # turned away: no
        Rec(yaw=D(92), target_direction=D(90), heading_cmd=D(92), blocked=(1,)),  # other sector: no
        Rec(yaw=D(95), target_direction=D(90), heading_cmd=D(60), blocked=(0,)),  # this one
        Rec(yaw=D(90), target_direction=D(90), heading_cmd=D(60), blocked=(0,)),
    ]
    assert find_avoidance_start(recs, off) == 3
    assert find_avoidance_start(recs[:3], off) is None


def test_winning_valley_moment_needs_a_valley_away_from_the_target_and_alignment():
    off = 0.0
    recs = [
        Rec(yaw=D(90), target_direction=D(90), heading_cmd=D(90), blocked=(18,)),
        # valley 0 … 10 (0°–55°) wins, but the robot still faces 80°: not aligned
        Rec(yaw=D(80), target_direction=D(90), heading_cmd=D(40), valleys=((0, 10),), winning_valley=0),
        # winning valley contains the target sector 18: not the moment
        Rec(yaw=D(40), target_direction=D(90), heading_cmd=D(40), valleys=((5, 20),), winning_valley=0),
        # aligned, valley 12 … 16 misses sector 18, but the heading is only 15° from Kt
        Rec(yaw=D(75), target_direction=D(90), heading_cmd=D(75), valleys=((12, 16),), winning_valley=0),
        # aligned (|40° − 45°| ≤ 10°) with a valley 0 … 10 that misses sector 18, 50° away
        Rec(
            yaw=D(45),
            target_direction=D(90),
            heading_cmd=D(40),
            valleys=((30, 40), (0, 10)),
            winning_valley=1,
        ),
    ]
    assert find_winning_valley(recs, off, after=0) == 4
    assert find_winning_valley(recs, off, after=4) is None


def test_frame_indices_are_bounded_even_and_end_at_the_last_cycle():
    assert frame_indices(5, 200).tolist() == [0, 1, 2, 3, 4]
    idx = frame_indices(1000, 200)
    assert len(idx) == 200 and idx[0] == 0 and idx[-1] == 999
    assert np.all(np.diff(idx) >= 4) and np.all(np.diff(idx) <= 6)
    assert frame_indices(0).size == 0


# A street with a 12 cm curb straight ahead and a gap in it: avoidance starts in front
# of the curb.
CURB = {
    "name": "curb-ahead",
    "world": {"size": [8.0, 6.0], "resolution": 0.02, "roughness": 0.002, "reflectivity": 0.4, "seed": 5},
    "start": {"xy": [1.0, 3.0], "yaw": 0.0},
    "goal": {"xy": [7.0, 3.0], "tolerance": 0.3},
    "limits": {"time": 17.0},
    "features": [{"kind": "box", "center": [5.5, 2.0], "size": [1.0, 4.0], "height": 0.12}],
}


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    scn = scenario_from_dict(CURB)
    rec = ScanPointRecorder()
    result = run_simulation(scn, on_scans=rec)
    out = tmp_path_factory.mktemp("figures")
    save_run(result, out)
    save_view_data(result, out, rec)
    notes = []
    written = write_run_figures(result, out, animation=True, cloud=False, log=notes.append)
    return result, out, written, notes


def test_write_run_figures_draws_terrain_maps_and_animation(figures):
    result, out, written, notes = figures
    names = {p.name for p in written}
    assert {"terrain.png", "maps.png", "animation.gif"} <= names
    for name in ("terrain.png", "maps.png"):
        with Image.open(out / name) as im:
            assert im.format == "PNG" and im.width > 400 and im.height > 300
            # not blank: many distinct colours
            small = np.asarray(im.convert("RGB").resize((100, 80))).reshape(-1, 3)
            assert len(np.unique(small, axis=0)) > 50
    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames == min(len(result.records), 200)
    assert all("skipped" in n for n in notes)


def test_histograms_are_drawn_exactly_when_their_moments_exist(figures):
    result, out, written, notes = figures
    names = {p.name for p in written}
    # A 12 cm curb straight ahead raises a PTI hill over the target direction (paper §7.1, Fig. 7b).
    ia = find_avoidance_start(result.records, result.nav_yaw_offset)
    assert ia is not None and "histogram_avoidance.png" in names
    r = result.records[ia]
    assert r.true_pose.x < 4.9  # still on the street, before the curb at x = 5
    with Image.open(out / "histogram_avoidance.png") as im:
        assert im.width > 400
    iv = find_winning_valley(result.records, result.nav_yaw_offset, ia)
    assert ("histogram_valley.png" in names) == (iv is not None)
    if iv is None:
        assert any("histogram_valley.png skipped" in n for n in notes)


def test_no_animation_when_asked(figures, tmp_path):
    result, _, _, _ = figures
    written = write_run_figures(result, tmp_path, animation=False, cloud=True, log=lambda s: None)
    assert not (tmp_path / "animation.gif").exists()
    # No points.npz here: the cloud is skipped with a note, never a traceback.
    notes = []
    write_run_figures(result, tmp_path, animation=False, cloud=True, log=notes.append)
    assert any(n.startswith("cloud.png skipped") for n in notes)
    assert all(p.exists() for p in written)
