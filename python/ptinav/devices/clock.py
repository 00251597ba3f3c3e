"""Byte-arrival timing and the serial link shared by the drivers (docs/devices.md).

Every timestamp of the device layer is ``time.monotonic()`` taken when the read that
delivered a telegram's last byte returned: the bytes arrived at most one read slice
(``SLICE_S``) earlier. :class:`TimedPort` wraps a pyserial port (a device path, or a
``socket://host:port`` URL) and turns pyserial's exceptions into the typed errors of
:mod:`ptinav.devices.errors`.
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Deque, Optional, Tuple

import serial

from ptinav.devices.errors import ConnectionLost, PortNotFound

#: Longest a single blocking read waits [s]; bounds the timestamp error of a byte.
SLICE_S = 0.005


def monotonic() -> float:
    """The clock of every device timestamp [s] (``time.monotonic``)."""
    return time.monotonic()


class TimedPort:
    """A pyserial port opened with typed errors, read in timestamped chunks.

    Parameters
    ----------
    port : str
        Device path (``/dev/ttyUSB0``) or pyserial URL (``socket://127.0.0.1:8101``).
    baudrate : int
        Line rate [bit/s]; 8 data bits, no parity, 1 stop bit.
    """

    def __init__(self, port: str, baudrate: int) -> None:
        if not isinstance(port, str) or not port:
            raise ValueError("port: expected a device path or URL, got %r" % (port,))
        if int(baudrate) <= 0:
            raise ValueError("baudrate: must be positive, got %r" % (baudrate,))
        self.port = port
        self.baudrate = int(baudrate)
        problem = port_problem(port)
        if problem is not None:
            raise PortNotFound(port, problem)
        try:
            self._ser = serial.serial_for_url(
                port,
                baudrate=self.baudrate,
                bytesize=8,
                parity="N",
                stopbits=1,
                timeout=SLICE_S,
                write_timeout=2.0,
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise PortNotFound(port, f"cannot open at {self.baudrate} baud ({exc})") from None

    @property
    def is_open(self) -> bool:
        return self._ser is not None and self._ser.is_open

    def read(self, max_wait_s: float) -> Tuple[bytes, float]:
        """Bytes that arrive within ``max_wait_s``, and the arrival time [s].

        Returns as soon as at least one byte is there (with everything already buffered),
        or ``(b"", now)`` after ``max_wait_s``.
        """
        deadline = time.monotonic() + max(0.0, max_wait_s)
        while True:
            try:
                waiting = self._ser.in_waiting
                data = self._ser.read(max(1, waiting))
                if data:
                    more = self._ser.in_waiting
                    if more:
                        data += self._ser.read(more)
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                raise ConnectionLost(f"{self.port}: read failed ({exc})") from None
            now = time.monotonic()
            if data or now >= deadline:
                return data, now

    def write(self, data: bytes) -> None:
        """Send ``data`` completely, or raise :class:`ConnectionLost`."""
        try:
            self._ser.write(data)
            self._ser.flush()
        except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
            raise ConnectionLost(f"{self.port}: write failed ({exc})") from None

    def discard_input(self) -> None:
        """Drop whatever the OS has buffered from the device."""
        try:
            self._ser.reset_input_buffer()
        except (serial.SerialException, OSError, AttributeError):
            pass

    def close(self) -> None:
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except (serial.SerialException, OSError):
                pass


def port_problem(port: str) -> Optional[str]:
    """Why ``port`` cannot name a port, or None: a device path (not empty, no NUL, no
    control characters) or ``socket://HOST:PORT`` with PORT in 1 … 65535 (the only URL
    the drivers use; pyserial's others are not supported)."""
    if not isinstance(port, str) or not port.strip():
        return "must be a device path or socket://HOST:PORT, got an empty name"
    if any(ord(c) < 32 for c in port):
        return "must not contain control characters (NUL, newline …)"
    if "://" not in port:
        return None
    scheme, _, rest = port.partition("://")
    if scheme != "socket":
        return f"URL scheme {scheme!r} is not supported: use a device path or socket://HOST:PORT"
    host, sep, number = rest.rpartition(":")
    if not sep or not host or "/" in number or "?" in number:
        return "must be socket://HOST:PORT, e.g. socket://127.0.0.1:8101"
    if not number.isdigit() or not 1 <= int(number) <= 65535:
        return f"TCP port must be 1 … 65535, got {number!r}"
    return None


def open_port(port: str, baudrate: int) -> TimedPort:
    """Open ``port`` at ``baudrate``; :class:`PortNotFound` names the port if it cannot."""
    return TimedPort(port, baudrate)


def sleep_until(deadline: float) -> None:
    """Sleep until ``time.monotonic()`` reaches ``deadline``."""
    left = deadline - time.monotonic()
    if left > 0:
        time.sleep(left)


def remaining(deadline: float) -> float:
    """Seconds left until ``deadline`` (0 when past)."""
    return max(0.0, deadline - time.monotonic())


def deadline_after(timeout_s: Optional[float]) -> float:
    """The monotonic time ``timeout_s`` from now (``inf`` for ``None``)."""
    return float("inf") if timeout_s is None else time.monotonic() + float(timeout_s)


class SteadyRateClock:
    """Dates the packets of a device that sends at a steady rate, from how they arrive.

    A packet can arrive late, never early. A busy host reads a serial port in bursts:
    the packets that waited in its buffer come in one read, and all carry that read's
    late arrival time. Dated so, a gyro's rates are integrated over the wrong intervals
    (docs/devices.md, "Rate gyro"). So the packets of one read are dated back from its arrival
    at the device's period T, the last of them at the arrival. A packet that comes alone
    in its read keeps its arrival time, so a device that really pauses is dated as it
    sends.

    T is measured between packets that came alone in their reads (late by at most one
    poll of the reader): the time between the oldest and the newest of the last
    ``history`` of them, over the packets counted in between. Until they span
    ``min_span`` packets, a read's packets keep the times they were given. Dates never
    decrease, and a date is never later than the packet's arrival.

    Parameters
    ----------
    history : int
        How many lone packets give the period (64).
    min_span : int
        How many packets they must span before a burst is dated back (50).
    """

    def __init__(self, history: int = 64, min_span: int = 50) -> None:
        if not (
            isinstance(history, int)
            and isinstance(min_span, int)
            and 2 <= history <= 10000
            and 1 <= min_span <= 1_000_000
        ):
            raise ValueError("history, min_span: integers, history in 2 … 10000, min_span in 1 … 10⁶")
        self._lone: Deque[Tuple[int, float]] = deque(maxlen=history)
        self.min_span = min_span
        self.reset()

    def reset(self) -> None:
        self._lone.clear()
        self._count = 0  # packets seen
        self._last = -math.inf

    @property
    def period_s(self) -> float:
        """The period T in use [s] (NaN until it is known)."""
        lone = self._lone
        if len(lone) < 2 or lone[-1][0] - lone[0][0] < self.min_span:
            return math.nan
        return (lone[-1][1] - lone[0][1]) / (lone[-1][0] - lone[0][0])

    def date_read(self, arrivals) -> list:
        """The dates [s] of the packets of one read, given their arrival times (in
        order; the parser's, from the read's time and the bytes after each packet)."""
        arrivals = [float(a) for a in arrivals]
        n = len(arrivals)
        if n == 0:
            return []
        self._count += n
        period = self.period_s
        if n == 1:
            if not self._lone or arrivals[0] > self._lone[-1][1]:
                self._lone.append((self._count, arrivals[0]))
            dates = arrivals
        elif math.isnan(period):
            dates = arrivals
        else:
            end = arrivals[-1]
            dates = [min(a, end - (n - 1 - i) * period) for i, a in enumerate(arrivals)]
        out = []
        for d, a in zip(dates, arrivals):
            d = min(a, max(d, self._last + 1e-6))
            self._last = d
            out.append(d)
        return out
