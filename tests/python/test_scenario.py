"""Scenario files (docs/simulator.md): bundled scenarios, validation errors that name the key, and
round trips between the Python API and TOML."""

import copy
import math

import pytest
from hypothesis import given, settings, strategies as st

from ptinav.sim import (
    Box,
    Bumps,
    Goal,
    Limits,
    Ramp,
    Scenario,
    ScenarioError,
    Start,
    World,
    bundled_scenarios,
    load_scenario,
    scenario_from_dict,
)

BUNDLED = ("boxes", "fig7", "fig8", "indoor", "unreachable")


def minimal() -> dict:
    return {
        "name": "t",
        "world": {"size": [10.0, 8.0], "resolution": 0.02},
        "start": {"xy": [1.0, 1.0], "yaw": 90.0},
        "goal": {"xy": [9.0, 7.0]},
        "limits": {"time": 60.0},
        "features": [
            {"kind": "box", "center": [5.0, 6.0], "size": [10.0, 2.0], "height": 0.12},
            {"kind": "ramp", "center": [3.0, 4.5], "size": [1.44, 1.5], "yaw": 90.0, "rise": 0.12},
            {"kind": "bumps", "center": [5.0, 2.0], "size": [4.0, 2.0], "amplitude": 0.02, "wavelength": 0.8},
        ],
    }


def test_every_bundled_scenario_loads_with_a_time_limit_and_start_and_goal_in_the_world():
    assert set(BUNDLED) <= set(bundled_scenarios())
    for name in BUNDLED:
        scn = load_scenario(name)
        assert scn.name == name
        assert scn.limits.time_s > 0
        assert scn.description
        sx, sy = scn.world.size
        for x, y in (scn.start.xy, scn.goal.xy):
            assert 0 <= x <= sx and 0 <= y <= sy
        assert len(scn.features) >= 1


def test_bundled_scenario_loads_the_same_by_path(tmp_path):
    text = load_scenario("fig7").to_toml()
    path = tmp_path / "copy.toml"
    path.write_text(text)
    assert load_scenario(path) == load_scenario("fig7")
    assert load_scenario(str(path)) == load_scenario("fig7")


def test_fig7_goal_lies_beyond_two_12cm_curbs_and_fig8_ramp_is_too_steep_straight_only():
    fig7 = load_scenario("fig7")
    boxes = [f for f in fig7.features if isinstance(f, Box) and f.height < 1.0]  # not the buildings
    ramps = [f for f in fig7.features if isinstance(f, Ramp)]
    assert sorted(b.height for b in boxes) == [0.12, 0.24]
    assert len(ramps) == 2 and all(r.rise == 0.12 for r in ramps)
    fig8 = load_scenario("fig8")
    main = max((f for f in fig8.features if isinstance(f, Ramp)), key=lambda r: r.size[1])
    # Steeper than the P3-DX's 14° (atan 0.25) straight up, below it 45° off the fall line
    # (heading 45°) with 3° to spare (docs/scenarios.md).
    assert math.degrees(main.slope_rad) == pytest.approx(15.0, abs=0.01)
    assert main.slope_rad > math.atan(0.25)
    assert math.degrees(math.atan(math.tan(main.slope_rad) * math.cos(math.radians(45)))) < 11.0
    assert main.size[1] >= 3.0
    assert fig8.start.yaw_deg == 90.0


def _mutated(path, value):
    d = minimal()
    node = d
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


@pytest.mark.parametrize(
    "path, value, message",
    [
        (("features", 2, "size"), [4.0, -2.0], "features[2].size: must be two positive numbers"),
        (("features", 0, "size"), [1.0], "features[0].size: must be two positive numbers"),
        (("features", 0, "op"), "min", "features[0].op:"),
        (("features", 1, "kind"), "pyramid", "features[1].kind:"),
        (("features", 1, "rise"), KeyError, "features[1].rise: is required"),
        (("features", 0, "height"), "tall", "features[0].height:"),
        (("features", 0, "colour"), "red", "features[0].colour: unknown key"),
        (("features", 2, "wavelength"), 0.0, "features[2].wavelength:"),
        (("features", 0, "reflectivity"), 1.5, "features[0].reflectivity:"),
        (("world", "resolution"), 0.5, "world.resolution:"),
        (("world", "size"), [10.0, float("inf")], "world.size: must be two positive numbers"),
        (("world", "reflectivity"), -0.1, "world.reflectivity:"),
        (("world", "seed"), True, "world.seed:"),
        (("world", "colour"), 1, "world.colour: unknown key"),
        (("start", "xy"), [11.0, 1.0], "start.xy:"),
        (("start", "yaw"), "north", "start.yaw:"),
        (("goal", "tolerance"), 0.0, "goal.tolerance:"),
        (("limits", "time"), -1.0, "limits.time:"),
        (("limits",), KeyError, "limits: is required"),
        (("extra",), 1, "extra: unknown key"),
        (("lidar",), {"range_noise_std_m": -1.0}, "lidar.range_noise_std_m:"),
        (("lidar",), {"beams": 361}, "lidar.beams: unknown key"),
        (("robot",), {"max_step_m": 0.0}, "robot.max_step_m:"),
    ],
)
def test_impossible_values_and_unknown_keys_are_errors_that_name_the_key(path, value, message):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_mutated(path, value))
    assert str(info.value).startswith(message)
    assert isinstance(info.value, ValueError)


def test_the_python_api_validates_too():
    with pytest.raises(ScenarioError, match=r"^size: must be two positive numbers"):
        Box(center=(1.0, 1.0), size=(1.0, 0.0), height=0.1)
    with pytest.raises(ScenarioError, match=r"^op:"):
        Ramp(center=(1.0, 1.0), size=(1.0, 1.0), rise=0.1, op="xor")
    with pytest.raises(ScenarioError, match=r"^goal.xy:"):
        Scenario(
            name="x",
            world=World(size=(5.0, 5.0)),
            start=Start((1.0, 1.0)),
            goal=Goal((6.0, 1.0)),
            limits=Limits(10.0),
        )


def test_a_world_too_large_for_the_raster_is_an_error_naming_size():
    with pytest.raises(ScenarioError, match=r"^world.size: with resolution"):
        scenario_from_dict(_mutated(("world", "size"), [1000.0, 1000.0]))


def test_unknown_name_missing_file_and_broken_toml_are_scenario_errors(tmp_path):
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'; bundled: boxes"):
        load_scenario("nope")
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[world\nsize = 1")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)


def test_name_defaults_to_the_file_stem(tmp_path):
    d = minimal()
    del d["name"]
    scn = scenario_from_dict(d, default_name="mine")
    assert scn.name == "mine"


def test_scenario_built_in_code_round_trips_through_toml(tmp_path):
    scn = Scenario(
        name="api",
        description='quotes " and ünïcode',
        world=World(
            size=(12.0, 9.0),
            resolution=0.01,
            roughness=0.002,
            reflectivity=0.4,
            seed=3,
            roughness_length=0.15,
        ),
        start=Start(xy=(1.0, 2.0), yaw_deg=33.5),
        goal=Goal(xy=(11.0, 8.0), tolerance=0.25),
        limits=Limits(time_s=99.5),
        features=(
            Box(center=(6.0, 8.0), size=(12.0, 2.0), height=0.12, reflectivity=0.6),
            Ramp(center=(3.0, 6.3), size=(1.4, 1.5), rise=0.12, base=0.0, yaw_deg=90.0),
            Bumps(center=(6.0, 3.0), size=(4.0, 3.0), amplitude=0.02, wavelength=0.7, op="add", seed=11),
            Box(center=(8.0, 3.0), size=(1.0, 1.0), height=-0.05, op="set", yaw_deg=12.0),
        ),
        lidar={"range_noise_std_m": 0.005, "quantize_mm": False},
        robot={"max_step_m": 0.02},
    )
    path = scn.save(tmp_path / "api.toml")
    back = load_scenario(path)
    assert back == scn
    assert back.lidar_params().range_noise_std_m == 0.005
    assert back.lidar_params().quantize_mm is False
    assert back.robot_params().max_step_m == 0.02


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenarios_round_trip_through_toml(name):
    import tomllib

    scn = load_scenario(name)
    assert scenario_from_dict(tomllib.loads(scn.to_toml())) == scn
    assert scenario_from_dict(copy.deepcopy(scn.to_dict())) == scn


coord = st.floats(min_value=0.0, max_value=20.0, allow_nan=False)
length = st.floats(min_value=0.01, max_value=10.0, allow_nan=False)
angle = st.floats(min_value=-720.0, max_value=720.0, allow_nan=False)
height = st.floats(min_value=-1.0, max_value=3.0, allow_nan=False)
op = st.sampled_from(["max", "set", "add"])
refl = st.one_of(st.none(), st.floats(min_value=0.0, max_value=1.0))
feature = st.one_of(
    st.builds(
        Box,
        center=st.tuples(coord, coord),
        size=st.tuples(length, length),
        height=height,
        yaw_deg=angle,
        op=op,
        reflectivity=refl,
    ),
    st.builds(
        Ramp,
        center=st.tuples(coord, coord),
        size=st.tuples(length, length),
        rise=height,
        base=height,
        yaw_deg=angle,
        op=op,
        reflectivity=refl,
    ),
    st.builds(
        Bumps,
        center=st.tuples(coord, coord),
        size=st.tuples(length, length),
        amplitude=st.floats(min_value=0.0, max_value=0.1),
        wavelength=length,
        yaw_deg=angle,
        op=op,
        reflectivity=refl,
        seed=st.one_of(st.none(), st.integers(0, 2**31)),
    ),
)


@settings(max_examples=40, deadline=None)
@given(features=st.lists(feature, max_size=5), yaw=angle, seed=st.integers(0, 2**40))
def test_any_valid_scenario_round_trips_through_toml(features, yaw, seed):
    import tomllib

    scn = Scenario(
        name="h",
        world=World(size=(20.0, 20.0), seed=seed),
        start=Start((1.0, 1.0), yaw),
        goal=Goal((19.0, 19.0)),
        limits=Limits(10.0),
        features=tuple(features),
    )
    assert scenario_from_dict(tomllib.loads(scn.to_toml())) == scn
