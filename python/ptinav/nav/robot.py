"""``ptinav run``: open the three devices a configuration names, drive to the goal, record
the run (docs/robot.md).

Start-up problems (a missing port, a device that does not answer, the wrong device on
the port) are :class:`StartupError` with a one-line message naming the device, its
configuration key and its port; whatever was opened before is closed again.
"""

from __future__ import annotations

import math
from contextlib import ExitStack
from pathlib import Path
from typing import Optional, Tuple

from ptinav.devices.errors import DeviceError
from ptinav.devices.gyro import CrossbowVG700
from ptinav.devices.lms200 import LMS200
from ptinav.devices.p3dx import P3DX, VelocityLimits
from ptinav.nav.loop import DEVICE_OF, LoopResult, NavigationLoop
from ptinav.nav.status import StatusLine
from ptinav.protocols.arcos import P3DXParams


class StartupError(RuntimeError):
    """A device could not be opened; the message is one line naming device and port."""


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def open_devices(cfg, stack: ExitStack) -> Tuple[LMS200, CrossbowVG700, P3DX]:
    """Open the robot, the gyro and the laser of ``cfg`` (a :class:`ptinav.config.Config`);
    each is registered with ``stack`` to be closed.

    The robot is opened first, so that a failing sensor start-up finds the motors already
    under control (stopped) and closes them again.

    Raises
    ------
    StartupError
        Naming the device, its key in the configuration and the driver's reason.
    """
    lim = cfg.limits
    robot = P3DX(
        cfg.robot.port,
        VelocityLimits(lim.max_speed_mps, lim.max_turn_rate_radps),
        baudrate=cfg.robot.baud,
        params=P3DXParams(ticks_per_m=cfg.robot.ticks_per_m),
        pulse_period_s=cfg.robot.pulse_period_s,
    )
    gyro = CrossbowVG700(
        cfg.gyro.port,
        rate_range_dps=cfg.gyro.rate_range_dps,
        accel_range_g=cfg.gyro.accel_range_g,
        mode=cfg.gyro.mode,
    )
    laser = LMS200(
        cfg.lms.port,
        baudrate=cfg.lms.baud,
        reflectivity=cfg.lms.reflectivity,
        output_delay_s=float(cfg.lms.output_delay_s),
    )
    for stream, dev in (("encoder", robot), ("gyro", gyro), ("scan", laser)):
        _, what, key, _ = DEVICE_OF[stream]
        try:
            dev.open()
        except DeviceError as exc:
            raise StartupError(
                _one_line(f"{what}, {key} = {getattr(dev, 'port_name', '?')}: {exc}")
            ) from None
        stack.callback(_close_quietly, dev)
    return laser, gyro, robot


def _close_quietly(dev) -> None:
    try:
        dev.close()
    except Exception:  # closing after a failure must not hide the failure
        pass


def run_on_robot(
    cfg,
    goal_xy: Tuple[float, float],
    out_dir: Optional[Path] = None,
    status: Optional[StatusLine] = None,
    live=None,
    recorder=None,
) -> LoopResult:
    """Open the devices of ``cfg``, drive to ``goal_xy`` (navigation frame) [m], write
    ``run_metrics.json`` and ``trajectory.csv`` into ``out_dir`` if given.

    ``live`` (a :class:`ptinav.viz.live.RobotLiveTap`, optional) observes the cycle and
    the base for the live view; it changes nothing the loop does. ``recorder`` (a
    :class:`ptinav.ros.bag.RunRecorder`, optional) records what the navigator gets.

    Raises
    ------
    StartupError
        A device could not be opened.
    """
    with ExitStack() as stack:
        laser, gyro, robot = open_devices(cfg, stack)
        cycle = None
        if live is not None:  # live view (ptinav.viz.live): observers around the cycle and the base
            from ptinav.core import NavigationCycle
            from ptinav.nav.navigator import with_goal_margin

            cycle = live.wrap_cycle(
                NavigationCycle(with_goal_margin(cfg.navigation_params(), cfg.task_params()))
            )
            robot = live.wrap_base(robot)
        loop = NavigationLoop(
            laser,
            gyro,
            robot,
            goal_xy,
            params=cfg.navigation_params(),
            limits=cfg.robot_limits(),
            watchdog=cfg.watchdog_params(),
            loop=cfg.loop_params(),
            task=cfg.task_params(),
            status=status,
            cycle=cycle,
            recorder=recorder,
        )
        result = loop.run()  # closes the devices (motors stopped first)
    if out_dir is not None:
        result.metrics.write(out_dir, extra=result.summary(loop.goal_xy))
        loop.cycle.save_map(Path(out_dir) / "map.npz")  # in frame n: frame_origin zero
    return result


def describe(result: LoopResult) -> str:
    """One line: how the run ended, its timing and its faults."""
    s = result.metrics.summary()
    lat, jit = s["latency_s"], s["abs_jitter_s"]

    def ms(v):
        return "n/a" if v is None or not math.isfinite(v) else f"{1e3 * v:.1f} ms"

    f = result.faults
    how = {
        "reached": "reached the goal",
        "time_limit": "gave up at the time limit",
        "gave_up": "gave up: the search is exhausted",
        "device_lost": "stopped, device lost",
        "interrupted": "interrupted",
        "terminated": "terminated",
        "stopped": "stopped",
    }.get(result.reason, result.reason)
    return (
        f"{how} after {result.duration_s:.1f} s and {result.cycles} cycles, "
        f"{result.distance_to_goal_m:.2f} m from the goal; latency median {ms(lat['median'])}, "
        f"p99 {ms(lat['p99'])}; |jitter| median {ms(jit['median'])}, p99 {ms(jit['p99'])}; "
        f"watchdog stops: scan {f['scan_watchdog']}, gyro {f['gyro_watchdog']}, "
        f"encoder {f['encoder_watchdog']}; reconnects {f['reconnects']}"
    )
