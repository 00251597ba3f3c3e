"""The real-time navigation loop on the robot (paper §7.2; docs/robot.md).

Reader threads per device push timestamped samples; the main loop hands them to the
:class:`Navigator` (the simulator's too), which runs one
:class:`ptinav.core.NavigationCycle` call per 7 scans; the loop sends the bounded command;
watchdogs stop the robot when a stream falls silent. The loop knows its devices only
through the small interfaces of :mod:`ptinav.nav.interfaces`.
"""

from ptinav.frames import attitude_from_gravity
from ptinav.nav.interfaces import (
    Base,
    EncoderSample,
    Gyro,
    Laser,
    RateSample,
    ScanSample,
    encoder_sample,
    rate_sample,
    scan_sample,
)
from ptinav.nav.limits import CommandLimiter
from ptinav.nav.loop import EXIT_CODES, LoopResult, NavigationLoop
from ptinav.nav.metrics import TRAJECTORY_COLUMNS, RunMetrics, summary_stats
from ptinav.nav.navigator import Decision, Navigator, TaskParams
from ptinav.nav.params import LoopParams, RobotLimits, WatchdogParams
from ptinav.nav.readers import DeviceReader, RateMeter
from ptinav.nav.status import Status, StatusLine

__all__ = [
    "Base",
    "EncoderSample",
    "Gyro",
    "Laser",
    "RateSample",
    "ScanSample",
    "encoder_sample",
    "rate_sample",
    "scan_sample",
    "CommandLimiter",
    "EXIT_CODES",
    "LoopResult",
    "NavigationLoop",
    "TRAJECTORY_COLUMNS",
    "RunMetrics",
    "summary_stats",
    "LoopParams",
    "RobotLimits",
    "WatchdogParams",
    "Navigator",
    "TaskParams",
    "Decision",
    "attitude_from_gravity",
    "DeviceReader",
    "RateMeter",
    "Status",
    "StatusLine",
]
