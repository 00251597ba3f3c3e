"""Serving emulated devices: pseudo-terminals, TCP, pacing, faults and the worker thread.

An emulator is a :class:`DeviceEmulator` subclass that speaks one protocol (framing from
its codec in :mod:`ptinav.protocols`) over a *link*:

- :class:`PtyLink`: a pseudo-terminal pair from ``os.openpty()``. The driver opens the
  slave path (or a stable symlink to it) with pyserial exactly like a real port. The line
  rate the driver selects is observable here (the slave's termios speed), so an emulator
  can refuse to understand a driver that talks at the wrong rate, as a real UART would.
- :class:`TcpLink`: a listening TCP socket (the P3-DX is also reached over TCP, port 8101
  by default); pyserial opens it as ``socket://127.0.0.1:8101``.

:class:`DeviceEmulator` runs the protocol in a background thread (``start()`` /
``stop()``), paces output at the emulated line rate (10 bits per byte, 8N1), and injects
faults (:class:`FaultConfig`: bit flips, dropped bytes, stalls; ``reopen_port()``).
"""

from __future__ import annotations

import abc
import errno
import os
import select
import socket
import termios
import threading
import time
import tty
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Deque, Optional, Tuple, Union

import numpy as np

_SPEEDS = {
    getattr(termios, f"B{n}"): n
    for n in (
        50,
        75,
        110,
        134,
        150,
        200,
        300,
        600,
        1200,
        1800,
        2400,
        4800,
        9600,
        19200,
        38400,
        57600,
        115200,
        230400,
        460800,
        500000,
        576000,
        921600,
        1000000,
    )
    if hasattr(termios, f"B{n}")
}
_CONSTANTS = {v: k for k, v in _SPEEDS.items()}


class PtyLink:
    """A pseudo-terminal pair; the device side is the master, the driver opens ``path``.

    Parameters
    ----------
    symlink : str or Path, optional
        Publish the slave under this stable path (a symlink, replaced atomically), so
        that a driver can reopen the "same port" after :meth:`renew`.
    baud : int
        Initial termios speed of the slave [bit/s].
    """

    def __init__(self, symlink: Union[str, Path, None] = None, baud: int = 9600) -> None:
        self._symlink = Path(symlink) if symlink is not None else None
        self._master = -1
        self._slave = -1
        self.slave_name = ""
        self.generation = 0
        self._open_pair(baud)

    def _open_pair(self, baud: int) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line editing, no output processing
        attrs = termios.tcgetattr(slave)
        speed = _CONSTANTS.get(int(baud))
        if speed is not None:
            attrs[4] = attrs[5] = speed
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.slave_name = os.ttyname(slave)
        if self._symlink is not None:
            tmp = self._symlink.with_name(self._symlink.name + ".new")
            if tmp.is_symlink() or tmp.exists():
                tmp.unlink()
            os.symlink(self.slave_name, tmp)
            os.replace(tmp, self._symlink)

    @property
    def path(self) -> str:
        """What the driver opens: the symlink if one was asked for, else the slave."""
        return str(self._symlink) if self._symlink is not None else self.slave_name

    def read(self, timeout_s: float) -> bytes:
        if self._master < 0:
            time.sleep(max(0.0, timeout_s))
            return b""
        try:
            r, _, _ = select.select([self._master], [], [], max(0.0, timeout_s))
            if not r:
                return b""
            return os.read(self._master, 65536)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as exc:
            if exc.errno in (errno.EIO, errno.EBADF):
                return b""
            raise

    def write(self, data: bytes) -> int:
        """Write what the pty takes now; returns the bytes written (the rest is lost)."""
        if self._master < 0 or not data:
            return 0
        try:
            return os.write(self._master, data)
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError as exc:
            if exc.errno in (errno.EIO, errno.EBADF):
                return 0
            raise

    def line_baud(self) -> Optional[int]:
        """The line rate the driver set on its side [bit/s], or None if unknown."""
        if self._slave < 0:
            return None
        try:
            return _SPEEDS.get(termios.tcgetattr(self._slave)[4])
        except termios.error:
            return None

    def hang_up(self) -> None:
        """Close both ends: the driver's port fails like an unplugged adapter."""
        for fd in (self._master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = -1

    def renew(self, baud: Optional[int] = None) -> None:
        """Hang up and create a new pair (the symlink now points to it)."""
        self.hang_up()
        self._open_pair(baud if baud is not None else 9600)
        self.generation += 1

    def close(self) -> None:
        self.hang_up()
        if self._symlink is not None and self._symlink.is_symlink():
            try:
                self._symlink.unlink()
            except OSError:
                pass


class TcpLink:
    """A TCP server for one client at a time (``socket://host:port`` for pyserial).

    Parameters
    ----------
    host : str
        Address to listen on (default loopback).
    port : int
        TCP port (default 8101, where Pioneer simulators listen; 0 picks a free one).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8101) -> None:
        self._srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._srv.bind((host, int(port)))
        self._srv.listen(1)
        self._srv.setblocking(False)
        self._client: Optional[socket.socket] = None
        self.generation = 0

    @property
    def address(self) -> Tuple[str, int]:
        return self._srv.getsockname()[:2]

    @property
    def path(self) -> str:
        host, port = self.address
        return f"socket://{host}:{port}"

    @property
    def connected(self) -> bool:
        return self._client is not None

    def _drop_client(self) -> None:
        if self._client is not None:
            try:
                self._client.close()
            except OSError:
                pass
            self._client = None
            self.generation += 1

    def read(self, timeout_s: float) -> bytes:
        sock = self._client if self._client is not None else self._srv
        try:
            r, _, _ = select.select([sock], [], [], max(0.0, timeout_s))
        except (OSError, ValueError):
            return b""
        if not r:
            return b""
        if self._client is None:
            try:
                client, _ = self._srv.accept()
            except (BlockingIOError, OSError):
                return b""
            client.setblocking(False)
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._client = client
            self.generation += 1
            return b""
        try:
            data = self._client.recv(65536)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            data = b""
        if not data:
            self._drop_client()
        return data

    def write(self, data: bytes) -> int:
        if self._client is None or not data:
            return 0
        try:
            return self._client.send(data)
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError:
            self._drop_client()
            return 0

    def line_baud(self) -> Optional[int]:
        return None

    def hang_up(self) -> None:
        self._drop_client()

    def renew(self, baud: Optional[int] = None) -> None:
        self._drop_client()

    def close(self) -> None:
        self._drop_client()
        try:
            self._srv.close()
        except OSError:
            pass


Link = Union[PtyLink, TcpLink]


@dataclass(frozen=True)
class FaultConfig:
    """Faults an emulator injects into what it sends.

    Attributes
    ----------
    bit_flip_rate : float
        Probability per sent byte that one of its bits flips (0 … 1).
    drop_rate : float
        Probability per sent byte that it is lost (0 … 1).
    stall_period_s : float or None
        A stall starts every this many seconds [s] (None: no scheduled stalls).
    stall_duration_s : float
        Length of each scheduled stall [s]: the device neither sends nor listens.
    seed : int
        Seed of the fault random generator.
    """

    bit_flip_rate: float = 0.0
    drop_rate: float = 0.0
    stall_period_s: Optional[float] = None
    stall_duration_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("bit_flip_rate", "drop_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"FaultConfig.{name}: must be within 0 … 1, got {v}")
        if self.stall_period_s is not None and not self.stall_period_s > 0:
            raise ValueError("FaultConfig.stall_period_s: must be positive or None")
        if not self.stall_duration_s >= 0:
            raise ValueError("FaultConfig.stall_duration_s: must be >= 0")


@dataclass
class EmulatorStats:
    """Byte-level statistics of a :class:`DeviceEmulator`."""

    bytes_in: int = 0
    bytes_out: int = 0
    bits_flipped: int = 0
    bytes_dropped: int = 0
    bytes_overflowed: int = 0  #: the driver did not read; the pty buffer was full
    baud_mismatch_bytes: int = 0  #: bytes lost because the two sides' rates differ
    stalls: int = 0
    reopens: int = 0


class DeviceEmulator(abc.ABC):
    """Base of the emulators: a protocol state machine served from a worker thread.

    Subclasses implement :meth:`on_bytes` (input from the driver), :meth:`on_tick`
    (periodic output; returns the next time it wants to run) and optionally
    :meth:`on_link_reset`. They send with :meth:`send`.

    Parameters
    ----------
    link : PtyLink or TcpLink
        Where the driver connects.
    baud : int or None
        Emulated line rate [bit/s]; None for an untimed link (TCP).
    faults : FaultConfig, optional
        Injected faults (none by default).
    pace : bool
        Send no faster than ``baud`` allows (10 bits per byte).
    check_baud : bool
        Ignore input and lose output while the driver's line rate differs from ``baud``.
    """

    def __init__(
        self,
        link: Link,
        *,
        baud: Optional[int],
        faults: Optional[FaultConfig] = None,
        pace: bool = True,
        check_baud: bool = True,
    ) -> None:
        self.link = link
        self._baud = baud
        self.faults = faults or FaultConfig()
        self.pace = pace
        self.check_baud = check_baud
        self.stats = EmulatorStats()
        self.error: Optional[BaseException] = None
        self._out: Deque[Tuple[bytes, Optional[int]]] = deque()
        self._credit = 0.0
        self._last_drain = time.monotonic()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._stalled_until = 0.0
        self._reopen_request: Optional[float] = None
        self._generation = getattr(link, "generation", 0)

    # -- control (any thread) --------------------------------------------------------
    @property
    def faults(self) -> FaultConfig:
        """Injected faults; may be replaced while running (reseeds the fault generator)."""
        return self._faults

    @faults.setter
    def faults(self, value: FaultConfig) -> None:
        if not isinstance(value, FaultConfig):
            raise ValueError("faults: expected a FaultConfig")
        self._rng = np.random.default_rng(value.seed)
        self._faults = value

    @property
    def port(self) -> str:
        """What a driver opens: a device path or ``socket://`` URL."""
        return self.link.path

    @property
    def baud(self) -> Optional[int]:
        return self._baud

    def set_baud(self, baud: Optional[int]) -> None:
        """Change the emulated line rate; bytes already queued keep their rate."""
        self._baud = baud

    def start(self) -> "DeviceEmulator":
        if self._thread is not None:
            return self
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=type(self).__name__, daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the worker thread and close the link."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        self.link.close()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def __enter__(self) -> "DeviceEmulator":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def stall(self, duration_s: float) -> None:
        """Go silent for ``duration_s`` [s]: send nothing, ignore input."""
        with self._lock:
            self._stalled_until = max(self._stalled_until, time.monotonic() + float(duration_s))
            self.stats.stalls += 1

    def reopen_port(self, downtime_s: float = 0.2) -> None:
        """Close the port (the driver's reads fail) and reopen it after ``downtime_s``.

        On a :class:`PtyLink` with a symlink the driver can reopen the same path.
        """
        with self._lock:
            self._reopen_request = float(downtime_s)

    def raise_if_failed(self) -> None:
        """Re-raise an exception that ended the worker thread."""
        if self.error is not None:
            raise self.error

    # -- for subclasses (worker thread) -----------------------------------------------
    @abc.abstractmethod
    def on_bytes(self, data: bytes, now: float) -> None:
        """Handle bytes the driver sent (protocol input), at monotonic time ``now``."""

    def on_tick(self, now: float) -> float:
        """Periodic work; returns the monotonic time of the next call."""
        return now + 0.05

    def on_link_reset(self) -> None:
        """The link was renewed (port reopened, TCP client changed)."""

    def send(self, data: bytes) -> None:
        """Queue ``data`` for output at the current line rate."""
        if data:
            self._out.append((bytes(data), self._baud))

    @property
    def output_pending(self) -> int:
        return sum(len(c) for c, _ in self._out)

    # -- worker ---------------------------------------------------------------------
    def _run(self) -> None:
        f = None
        next_stall = float("inf")
        next_tick = time.monotonic()
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if self.faults is not f:  # (re)schedule stalls of a new configuration
                    f = self.faults
                    next_stall = now + f.stall_period_s if f.stall_period_s else float("inf")
                with self._lock:
                    reopen, self._reopen_request = self._reopen_request, None
                if reopen is not None:
                    self._do_reopen(reopen)
                    continue
                gen = getattr(self.link, "generation", 0)
                if gen != self._generation:
                    self._generation = gen
                    self._out.clear()
                    self.on_link_reset()
                if now >= next_stall:
                    with self._lock:
                        self._stalled_until = max(self._stalled_until, now + f.stall_duration_s)
                        self.stats.stalls += 1
                    next_stall += f.stall_period_s
                stalled = now < self._stalled_until
                if not stalled:
                    if now >= next_tick:
                        next_tick = self.on_tick(now)
                    self._drain(now)
                else:
                    self._last_drain = now
                    self._credit = 0.0
                wake = min(next_tick, next_stall, self._stalled_until if stalled else next_tick)
                wait = max(0.0, min(wake - time.monotonic(), 0.05))
                if self._out and not stalled:
                    wait = min(wait, 0.002)
                data = self.link.read(wait)
                if not data:
                    continue
                self.stats.bytes_in += len(data)
                if time.monotonic() < self._stalled_until:
                    continue
                if self.check_baud and self._baud is not None:
                    line = self.link.line_baud()
                    if line is not None and line != self._baud:
                        self.stats.baud_mismatch_bytes += len(data)
                        continue
                self.on_bytes(data, time.monotonic())
        except BaseException as exc:  # recorded for raise_if_failed(); the thread ends
            self.error = exc

    def _do_reopen(self, downtime_s: float) -> None:
        self.link.hang_up()
        self._out.clear()
        self.stats.reopens += 1
        self._stop.wait(downtime_s)
        if self._stop.is_set():
            return
        self.link.renew(self._baud if self._baud else None)
        self._generation = getattr(self.link, "generation", 0)
        self.on_link_reset()

    def _drain(self, now: float) -> None:
        if not self._out:
            self._credit = 0.0
            self._last_drain = now
            return
        paced = self.pace
        if paced:
            rate = self._out[0][1]
            if rate:
                self._credit += (now - self._last_drain) * rate / 10.0
                self._credit = min(self._credit, max(64.0, rate / 10.0 * 0.02))
        self._last_drain = now
        while self._out:
            chunk, rate = self._out[0]
            if paced and rate:
                n = int(self._credit)
                if n <= 0:
                    break
                part = chunk[:n]
                self._credit -= len(part)
            else:
                part = chunk
            if len(part) < len(chunk):
                self._out[0] = (chunk[len(part) :], rate)
            else:
                self._out.popleft()
            self._write_out(part, rate)

    def _write_out(self, part: bytes, rate: Optional[int]) -> None:
        if self.check_baud and rate is not None:
            line = self.link.line_baud()
            if line is not None and line != rate:
                self.stats.baud_mismatch_bytes += len(part)
                return
        f = self.faults
        if f.bit_flip_rate > 0 or f.drop_rate > 0:
            arr = np.frombuffer(part, dtype=np.uint8).copy()
            if f.bit_flip_rate > 0:
                flip = self._rng.random(arr.size) < f.bit_flip_rate
                k = int(flip.sum())
                if k:
                    arr[flip] ^= np.uint8(1) << self._rng.integers(0, 8, k).astype(np.uint8)
                    self.stats.bits_flipped += k
            if f.drop_rate > 0:
                keep = self._rng.random(arr.size) >= f.drop_rate
                self.stats.bytes_dropped += int((~keep).sum())
                arr = arr[keep]
            part = arr.tobytes()
        written = self.link.write(part)
        self.stats.bytes_out += written
        self.stats.bytes_overflowed += len(part) - written
