"""The ``ptinav`` command line: ``sim``, ``run``, ``emulate``, ``view``, ``bench``, ``ros``
and ``replay``.

User mistakes (a bad file, a missing port, an impossible parameter) end in a one-line
message and exit status 2, never in a traceback.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Optional, Tuple

import typer

import ptinav


class UserError(Exception):
    """A mistake in what the user asked for; printed as one line, exit status 2."""


app = typer.Typer(
    name="ptinav",
    help="Navigation in urban terrain with a tilted 2-D laser rangefinder and the Polar "
    "Traversability Index (C. Ye, 'Toward safe navigation in urban environments').",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
)


def _version_callback(value: bool) -> None:
    if value:
        from ptinav.core import _core_info  # loading the compiled core is the proof

        info = _core_info()
        typer.echo(f"ptinav {ptinav.__version__} (core {info['version']}, Eigen {info['eigen']})")
        raise typer.Exit()


@app.callback()
def _root(
    version: Optional[bool] = typer.Option(
        None,
        "--version",
        callback=_version_callback,
        is_eager=True,
        help="Print the version, load the compiled core, and exit.",
    ),
) -> None:
    """ptinav command line."""


# Live-view options shared by `sim` and `run` (docs/visualisation.md).
_LIVE_OPTION = typer.Option(
    False,
    "--live",
    rich_help_panel="Live view (docs/visualisation.md)",
    help="Stream pose, points, map, PTI histogram and commands to a Foxglove viewer (read-only).",
)
_LIVE_ADDRESS_OPTION = typer.Option(
    None,
    "--live-address",
    metavar="HOST:PORT",
    rich_help_panel="Live view (docs/visualisation.md)",
    help="Where the live view listens (implies --live; default 127.0.0.1:8765).",
)


_NAV_CONFIG_OPTION = typer.Option(
    None,
    "--config",
    metavar="ROBOT.toml",
    help="Navigator parameters from a robot configuration (docs/configuration.md); default: the defaults.",
)


def _navigation_params(config: Optional[Path]):
    """The navigator's parameters of a robot configuration file, or None (the defaults)."""
    if config is None:
        return None
    from ptinav.config import ConfigError, load_config

    try:
        return load_config(config).navigation_params()
    except ConfigError as exc:
        raise UserError(str(exc)) from None


@app.command(rich_help_panel="Simulation")
def sim(
    scenario: str = typer.Argument(
        "fig7", help="A bundled scenario name or the path of a scenario TOML file."
    ),
    out: Optional[Path] = typer.Option(
        None, "--out", help="Directory for metrics, trajectory, maps and plots (default: runs/NAME)."
    ),
    ti: str = typer.Option(
        "polar", "--ti", help="Traversability index: polar (the paper's PTI) or conventional."
    ),
    seed: Optional[int] = typer.Option(
        None, "--seed", help="Seed of the sensor and robot noise (default: the scenario's)."
    ),
    no_animation: bool = typer.Option(False, "--no-animation", help="Skip the animation (faster)."),
    no_plots: bool = typer.Option(False, "--no-plots", help="Write only metrics and trajectory."),
    live: bool = _LIVE_OPTION,
    live_address: Optional[str] = _LIVE_ADDRESS_OPTION,
    record: Optional[Path] = typer.Option(
        None,
        "--record",
        metavar="FILE.mcap",
        rich_help_panel="Live view (docs/visualisation.md)",
        help="Record the live view's messages to an MCAP file (opens in the Foxglove app).",
    ),
    realtime: bool = typer.Option(
        False,
        "--realtime",
        rich_help_panel="Live view (docs/visualisation.md)",
        help="Pace the simulation to the wall clock (to watch it live); it never runs ahead.",
    ),
    config: Optional[Path] = _NAV_CONFIG_OPTION,
    bag: Optional[Path] = typer.Option(
        None,
        "--bag",
        metavar="DIR",
        rich_help_panel="ROS 2 (docs/ros.md)",
        help="Record the sensor streams and the commands as a rosbag2 (MCAP) in DIR (must not exist); "
        "ptinav replay DIR gives the same commands.",
    ),
) -> None:
    """Run a scenario in the urban-terrain simulator (paper Figs. 7 and 8)."""
    from tqdm import tqdm

    from ptinav.sim import ScenarioError, load_scenario
    from ptinav.sim.results import save_run
    from ptinav.sim.run import run_simulation

    if ti not in ("polar", "conventional"):
        raise UserError(f"--ti: must be 'polar' or 'conventional', got {ti!r}")
    try:
        scn = load_scenario(scenario)
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    from ptinav.core import NavigationParams

    params = _navigation_params(config)
    nominal = params if params is not None else NavigationParams()
    out_dir = out if out is not None else Path("runs") / scn.name
    tap = _open_bag(bag, nominal.scan, scn.robot_params().kinematic_track_m) if bag is not None else None
    # Registered points for points.npz and the live view (ptinav.viz; docs/run-format.md).
    from ptinav.viz import ScanPointRecorder, save_view_data

    recorder = ScanPointRecorder()
    on_scans, on_live, view = recorder, None, None
    if live or live_address is not None or record is not None:
        view, bridge = _start_live_view(live or live_address is not None, live_address, record, recorder)
        on_scans, on_live = bridge.on_scans, bridge.on_cycle
    period = nominal.scans_per_cycle / nominal.scan.scan_rate_hz  # one cycle's simulated time
    import time

    wall0 = time.monotonic()

    def on_cycle(rec) -> None:
        bar.update(period)
        if on_live is not None:
            on_live(rec)
        if realtime:  # waits between cycles only: the simulated control loop is unchanged
            ahead = rec.t - (time.monotonic() - wall0)
            if ahead > 0.0:
                time.sleep(ahead)

    try:
        with tqdm(
            total=scn.limits.time_s,
            unit="s sim",
            desc=scn.name,
            leave=False,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s simulated [{elapsed}]",
        ) as bar:
            result = run_simulation(
                scn, ti_mode=ti, seed=seed, params=params, on_cycle=on_cycle, on_scans=on_scans, tap=tap
            )
    finally:
        if tap is not None:
            tap.close()
        if view is not None:
            view.close()
            typer.echo(f"ptinav sim: {view.summary()}")
    save_run(result, out_dir)
    save_view_data(result, out_dir, recorder)
    if not no_plots:
        _write_plots(result, out_dir, animation=not no_animation)
    typer.echo(f"wrote {out_dir}/")
    if tap is not None:
        typer.echo(f"wrote {bag}/ ({', '.join(f'{n} {k}' for k, n in tap.counts.items())} messages)")
    typer.echo(result.verdict)
    if not result.reached_goal:
        raise typer.Exit(1)


def _open_bag(bag: Path, layout, track_m: float, robot: bool = False):
    """The recorder of ``--bag`` (the ``ros`` extra's rosbags): ``ptinav sim``'s, or with
    ``robot`` that of ``ptinav run``, whose beams are one angular step of the sweep apart in
    time (1/(360 · 75) s on the LMS 200 at 1°)."""
    try:
        from ptinav.ros.bag import BagError, RunRecorder, SimRecorder
    except ImportError as exc:
        raise UserError(f"--bag needs the ros extra (pip install 'ptinav[ros]'): {exc}") from None
    try:
        if robot:
            beam_interval_s = layout.angular_step_rad / (2.0 * math.pi) * layout.scan_period_s
            return RunRecorder(bag, layout, track_m=track_m, beam_interval_s=beam_interval_s)
        return SimRecorder(bag, layout, track_m=track_m)
    except BagError as exc:
        raise UserError(f"--bag: {exc}") from None


def _write_plots(result, out_dir: Path, animation: bool) -> None:
    """Plots, maps, histograms, animation and cloud of a run (ptinav.viz)."""
    try:
        from ptinav.viz import write_run_figures
    except ImportError:
        return
    write_run_figures(
        result, out_dir, animation=animation, log=lambda line: typer.echo(f"ptinav sim: {line}")
    )


def _start_live_view(serve: bool, address: Optional[str], record: Optional[Path], recorder):
    """The live view of 'ptinav sim', fed from the simulator's hooks."""
    from ptinav.viz.live import SimLiveBridge

    view = _open_live_view(serve, address, record, "world", "ptinav sim")
    return view, SimLiveBridge(view, recorder)


def _open_live_view(serve: bool, address: Optional[str], record: Optional[Path], frame: str, who: str):
    """A Foxglove server and/or an MCAP recording (ptinav.viz.live); one-line errors for
    a missing extra or a busy address."""
    from ptinav.viz import MissingExtra
    from ptinav.viz.live import LiveView, parse_address

    try:
        host, port = parse_address(address)
        view = LiveView(host, port, record=record, serve=serve, fixed_frame=frame)
    except MissingExtra as exc:
        raise UserError(str(exc)) from None
    except (ValueError, OSError, RuntimeError) as exc:
        raise UserError(f"live view: {exc}") from None
    if view.port is not None:
        typer.echo(
            f"{who}: live view on ws://{host}:{view.port} (Foxglove: Open connection → "
            f"Foxglove WebSocket); read-only",
            err=who == "ptinav run",
        )
    if record is not None:
        typer.echo(f"{who}: recording the live view to {record}", err=who == "ptinav run")
    return view


@app.command(rich_help_panel="Robot")
def run(
    config: Optional[Path] = typer.Option(
        None, "--config", "-c", help="Robot configuration (TOML); keys left out keep their defaults."
    ),
    goal: Optional[Tuple[float, float]] = typer.Option(
        None,
        "--goal",
        metavar="X Y",
        help="Goal in the navigation frame: level, at the robot's position and heading at the start "
        "(x ahead, y left), in metres.",
    ),
    out: Optional[Path] = typer.Option(
        None, "--out", help="Write run_metrics.json and trajectory.csv into this directory."
    ),
    bag: Optional[Path] = typer.Option(
        None,
        "--bag",
        metavar="DIR",
        help="Record the sensor streams and the navigator's commands as a rosbag2 MCAP directory "
        "(ptinav replay DIR re-runs them; needs the ros extra).",
    ),
    print_config: bool = typer.Option(
        False,
        "--print-config",
        help="Print the configuration (the defaults, or --config over them) as TOML and exit.",
    ),
    live: bool = _LIVE_OPTION,
    live_address: Optional[str] = _LIVE_ADDRESS_OPTION,
    record: Optional[Path] = typer.Option(
        None,
        "--record",
        metavar="FILE.mcap",
        rich_help_panel="Live view (docs/visualisation.md)",
        help="Record the live view's messages to an MCAP file.",
    ),
) -> None:
    """Drive a real (or emulated) P3-DX with an LMS 200 and a gyro to a goal (docs/robot.md).

    Exit status: 0 at the goal, 1 at the configured time limit or when the search is
    exhausted, 2 for a bad configuration or a device that cannot be opened, 3 when a device
    is lost for longer than [watchdog] device_lost_s during the run, 130 after Ctrl-C,
    143 after SIGTERM.
    """
    from ptinav.config import ConfigError, load_config

    try:
        cfg = load_config(config)
    except ConfigError as exc:
        raise UserError(str(exc)) from None
    if print_config:
        typer.echo(cfg.to_toml(header="ptinav robot configuration (docs/configuration.md)"), nl=False)
        return
    if goal is None:
        raise UserError("--goal X Y is required (the goal in the navigation frame [m])")
    if not all(math.isfinite(v) for v in goal):
        raise UserError("--goal: X and Y must be finite numbers [m]")

    from ptinav.nav.robot import StartupError, describe, run_on_robot

    view = tap = recorder = None
    if bag is not None:
        from ptinav.p3dx_geometry import KINEMATIC_TRACK_M

        recorder = _open_bag(bag, cfg.navigation_params().scan, KINEMATIC_TRACK_M, robot=True)
    if live or live_address is not None or record is not None:  # live view (docs/visualisation.md)
        from ptinav.viz.live import RobotLiveTap

        view = _open_live_view(live or live_address is not None, live_address, record, "nav", "ptinav run")
        tap = RobotLiveTap(view)
    try:
        result = run_on_robot(cfg, (goal[0], goal[1]), out_dir=out, live=tap, recorder=recorder)
    except StartupError as exc:
        raise UserError(str(exc)) from None
    finally:
        if recorder is not None:
            recorder.close()
            typer.echo(
                f"ptinav run: wrote {bag}/ ({', '.join(f'{n} {k}' for k, n in recorder.counts.items())} "
                f"messages)",
                err=True,
            )
        if view is not None:
            view.close()
            typer.echo(f"ptinav run: {view.summary()}", err=True)
    if result.lost is not None:  # the one line that says which device went and how
        typer.echo(f"ptinav run: device lost: {result.lost['message']}", err=True)
    typer.echo(f"ptinav run: {describe(result)}", err=True)
    if out is not None:
        typer.echo(f"ptinav run: wrote {out / 'run_metrics.json'} and {out / 'trajectory.csv'}", err=True)
    raise typer.Exit(result.exit_code)


@app.command("ros", rich_help_panel="ROS 2 (docs/ros.md)")
def ros_node(
    params_file: Optional[Path] = typer.Option(
        None,
        "--params-file",
        metavar="PARAMS.yaml",
        help="A ros__parameters YAML file: the robot configuration's tables (same names and checks) and a ros table.",
    ),
    name: str = typer.Option(
        "ptinav", "--name", help="The node's name (and its entry in the parameter file)."
    ),
    print_params: bool = typer.Option(
        False, "--print-params", help="Print the parameters (defaults, or the file over them) and exit."
    ),
) -> None:
    """Run the navigator as a ROS 2 node: LaserScan, Imu, Odometry and /goal_pose in;
    cmd_vel, a traversability OccupancyGrid, the elevation map, the PTI histogram and
    diagnostics out (docs/ros.md). Needs the ros extra: pip install 'ptinav[ros]'.

    Exit status: 0 after Ctrl-C or SIGTERM (the robot stopped), 2 for a bad parameter file.
    """
    from ptinav.config import ConfigError
    from ptinav.ros.params import load_node_params

    try:
        np_ = load_node_params(params_file, name)
    except ConfigError as exc:
        raise UserError(str(exc)) from None
    except ImportError as exc:
        raise UserError(f"ptinav ros needs the ros extra (pip install 'ptinav[ros]'): {exc}") from None
    if print_params:
        import dataclasses

        typer.echo(f"use_sim_time: {str(np_.use_sim_time).lower()}")
        for k, v in dataclasses.asdict(np_.ros).items():
            typer.echo(f"ros.{k}: {v!r}")
        typer.echo(np_.config.to_toml(header="the robot tables (docs/configuration.md)"), nl=False)
        return
    try:
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from ptinav.ros.node import PtinavNode
    except ImportError as exc:
        raise UserError(f"ptinav ros needs the ros extra (pip install 'ptinav[ros]'): {exc}") from None
    from ptinav.nav.status import StatusLine

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = PtinavNode(
            np_,
            name=name,
            status=StatusLine(np_.config.loop_params().status_rate_hz),
            log=lambda line: typer.echo(f"ptinav ros: {line}", err=True),
        )
        typer.echo(f"ptinav ros: node {name} up; waiting for a goal on {np_.ros.goal_topic}", err=True)
        node.run()
    finally:
        if node is not None:
            node.close()
        rclpy.try_shutdown()
    typer.echo("ptinav ros: stopped (v = ω = 0 sent)", err=True)


@app.command(rich_help_panel="ROS 2 (docs/ros.md)")
def replay(
    bag: Path = typer.Argument(..., help="A rosbag2 directory (MCAP or sqlite3)."),
    out: Optional[Path] = typer.Option(
        None,
        "--out",
        help="Directory for trajectory, map, PTI histograms and cloud (default: runs/replay-NAME).",
    ),
    config: Optional[Path] = typer.Option(
        None,
        "--config",
        metavar="ROBOT.toml",
        help="Navigator parameters (docs/configuration.md); default: the bag's own (ptinav sim --bag), else the defaults.",
    ),
    goal: Optional[Tuple[float, float]] = typer.Option(
        None, "--goal", metavar="X Y", help="Goal in the navigation frame [m]; default: the bag's."
    ),
    scan_topic: str = typer.Option("/scan", "--scan-topic", help="sensor_msgs/LaserScan topic."),
    imu_topic: str = typer.Option("/imu", "--imu-topic", help="sensor_msgs/Imu topic."),
    odom_topic: str = typer.Option("/odom", "--odom-topic", help="nav_msgs/Odometry topic."),
    cmd_topic: str = typer.Option(
        "/cmd_vel", "--cmd-topic", help="The recorded commands (compared with the replay's)."
    ),
    goal_topic: str = typer.Option(
        "/goal_pose", "--goal-topic", help="geometry_msgs/PoseStamped goal topic."
    ),
) -> None:
    """Re-run the navigator offline on a recorded run (docs/ros.md). A bag of
    ptinav sim --bag is replayed with its own parameters, start and goal, and the
    commands are compared with the recorded ones; exit status 1 if they differ."""
    try:
        from ptinav.ros.bag import BagError
        from ptinav.ros.replay import replay as run_replay, write_outputs
    except ImportError as exc:
        raise UserError(f"ptinav replay needs the ros extra (pip install 'ptinav[ros]'): {exc}") from None
    if goal is not None and not all(math.isfinite(v) for v in goal):
        raise UserError("--goal: X and Y must be finite numbers [m]")
    params = _navigation_params(config)
    recorder = None
    try:
        from ptinav.viz import ScanPointRecorder

        recorder = ScanPointRecorder()
    except ImportError:
        pass
    try:
        res = run_replay(
            bag,
            params=params,
            goal_xy=goal,
            on_scans=recorder,
            topics={
                "scan": scan_topic,
                "imu": imu_topic,
                "odom": odom_topic,
                "cmd_vel": cmd_topic,
                "goal": goal_topic,
            },
        )
    except BagError as exc:
        raise UserError(str(exc)) from None
    except ValueError as exc:  # a goal or a message the navigator refuses
        raise UserError(f"{bag}: {' '.join(str(exc).split())}") from None
    out_dir = out if out is not None else Path("runs") / f"replay-{Path(bag).name}"
    write_outputs(res, out_dir, recorder)
    typer.echo(f"wrote {out_dir}/")
    typer.echo(
        f"replay: {res.reason} after {len(res.commands)} cycles "
        f"({res.counts['scan']} scans, {res.counts['imu']} imu, {res.counts['odom']} odometry)"
    )
    if res.recorded:
        same = res.reproduces_recording
        typer.echo(
            f"replay: the {len(res.recorded)} recorded commands are "
            + ("reproduced bit for bit" if same else "NOT reproduced")
        )
        if not same:
            raise typer.Exit(1)


@app.command(rich_help_panel="Robot")
def emulate(
    scenario: str = typer.Argument(..., help="Bundled scenario name (e.g. fig7) or a scenario TOML file."),
    config_out: Optional[Path] = typer.Option(
        None, "--config-out", help="Write a robot configuration that points at the emulated devices."
    ),
    duration: Optional[float] = typer.Option(
        None, "--duration", min=0.0, help="Stop after this many seconds (default: run until Ctrl-C)."
    ),
    port_dir: Path = typer.Option(
        Path("/tmp/ptinav-emulate"),
        "--port-dir",
        help="Directory of the stable device links lms, gyro, robot.",
    ),
    tcp_port: int = typer.Option(
        8101,
        "--tcp-port",
        min=-1,
        max=65535,
        help="Also serve the P3-DX on TCP 127.0.0.1:PORT (0: any free port, -1: none).",
    ),
    robot_via_tcp: bool = typer.Option(
        False,
        "--robot-via-tcp",
        help="Point the written configuration at the TCP server instead of the pseudo-terminal.",
    ),
    seed: Optional[int] = typer.Option(
        None, "--seed", help="Seed of the sensor noise (default: the scenario's)."
    ),
    log_out: Optional[Path] = typer.Option(
        None, "--log-out", help="At exit, write the robot's command and state log and the fault events here."
    ),
    bit_flip_rate: float = typer.Option(
        0.0,
        "--bit-flip-rate",
        min=0.0,
        max=1.0,
        rich_help_panel="Faults (from the robot's first motion)",
        help="Probability per sent byte of one flipped bit.",
    ),
    drop_rate: float = typer.Option(
        0.0,
        "--drop-rate",
        min=0.0,
        max=1.0,
        rich_help_panel="Faults (from the robot's first motion)",
        help="Probability per sent byte that it is lost.",
    ),
    fault_devices: str = typer.Option(
        "lms,gyro,robot",
        "--fault-devices",
        rich_help_panel="Faults (from the robot's first motion)",
        help="Devices whose output gets the bit flips and drops (comma-separated).",
    ),
    laser_stall: Optional[Tuple[float, float]] = typer.Option(
        None,
        "--laser-stall",
        metavar="START LENGTH",
        rich_help_panel="Faults (from the robot's first motion)",
        help="The LMS goes silent LENGTH s from START s after the robot first moves.",
    ),
    laser_reopen: Optional[float] = typer.Option(
        None,
        "--laser-reopen",
        metavar="AT",
        rich_help_panel="Faults (from the robot's first motion)",
        help="The LMS port closes AT s after the robot first moves, and reopens at the same path.",
    ),
    laser_reopen_downtime: float = typer.Option(
        0.3,
        "--laser-reopen-downtime",
        rich_help_panel="Faults (from the robot's first motion)",
        help="How long the LMS port stays closed, in seconds.",
    ),
    lms_variant: Optional[str] = typer.Option(
        None,
        "--lms-variant",
        metavar="MODEL",
        help="The LMS 2xx the laser presents itself as: 200-30106, 211-30106, 221-30106, "
        "291-S05 (ranges only) or 211-S14, 221-S14, 291-S14 (ranges and reflectivity; "
        "the default).",
    ),
    lms_real_time_indices: bool = typer.Option(
        False,
        "--lms-real-time-indices",
        help="The LMS powers up with real-time indices in every scan telegram.",
    ),
) -> None:
    """Serve emulated LMS 2xx, gyro and P3-DX devices fed by the simulator (docs/robot.md).

    The LMS boots at 9600 baud on a pseudo-terminal, the gyro talks at 38400 baud, the
    P3-DX at 115200 baud on a pseudo-terminal and on TCP. The scenario's goal is printed in
    the navigation frame, ready for 'ptinav run --goal X Y'.
    """
    import signal
    import time

    from ptinav.emulated_robot import EmulatedRobot, FaultPlan
    from ptinav.sim.scenario import ScenarioError, load_scenario

    try:
        scn = load_scenario(scenario)
    except ScenarioError as exc:
        raise UserError(f"scenario: {exc}") from None
    try:
        plan = FaultPlan(
            bit_flip_rate=bit_flip_rate,
            drop_rate=drop_rate,
            devices=tuple(d.strip() for d in fault_devices.split(",") if d.strip()),
            laser_stall=laser_stall,
            laser_reopen_at_s=laser_reopen,
            laser_reopen_downtime_s=laser_reopen_downtime,
            seed=0 if seed is None else seed,
        )
        world = EmulatedRobot(
            scn,
            port_dir,
            tcp_port=None if tcp_port < 0 else tcp_port,
            faults=plan,
            seed=seed,
            lms_real_time_indices=lms_real_time_indices,
            **({} if lms_variant is None else {"lms_variant": lms_variant}),
        )
    except ValueError as exc:
        raise UserError(str(exc).replace("FaultPlan.", "faults: ")) from None
    except OSError as exc:
        raise UserError(f"cannot serve the emulated devices ({exc})") from None

    stop = {"requested": False}
    old_term = signal.signal(signal.SIGTERM, lambda *_: stop.update(requested=True))
    try:
        with world:
            ports = world.ports
            gx, gy = world.goal_nav
            echo = lambda text: typer.echo(f"ptinav emulate: {text}")  # noqa: E731
            echo(f"scenario {scn.name}: {scn.description or ''}".rstrip(": "))
            echo(f"lms   {ports['lms']}  ({world.lms.type_string}, boots at 9600 baud)")
            echo(f"gyro  {ports['gyro']}  (VG700M, 38400 baud)")
            echo(
                f"robot {ports['robot']}  (P3-DX, 115200 baud)"
                + (f" and {ports['robot_tcp']}" if "robot_tcp" in ports else "")
            )
            echo(f"goal in the navigation frame: {gx:.4f} {gy:.4f} [m]")
            if config_out is not None:
                cfg = world.robot_config(via_tcp=robot_via_tcp)
                cfg.save(
                    config_out,
                    header=(
                        f"ptinav robot configuration for the emulated devices of scenario {scn.name!r}\n"
                        f"goal in the navigation frame: ptinav run --config {config_out} --goal {gx:.4f} {gy:.4f}"
                    ),
                )
                echo(
                    f"wrote {config_out}; drive with: ptinav run --config {config_out} --goal {gx:.4f} {gy:.4f}"
                )
            if plan.any:
                echo("faults start when the robot first moves")
            t_end = math.inf if duration is None else time.monotonic() + duration
            seen = 0
            while not stop["requested"] and time.monotonic() < t_end:
                time.sleep(0.05)
                world.raise_if_failed()
                events = world.log.events
                for ev in events[seen:]:
                    detail = {k: v for k, v in ev.items() if k not in ("event", "t")}
                    echo(f"{ev['event']} {detail if detail else ''}".rstrip())
                seen = len(events)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, old_term)
        if log_out is not None:
            world.log.write(log_out)
    snap = world.snapshot()
    typer.echo(
        f"ptinav emulate: stopped; robot at ({snap['x']:.2f}, {snap['y']:.2f}) in the navigation "
        f"frame, {snap['distance_to_goal_m']:.2f} m from the goal"
    )


@app.command(rich_help_panel="Visualisation")
def view(
    run_dir: Path = typer.Argument(..., help="A run directory written by 'ptinav sim' (runs/NAME)."),
    png: Optional[Path] = typer.Option(
        None, "--png", metavar="FILE", help="Render headless into this PNG instead of opening a window."
    ),
    color: str = typer.Option("elevation", "--color", help="Point colour: elevation or reflectivity."),
    layer: str = typer.Option(
        "points",
        "--layer",
        help="What to show: points (the laser cloud), elevation or traversability (the map).",
    ),
    width: int = typer.Option(1280, "--width", min=16, max=8192, help="PNG width [pixels]."),
    height: int = typer.Option(800, "--height", min=16, max=8192, help="PNG height [pixels]."),
) -> None:
    """Show a run's terrain cloud, maps and trajectory in Open3D (docs/visualisation.md).

    In the window: C switches the colour, L the layer, R resets the view.
    """
    from ptinav.viz import MissingExtra, load_run
    from ptinav.viz.cloud import COLORS, LAYERS

    if color not in COLORS:
        raise UserError(f"--color: must be one of {', '.join(COLORS)}, got {color!r}")
    if layer not in LAYERS:
        raise UserError(f"--layer: must be one of {', '.join(LAYERS)}, got {layer!r}")
    try:
        run_data = load_run(run_dir)
        if png is not None:
            from ptinav.viz.cloud import render_png

            render_png(run_data, png, color=color, layer=layer, width=width, height=height)
            typer.echo(f"ptinav view: wrote {png}")
        else:
            from ptinav.viz.cloud import show

            show(run_data, color=color, layer=layer)
    except MissingExtra as exc:
        raise UserError(str(exc)) from None
    except (FileNotFoundError, ValueError, RuntimeError) as exc:
        raise UserError(str(exc)) from None


@app.command(rich_help_panel="Development")
def bench(
    cycles: int = typer.Option(300, min=200, help="Navigation cycles of the recorded drive (>= 200)."),
    reference_windows: int = typer.Option(20, min=1, help="Windows on which the NumPy reference runs."),
    distance: float = typer.Option(1000.0, min=10.0, help="Length of the map-growth drive, in metres."),
    json_out: bool = typer.Option(
        False, "--json", help="Print the machine-readable record instead of tables."
    ),
) -> None:
    """Benchmark the navigation core against the NumPy reference (stage medians and p99,
    window sweep ws 31…201, cycle time and memory over a long drive)."""
    import json

    from ptinav.bench import format_table, run_benchmark

    record = run_benchmark(
        cycles=cycles, reference_windows=reference_windows, distance_m=distance, progress=not json_out
    )
    typer.echo(json.dumps(record, indent=2) if json_out else format_table(record))


@app.command(rich_help_panel="Simulation")
def benchmark(
    n: int = typer.Option(1000, "--n", help="Number of worlds (>= 1); every world runs once per TI mode."),
    root_seed: int = typer.Option(0, "--root-seed", help="Root of every world seed (docs/benchmark.md)."),
    families: Optional[str] = typer.Option(
        None,
        "--families",
        metavar="A,B,...",
        help="Families to draw the worlds from, round robin (default: all).",
    ),
    ti: str = typer.Option("polar", "--ti", help="Traversability index: polar, conventional or both."),
    jobs: Optional[int] = typer.Option(
        None, "--jobs", help="Local worker processes (default: the CPUs available; 1: in this process)."
    ),
    dask: Optional[str] = typer.Option(
        None,
        "--dask",
        metavar="tcp://HOST:PORT",
        help="Run the worlds on the Dask cluster of this scheduler instead.",
    ),
    dask_timeout: float = typer.Option(
        10.0, "--dask-timeout", help="Seconds to wait for the Dask scheduler to answer."
    ),
    out: Path = typer.Option(
        Path("runs/benchmark"), "--out", help="Output directory (its results are replaced)."
    ),
    save_worlds: str = typer.Option(
        "failures", "--save-worlds", help="Scenario TOMLs to write into OUT/worlds: failures, all or none."
    ),
    time_scale: float = typer.Option(
        1.0,
        "--time-scale",
        help="Multiply every world's time limit (quick trials; 1 for the benchmark proper).",
    ),
    source: str = typer.Option(
        "ptinav.sim.families",
        "--source",
        metavar="MODULE",
        help="Module of the world families (FAMILIES and make_world(family, seed)).",
    ),
    world: Optional[Tuple[str, int]] = typer.Option(
        None, "--world", metavar="FAMILY SEED", help="Write this world as a scenario TOML and run nothing."
    ),
    write: Optional[Path] = typer.Option(
        None, "--write", metavar="FILE", help="Where --world writes (default: standard output)."
    ),
    config: Optional[Path] = _NAV_CONFIG_OPTION,
) -> None:
    """Run the navigator over many generated worlds and judge it (docs/benchmark.md).

    Writes results.csv, summary.json, table.md, rates.png, gallery/ (one
    image per failure) and worlds/ (scenario TOMLs) into --out.

    PASS: no unsafe run (collision, stall, tip-over), no error, >= 95 % of
    the reachable worlds reached, every unreachable world stopped safely.
    With --ti both the polar TI is judged, the conventional one compared.

    Exit status: 0 PASS, 1 FAIL, 2 a usage error.
    """
    import shlex

    from ptinav.benchmark import runner
    from ptinav.benchmark.report import SAVE_WORLDS, write_report

    try:
        if world is not None:
            _benchmark_write_world(source, world, write, time_scale)
            return
        if write is not None:
            raise UserError("--write: only with --world FAMILY SEED")
        modes = {"polar": ("polar",), "conventional": ("conventional",), "both": ("polar", "conventional")}
        if ti not in modes:
            raise UserError(f"--ti: must be polar, conventional or both, got {ti!r}")
        if save_worlds not in SAVE_WORLDS:
            raise UserError(f"--save-worlds: must be one of {', '.join(SAVE_WORLDS)}, got {save_worlds!r}")
        if not (math.isfinite(dask_timeout) and dask_timeout > 0):
            raise UserError("--dask-timeout: must be a number of seconds > 0")
        fams = None if families is None else families.split(",")
        params = _navigation_params(config)
        tasks = runner.plan_benchmark(
            n,
            root_seed=root_seed,
            families=fams,
            ti_modes=modes[ti],
            jobs=jobs,
            dask=dask,
            source=source,
            time_scale=time_scale,
            params=params,
        )
        if dask is not None:  # fail early, before any world is built
            runner.connect_dask(dask, dask_timeout).close()
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), unit="run", desc="benchmark", disable=None, leave=False)
        bad = {"unsafe": 0, "errors": 0}

        def on_result(res) -> None:
            o = res["row"]["outcome"]
            bad["unsafe"] += o in runner.UNSAFE
            bad["errors"] += o == runner.ERROR
            bar.set_postfix(bad, refresh=False)
            bar.update(1)

        try:
            run = runner.execute(
                tasks, jobs=jobs, dask=dask, on_result=on_result, dask_timeout_s=dask_timeout
            )
        finally:
            bar.close()
    except runner.BenchmarkError as exc:
        raise UserError(str(exc)) from None

    fam_list = sorted({t.family for t in run.tasks}, key=[t.family for t in run.tasks].index)
    cmd = [
        "ptinav",
        "benchmark",
        "--n",
        str(n),
        "--root-seed",
        str(root_seed),
        "--families",
        ",".join(fam_list),
        "--ti",
        ti,
        "--out",
        str(out),
        "--save-worlds",
        save_worlds,
    ]
    if time_scale != 1.0:
        cmd += ["--time-scale", f"{time_scale:g}"]
    if source != runner.DEFAULT_SOURCE:
        cmd += ["--source", source]
    if config is not None:
        cmd += ["--config", str(config)]
    meta = {
        "command": shlex.join(cmd),
        "root_seed": root_seed,
        "n": n,
        "source": source,
        "time_scale": time_scale,
        "execution": run.execution,
        "wall_s": run.wall_s,
    }
    summary = write_report(
        run.rows,
        run.trajectories,
        out,
        scenarios=run.scenarios,
        meta=meta,
        save_worlds=save_worlds,
        time_scale=time_scale,
        source=source if source != runner.DEFAULT_SOURCE else None,
        log=typer.echo,
        config=str(config) if config is not None else None,
    )
    verdict = summary["verdict"]
    for mode, v in verdict["by_ti"].items():
        if mode != verdict["judged_ti"]:
            typer.echo(f"  for comparison (not judged) {v['figures']}")
    typer.echo(verdict["line"])
    if not verdict["pass"]:
        raise typer.Exit(1)


def _benchmark_write_world(
    source: str, world: Tuple[str, int], write: Optional[Path], time_scale: float
) -> None:
    """``ptinav benchmark --world FAMILY SEED [--write FILE]``."""
    from ptinav.benchmark import runner

    if not (math.isfinite(time_scale) and time_scale > 0):
        raise UserError(f"--time-scale: must be a number > 0, got {time_scale!r}")
    family, seed = world
    if seed < 0:
        raise UserError(f"--world: the seed must be >= 0, got {seed}")
    ws = runner.WorldSource(source)
    runner.resolve_families([family], ws.families())
    try:
        w, scn = runner.build_world(ws.make_world, family, seed, time_scale)
    except Exception as exc:
        raise UserError(
            f"--world {family} {seed}: the world cannot be built ({runner._one_line(exc)})"
        ) from None
    hint = (
        f"{family} world {seed} ({'reachable' if w.reachable else 'unreachable'}); run it: "
        f"ptinav sim {write if write is not None else 'FILE.toml'} --seed {runner.run_seed_for(seed)} --ti polar"
    )
    if write is None:
        typer.echo(scn.to_toml(), nl=False)
    else:
        try:
            scn.save(write)
        except OSError as exc:
            raise UserError(f"--write: {write}: {exc.strerror or exc}") from None
        typer.echo(f"wrote {write}")
    typer.echo(hint, err=True)


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point of the ``ptinav`` console script; returns the exit status."""
    try:
        app(args=argv, prog_name="ptinav")  # standalone: usage errors print and exit 2
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except UserError as exc:
        typer.echo(f"ptinav: error: {exc}", err=True)
        return 2
    except KeyboardInterrupt:
        typer.echo("ptinav: interrupted", err=True)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
