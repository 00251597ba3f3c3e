"""Hostile files through the command line: every robot configuration (``ptinav run
--config F --print-config``) and every scenario (``ptinav sim F``) below ends in one line
``ptinav: error: …`` naming the key (or the file, for file-level problems), exit status 2,
no traceback, within 1 s, without building anything large to find out.

The files are generated here: huge numbers, out-of-range integers, values that would size
memory or work without bound, deep nesting, bad encodings and a BOM, bad port URLs.
"""

import json
import subprocess
import sys
import time

import pytest

import ptinav.config  # noqa: F401  (imported, and the core built, before any test is timed)
import ptinav.core  # noqa: F401
import ptinav.sim.run  # noqa: F401
import ptinav.sim.scenario  # noqa: F401
from ptinav.cli import main

BIG = 2**70

# (name, TOML text, what the message must name)
CONFIGS = [
    ("window_huge", "[histogram]\nwindow_size = 20001\n", "histogram.window_size"),
    ("window_2e70", f"[histogram]\nwindow_size = {BIG + 1}\n", "histogram.window_size"),
    ("window_neg", "[histogram]\nwindow_size = -55\n", "histogram.window_size"),
    ("scans_2e70", f"[navigation]\nscans_per_cycle = {BIG}\n", "navigation.scans_per_cycle"),
    ("scans_huge", "[navigation]\nscans_per_cycle = 1000000\n", "navigation.scans_per_cycle"),
    ("sectors_huge", "[histogram]\nsectors = 1000000000\n", "histogram.sectors"),
    ("steer_sectors_huge", "[steering]\nsectors = 1000000000\n", "steering.sectors"),
    ("patch_huge", "[traversability]\npatch_half_size = 1000000\n", "traversability.patch_half_size"),
    ("patch_2e70", f"[traversability]\npatch_half_size = {BIG}\n", "traversability.patch_half_size"),
    ("tile_huge", "[map]\ntile_size_cells = 1000000000\n", "map.tile_size_cells"),
    ("cell_tiny", "[map]\ncell_size_m = 1e-300\n", "map.cell_size_m"),
    ("cell_huge", "[map]\ncell_size_m = 1e308\n", "map.cell_size_m"),
    ("certainty_2e70", f"[map]\ncertainty_increment = {BIG}\n", "map.certainty_increment"),
    ("neighbours_2e70", f"[map]\nfilter_min_neighbours = {BIG}\n", "map.filter_min_neighbours"),
    ("margin_2e70", f"[map]\nfilter_certainty_margin = {BIG}\n", "map.filter_certainty_margin"),
    ("segment_points_2e70", f"[segmenter]\nmin_segment_points = {BIG}\n", "segmenter.min_segment_points"),
    ("pool_2e70", f"[histogram]\npool_sectors = {BIG}\n", "histogram.pool_sectors"),
    ("first_beam_2e70", f"[scan]\nfirst_used_beam = {BIG}\n", "scan.first_used_beam"),
    ("beams_2e70", f"[scan]\nbeams = {BIG}\n", "scan.beams"),
    (
        "rough_patch_huge",
        "[clearance]\nroughness_patch_half_size = 1000000\n",
        "clearance.roughness_patch_half_size",
    ),
    ("lookahead_huge", "[clearance]\nlookahead_m = 1e308\n", "clearance.lookahead_m"),
    ("history_huge", "[pose]\nhistory_s = 1e308\n", "pose.history_s"),
    ("extrapolation_huge", "[pose]\nmax_extrapolation_s = 1e308\n", "pose.max_extrapolation_s"),
    ("status_rate_huge", "[loop]\nstatus_rate_hz = 1e308\n", "loop.status_rate_hz"),
    ("scan_period_huge_cfg", "[scan]\nscan_period_s = 1e308\n", "scan.scan_period_s"),
    ("scan_period_zero_cfg", "[scan]\nscan_period_s = 0\n", "scan.scan_period_s"),
    ("read_timeout_huge", "[loop]\nread_timeout_s = 1e308\n", "loop.read_timeout_s"),
    ("reconnect_tiny", "[loop]\nreconnect_delay_s = 1e-300\n", "loop.reconnect_delay_s"),
    ("time_limit_huge", "[loop]\ntime_limit_s = 1e308\n", "loop.time_limit_s"),
    ("scan_timeout_huge", "[watchdog]\nscan_timeout_s = 1e308\n", "watchdog.scan_timeout_s"),
    ("lost_tiny", "[watchdog]\ndevice_lost_s = 0.1\n", "watchdog.device_lost_s"),
    ("speed_huge", "[limits]\nmax_speed_mps = 1e308\n", "limits.max_speed_mps"),
    ("ticks_huge", "[robot]\nticks_per_m = 1e308\n", "robot.ticks_per_m"),
    ("pulse_huge", "[robot]\npulse_period_s = 1e308\n", "robot.pulse_period_s"),
    ("pulse_tiny", "[robot]\npulse_period_s = 1e-300\n", "robot.pulse_period_s"),
    ("port_99999", '[robot]\nport = "socket://127.0.0.1:99999"\n', "robot.port"),
    ("port_no_port", '[robot]\nport = "socket://127.0.0.1"\n', "robot.port"),
    ("port_garbage_url", '[robot]\nport = "socket://:::"\n', "robot.port"),
    ("port_empty", '[lms]\nport = ""\n', "lms.port"),
    ("port_nul", '[gyro]\nport = "/dev/tty\\u0000S0"\n', "gyro.port"),
    ("port_scheme", '[lms]\nport = "rfc2217://127.0.0.1:7000"\n', "lms.port"),
    ("rate_range_huge", "[gyro]\nrate_range_dps = 1e308\n", "gyro.rate_range_dps"),
    ("accel_range_huge", "[gyro]\naccel_range_g = 1e308\n", "gyro.accel_range_g"),
    ("tilt_huge", "[mount]\ntilt_rad = 1e308\n", "mount.tilt_rad"),
    ("stall_huge", "[search]\nstall_s = 1e308\n", "search.stall_s"),
    ("f1_huge", "[traversability]\nf1 = 1e308\n", "traversability.f1"),
    ("sigma_tiny", "[segmenter]\nrange_sigma_m = 1e-308\n", "segmenter.range_sigma_m"),
    ("gate_huge", "[segmenter]\ngate = 1e308\n", "segmenter.gate"),
    ("beams_wrong", "[scan]\nbeams = 361\n", "scan.beams"),
    ("int_neg_2e70", f"[map]\ntile_size_cells = {-BIG}\n", "map.tile_size_cells"),
    ("table_as_value", "histogram = 3\n", "histogram"),
    ("value_as_table", "[histogram.window_size]\nx = 1\n", "histogram.window_size"),
]

FILE_LEVEL = [  # (name, bytes, what the message must say)
    ("deep_nesting", ("x = " + "[" * 5000 + "]" * 5000 + "\n").encode(), "nested"),
    ("deep_tables", ("x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n").encode(), "nested"),
    ("latin1", '# stra\xdfe\n[robot]\nport = "/dev/ttyS0"\n'.encode("latin-1"), "UTF-8"),
    ("bom", b'\xef\xbb\xbf[robot]\nport = "/dev/ttyS0"\n', "byte order mark"),
    ("utf16", "[robot]\n".encode("utf-16"), "UTF-8"),
    ("not_toml", b"[robot\nport = 1\n", "not valid TOML"),
    ("too_large", b"# padding\n" * 30000, "more than the 256000"),
]


def _run(argv, capsys):
    t0 = time.monotonic()
    code = main(argv)
    dt = time.monotonic() - t0
    out = capsys.readouterr()
    return code, out.err.strip(), dt


def _check(code, err, dt, must):
    assert "Traceback" not in err, err
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("ptinav: error: "), err
    assert must in err, err
    assert dt < 1.0, f"{dt:.2f} s"


@pytest.mark.parametrize("name, text, key", CONFIGS, ids=[c[0] for c in CONFIGS])
def test_a_hostile_robot_configuration_is_one_line_naming_the_key(tmp_path, capsys, name, text, key):
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    code, err, dt = _run(["run", "--config", str(path), "--print-config"], capsys)
    _check(code, err, dt, key)


@pytest.mark.parametrize("name, data, what", FILE_LEVEL, ids=[c[0] for c in FILE_LEVEL])
def test_a_hostile_robot_configuration_file_is_one_line_naming_the_problem(
    tmp_path, capsys, name, data, what
):
    path = tmp_path / f"{name}.toml"
    path.write_bytes(data)
    code, err, dt = _run(["run", "--config", str(path), "--print-config"], capsys)
    _check(code, err, dt, what)
    assert str(path) in err


def test_the_hostile_configurations_are_at_least_forty():
    assert len(CONFIGS) + len(FILE_LEVEL) >= 40
    assert len(SCENARIOS) + len(FILE_LEVEL) >= 40


# --- scenarios ----------------------------------------------------------------------------

BASE = {
    "world": "size = [8.0, 5.0]\nresolution = 0.02\n",
    "start": "xy = [1.0, 2.5]\n",
    "goal": "xy = [3.8, 2.5]\n",
    "limits": "time = 40.0\n",
}


def scenario(**tables):
    """A scenario TOML text: the base tables with some replaced, plus extra text."""
    extra = tables.pop("extra", "")
    parts = {**BASE, **tables}
    return "".join(f"[{k}]\n{v}" for k, v in parts.items()) + extra


BOX = '[[features]]\nkind = "box"\ncenter = [4.0, 2.0]\nsize = [0.5, 0.5]\nheight = 0.1\n'

SCENARIOS = [
    ("size_huge", scenario(world="size = [1e308, 1e308]\n"), "world.size"),
    ("size_big", scenario(world="size = [100000.0, 100000.0]\n"), "world.size"),
    ("size_one_huge", scenario(world="size = [1e308, 5.0]\n"), "world.size"),
    ("resolution_tiny", scenario(world="size = [8.0, 5.0]\nresolution = 1e-308\n"), "world.resolution"),
    ("roughness_huge", scenario(world="size = [8.0, 5.0]\nroughness = 1e300\n"), "world.roughness"),
    (
        "roughness_length_huge",
        scenario(world="size = [8.0, 5.0]\nroughness_length = 1e308\n"),
        "world.roughness_length",
    ),
    ("seed_2e70", scenario(world=f"size = [8.0, 5.0]\nseed = {BIG}\n"), "world.seed"),
    ("start_huge", scenario(start="xy = [1e308, 2.5]\n"), "start.xy"),
    ("start_yaw_huge", scenario(start="xy = [1.0, 2.5]\nyaw = 1e308\n"), "start.yaw"),
    ("goal_huge", scenario(goal="xy = [1e308, 1e308]\n"), "goal.xy"),
    ("goal_tolerance_huge", scenario(goal="xy = [3.8, 2.5]\ntolerance = 1e308\n"), "goal.tolerance"),
    ("time_huge", scenario(limits="time = 1e308\n"), "limits.time"),
    ("time_2e70", scenario(limits=f"time = {BIG}\n"), "limits.time"),
    ("box_center_huge", scenario(extra=BOX.replace("[4.0, 2.0]", "[1e308, 1e308]")), "features[0].center"),
    ("box_size_huge", scenario(extra=BOX.replace("[0.5, 0.5]", "[1e308, 1e308]")), "features[0].size"),
    ("box_height_huge", scenario(extra=BOX.replace("height = 0.1", "height = 1e300")), "features[0].height"),
    ("box_yaw_huge", scenario(extra=BOX + "yaw = 1e308\n"), "features[0].yaw"),
    (
        "ramp_rise_huge",
        scenario(extra='[[features]]\nkind = "ramp"\ncenter = [4.0, 2.0]\nsize = [1.0, 1.0]\nrise = 1e300\n'),
        "features[0].rise",
    ),
    (
        "ramp_base_huge",
        scenario(
            extra='[[features]]\nkind = "ramp"\ncenter = [4.0, 2.0]\nsize = [1.0, 1.0]\n'
            "rise = 0.1\nbase = 1e300\n"
        ),
        "features[0].base",
    ),
    (
        "bumps_amplitude_huge",
        scenario(
            extra='[[features]]\nkind = "bumps"\ncenter = [4.0, 2.0]\n'
            "size = [1.0, 1.0]\namplitude = 1e300\nwavelength = 0.5\n"
        ),
        "features[0].amplitude",
    ),
    (
        "bumps_wavelength_tiny",
        scenario(
            extra='[[features]]\nkind = "bumps"\ncenter = [4.0, 2.0]\n'
            "size = [1.0, 1.0]\namplitude = 0.1\nwavelength = 1e-300\n"
        ),
        "features[0].wavelength",
    ),
    (
        "bumps_seed_2e70",
        scenario(
            extra='[[features]]\nkind = "bumps"\ncenter = [4.0, 2.0]\nsize = [1.0, 1.0]\n'
            f"amplitude = 0.1\nwavelength = 0.5\nseed = {BIG}\n"
        ),
        "features[0].seed",
    ),
    ("features_many", scenario(extra=BOX * 1001), "features"),
    ("gyro_rate_huge", scenario(extra="[robot]\ngyro_rate_hz = 1e9\n"), "robot.gyro_rate_hz"),
    ("encoder_rate_huge", scenario(extra="[robot]\nencoder_rate_hz = 1e9\n"), "robot.encoder_rate_hz"),
    ("substep_tiny", scenario(extra="[robot]\nmax_substep_s = 1e-9\n"), "robot.max_substep_s"),
    ("speed_huge", scenario(extra="[robot]\nmax_speed_m_s = 1e308\n"), "robot.max_speed_m_s"),
    ("ticks_huge", scenario(extra="[robot]\nencoder_ticks_per_rev = 1e308\n"), "robot.encoder_ticks_per_rev"),
    ("scan_period_tiny", scenario(extra="[lidar]\nscan_period_s = 1e-9\n"), "lidar.scan_period_s"),
    ("scan_period_huge", scenario(extra="[lidar]\nscan_period_s = 1e308\n"), "lidar.scan_period_s"),
    ("footprint_rays_huge", scenario(extra="[lidar]\nfootprint_rays = 1000000\n"), "lidar.footprint_rays"),
    ("footprint_rays_2e70", scenario(extra=f"[lidar]\nfootprint_rays = {BIG}\n"), "lidar.footprint_rays"),
    ("max_range_huge", scenario(extra="[lidar]\nmax_range_m = 1e308\n"), "lidar.max_range_m"),
    ("divergence_huge", scenario(extra="[lidar]\ndivergence_rad = 1e308\n"), "lidar.divergence_rad"),
    ("noise_huge", scenario(extra="[lidar]\nrange_noise_std_m = 1e300\n"), "lidar.range_noise_std_m"),
    ("lidar_not_table", "lidar = 3\n" + scenario(), "lidar: must be a table"),
    (
        "world_not_table",
        "world = 3\n" + "".join(f"[{k}]\n{v}" for k, v in BASE.items() if k != "world"),
        "world",
    ),
    ("features_not_array", "features = 3\n" + scenario(), "features: must be an array"),
    ("name_not_text", "name = 3\n" + scenario(), "name"),
    ("size_three", scenario(world="size = [8.0, 5.0, 1.0]\n"), "world.size"),
]


@pytest.fixture
def no_simulation(monkeypatch):
    """A scenario that loads would start a simulation: that is a failure here."""
    import ptinav.sim.run

    def refuse(*a, **k):
        raise AssertionError("the hostile scenario loaded and a simulation started")

    monkeypatch.setattr(ptinav.sim.run, "run_simulation", refuse)


@pytest.mark.parametrize("name, text, key", SCENARIOS, ids=[c[0] for c in SCENARIOS])
def test_a_hostile_scenario_is_one_line_naming_the_key(tmp_path, capsys, no_simulation, name, text, key):
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    code, err, dt = _run(["sim", str(path), "--out", str(tmp_path / "out"), "--no-plots"], capsys)
    _check(code, err, dt, key)


@pytest.mark.parametrize("name, data, what", FILE_LEVEL, ids=[c[0] for c in FILE_LEVEL])
def test_a_hostile_scenario_file_is_one_line_naming_the_problem(
    tmp_path, capsys, no_simulation, name, data, what
):
    path = tmp_path / f"{name}.toml"
    path.write_bytes(data)
    code, err, dt = _run(["sim", str(path), "--out", str(tmp_path / "out"), "--no-plots"], capsys)
    _check(code, err, dt, what)
    assert str(path) in err


def test_all_hostile_files_together_stay_under_200_mb(tmp_path):
    """Every file above in one fresh process: its peak resident memory stays below 200 MB
    (so no file makes the loaders build something large)."""
    files = []
    for name, text, _ in CONFIGS:
        p = tmp_path / f"cfg_{name}.toml"
        p.write_text(text, encoding="utf-8")
        files.append(["run", "--config", str(p), "--print-config"])
    for name, text, _ in SCENARIOS:
        p = tmp_path / f"scn_{name}.toml"
        p.write_text(text, encoding="utf-8")
        files.append(["sim", str(p), "--out", str(tmp_path / "out"), "--no-plots"])
    for name, data, _ in FILE_LEVEL:
        for kind in ("cfg", "scn"):
            p = tmp_path / f"{kind}_{name}.toml"
            p.write_bytes(data)
            files.append(
                ["run", "--config", str(p), "--print-config"]
                if kind == "cfg"
                else ["sim", str(p), "--out", str(tmp_path / "out"), "--no-plots"]
            )
    script = (
        "import json, sys, contextlib, io\n"
        "def hwm():  # this process's peak resident memory [kB] (ru_maxrss carries the parent's over exec)\n"
        "    for line in open('/proc/self/status'):\n"
        "        if line.startswith('VmHWM:'): return int(line.split()[1])\n"
        "import ptinav.sim.run\n"
        "def refuse(*a, **k): raise SystemExit(99)\n"
        "ptinav.sim.run.run_simulation = refuse\n"
        "from ptinav.cli import main\n"
        "base = hwm()\n"
        "codes = []\n"
        "for argv in json.loads(sys.argv[1]):\n"
        "    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):\n"
        "        codes.append(main(argv))\n"
        "peak = hwm()\n"
        "print(json.dumps({'codes': codes, 'base_kb': base, 'peak_kb': peak}))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script, json.dumps(files)], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(res["codes"]) == {2}
    print(f"peak RSS {res['peak_kb'] / 1024:.0f} MB (after imports {res['base_kb'] / 1024:.0f} MB)")
    assert res["peak_kb"] < 200 * 1024
