"""Python face of the extended terrain map (Eqs. 12–14, docs/terrain-map.md): values derived by hand,
argument checks, and property tests on arbitrary input."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ptinav.core import (
    MountParams,
    Pose,
    RegistrationStats,
    TerrainMap,
    TerrainMapParams,
    motion_continuity_bound,
    scan_to_points,
)

GROUND = -0.0975  # flat ground in n: the body origin is the axle, 97.5 mm up (docs/conventions.md)


def flat_ranges(bearings, mount=MountParams()):
    """Ranges to flat ground z = GROUND for a level robot at z = 0."""
    a = mount.tilt_rad
    z_receiver = mount.bracket_z_m - math.sin(a) * mount.receiver_x_m + math.cos(a) * mount.receiver_z_m
    return (z_receiver - GROUND) / (math.sin(a) * np.cos(bearings))


BEARINGS = np.radians(np.arange(-75.0, 76.0))


def test_flat_ground_scan_lands_at_the_analytic_height():
    m = TerrainMap()
    pose = Pose(x=-3.0, y=1.5, yaw=2.0)
    ranges = flat_ranges(BEARINGS)
    stats = m.register_scan(ranges, BEARINGS, pose)
    assert isinstance(stats, RegistrationStats)
    assert stats.returns_registered == 151 and stats.inconsistent_hits == 0
    pts = scan_to_points(ranges, BEARINGS, pose)
    assert np.allclose(pts[:, 2], GROUND, atol=1e-12)
    for x, y, _ in pts:
        i, j = m.cell_of(x, y)
        assert m.elevation_at(i, j) == pytest.approx(GROUND, abs=1e-7)
    cells = m.seen_cells()
    assert len(cells) == stats.new_cells == m.seen_cell_count
    assert int(cells.certainty.astype(int).sum()) == 3 * 151
    assert cells.certainty.dtype == np.uint8
    assert m.last_changed_cells().shape == (len(cells), 2)


def test_repeated_hits_raise_certainty_by_three_until_255():
    m = TerrainMap()
    for k in range(1, 90):
        m.register_point(0.01, 0.01, 0.5, 0.0)
        assert m.certainty_at(0, 0) == min(255, 3 * k)


def test_a_violating_return_keeps_certainty_but_raises_elevation():
    m = TerrainMap()
    m.register_point(0.01, 0.01, 0.0, 0.02)
    m.register_point(0.01, 0.01, 0.1, 0.02)
    assert m.certainty_at(0, 0) == 3
    assert m.elevation_at(0, 0) == pytest.approx(0.1, abs=1e-7)


def test_motion_continuity_bound_of_a_forward_step():
    mt = MountParams()
    dz = motion_continuity_bound(2.0, 0.3, Pose(x=0.05), Pose(), mt, 0.032)
    expected = 0.05 * math.tan(mt.tilt_rad) + math.sin(mt.tilt_rad) * math.cos(0.3) * 0.032
    assert dz == pytest.approx(expected, abs=1e-15)


def test_window_rows_go_with_y_and_columns_with_x():
    m = TerrainMap()
    cs = m.params.cell_size_m
    m.register_point((-10 + 2 + 0.5) * cs, (7 - 3 + 0.5) * cs, 0.4, 0.0)
    h, seen, c = m.extract_window(-10, 7, 9, with_certainty=True)
    assert h.shape == seen.shape == c.shape == (9, 9)
    assert seen.dtype == np.bool_ and h.dtype == np.float64 and c.dtype == np.uint8
    assert np.argwhere(seen).tolist() == [[1, 6]]  # row 1 = y + (−3 + 4), col 6 = x + (2 + 4)
    assert h[1, 6] == pytest.approx(0.4, abs=1e-7)
    assert np.count_nonzero(h) == 1 and c[1, 6] == 3


def test_negative_coordinates_use_floor_division():
    m = TerrainMap()
    assert m.cell_of(-0.01, -0.08) == (-1, -1)
    assert m.cell_of(-0.0800001, 0.0) == (-2, 0)
    assert m.cell_center(-1, -1) == pytest.approx((-0.04, -0.04))
    m.register_point(-0.01, -5.13, 0.3, 0.0)
    assert m.elevation_at(-1, -65) == pytest.approx(0.3, abs=1e-7)
    assert m.tile_count == 1 and m.memory_bytes > 64 * 64 * 5


def test_the_filter_removes_an_isolated_spike():
    m = TerrainMap()
    for i in (-1, 0, 1):
        for j in (-1, 0, 1):
            if (i, j) != (0, 0):
                for _ in range(10):
                    m.register_point((i + 0.5) * 0.08, (j + 0.5) * 0.08, 0.0, 0.01)
    m.register_point(0.04, 0.04, 0.3, 0.0)
    assert m.filter_cells([[0, 0]]) == 1
    assert not m.seen(0, 0)
    off = TerrainMap(TerrainMapParams(filter_enabled=False))
    assert off.params.filter_enabled is False


def test_invalid_returns_are_skipped_and_counted():
    m = TerrainMap()
    ranges = np.array([2.0, np.nan, -1.0, np.inf, 3.0])
    keep = np.array([True, True, True, True, False])
    s = m.register_scan(ranges, np.zeros(5), Pose(), keep=keep)
    assert (s.returns_registered, s.returns_invalid, s.returns_masked) == (1, 3, 1)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda m: m.register_scan(np.ones((2, 2)), np.zeros(2), Pose()), "ranges"),
        (lambda m: m.register_scan(np.ones(3), np.zeros(2), Pose()), "bearings"),
        (lambda m: m.register_scan(np.ones(3), np.zeros(3), Pose(), keep=[True]), "keep"),
        (lambda m: m.register_scan(np.ones(3), np.zeros(3), Pose(yaw=math.nan)), "pose.yaw"),
        (lambda m: m.register_scan(np.ones(3), np.zeros(3), Pose(), Pose(x=math.inf)), "previous_pose.x"),
        (lambda m: m.register_scan(np.ones(3), np.zeros(3), (0, 0, 0)), "pose"),
        (lambda m: m.register_scan(["a"], [0.0], Pose()), "ranges"),
        (lambda m: m.extract_window(0, 0, 8), "size"),
        (lambda m: m.extract_window(0.5, 0, 9), "center_i"),
        (lambda m: m.extract_window(0, 2**31, 9), "center_j"),
        (lambda m: m.cell_of(math.nan, 0.0), "x"),
        (lambda m: m.cell_of(0.0, 1e300), "beyond"),
        (lambda m: m.elevation_at(True, 0), "i"),
        (lambda m: m.filter_cells([1, 2, 3]), "cells"),
        (lambda m: m.register_point("x", 0, 0, 0), "x"),
    ],
)
def test_bad_arguments_are_value_errors_naming_them(call, match):
    with pytest.raises(ValueError, match=match):
        call(TerrainMap())


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"cell_size_m": 0.0}, "cell_size_m"),
        ({"certainty_increment": 0}, "certainty_increment"),
        ({"certainty_increment": 2.5}, "certainty_increment"),
        ({"tile_size_cells": 48}, "tile_size_cells"),
        ({"range_error_m": -0.1}, "range_error_m"),
        ({"filter_enabled": "yes"}, "filter_enabled"),
        ({"filter_min_neighbours": 9}, "filter_min_neighbours"),
        ({"filter_height_m": math.nan}, "filter_height_m"),
    ],
)
def test_impossible_parameters_are_value_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TerrainMapParams(**kwargs)


# --- properties on arbitrary input ------------------------------------------------

# anything in the core's valid range (docs/terrain-map.md: |coordinates|, ranges ≤ 1e6 m,
# |angles| ≤ 1e6 rad), NaN and infinities (skipped returns) included
any_float = st.one_of(st.floats(-1e6, 1e6), st.sampled_from([math.nan, math.inf, -math.inf]))
finite = st.floats(-1e6, 1e6)
small = st.floats(-20.0, 20.0)
angle = st.floats(-7.0, 7.0)
poses = st.builds(Pose, x=small, y=small, z=st.floats(-1.0, 1.0), roll=angle, pitch=angle, yaw=angle)
wild_poses = st.builds(Pose, x=finite, y=finite, z=finite, roll=finite, pitch=finite, yaw=finite)


def snapshot(m):
    c = m.seen_cells()
    return {(int(i), int(j)): (float(h), int(k)) for i, j, h, k in zip(c.i, c.j, c.elevation, c.certainty)}


@settings(max_examples=60, deadline=None)
@given(
    scans=st.lists(
        st.tuples(
            st.lists(st.one_of(any_float, st.floats(0.05, 8.0)), min_size=0, max_size=40),
            st.one_of(poses, wild_poses),
        ),
        min_size=1,
        max_size=6,
    )
)
def test_certainty_moves_by_multiples_of_a_and_stays_in_a_byte(scans):
    m = TerrainMap()
    previous = None
    before = {}
    for ranges, pose in scans:
        bearings = np.linspace(-1.3, 1.3, len(ranges)) if ranges else np.zeros(0)
        s = m.register_scan(np.array(ranges, dtype=float), bearings, pose, previous)
        assert s.returns_registered + s.returns_invalid + s.returns_masked == s.returns_total
        after = snapshot(m)
        for cell, (h, c) in after.items():
            assert 1 <= c <= 255 and c % 3 == 0
            if cell in before:
                h0, c0 = before[cell]
                assert c >= c0  # only a filter reset lowers c, and then the cell is gone
                assert h >= h0  # Eq. 14 never lowers h of a cell that stays seen
        removed = [cell for cell in before if cell not in after]
        assert len(removed) <= s.cells_removed
        before = after
        previous = pose


@settings(max_examples=40, deadline=None)
@given(
    field=st.sampled_from(["x", "y", "z", "roll", "pitch", "yaw"]),
    bad=st.sampled_from([math.nan, math.inf, -math.inf]),
)
def test_non_finite_poses_are_rejected(field, bad):
    m = TerrainMap()
    kwargs = {field: bad}
    with pytest.raises(ValueError, match=f"pose.{field}"):
        m.register_scan(flat_ranges(BEARINGS), BEARINGS, Pose(**kwargs))
    assert m.tile_count == 0
