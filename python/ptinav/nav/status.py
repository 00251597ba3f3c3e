"""The loop's status line: stream rates, cycle time, pose, distance to the goal and fault
counters, a few times per second (docs/robot.md, "Status line").

On a terminal the line is redrawn in place; into a file or a pipe each update is a line
of its own.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Optional, TextIO


@dataclass(frozen=True)
class Status:
    """What the status line shows.

    Attributes
    ----------
    t : float
        Time since the task start [s].
    state : str
        ``"calibrating gyro"`` (standing still before the task), ``"driving"``,
        ``"waiting"`` (collecting the first scans), ``"stopped: <streams>"`` (a watchdog
        holds the robot), ``"reached"``.
    scan_hz, gyro_hz, encoder_hz : float
        Sample rates over the last second [Hz].
    cycle_ms : float
        Wall time of the last navigation cycle [ms] (NaN before the first).
    latency_ms : float
        Last scan byte → command write of the last cycle [ms] (NaN before the first).
    x, y, yaw : float
        Estimated pose in the navigation frame [m, m, rad].
    distance_m : float
        Distance to the goal [m].
    v, omega : float
        Last command sent [m/s, rad/s].
    faults : dict
        Watchdog trips per stream and other fault counters.
    roll, pitch : float
        Estimated attitude in the navigation frame [rad]: before the first cycle, the
        level start's, from gravity (docs/navigator.md); NaN during the calibration.
    """

    t: float
    state: str
    scan_hz: float
    gyro_hz: float
    encoder_hz: float
    cycle_ms: float
    latency_ms: float
    x: float
    y: float
    yaw: float
    distance_m: float
    v: float
    omega: float
    faults: dict
    roll: float = math.nan
    pitch: float = math.nan

    def line(self) -> str:
        f = self.faults
        return (
            f"{self.t:7.1f} s  {self.state:<16s} scan {self.scan_hz:5.1f} Hz  gyro "
            f"{self.gyro_hz:5.1f} Hz  enc {self.encoder_hz:4.1f} Hz  cycle {self.cycle_ms:5.1f} ms  "
            f"lat {self.latency_ms:5.1f} ms  pose ({self.x:6.2f}, {self.y:6.2f}) "
            f"{math.degrees(self.yaw) % 360.0:5.1f}°  roll {math.degrees(self.roll):+5.1f}° "
            f"pitch {math.degrees(self.pitch):+5.1f}°  goal {self.distance_m:5.2f} m  "
            f"v {self.v:+.2f} ω {self.omega:+.2f}  faults scan {f.get('scan', 0)} gyro "
            f"{f.get('gyro', 0)} enc {f.get('encoder', 0)} crc {f.get('crc', 0)} "
            f"reopen {f.get('reconnects', 0)}"
        )


class StatusLine:
    """Print :class:`Status` updates, at most ``rate_hz`` per second.

    Parameters
    ----------
    rate_hz : float
        Largest update rate [Hz]; 0 prints nothing.
    stream : file, optional
        Where to print (default: standard error).
    """

    def __init__(self, rate_hz: float = 4.0, stream: Optional[TextIO] = None) -> None:
        self.period_s = 1.0 / rate_hz if rate_hz > 0 else math.inf
        self.stream = stream if stream is not None else sys.stderr
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._next = -math.inf
        self._width = 0

    def due(self, now: float) -> bool:
        """Whether an update would be printed at ``now`` [s]."""
        return math.isfinite(self.period_s) and now >= self._next

    def show(self, now: float, status: Status, force: bool = False) -> None:
        if not (force or self.due(now)) or not math.isfinite(self.period_s):
            return
        self._next = now + self.period_s
        text = status.line()
        if self._tty:
            pad = max(0, self._width - len(text))
            self.stream.write("\r" + text + " " * pad)
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End a redrawn line with a newline."""
        if self._tty and self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0
