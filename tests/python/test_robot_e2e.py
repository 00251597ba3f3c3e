"""End to end: `ptinav run` (a subprocess) drives the emulated robot of `ptinav emulate`
(pseudo-terminals; the LMS at 500 kbaud after its 9600-baud start-up) to the goal, with
and without injected faults; start-up errors are one line and exit status 2.

The emulated world is in this process (EmulatedRobot, the object `ptinav emulate` runs),
so the tests read the robot model's command and velocity log directly.
"""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from contextlib import ExitStack

import numpy as np
import pytest

from ptinav.cli import main
from ptinav.config import Config, load_config
from ptinav.devices import P3DX, VelocityLimits
from ptinav.emulated_robot import EmulatedRobot, FaultPlan
from ptinav.emulators import LMS200Emulator, P3DXEmulator, VG700Emulator
from ptinav.frames import rotation_from_euler
from ptinav.nav.robot import open_devices
from ptinav.sim import scenario_from_dict

#: Flat ground; the goal 2.8 m straight ahead.
FLAT = {
    "name": "flat",
    "description": "flat ground, goal 2.8 m ahead",
    "world": {"size": [8.0, 5.0], "resolution": 0.02, "roughness": 0.003, "seed": 3},
    "start": {"xy": [1.0, 2.5], "yaw": 0.0},
    "goal": {"xy": [3.8, 2.5], "tolerance": 0.3},
    "limits": {"time": 40.0},
}
#: Flat ground; the goal 2.9 m away, 38° to the left of the start heading.
TURN = {
    **FLAT,
    "name": "turn",
    "description": "flat ground, goal to the front left",
    "world": {**FLAT["world"], "size": [8.0, 6.0]},
    "start": {"xy": [1.0, 2.0], "yaw": 0.0},
    "goal": {"xy": [3.3, 3.8], "tolerance": 0.3},
}

ENV = dict(os.environ, SKBUILD_EDITABLE_VERBOSE="0", PYTHONUNBUFFERED="1")


def built_core():
    """The subprocesses import the compiled core; an editable install rebuilds it on import
    when a C++ source changed, which must not eat into a run's time."""
    subprocess.run(
        [sys.executable, "-c", "import ptinav.core"], env=ENV, timeout=900, capture_output=True, check=True
    )


def ptinav_run(config, goal, out, timeout=80.0, watch=None):
    """``ptinav run`` in a subprocess; ``watch()`` is called every 50 ms while it runs."""
    built_core()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ptinav.cli",
            "run",
            "--config",
            str(config),
            "--goal",
            repr(goal[0]),
            repr(goal[1]),
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    deadline = time.monotonic() + timeout
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            if watch is not None:
                watch()
            time.sleep(0.05)
        out_text, err_text = proc.communicate(timeout=max(0.1, deadline - time.monotonic()))
    finally:
        proc.kill()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out_text, err_text)


def drive(tmp_path, scenario, faults=FaultPlan()):
    scn = scenario_from_dict(scenario)
    with EmulatedRobot(scn, tmp_path / "ports", tcp_port=None, faults=faults) as world:
        cfg = world.robot_config().replace(loop={"time_limit_s": 45.0, "status_rate_hz": 1.0})
        cfg.save(tmp_path / "robot.toml")
        world.lms_bauds = []  # the LMS emulator's line rate while the run lasts
        proc = ptinav_run(
            tmp_path / "robot.toml",
            world.goal_nav,
            tmp_path / "out",
            watch=lambda: world.lms_bauds.append(world.lms.baud),
        )
        time.sleep(0.3)  # let the last commands reach the model
        world.raise_if_failed()
        snap = world.snapshot()
    metrics = None
    if (tmp_path / "out" / "run_metrics.json").exists():
        metrics = json.loads((tmp_path / "out" / "run_metrics.json").read_text())
    return scn, world, cfg, proc, snap, metrics


def test_the_emulated_robot_turns_and_drives_to_the_goal(tmp_path):
    scn, world, cfg, proc, snap, m = drive(tmp_path, TURN)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert m["reason"] == "reached" and m["reached_goal"]
    # the emulated robot's true pose, not the navigator's estimate, is at the goal
    assert snap["distance_to_goal_m"] <= scn.goal.tolerance
    assert snap["event"] is None
    gx, gy = world.goal_nav
    assert gy == pytest.approx(1.8, abs=0.01)
    # it turned toward the goal (true yaw, navigation frame) and drove there
    yaws = [math.remainder(st[5], 2 * math.pi) for st in world.log.states]
    assert max(yaws) > math.radians(25)
    assert m["final_pose"]["x"] == pytest.approx(snap["x"], abs=0.1)  # dead reckoning held up
    assert m["final_pose"]["y"] == pytest.approx(snap["y"], abs=0.1)
    # the LMS ran at 500 kbaud after its start-up at 9600 (and is back at 9600 after close)
    changes = [b for i, b in enumerate(world.lms_bauds) if i == 0 or b != world.lms_bauds[i - 1]]
    assert cfg.lms.baud == 500000 and changes in ([9600, 500000], [9600, 500000, 9600])
    assert world.lms.baud == 9600
    assert m["devices"]["lms"]["driver"]["scans"] > 7 * m["cycles"] - 1
    # the robot's watchdog as its CONFIGpac reported it, and the keep-alive within half of it
    server = m["devices"]["robot"]["server"]
    assert server["watchdog_s"] == pytest.approx(world.p3dx.watchdog_s)
    assert server["pulse_period_s"] <= server["watchdog_s"] / 2
    # every command the robot got lay inside the configured envelope
    lim = cfg.robot_limits()
    assert all(
        abs(v) <= lim.max_speed_mps and abs(w) <= lim.max_turn_rate_radps for _, v, w in world.log.commands
    )
    assert world.log.commands[-1][1:] == (0.0, 0.0)  # stopped at the end
    # the record: one trajectory row and one latency per cycle
    rows = list(csv.DictReader((tmp_path / "out" / "trajectory.csv").open()))
    assert len(rows) == m["cycles"] == m["latency_s"]["count"] > 50
    assert m["latency_s"]["median"] > 0 and m["period_s"]["count"] == m["cycles"] - 1
    assert (
        m["faults"]["scan_watchdog"] == m["faults"]["gyro_watchdog"] == m["faults"]["encoder_watchdog"] == 0
    )
    # the gyro bias measured at standstill before the task is the emulated gyro's own, to
    # within its white noise averaged over the calibration (σ = density / √T per axis)
    cal = m["gyro_calibration"]
    assert cal["used"] and not cal["robot_moved"] and cal["samples"] > 400
    rp = world.robot.params
    sigma = rp.gyro_noise_density / math.sqrt(cal["duration_s"])
    assert np.max(np.abs(np.array(cal["bias_radps"]) - world.robot.gyro_bias)) < 4 * sigma
    # the map it drove by (frame n), placed in the world with frame n's true pose, lies on
    # the simulated ground
    cells = np.load(tmp_path / "out" / "map.npz")
    cs = float(cells["cell_size"])
    assert cells["i"].size > 1000 and cs == cfg.navigation_params().map.cell_size_m
    assert np.all(cells["frame_origin"] == 0.0)
    o = world.frame.origin
    nav = np.column_stack([(cells["i"] + 0.5) * cs, (cells["j"] + 0.5) * cs, cells["elevation"]])
    xyz = nav @ rotation_from_euler(o.roll, o.pitch, o.yaw).T + np.array([o.x, o.y, o.z])
    ground = world.terrain.heights_at(xyz[:, 0], xyz[:, 1])
    inside = np.isfinite(ground)  # (cells at the world's edge reach past it)
    assert inside.mean() > 0.95
    err = xyz[inside, 2] - ground[inside]
    print("map error median / p95 [m]", np.median(err), np.percentile(np.abs(err), 95))
    assert abs(np.median(err)) < 0.02 and np.percentile(np.abs(err), 95) < 0.05


def test_with_bit_flips_a_laser_stall_and_a_port_reopen_it_still_reaches_the_goal(tmp_path):
    plan = FaultPlan(
        bit_flip_rate=1e-4, laser_stall=(2.0, 0.5), laser_reopen_at_s=4.0, laser_reopen_downtime_s=0.3, seed=5
    )
    scn, world, cfg, proc, snap, m = drive(tmp_path, FLAT, plan)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert m["reached_goal"] and snap["distance_to_goal_m"] <= scn.goal.tolerance
    f = m["faults"]
    assert f["scan_watchdog"] >= 2 and f["resumes"] >= 2  # the stall and the closed port
    assert f["reconnects"] >= 1
    assert m["devices"]["lms"]["driver"]["link"]["crc_errors"] > 0  # bit flips reached it
    assert world.lms.stats.bits_flipped > 10  # ~35 expected: 1e-4 of ~350 kB

    log = world.log
    stall, reopen = log.event("laser_stall"), log.event("laser_reopen")
    estops = [ev["t"] for ev in log.events if ev["event"] == "estop"]
    brake = world.robot.params.estop_decel_m_s2
    step = world.lidar.params.scan_period_s  # one simulation step
    # (start, end, what): the laser is silent from start to end; after the port reopens
    # the driver's start-up at 9600 baud takes longer, so that outage ends when the loop
    # drives again
    outages = [(stall["start"], stall["end"], "laser stall"), (reopen["closed"], None, "laser port closed")]
    for start, end, what in outages:
        before = [c for c in log.commands if c[0] <= start]
        assert before[-1][1] > 0.1, f"the robot was driving when the {what} began"
        # the watchdog's E_STOP reached the robot 0.2 s (+ one check) into the outage
        t_stop = next(t for t in estops if t > start)
        assert start + 0.15 < t_stop < start + 0.3, what
        zero = next(c for c in log.commands if c[0] > start and c[1:] == (0.0, 0.0))
        assert zero[0] <= t_stop, what
        t_move = next(c[0] for c in log.commands if c[0] > t_stop and (c[1] or c[2]))
        end = t_move if end is None else end
        assert t_move >= end, f"nothing moved the robot before the {what} ended"
        # the robot itself: braking from the E_STOP on, then at rest until it is told to move
        v0 = next(abs(st[6]) for st in log.states if st[0] > t_stop)
        t_rest = t_stop + v0 / brake + 2 * step
        assert t_rest < end, what
        held = [st for st in log.states if t_stop < st[0] <= t_move]
        speeds = [abs(st[6]) for st in held]
        assert all(b <= a + 1e-9 for a, b in zip(speeds, speeds[1:])), what
        at_rest = [st for st in held if st[0] >= t_rest]
        assert len(at_rest) >= 3 and all(st[6] == 0.0 and st[7] == 0.0 for st in at_rest), (
            f"the robot is at zero velocity from {t_rest - start:.2f} s into the {what}"
        )
    assert world.p3dx.estops == len(estops) >= 2
    # the robot's true path: the same goal, no collision or stall
    assert snap["event"] is None


def test_ptinav_emulate_serves_the_devices_and_writes_their_configuration(tmp_path):
    scn = scenario_from_dict(FLAT)
    scn_path = scn.save(tmp_path / "flat.toml")
    cfg_path = tmp_path / "robot.toml"
    built_core()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ptinav.cli",
            "emulate",
            str(scn_path),
            "--config-out",
            str(cfg_path),
            "--duration",
            "5",
            "--tcp-port",
            "0",
            "--port-dir",
            str(tmp_path / "ports"),
            "--log-out",
            str(tmp_path / "log"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            if "drive with" in line:
                break
        text = "".join(lines)
        assert "drive with" in text, text + proc.stderr.read()
        tcp = next(w for w in text.split() if w.startswith("socket://"))
        goal = [float(v) for v in text.split("goal in the navigation frame:")[1].split()[:2]]
        assert goal == pytest.approx([2.8, 0.0], abs=2e-3)
        cfg = load_config(cfg_path)
        assert cfg.lms.port == str(tmp_path / "ports" / "lms") and os.path.islink(cfg.lms.port)
        assert cfg.gyro.port == str(tmp_path / "ports" / "gyro")
        assert cfg.robot.port == str(tmp_path / "ports" / "robot")
        assert f"--goal {goal[0]:.4f} {goal[1]:.4f}" in cfg_path.read_text().splitlines()[1]
        # the P3-DX also answers on TCP
        robot = P3DX(tcp, VelocityLimits(0.5, 1.0)).open()
        robot.set_velocity(0.2, 0.0)
        robot.read_sip(timeout_s=1.0)
        time.sleep(0.3)
        robot.close()
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "stopped; robot at" in out
    commands = list(csv.DictReader((tmp_path / "log" / "emulator_commands.csv").open()))
    assert [float(c["v"]) for c in commands][:2] == [0.2, 0.0]


def test_the_configured_limits_reach_the_robot(tmp_path):
    scn = scenario_from_dict(FLAT)
    with EmulatedRobot(scn, tmp_path / "ports", tcp_port=None) as world, ExitStack() as stack:
        cfg = world.robot_config().replace(limits={"max_speed_mps": 0.2, "max_turn_rate_radps": 0.3})
        laser, gyro, robot = open_devices(cfg, stack)
        sent = robot.set_velocity(1.0, -2.0)
        time.sleep(0.2)
        assert sent == (0.2, math.radians(-17))  # whole deg/s, not beyond 0.3 rad/s
        assert world.p3dx.v_max_mps == pytest.approx(0.2)  # SETV from the configuration
        assert world.p3dx.v_cmd == pytest.approx(0.2)
        assert laser.baudrate == 500000 and world.lms.baud == 500000


def test_each_scan_is_dated_at_its_middle_value_as_the_emulated_sweep_ends(tmp_path):
    scn = scenario_from_dict(FLAT)
    with EmulatedRobot(scn, tmp_path / "ports", tcp_port=None) as world, ExitStack() as stack:
        laser, gyro, robot = open_devices(world.robot_config(), stack)
        scans = [laser.read_scan(0.5) for _ in range(60)]
        steps = np.array([st[0] for st in world.log.states])
    half_field = 0.5 * 180.0 / 360.0 / 75.0
    line = 560 * 10.0 / 500000  # the 0xC4 telegram of the 180° variant
    for s in scans:
        assert s.t_monotonic - s.t_scan == pytest.approx(line + half_field, abs=1e-9)
    # the sweep of each scan ended at the simulation step the LMS took for it; the driver's
    # date misses that by the step's compute time and the pseudo-terminal's delay only
    ends = np.array([s.t_scan + half_field for s in scans])
    k = np.searchsorted(steps, ends) - 1
    late = ends - steps[k]
    assert np.all(k >= 0) and 0.0 <= np.median(late) < 0.006, np.median(late)


def _config(tmp_path, **ports):
    cfg = Config().replace(**{k: {"port": v} for k, v in ports.items()})
    return cfg.save(tmp_path / "robot.toml")


def _run_main(path, capsys):
    code = main(["run", "--config", str(path), "--goal", "1", "0"])
    err = capsys.readouterr().err.strip()
    return code, err


def test_a_missing_port_is_one_line_naming_the_port(tmp_path, capsys):
    path = _config(tmp_path, robot="/nonexistent/ptinav-robot")
    code, err = _run_main(path, capsys)
    assert code == 2 and len(err.splitlines()) == 1
    assert err.startswith("ptinav: error: robot (P3-DX), robot.port = /nonexistent/ptinav-robot: ")
    assert "Traceback" not in err


def test_a_device_that_does_not_answer_is_one_line_naming_it(tmp_path, capsys):
    silent_master, silent_slave = os.openpty()  # a port with nothing behind it
    silent = os.ttyname(silent_slave)
    try:
        with P3DXEmulator(symlink=tmp_path / "robot"):
            path = _config(tmp_path, robot=str(tmp_path / "robot"), gyro=silent)
            code, err = _run_main(path, capsys)
    finally:
        os.close(silent_master)
        os.close(silent_slave)
    assert code == 2 and len(err.splitlines()) == 1
    assert err.startswith(f"ptinav: error: gyro (VG700M), gyro.port = {silent}: ")
    assert "no reply" in err


def test_the_wrong_device_is_one_line_naming_it(tmp_path, capsys):
    with (
        P3DXEmulator(symlink=tmp_path / "robot"),
        VG700Emulator(symlink=tmp_path / "gyro"),
        LMS200Emulator(symlink=tmp_path / "lms", type_string="PLS101;30106"),
    ):
        path = _config(
            tmp_path, robot=str(tmp_path / "robot"), gyro=str(tmp_path / "gyro"), lms=str(tmp_path / "lms")
        )
        code, err = _run_main(path, capsys)
    assert code == 2 and len(err.splitlines()) == 1
    assert err.startswith(f"ptinav: error: laser (LMS 200), lms.port = {tmp_path / 'lms'}: ")
    assert "not an LMS 2xx" in err

    with P3DXEmulator(symlink=tmp_path / "robot2", subtype="p3at-sh"):
        path = _config(tmp_path, robot=str(tmp_path / "robot2"))
        code, err = _run_main(path, capsys)
    assert code == 2 and "robot (P3-DX)" in err and "p3at-sh" in err


def test_a_killed_emulator_ends_the_run_within_device_lost_s_with_the_message_metrics_and_status(tmp_path):
    """The devices vanish for good (``ptinav emulate`` killed with SIGKILL while the robot
    drives): ``ptinav run`` ends within ``[watchdog] device_lost_s`` + 1 s, says which
    device was lost, writes its metrics and exits with status 3."""
    scn = scenario_from_dict({**FLAT, "goal": {"xy": [7.5, 2.5], "tolerance": 0.3}})
    scn_path = scn.save(tmp_path / "far.toml")
    built_core()
    emu = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ptinav.cli",
            "emulate",
            str(scn_path),
            "--config-out",
            str(tmp_path / "emulated.toml"),
            "--duration",
            "120",
            "--tcp-port",
            "-1",
            "--port-dir",
            str(tmp_path / "ports"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    run = None
    lost_s = 2.0
    try:
        text = ""
        for line in emu.stdout:
            text += line
            if "drive with" in line:
                break
        assert "drive with" in text, text + emu.stderr.read()
        goal = [float(v) for v in text.split("goal in the navigation frame:")[1].split()[:2]]
        cfg = load_config(tmp_path / "emulated.toml").replace(
            watchdog={"device_lost_s": lost_s},
            loop={"time_limit_s": 90.0, "status_rate_hz": 4.0},
            task={"gyro_calibration_s": 1.0},
        )
        cfg.save(tmp_path / "robot.toml")
        run = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "ptinav.cli",
                "run",
                "--config",
                str(tmp_path / "robot.toml"),
                "--goal",
                repr(goal[0]),
                repr(goal[1]),
                "--out",
                str(tmp_path / "out"),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=ENV,
        )
        # wait until it drives (the status line says so), then kill the emulator
        err = ""
        deadline = time.monotonic() + 60.0
        while "driving" not in err and time.monotonic() < deadline and run.poll() is None:
            err += run.stderr.readline()
        assert "driving" in err, err
        time.sleep(1.0)
        emu.kill()
        t_kill = time.monotonic()
        rest, _ = "", None
        while run.poll() is None and time.monotonic() < t_kill + lost_s + 10.0:
            time.sleep(0.02)
        t_exit = time.monotonic()
        out_text, rest = run.communicate(timeout=10.0)
    finally:
        emu.kill()
        if run is not None:
            run.kill()
    err += rest
    print(f"killed emulator -> ptinav run exited after {t_exit - t_kill:.2f} s")
    assert t_exit - t_kill < lost_s + 1.0, err[-3000:]
    assert run.returncode == 3, err[-3000:]
    lines = [ln for ln in err.splitlines() if ln.startswith("ptinav run: device lost: ")]
    assert len(lines) == 1, err[-3000:]
    assert " = " + str(tmp_path / "ports") in lines[0] and ": lost, no " in lines[0]
    assert "Traceback" not in err
    # the status line showed the fault before the end
    assert "FAULT no " in err
    m = json.loads((tmp_path / "out" / "run_metrics.json").read_text())
    assert m["reason"] == "device_lost" and m["exit_code"] == 3 and m["cycles"] > 5
    assert m["device_lost"]["message"] in lines[0]
    assert m["faults"]["stops"] >= 1
    # no storm of failed writes: at most one emergency stop per check while lost
    assert m["faults"]["command_errors"] <= 100 * (lost_s + 0.5)


# --- a killed `ptinav run` ------------------------------------------------------------------
# Killed with SIGKILL while the robot drives, nothing sends a stop: the emulated P3-DX drives
# on with its last command until its communication watchdog (ARCOS's FLASH ``watchdog``, 2 s
# by default; docs/robot.md, "Safety") stops the motors, and then brakes to rest at its
# deceleration. Ordering and behaviour only, from the emulator's own log: the watchdog fires
# after the kill, nothing but its stop reached the robot after the kill, and the robot is at
# rest within the watchdog time plus its braking time plus a generous margin (no tight
# timing). The test prints the figures docs/robot.md quotes.

#: Flat ground, the goal far ahead, so that the robot is still driving when it is killed.
LONG = {
    **FLAT,
    "name": "long",
    "description": "flat ground, goal 7 m ahead",
    "world": {**FLAT["world"], "size": [10.0, 5.0]},
    "goal": {"xy": [8.5, 2.5], "tolerance": 0.3},
}

MARGIN_S = 3.0  # generous: the checks hold on two busy cores


def wait_until(cond, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


def test_a_killed_run_leaves_the_robot_to_the_watchdog_which_brings_it_to_rest(tmp_path):
    built_core()
    scn = scenario_from_dict(LONG)
    with EmulatedRobot(scn, tmp_path / "ports", tcp_port=None) as world:
        cfg = world.robot_config().replace(loop={"time_limit_s": 60.0, "status_rate_hz": 1.0})
        cfg.save(tmp_path / "robot.toml")
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "ptinav.cli",
                "run",
                "--config",
                str(tmp_path / "robot.toml"),
                "--goal",
                repr(world.goal_nav[0]),
                repr(world.goal_nav[1]),
                "--out",
                str(tmp_path / "out"),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env=ENV,
        )
        try:
            # driving: the robot's own speed above 0.1 m/s for a second
            moving_since = []

            def driving():
                if world.snapshot()["v"] > 0.1:
                    moving_since.append(time.monotonic())
                    return moving_since[-1] - moving_since[0] > 1.0
                moving_since.clear()
                return proc.poll() is not None

            assert wait_until(driving, 60.0), "the robot never drove"
            assert proc.poll() is None, proc.stderr.read()[-2000:]
            n_commands = len(world.log.commands)
            v_kill = world.snapshot()["v"]
            t_kill = time.monotonic()
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(10.0)
            assert proc.returncode == -signal.SIGKILL
            wd = world.p3dx.watchdog_s
            decel = world.robot.params.accel_m_s2
            bound = wd + v_kill / decel + MARGIN_S

            def at_rest():
                s = world.snapshot()
                return world.log.event("watchdog") is not None and s["v"] == 0.0 and s["omega"] == 0.0

            assert wait_until(at_rest, bound), f"not at rest {bound:.1f} s after the kill"
            time.sleep(0.3)  # it stays there
        finally:
            proc.kill()
            proc.wait(10.0)
        world.raise_if_failed()
        log = world.log
    event = log.event("watchdog")
    # the last client packet came before the kill, the watchdog stop after it, and the
    # watchdog's zero command is the only one the robot got after the kill
    assert event["last_packet"] <= t_kill < event["t"]
    assert event["t"] - event["last_packet"] >= wd
    after = log.commands[n_commands:]
    assert [c[1:] for c in after] == [(0.0, 0.0)] and after[0][0] >= t_kill
    # until the watchdog the robot drove on; from it on, it slowed down to rest and stayed
    states = [s for s in log.states if s[0] >= t_kill]
    before = [s for s in states if s[0] < event["t"]]
    assert before and min(s[6] for s in before) > 0.05
    braking = [s[6] for s in states if s[0] >= event["t"]]
    assert all(b <= a + 1e-9 for a, b in zip(braking, braking[1:]))
    t_rest = next(s[0] for s in states if s[0] >= event["t"] and s[6] == 0.0 and s[7] == 0.0)
    assert all(s[6] == 0.0 and s[7] == 0.0 for s in states if s[0] >= t_rest)
    assert t_rest - t_kill < bound
    x_kill = next(s for s in log.states if s[0] >= t_kill)
    x_rest = next(s for s in states if s[0] >= t_rest)
    blind = math.hypot(x_rest[2] - x_kill[2], x_rest[3] - x_kill[3])
    print(
        f"\nkilled at v = {v_kill:.3f} m/s; last client packet {t_kill - event['last_packet']:.3f} s "
        f"before the kill; watchdog stop {event['t'] - t_kill:.3f} s after it; at rest "
        f"{t_rest - t_kill:.3f} s after it; {blind:.3f} m driven after the kill "
        f"(emulator watchdog {wd:g} s, deceleration {decel:g} m/s²)"
    )
    assert blind > 0.0
