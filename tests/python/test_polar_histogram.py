"""PTI histogram (Eqs. 17–20): the compiled core against the NumPy reference, the sector
convention, the window decision and argument checks."""

import math

import numpy as np
import pytest

from ptinav import _core, core
from ptinav.core import reference

CELL = 0.08


def terrain(rng, g, fill, steep=False):
    c = np.arange(g)[None, :]
    r = np.arange(g)[:, None]
    slope = 0.25 if steep else 0.05
    e = 0.2 + slope * CELL * (c + 0.5 * r) + rng.normal(0.0, 0.004, (g, g))
    e = e + 0.12 * ((c - g // 2) ** 2 + (r - g // 3) ** 2 < 9)  # a box obstacle
    seen = rng.random((g, g)) < fill
    return np.where(seen, e, np.nan), seen


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("fill", [1.0, 0.75])
@pytest.mark.parametrize("conventional", [False, True])
@pytest.mark.parametrize("unknown_ti, equalize", [(0.0, False), (2.5, True)])
def test_core_matches_the_numpy_reference_on_a_small_window(seed, fill, conventional, unknown_ti, equalize):
    rng = np.random.default_rng(seed)
    e, seen = terrain(rng, 23, fill, steep=seed == 1)
    params = core.PolarHistogramParams(window_size=15, unknown_ti=unknown_ti, equalize_sectors=equalize)
    got = core.polar_histogram(e, seen, CELL, conventional=conventional, params=params)
    want = reference.polar_histogram(
        e,
        seen,
        CELL,
        conventional=conventional,
        window_size=15,
        unknown_ti=unknown_ti,
        equalize_sectors=equalize,
    )
    assert got.shape == (72,)
    assert want.max() > 0.0
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_core_matches_the_reference_on_the_default_window():
    rng = np.random.default_rng(5)
    e, seen = terrain(rng, 63, 0.8)
    np.testing.assert_allclose(
        core.polar_histogram(e, seen, CELL), reference.polar_histogram(e, seen, CELL), rtol=1e-9, atol=1e-9
    )


def test_sector_k_covers_bearings_from_k_times_5_degrees_counter_clockwise_from_x():
    ph = core.PolarHistogram()
    ti = np.zeros((55, 55))
    ti[27 + 3, 27 + 5] = 1.0  # row +3 is +y, column +5 is +x: bearing 30.96°, sector 6
    ti[27 + 5, 27 - 3] = 2.0  # (x, y) = (−3, 5): bearing 120.96°, sector 24
    h = ph.accumulate(ti, CELL)
    d_max = 27 * math.sqrt(2.0) * CELL
    expected = np.zeros(72)
    expected[6] = 1.0 * (d_max - math.sqrt(34.0) * CELL)
    expected[24] = 4.0 * (d_max - math.sqrt(34.0) * CELL)
    np.testing.assert_allclose(h, expected, rtol=1e-12, atol=1e-15)
    assert ph.sector_table[27, 27] == -1
    assert ph.sector_table[27, 40] == 0 and ph.sector_table[40, 27] == 18 and ph.sector_table[20, 20] == 45


def test_each_cell_is_evaluated_at_its_sectors_heading_which_makes_it_polar():
    # 16° ramp with fall line +y: the sectors along the fall line read the full slope, the
    # sectors 45° off it much less; with the conventional TI they all read the same.
    s = math.radians(16.0)
    e = np.tan(s) * CELL * np.arange(63)[:, None] * np.ones((1, 63))
    seen = np.ones_like(e, bool)
    params = core.PolarHistogramParams(equalize_sectors=True)
    polar = core.polar_histogram(e, seen, CELL, params=params)
    conv = core.polar_histogram(e, seen, CELL, conventional=True, params=params)
    np.testing.assert_allclose(conv, conv.mean(), rtol=1e-9)
    assert polar[18] == pytest.approx(conv[18], rel=1e-9)
    assert polar[9] < 0.6 * conv[9]
    assert polar[27] < 0.6 * conv[27]


def test_reusable_object_exposes_its_tables_and_last_window():
    ph = core.PolarHistogram(core.PolarHistogramParams(window_size=21))
    assert ph.params.grid_size == 29
    rng = np.random.default_rng(2)
    e, seen = terrain(rng, 29, 0.9)
    h = ph.compute(e, seen, CELL)
    assert ph.window_ti.shape == (21, 21) and np.isnan(ph.window_ti[10, 10])
    np.testing.assert_allclose(ph.accumulate(ph.window_ti, CELL), h, rtol=1e-12)
    assert ph.weight_table_cells[0, 0] == pytest.approx(0.0, abs=1e-12)
    assert ph.sector_heading(18) == pytest.approx(math.pi / 2)
    np.testing.assert_array_equal(ph.sector_scale, np.ones(72))


@pytest.mark.parametrize(
    "shape, match", [((53, 53), "smaller than the window"), ((64, 64), "odd"), ((63, 65), "square")]
)
def test_grids_that_cannot_be_centred_are_value_errors(shape, match):
    with pytest.raises(ValueError, match=match):
        core.polar_histogram(np.zeros(shape), np.ones(shape, bool), CELL)


@pytest.mark.parametrize(
    "field, value",
    [
        ("window_size", 54),
        ("window_size", 1),
        ("sectors", 0),
        ("unknown_ti", -1.0),
        ("equalize_sectors", "yes"),
        ("traversability", None),
        ("pool_sectors", 36),
        ("pool_sectors", -1),
        ("known_weight_floor", 0.0),
        ("known_weight_floor", 1.5),
    ],
)
def test_invalid_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        core.PolarHistogramParams(**{field: value})


def test_accumulate_checks_its_window_shape():
    with pytest.raises(ValueError, match="ti_window"):
        core.PolarHistogram().accumulate(np.zeros((54, 55)), CELL)


def test_python_and_cpp_defaults_are_the_same_and_the_navigator_pools_and_floors():
    native = core.PolarHistogramParams()._native()
    cpp = _core._PolarHistogramParams()
    for name in (
        "window_size",
        "sectors",
        "unknown_ti",
        "equalize_sectors",
        "pool_sectors",
        "known_weight_floor",
    ):
        assert getattr(native, name) == getattr(cpp, name), name
    nav_cpp = _core._NavigationParams().histogram
    nav_py = core.NavigationParams().histogram
    assert (nav_py.equalize_sectors, nav_py.pool_sectors, nav_py.known_weight_floor) == (True, 1, 0.25)
    for name in ("equalize_sectors", "pool_sectors", "known_weight_floor"):
        assert getattr(nav_cpp, name) == getattr(nav_py, name), name


def test_a_sector_seen_in_part_reads_its_seen_part_with_the_known_weight_floor():
    # Uniform TI 3 known within 1 m of the RGC, unknown beyond: with f = 0.25 every sector
    # whose known cells hold a quarter of its weight reads the full window's 9·W̄·cs.
    ph1 = core.PolarHistogram(core.PolarHistogramParams(equalize_sectors=True))
    ph = core.PolarHistogram(core.PolarHistogramParams(equalize_sectors=True, known_weight_floor=0.25))
    r, c = np.mgrid[0:55, 0:55]
    ti = np.where(np.hypot(r - 27, c - 27) <= 12.5, 3.0, np.nan)
    h1, h = ph1.accumulate(ti, CELL), ph.accumulate(ti, CELL)
    sec, w = ph.sector_table, ph.weight_table_cells
    wk = np.array([w[sec == k].sum() for k in range(72)])
    kk = np.array([w[(sec == k) & ~np.isnan(ti)].sum() for k in range(72)])
    full = 9.0 * wk.mean() * CELL
    np.testing.assert_allclose(h, full * np.minimum(1.0, kk / (0.25 * wk)), rtol=1e-9)
    np.testing.assert_allclose(h1, full * kk / wk, rtol=1e-9)
