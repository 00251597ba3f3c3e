"""Traversability (Eqs. 15–16): the compiled core against the plain NumPy reference, the
grid convention, and argument checks."""

import math

import numpy as np
import pytest

from ptinav import core
from ptinav.core import reference

CELL = 0.08


def random_terrain(rng, rows, cols, fill, offset=0.3):
    """Rough terrain with a slope, a curb-like step, a dip and holes in the seen mask."""
    c = np.arange(cols)[None, :]
    r = np.arange(rows)[:, None]
    e = offset + 0.03 * c * CELL + 0.05 * r * CELL + rng.normal(0.0, 0.01, (rows, cols))
    e = e + 0.12 * (c > cols // 2) - 0.08 * (r > 2 * rows // 3)
    seen = rng.random((rows, cols)) < fill
    e = np.where(seen, e, np.nan)  # unseen cells may hold anything
    return e, seen


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("fill", [1.0, 0.85, 0.62])
@pytest.mark.parametrize("conventional", [False, True])
def test_core_matches_the_numpy_reference_on_random_terrain(seed, fill, conventional):
    rng = np.random.default_rng(seed)
    e, seen = random_terrain(rng, 19, 23, fill)
    yaw = rng.uniform(0.0, 2.0 * math.pi)
    got = core.traversability(e, seen, CELL, yaw, conventional=conventional)
    want = reference.traversability(e, seen, CELL, yaw, conventional=conventional)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    assert np.count_nonzero(~np.isnan(want)) > 20 or fill < 0.7
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-10, equal_nan=True)


def test_core_matches_the_reference_far_above_the_datum_and_with_other_params():
    # Heights 100 m up: the core's moments are taken about the mean height, so nothing
    # cancels; a 5×5 patch and a lower seen fraction exercise the parameters.
    rng = np.random.default_rng(9)
    e, seen = random_terrain(rng, 16, 17, 0.8, offset=100.0)
    params = core.TraversabilityParams(patch_half_size=2, f1=2.0, f2=0.5, min_seen_fraction=0.5)
    got = core.traversability(e, seen, CELL, 0.7, params=params)
    want = reference.traversability(
        e, seen, CELL, 0.7, patch_half_size=2, f1=2.0, f2=0.5, min_seen_fraction=0.5
    )
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-10, equal_nan=True)


def test_fit_plane_matches_the_reference_and_is_exact_on_a_plane():
    rng = np.random.default_rng(4)
    pts = rng.uniform(-1.0, 1.0, (30, 3))
    pts[:, 2] = 0.5 + 0.4 * pts[:, 0] - 1.7 * pts[:, 1]
    n, res = core.fit_plane(pts)
    np.testing.assert_allclose(n, np.array([-0.4, 1.7, 1.0]) / math.sqrt(0.16 + 2.89 + 1.0), atol=1e-12)
    assert res < 1e-25
    pts[:, 2] += rng.normal(0.0, 0.05, 30)
    n, res = core.fit_plane(pts)
    n_ref, res_ref = reference.fit_plane(pts)
    np.testing.assert_allclose(n, n_ref, atol=1e-12)
    assert res == pytest.approx(res_ref, rel=1e-10)
    assert n[2] > 0.0


def test_columns_are_x_and_rows_are_y():
    # A 12° ramp rising along +x only (along the columns). At heading 20° the robot is 20°
    # off the fall line; had rows and columns been swapped, it would be 70° off.
    s = math.radians(12.0)
    e = np.tile(np.tan(s) * CELL * np.arange(15), (15, 1))
    ti = core.traversability(e, np.ones_like(e, bool), CELL, math.radians(20.0))
    delta = math.radians(20.0)
    expected = 3.7 * math.degrees(
        max(math.asin(math.sin(s) * math.sin(delta)), math.atan(math.tan(s) * math.cos(delta)))
    )
    assert ti[7, 7] == pytest.approx(expected, rel=1e-9)
    swapped = 3.7 * math.degrees(
        max(
            math.asin(math.sin(s) * math.sin(math.pi / 2 - delta)),
            math.atan(math.tan(s) * math.cos(math.pi / 2 - delta)),
        )
    )
    # Roll and pitch nearly mirror each other (11.30° against 11.27°), but 0.1 TI is a
    # million times the tolerance above.
    assert abs(expected - swapped) > 0.05


def test_conventional_and_polar_differ_on_a_steep_ramp_off_its_fall_line():
    s = math.radians(16.0)
    e = np.tan(s) * CELL * np.arange(13)[:, None] * np.ones((1, 13))  # fall line +y
    seen = np.ones_like(e, bool)
    along = core.traversability(e, seen, CELL, math.pi / 2)[6, 6]
    across = core.traversability(e, seen, CELL, math.pi / 4)[6, 6]
    conv = core.traversability(e, seen, CELL, math.pi / 4, conventional=True)[6, 6]
    assert along == pytest.approx(3.7 * 16.0, rel=1e-9)
    assert conv == pytest.approx(3.7 * 16.0, rel=1e-9)
    assert across < 0.75 * conv  # 45° off the fall line the robot pitches and rolls ≈ 11.4°


def test_nan_where_the_patch_leaves_the_grid_or_is_too_sparse():
    e = np.zeros((12, 12))
    seen = np.ones_like(e, bool)
    seen[0:9, 0:9] = False
    seen[0:9, 0:9].flat[:48] = True  # 48 of the 81 cells of the patch of (4, 4)
    ti = core.traversability(e, seen, CELL, 0.0)
    assert np.isnan(ti[4, 4])
    assert np.isnan(ti[0, 5]) and np.isnan(ti[11, 11]) and np.isnan(ti[5, 3])
    assert ti[7, 7] == pytest.approx(0.0, abs=1e-9)
    assert core.TraversabilityParams().min_seen_cells == 49


def test_slope_and_roll_pitch_helpers_follow_spec_section_6():
    s = math.radians(10.0)
    n = np.array([-math.sin(s), 0.0, math.cos(s)])
    roll, pitch = core.roll_pitch_on_plane(n, 0.0)
    assert pitch == pytest.approx(-s) and roll == pytest.approx(0.0, abs=1e-15)
    assert core.slope_deg(n, 0.0) == pytest.approx(10.0)
    assert core.slope_deg(n, 1.0, conventional=True) == pytest.approx(10.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(elevation=np.zeros(5)), "elevation"),
        (dict(seen=np.ones((9, 8), bool)), "seen"),
        (dict(seen=np.ones((9, 9), np.float64)), "seen"),
        (dict(cell_size=0.0), "cell_size"),
        (dict(cell_size=float("nan")), "cell_size"),
        (dict(yaw=float("inf")), "yaw"),
        (dict(params="default"), "params"),
    ],
)
def test_bad_arguments_are_value_errors_naming_them(kwargs, match):
    args = dict(elevation=np.zeros((9, 9)), seen=np.ones((9, 9), bool), cell_size=CELL, yaw=0.0)
    params = kwargs.pop("params", None)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        core.traversability(args["elevation"], args["seen"], args["cell_size"], args["yaw"], params=params)


def test_a_seen_cell_without_a_finite_height_is_rejected():
    e = np.zeros((9, 9))
    e[2, 3] = np.nan
    with pytest.raises(ValueError, match="elevation"):
        core.traversability(e, np.ones((9, 9), bool), CELL, 0.0)


@pytest.mark.parametrize(
    "field, value",
    [
        ("patch_half_size", 0),
        ("patch_half_size", 2.5),
        ("f1", -1.0),
        ("f2", float("nan")),
        ("min_seen_fraction", 0.0),
        ("min_seen_fraction", 1.2),
    ],
)
def test_invalid_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        core.TraversabilityParams(**{field: value})


def test_fit_plane_rejects_too_few_or_malformed_points():
    with pytest.raises(ValueError, match="points"):
        core.fit_plane(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="points"):
        core.fit_plane(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="points"):
        core.fit_plane([[0, 0, 0], [1, 0, 0], [0, 1, float("nan")]])
