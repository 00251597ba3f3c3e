"""Terrain rasterisation: feature heights and ops at known points, materials, seeded
roughness and bumps, bilinear queries, and the random urban generator."""

import math

import numpy as np
import pytest

from ptinav.sim import (
    Box,
    Bumps,
    Goal,
    Limits,
    P3dxModel,
    Ramp,
    Scenario,
    Start,
    Terrain,
    World,
    generate_urban_scenario,
    load_scenario,
    rasterize,
)


def world_with(*features, size=(6.0, 4.0), res=0.02, **world):
    return Scenario(
        name="t",
        world=World(size=size, resolution=res, **world),
        start=Start((0.5, 0.5)),
        goal=Goal((5.5, 3.5)),
        limits=Limits(10.0),
        features=tuple(features),
    )


def test_raster_covers_the_world_with_nodes_at_multiples_of_the_resolution():
    t = Terrain.from_scenario(world_with(size=(6.0, 4.0), res=0.02))
    assert t.shape == (201, 301)
    assert t.extent_m == pytest.approx((6.0, 4.0))


def test_box_raises_its_rectangle_and_nothing_else():
    t = Terrain.from_scenario(world_with(Box(center=(3.0, 2.0), size=(1.0, 0.6), height=0.12)))
    assert t.height(3.0, 2.0) == pytest.approx(0.12)
    assert t.height(2.52, 1.72) == pytest.approx(0.12)  # inside, near a corner
    assert t.height(2.4, 2.0) == pytest.approx(0.0)  # beyond the end
    assert t.height(3.0, 2.4) == pytest.approx(0.0)  # beyond the side
    # On the bilinear face between the last inside node (x = 3.5) and the next one.
    assert t.height(3.51, 2.0) == pytest.approx(0.06)


def test_yaw_rotates_a_box_about_its_centre():
    # A 2 × 0.2 m bar rotated by 45°: (3.5, 2.5) lies on its axis, (3.5, 1.5) across it.
    t = Terrain.from_scenario(world_with(Box(center=(3.0, 2.0), size=(2.0, 0.2), height=0.3, yaw_deg=45.0)))
    assert t.height(3.5, 2.5) == pytest.approx(0.3)
    assert t.height(3.5, 1.5) == pytest.approx(0.0)
    assert t.height(2.4, 1.4) == pytest.approx(0.3)


def test_ramp_rises_linearly_along_its_own_x_turned_by_yaw():
    ramp = Ramp(center=(3.0, 2.0), size=(2.0, 1.0), rise=0.2, base=0.05, yaw_deg=90.0)
    t = Terrain.from_scenario(world_with(ramp))
    # Uphill is +y: low end at y = 1, high end at y = 3.
    assert t.height(3.0, 1.0) == pytest.approx(0.05)
    assert t.height(3.0, 2.0) == pytest.approx(0.15)
    assert t.height(3.0, 2.5) == pytest.approx(0.2)
    assert t.height(3.0, 3.0) == pytest.approx(0.25)
    assert t.height(3.2, 1.5) == pytest.approx(t.height(2.8, 1.5))  # level across
    assert ramp.slope_rad == pytest.approx(math.atan(0.1))


def test_ops_max_set_and_add_combine_in_order():
    base = Box(center=(3.0, 2.0), size=(4.0, 2.0), height=0.2)
    lower = Box(center=(2.0, 2.0), size=(0.4, 0.4), height=0.1)  # max: no effect
    carve = Box(center=(3.0, 2.0), size=(0.4, 0.4), height=-0.1, op="set")  # a depression
    stack = Box(center=(4.0, 2.0), size=(0.4, 0.4), height=0.05, op="add")  # on top
    t = Terrain.from_scenario(world_with(base, lower, carve, stack))
    assert t.height(2.0, 2.0) == pytest.approx(0.2)
    assert t.height(3.0, 2.0) == pytest.approx(-0.1)
    assert t.height(4.0, 2.0) == pytest.approx(0.25)
    # Order matters: a later "max" box over the carved hole fills it again.
    t2 = Terrain.from_scenario(world_with(base, carve, Box(center=(3.0, 2.0), size=(0.2, 0.2), height=0.2)))
    assert t2.height(3.0, 2.0) == pytest.approx(0.2)
    assert t2.height(3.15, 2.0) == pytest.approx(-0.1)


def test_a_feature_gives_its_material_only_where_it_forms_the_surface():
    high = Box(center=(3.0, 2.0), size=(2.0, 2.0), height=0.3, reflectivity=0.9)
    hidden = Box(center=(3.0, 2.0), size=(1.0, 1.0), height=0.1, reflectivity=0.1)  # max: below
    t = Terrain.from_scenario(world_with(high, hidden, reflectivity=0.4))
    assert t.reflectivity_at(3.0, 2.0) == pytest.approx(0.9)
    assert t.reflectivity_at(0.5, 0.5) == pytest.approx(0.4)
    painted = Box(center=(3.0, 2.0), size=(1.0, 1.0), height=0.0, op="add", reflectivity=0.1)
    t2 = Terrain.from_scenario(world_with(high, painted))
    assert t2.reflectivity_at(3.0, 2.0) == pytest.approx(0.1)
    assert t2.height(3.0, 2.0) == pytest.approx(0.3)


def test_bumps_stay_within_amplitude_vanish_at_their_border_and_are_seeded():
    bumps = Bumps(center=(3.0, 2.0), size=(4.0, 3.0), amplitude=0.03, wavelength=0.6)
    h1, _ = rasterize(world_with(bumps, seed=1))
    h2, _ = rasterize(world_with(bumps, seed=1))
    h3, _ = rasterize(world_with(bumps, seed=2))
    assert np.array_equal(h1, h2)
    assert not np.array_equal(h1, h3)
    assert h1.min() >= 0.0 and h1.max() <= 0.03
    assert h1.max() > 0.015  # they are really there
    t = Terrain(h1, np.full(h1.shape, 0.5), 0.02)
    for x, y in ((1.0, 2.0), (5.0, 2.0), (3.0, 0.5), (3.0, 3.5)):  # on the rectangle's border
        assert t.height(x, y) == pytest.approx(0.0, abs=1e-12)
    # An explicit seed overrides the world's.
    own = Bumps(center=(3.0, 2.0), size=(4.0, 3.0), amplitude=0.03, wavelength=0.6, seed=5)
    assert np.array_equal(rasterize(world_with(own, seed=1))[0], rasterize(world_with(own, seed=2))[0])


def test_roughness_has_the_requested_deviation_is_correlated_and_seeded():
    h1, _ = rasterize(world_with(roughness=0.003, seed=4))
    h2, _ = rasterize(world_with(roughness=0.003, seed=4))
    h3, _ = rasterize(world_with(roughness=0.003, seed=5))
    assert np.array_equal(h1, h2)
    assert not np.array_equal(h1, h3)
    assert h1.std() == pytest.approx(0.003, rel=1e-9)
    # Correlation length 0.1 m: neighbours 2 cm apart are strongly correlated, points 1 m
    # apart are not.
    a = h1 - h1.mean()
    near = np.mean(a[:, :-1] * a[:, 1:]) / a.var()
    far = np.mean(a[:, :-50] * a[:, 50:]) / a.var()
    assert near > 0.8
    assert abs(far) < 0.1


def test_height_queries_are_bilinear_nan_outside_and_clamped_on_request():
    h = np.array([[0.0, 1.0], [2.0, 4.0]])
    t = Terrain(h, np.full((2, 2), 0.5), 0.5)
    assert t.height(0.25, 0.25) == pytest.approx((0 + 1 + 2 + 4) / 4)
    assert t.height(0.5, 0.0) == pytest.approx(1.0)
    assert np.isnan(t.height(-0.01, 0.2))
    assert t.height(-1.0, 0.0, clamp=True) == pytest.approx(0.0)
    xs = np.array([0.0, 0.5, 0.6])
    assert np.allclose(t.height(xs, np.zeros(3)), [0.0, 1.0, np.nan], equal_nan=True)
    n = t.normal(0.1, 0.1)
    assert n[2] > 0 and np.linalg.norm(n) == pytest.approx(1.0)


def test_bad_rasters_are_value_errors_naming_the_argument():
    with pytest.raises(ValueError, match="heights"):
        Terrain(np.zeros(5), np.zeros(5), 0.02)
    with pytest.raises(ValueError, match="reflectivity"):
        Terrain(np.zeros((3, 3)), np.zeros((3, 2)), 0.02)
    with pytest.raises(ValueError, match="reflectivity"):
        Terrain(np.zeros((3, 3)), np.full((3, 3), 2.0), 0.02)
    with pytest.raises(ValueError, match="heights"):
        Terrain(np.full((3, 3), np.nan), np.zeros((3, 3)), 0.02)
    with pytest.raises(ValueError, match="resolution_m"):
        Terrain(np.zeros((3, 3)), np.zeros((3, 3)), 0.0)


def test_fig7_has_12cm_curbs_where_its_description_says():
    t = Terrain.from_scenario(load_scenario("fig7"))
    street, sidewalk, plaza = t.height(8.0, 5.5), t.height(8.0, 7.0), t.height(8.0, 13.0)
    assert sidewalk - street == pytest.approx(0.12, abs=0.015)
    assert plaza - sidewalk == pytest.approx(0.12, abs=0.015)
    # Ramp 1 climbs from the street to the sidewalk at x = 10.2 (y 4.56 … 6.0).
    assert t.height(10.2, 5.0) == pytest.approx(t.height(10.2, 4.8) + 0.2 * 0.12 / 1.44, abs=0.01)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_urban_terrain_is_seeded_and_keeps_its_rules(seed):
    a = generate_urban_scenario(seed)
    assert a == generate_urban_scenario(seed)
    assert a != generate_urban_scenario(seed + 100)
    boxes = [f for f in a.features if isinstance(f, Box)]
    sidewalks = [b for b in boxes if min(b.size) >= 2.0]
    ramps = [f for f in a.features if isinstance(f, Ramp)]
    assert 1 <= len(sidewalks) <= 2
    for s in sidewalks:
        assert 0.08 <= s.height <= 0.20
    curbs = {s.height for s in sidewalks}
    assert ramps and all(r.rise in curbs and r.base == 0.0 for r in ramps)
    for r in ramps:
        assert 1.0 / 14.0 - 1e-9 <= r.rise / r.size[0] <= 1.0 / 10.0 + 1e-9
    t = Terrain.from_scenario(a)
    top = sidewalks[0]
    assert t.height(*a.goal.xy) == pytest.approx(top.height, abs=0.015)  # the goal is up on the sidewalk
    assert abs(t.height(*a.start.xy)) < 0.04  # the start is on the street
    P3dxModel.from_scenario(t, a, seed=0)  # and the robot fits there


def test_urban_generator_rejects_a_world_too_small():
    with pytest.raises(ValueError, match="size"):
        generate_urban_scenario(0, size=(8.0, 8.0))
