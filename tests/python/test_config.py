"""Robot configuration: defaults from the dataclasses, TOML round trip, errors that name
the key, and the limits bounding every command."""

import dataclasses
import math
import re

import pytest
from hypothesis import given, settings, strategies as st

from ptinav.cli import main
from ptinav.config import SECTIONS, Config, ConfigError, config_from_dict, config_from_toml, load_config
from ptinav.core import NavigationParams
from ptinav.nav import CommandLimiter, LoopParams, RobotLimits, WatchdogParams


def _tables_of(obj, into):
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            into.setdefault(f.name, v)
            _tables_of(v, into)
    return into


def test_defaults_are_the_dataclasses_defaults():
    cfg = Config()
    assert cfg.navigation_params() == NavigationParams()
    assert cfg.robot_limits() == RobotLimits()
    assert cfg.watchdog_params() == WatchdogParams()
    assert cfg.loop_params() == LoopParams()
    # the navigator's own default differs from PolarHistogramParams' and must win
    assert cfg.histogram.equalize_sectors is NavigationParams().histogram.equalize_sectors


def test_every_algorithm_parameter_has_a_key():
    tables = _tables_of(NavigationParams(), {"navigation": NavigationParams()})
    for name, group in tables.items():
        keys = set(SECTIONS[name].model_fields)
        scalars = {
            f.name for f in dataclasses.fields(group) if not dataclasses.is_dataclass(getattr(group, f.name))
        }
        assert keys == scalars, name


def test_printed_defaults_read_back_equal():
    text = Config().to_toml()
    assert config_from_toml(text) == Config()
    assert config_from_toml(Config().to_toml(comments=False)) == Config()


def test_print_config_writes_the_defaults(capsys):
    assert main(["run", "--print-config"]) == 0
    out = capsys.readouterr().out
    assert config_from_toml(out, "stdout") == Config()
    assert "[steering]" in out and "max_speed_mps = 0.4" in out


def test_the_scan_period_is_a_key_of_the_scan_table():
    text = Config().to_toml()
    assert "scan_period_s = 0.013333333333333334" in text.split("[scan]")[1].split("\n[")[0]
    cfg = config_from_toml("[scan]\nscan_period_s = 0.013333333333333334\n")
    assert cfg.navigation_params().scan.scan_period_s == 1.0 / 75.0


def test_print_config_shows_a_loaded_file_over_the_defaults(tmp_path, capsys):
    p = tmp_path / "robot.toml"
    p.write_text('[lms]\nport = "/dev/ptinav-lms"\n[steering]\nmax_speed_mps = 0.25\n')
    assert main(["run", "--config", str(p), "--print-config"]) == 0
    cfg = config_from_toml(capsys.readouterr().out)
    assert cfg.lms.port == "/dev/ptinav-lms"
    assert cfg.navigation_params().steering.max_speed_mps == 0.25
    assert cfg.gyro == Config().gyro


finite = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None)
@given(
    v=st.floats(1e-6, 2.2),
    a=st.floats(1e-6, 20.0),
    tol=finite,
    cell=st.floats(0.01, 0.5),
    tilt=st.floats(0.01, 1.5),
)
def test_any_valid_values_round_trip_exactly(v, a, tol, cell, tilt):
    cfg = Config().replace(
        limits={"max_speed_mps": v, "max_accel_mps2": a},
        steering={"goal_tolerance_m": tol},
        map={"cell_size_m": cell},
        mount={"tilt_rad": tilt},
        lms={"port": "/dev/ttyUSB7"},
    )
    back = config_from_toml(cfg.to_toml())
    assert back == cfg
    assert back.robot_limits().max_speed_mps == v  # bit for bit
    assert back.navigation_params().mount.tilt_rad == tilt


def test_keys_left_out_keep_their_defaults():
    cfg = config_from_toml('[robot]\nport = "socket://127.0.0.1:8101"\n')
    assert cfg.robot.port == "socket://127.0.0.1:8101"
    assert cfg.robot.baud == 115200
    assert cfg.lms.baud == 500000
    assert cfg.gyro.baud == 38400


@pytest.mark.parametrize(
    "text, message",
    [
        ("[steering]\nmax_speedd = 1.0\n", "robot.toml: steering.max_speedd: unknown key"),
        ("[bogus]\nx = 1\n", "robot.toml: bogus: unknown table"),
        ("top = 1\n", "robot.toml: top: unknown table"),
        ("[lms]\nspeed = 9600\n", "robot.toml: lms.speed: unknown key"),
    ],
)
def test_unknown_keys_are_errors_naming_the_key(text, message):
    with pytest.raises(ConfigError) as err:
        config_from_toml(text, "robot.toml")
    assert str(err.value).startswith(message)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "text, key",
    [
        ("[steering]\nmax_speed_mps = -1.0\n", "steering.max_speed_mps"),
        ("[steering]\nmax_speed_mps = 0\n", "steering.max_speed_mps"),
        ("[limits]\nmax_speed_mps = 0.0\n", "limits.max_speed_mps"),
        ("[limits]\nmax_turn_rate_radps = nan\n", "limits.max_turn_rate_radps"),
        ("[limits]\nmax_accel_mps2 = true\n", "limits.max_accel_mps2"),
        ("[watchdog]\nscan_timeout_s = -0.2\n", "watchdog.scan_timeout_s"),
        ("[map]\ntile_size_cells = 3\n", "map.tile_size_cells"),
        ("[map]\ntile_size_cells = 2.5\n", "map.tile_size_cells"),
        ('[map]\ncell_size_m = "8 cm"\n', "map.cell_size_m"),
        ("[navigation]\nscans_per_cycle = 0\n", "navigation.scans_per_cycle"),
        ('[navigation]\nti_mode = "sideways"\n', "navigation.ti_mode"),
        ("[traversability]\nf1 = -3.7\n", "traversability.f1"),
        ("[lms]\nbaud = 115200\n", "lms.baud"),
        ("[gyro]\nbaud = 9600\n", "gyro.baud"),
        ("[lms]\nport = 3\n", "lms.port"),
        ("[robot]\nticks_per_m = 0\n", "robot.ticks_per_m"),
        ("[histogram]\nsectors = 36\n", "steering.sectors"),
        ("[scan]\nangular_step_rad = 0.00872664626\n", "scan.angular_step_rad"),
        ("[scan]\nscan_period_s = -0.01\n", "scan.scan_period_s"),
        ("[scan]\nscan_period_s = nan\n", "scan.scan_period_s"),
        ("[scan]\nscan_period_s = 0.02\n", "scan.scan_period_s"),
        ("[loop]\nnominal_scan_rate_hz = 75.0\n", "loop.nominal_scan_rate_hz"),
        ("[steering]\nthreshold_low = 1e9\n", "steering.threshold_high"),
        ("steering = 3\n", "steering"),
    ],
)
def test_bad_values_are_errors_naming_the_key(text, key):
    with pytest.raises(ConfigError) as err:
        config_from_toml(text, "robot.toml")
    assert str(err.value).startswith(f"robot.toml: {key}: ")
    assert err.value.key == key
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "text, where",
    [
        ("[loop]\ngyro_calibration_s = 5.0\n", "[task] gyro_calibration_s"),
        ("[loop]\nnominal_scan_rate_hz = 75.0\n", "[scan] scan_period_s"),
    ],
)
def test_a_key_that_moved_says_where_it_is_now(text, where):
    with pytest.raises(ConfigError, match=r"moved: it is now " + re.escape(where)):
        config_from_toml(text, "robot.toml")


def test_file_problems_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="no such configuration file"):
        load_config(tmp_path / "missing.toml")
    p = tmp_path / "broken.toml"
    p.write_text("[lms\nport = 1\n")
    with pytest.raises(ConfigError, match="broken.toml: not valid TOML"):
        load_config(p)
    with pytest.raises(ConfigError, match="must be a TOML table"):
        config_from_dict([1, 2])


def test_cli_prints_config_errors_in_one_line(tmp_path, capsys):
    p = tmp_path / "robot.toml"
    p.write_text("[steering]\nmax_speed_mps = -1\n")
    assert main(["run", "--config", str(p), "--goal", "1", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"ptinav: error: {p}: steering.max_speed_mps: must be finite and > 0"


def test_cli_run_needs_a_goal(capsys):
    assert main(["run"]) == 2
    assert "--goal" in capsys.readouterr().err


@settings(max_examples=60, deadline=None)
@given(
    v_max=st.floats(0.05, 2.0),
    w_max=st.floats(0.05, 3.0),
    a=st.floats(0.05, 3.0),
    alpha=st.floats(0.05, 6.0),
    requests=st.lists(
        st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(0.0, 0.5)), min_size=1, max_size=30
    ),
)
def test_configured_limits_bound_every_command(v_max, w_max, a, alpha, requests):
    cfg = Config().replace(
        limits={
            "max_speed_mps": v_max,
            "max_turn_rate_radps": w_max,
            "max_accel_mps2": a,
            "max_turn_accel_radps2": alpha,
        }
    )
    lim = cfg.robot_limits()
    limiter = CommandLimiter(lim, max_dt_s=0.1)
    t, prev = 0.0, (0.0, 0.0)
    limiter.stop(t)
    for v, w, dt in requests:
        t += dt
        out = limiter.limit(v, w, t)
        assert abs(out[0]) <= v_max and abs(out[1]) <= w_max
        credit = min(dt, 0.1)
        assert abs(out[0] - prev[0]) <= a * credit + 1e-12
        assert abs(out[1] - prev[1]) <= alpha * credit + 1e-12
        assert out[0] * 1000.0 == pytest.approx(round(out[0] * 1000.0), abs=1e-9)  # whole mm/s
        assert math.degrees(out[1]) == pytest.approx(round(math.degrees(out[1])), abs=1e-9)
        prev = out
