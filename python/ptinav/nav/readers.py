"""Reader threads: one per device, each turning a driver's blocking reads into timestamped
samples for the loop (docs/robot.md, "Threads").

A reader calls its device's read method with a short timeout, converts what it gets
(:mod:`ptinav.nav.interfaces`), makes the timestamps of its stream strictly increasing
(the drivers guarantee only that they never decrease) and hands each sample to a sink.
When the port goes away (``ConnectionLost``) or the device sends nonsense it cannot
recover from, the reader closes the device and reopens it every ``reconnect_delay_s``
until it answers again or the loop stops; the loop's watchdogs keep the robot stopped
meanwhile.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import replace
from typing import Any, Callable, Deque, Optional

from ptinav.devices.errors import DeviceTimeout

#: Smallest step between two timestamps of one stream [s].
MIN_TIME_STEP_S = 1e-6


class RateMeter:
    """Arrival rate over a sliding window (thread-safe enough for a status line).

    Parameters
    ----------
    window_s : float
        Length of the window [s].
    """

    def __init__(self, window_s: float = 1.0) -> None:
        self.window_s = float(window_s)
        self._times: Deque[float] = deque()
        self._lock = threading.Lock()

    def tick(self, t: float) -> None:
        with self._lock:
            self._times.append(t)
            while self._times and self._times[0] < t - self.window_s:
                self._times.popleft()

    def rate_hz(self, now: float) -> float:
        """Arrivals per second over the window ending at ``now`` [Hz]."""
        with self._lock:
            while self._times and self._times[0] < now - self.window_s:
                self._times.popleft()
            return len(self._times) / self.window_s


class DeviceReader:
    """Read one device in a daemon thread.

    Parameters
    ----------
    name : str
        ``"lms"``, ``"gyro"`` or ``"robot"`` (in counters and messages).
    device : object
        The device; ``close()`` and ``open()`` are used to recover from a lost port.
    read : callable
        ``read(timeout_s) -> raw sample``; raises ``DeviceTimeout`` when nothing came.
    convert : callable
        ``convert(raw) -> sample`` with a ``t`` attribute, or None to reject it.
    sink : callable
        Receives every accepted sample (from the reader thread).
    read_timeout_s : float
        Timeout of each read [s].
    reconnect_delay_s : float
        Pause before each attempt to reopen the device [s].
    """

    def __init__(
        self,
        name: str,
        device: Any,
        read: Callable[[float], Any],
        convert: Callable[[Any], Any],
        sink: Callable[[Any], None],
        *,
        read_timeout_s: float = 0.05,
        reconnect_delay_s: float = 0.5,
    ) -> None:
        self.name = name
        self.device = device
        self._read = read
        self._convert = convert
        self._sink = sink
        self.read_timeout_s = float(read_timeout_s)
        self.reconnect_delay_s = float(reconnect_delay_s)
        self.samples = 0
        self.timeouts = 0
        self.rejected = 0
        self.restamped = 0
        self.errors = 0
        self.reconnects = 0
        self.reconnect_failures = 0
        self.last_error: Optional[str] = None
        self.connected = True
        self._last_t = float("-inf")
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None

    def start(self) -> "DeviceReader":
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name=f"ptinav-{self.name}-reader", daemon=True)
            self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Ask the thread to end and wait for it (at most ``timeout_s``)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def counters(self) -> dict:
        """The reader's counters (samples, timeouts, rejected, restamped, errors,
        reconnects, reconnect_failures, last_error)."""
        return {
            "samples": self.samples,
            "timeouts": self.timeouts,
            "rejected": self.rejected,
            "restamped": self.restamped,
            "errors": self.errors,
            "reconnects": self.reconnects,
            "reconnect_failures": self.reconnect_failures,
            "last_error": self.last_error,
        }

    # -- thread -------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                raw = self._read(self.read_timeout_s)
            except DeviceTimeout:
                self.timeouts += 1
                continue
            except Exception as exc:  # ConnectionLost, ProtocolError, a broken port: reopen
                self.errors += 1
                self.last_error = f"{type(exc).__name__}: {exc}"
                self._reconnect()
                continue
            try:
                sample = self._convert(raw)
            except (TypeError, ValueError, AttributeError):
                sample = None
            if sample is None:
                self.rejected += 1
                continue
            if sample.t <= self._last_t:
                sample = replace(sample, t=self._last_t + MIN_TIME_STEP_S)
                self.restamped += 1
            self._last_t = sample.t
            self.samples += 1
            self._sink(sample)

    def _reconnect(self) -> None:
        self.connected = False
        try:
            self.device.close()
        except Exception:  # closing a dead port may fail in any way; it is gone anyway
            pass
        while not self._stop.wait(self.reconnect_delay_s):
            try:
                self.device.open()
            except Exception as exc:  # DeviceError mostly; whatever it is, try again later
                self.reconnect_failures += 1
                self.last_error = f"reopen failed: {exc}"
                continue
            self.reconnects += 1
            self.connected = True
            return
