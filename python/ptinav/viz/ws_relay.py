"""A queue per viewer of the live view, and a count of what each viewer loses, in a
process of its own (docs/visualisation.md, "Guarantees").

The Foxglove SDK drops the oldest messages of a viewer that falls behind its backlog but
reports no count. So viewers connect to this relay instead of the SDK's server. For each
viewer it opens a connection of its own to the SDK's server (on loopback), reads it as
soon as the SDK sends, and forwards every frame through that viewer's queue of
``backlog`` frames. A viewer that does not keep up fills its socket buffers, then its
queue; from then on the oldest *data* frame (binary: message data) in its queue is
dropped and counted for that viewer. Text frames, the protocol's control messages
(serverInfo, advertise, status, …), are never dropped, so the channels a viewer knows stay
right. What a viewer sends goes to the SDK unchanged; the SDK's server advertises no
capability, so nothing a viewer sends can reach the navigator.

The relay runs as a child process (:class:`RelayProcess`) so that none of its work takes
the interpreter lock of the process that runs the control loop: that process does
exactly what it did with viewers connected to the SDK directly (the SDK's own threads
send one copy per viewer connection). This file is run as a script and imports nothing
of ptinav, only the standard library and ``websockets``.

Talking to the parent (one JSON object a line):

- child → parent: ``{"port": N}`` once it listens, or ``{"error": "…"}`` if it cannot;
  then ``{"clients": {...}}`` whenever a count changed (at most every
  ``REPORT_PERIOD_S``) and once more when it ends;
- parent → child: nothing but the end of its standard input, on which the relay closes
  every connection and exits (also when the parent dies, since the pipe then closes).
"""

from __future__ import annotations

import asyncio
import collections
import io
import json
import select
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Dict, List

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
#: Largest frame a viewer may send [bytes]; its messages are small JSON (subscribe, …).
MAX_VIEWER_FRAME = 1 << 20
#: Viewers whose counts are listed; beyond it the oldest disconnected ones are summed up
#: under "earlier" (a viewer reconnecting in a loop must not grow the table without bound).
MAX_VIEWERS_KEPT = 64
#: Kernel send buffer of each viewer's connection [bytes] (Linux doubles it). Left to
#: itself the kernel grows it to megabytes, seconds of the stream, which a stalled viewer
#: would fill before its queue; 64 KiB still carries the stream (about 0.45 MB/s) over a
#: link of 100 ms round trip.
VIEWER_SNDBUF = 64 * 1024
#: Viewers connected at once; one more is refused (close code 1013, "try again later"),
#: so that connections in a loop cannot multiply the relay's queues and the SDK's.
MAX_VIEWERS_CONNECTED = 16
#: Shortest time between two reports of the counts to the parent [s].
REPORT_PERIOD_S = 0.2
#: How long the relay waits for a viewer to answer its closing handshake [s].
CLOSE_TIMEOUT_S = 1.0
#: How long the parent waits for the relay to listen [s] (a cold start imports websockets).
START_TIMEOUT_S = 20.0


# -- the child process ------------------------------------------------------------------
class ViewerCounts:
    """What one viewer got: frames ``forwarded``, data frames ``dropped``."""

    __slots__ = ("forwarded", "dropped", "connected")

    def __init__(self) -> None:
        self.forwarded, self.dropped, self.connected = 0, 0, True

    def as_dict(self) -> dict:
        return {"forwarded": self.forwarded, "dropped": self.dropped, "connected": self.connected}


def push_bounded(queue: collections.deque, frame, backlog: int) -> int:
    """Append ``frame`` to a viewer's ``queue`` of at most ``backlog`` frames and return
    how many data frames were dropped for it (0 or 1). When the queue is full, its oldest
    data (``bytes``) frame makes room; if it holds only control (``str``) frames, a new
    data frame is itself dropped and a control frame goes in regardless (control frames
    are few: one serverInfo, an advertise per channel change, status)."""
    if len(queue) < backlog:
        queue.append(frame)
        return 0
    for i, queued in enumerate(queue):
        if not isinstance(queued, str):
            del queue[i]
            queue.append(frame)
            return 1
    if isinstance(frame, str):
        queue.append(frame)
        return 0
    return 1


class Relay:
    """The relay's state and its asyncio tasks (in the child process)."""

    def __init__(self, upstream_port: int, backlog: int, out) -> None:
        self.upstream = f"ws://127.0.0.1:{int(upstream_port)}"
        self.backlog = int(backlog)
        self._out = out
        self._viewers: Dict[str, ViewerCounts] = {}
        self._queues: Dict[str, collections.deque] = {}
        self._earlier = ViewerCounts()
        self._earlier.connected = False
        self._changed = True

    def send_line(self, obj: dict) -> None:
        self._out.write(json.dumps(obj) + "\n")
        self._out.flush()

    def counts(self) -> dict:
        out = {a: c.as_dict() for a, c in self._viewers.items()}
        if self._earlier.forwarded or self._earlier.dropped:
            out["earlier"] = self._earlier.as_dict()
        return out

    async def report(self) -> None:
        while True:
            await asyncio.sleep(REPORT_PERIOD_S)
            if self._changed:
                self._changed = False
                self.send_line({"clients": self.counts()})

    def abandon_queues(self) -> None:
        """At the end: the data frames still queued for a viewer never reach it; they
        count as dropped for it."""
        for address, queue in self._queues.items():
            self._viewers[address].dropped += sum(1 for f in queue if not isinstance(f, str))
            queue.clear()
        self._changed = True

    def _fold_into_earlier(self, address: str) -> None:
        gone = self._viewers.pop(address)
        self._earlier.forwarded += gone.forwarded
        self._earlier.dropped += gone.dropped

    def _add_viewer(self, address: str) -> ViewerCounts:
        if address in self._viewers:  # a port used again by a later viewer
            self._fold_into_earlier(address)
        counts = ViewerCounts()
        self._viewers[address] = counts
        for old in [a for a, c in self._viewers.items() if not c.connected]:
            if len(self._viewers) <= MAX_VIEWERS_KEPT:
                break
            self._fold_into_earlier(old)
        self._changed = True
        return counts

    async def handle(self, viewer) -> None:
        from websockets.asyncio.client import connect
        from websockets.exceptions import ConnectionClosed

        if sum(1 for c in self._viewers.values() if c.connected) >= MAX_VIEWERS_CONNECTED:
            await viewer.close(1013, f"at most {MAX_VIEWERS_CONNECTED} viewers at once")
            return
        peer = viewer.remote_address
        address = f"{peer[0]}:{peer[1]}" if peer else "?"
        sock = viewer.transport.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, VIEWER_SNDBUF)
        counts = self._add_viewer(address)
        queue: collections.deque = collections.deque()
        self._queues[address] = queue
        wake = asyncio.Event()
        try:
            async with connect(
                self.upstream,
                subprotocols=[viewer.subprotocol or SUBPROTOCOLS[0]],
                compression=None,
                max_size=None,
                ping_interval=None,
            ) as sdk:

                async def from_sdk() -> None:
                    async for frame in sdk:
                        if push_bounded(queue, frame, self.backlog):
                            counts.dropped += 1
                            self._changed = True
                        wake.set()

                async def to_viewer() -> None:
                    while True:
                        while not queue:
                            wake.clear()
                            await wake.wait()
                        await viewer.send(queue.popleft())
                        counts.forwarded += 1
                        self._changed = True

                async def from_viewer() -> None:
                    async for frame in viewer:
                        await sdk.send(frame)

                tasks = [asyncio.ensure_future(f()) for f in (from_sdk, to_viewer, from_viewer)]
                try:
                    await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
                finally:
                    for t in tasks:
                        t.cancel()
                    await asyncio.gather(*tasks, return_exceptions=True)
        except (ConnectionClosed, OSError):
            pass
        finally:
            self._queues.pop(address, None)
            counts.connected = False
            self._changed = True


async def _serve(host: str, port: int, relay: Relay) -> None:
    from websockets.asyncio.server import serve

    loop = asyncio.get_running_loop()
    parent_gone = asyncio.Event()

    def watch_stdin() -> None:  # the parent closes our stdin to end us (or dies)
        try:
            while sys.stdin.buffer.read(4096):
                pass
        finally:
            loop.call_soon_threadsafe(parent_gone.set)

    try:
        server = await serve(
            relay.handle,
            host,
            port,
            subprotocols=list(SUBPROTOCOLS),
            compression=None,
            max_size=MAX_VIEWER_FRAME,
            ping_interval=None,
            close_timeout=CLOSE_TIMEOUT_S,
        )
    except OSError as exc:
        relay.send_line({"error": f"cannot listen on {host}:{port} ({exc.strerror or exc})"})
        return
    relay.send_line({"port": server.sockets[0].getsockname()[1]})
    threading.Thread(target=watch_stdin, name="ptinav-relay-stdin", daemon=True).start()
    reporter = asyncio.ensure_future(relay.report())
    try:
        await parent_gone.wait()
    finally:
        reporter.cancel()
        relay.abandon_queues()
        relay.send_line({"clients": relay.counts()})  # before a stalled viewer can delay us
        server.close(close_connections=True)
        try:
            await asyncio.wait_for(server.wait_closed(), CLOSE_TIMEOUT_S + 1.0)
        except asyncio.TimeoutError:
            pass
        relay.send_line({"clients": relay.counts()})


def main(argv: List[str]) -> int:
    """``ws_relay.py HOST PORT UPSTREAM_PORT BACKLOG`` (the child process)."""
    import logging
    import signal

    # Ctrl-C reaches the whole process group; the parent stops the run and then ends us by
    # closing our stdin, after it has read the final counts.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.getLogger("websockets").addHandler(logging.NullHandler())
    logging.getLogger("websockets").propagate = False
    host, port, upstream_port, backlog = argv[0], int(argv[1]), int(argv[2]), int(argv[3])
    relay = Relay(upstream_port, backlog, sys.stdout)
    try:
        asyncio.run(_serve(host, port, relay))
    except BrokenPipeError:  # the parent is gone
        return 0
    return 0


# -- the parent's handle ----------------------------------------------------------------
class RelayProcess:
    """Start the relay in a child process: it listens on ``host:port`` (0 picks a free
    port, then in :attr:`port`) and relays each viewer to the SDK's server at
    ``127.0.0.1:upstream_port`` through a queue of ``backlog`` frames.

    :meth:`clients` never waits: a thread of this process keeps the counts the child
    reports (a line at most every ``REPORT_PERIOD_S``, and only when a count changed).

    Raises ``OSError`` naming the address if the relay cannot listen there, and
    ``RuntimeError`` if it does not start.
    """

    def __init__(self, host: str, port: int, upstream_port: int, backlog: int) -> None:
        if int(backlog) != backlog or backlog < 1:
            raise ValueError("backlog: must be an integer >= 1")
        # -c rather than the script itself, so that the script's folder (ptinav/viz) is
        # not put on the child's sys.path; and no import of ptinav in the child.
        launcher = (
            "import runpy, sys; del sys.path[0]; sys.argv = sys.argv[1:]; "
            "runpy.run_path(sys.argv[0], run_name='__main__')"
        )
        self._proc = subprocess.Popen(
            [
                sys.executable,
                "-c",
                launcher,
                str(Path(__file__).resolve()),
                str(host),
                str(int(port)),
                str(int(upstream_port)),
                str(int(backlog)),
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            bufsize=0,
        )
        self._lock = threading.Lock()
        self._clients: Dict[str, dict] = {}
        first = self._first_line(START_TIMEOUT_S)
        if "port" not in first:
            self._end()
            if "error" in first:
                raise OSError(first["error"])
            raise RuntimeError(f"the live view's relay did not start ({first.get('why', 'no answer')})")
        self.port = int(first["port"])
        self._reader = threading.Thread(target=self._read, name="ptinav-live-relay-counts", daemon=True)
        self._reader.start()

    def clients(self) -> Dict[str, dict]:
        """Per viewer (``host:port`` of its connection): ``forwarded`` and ``dropped``
        frames, and whether it is still ``connected``, as last reported."""
        with self._lock:
            return {a: dict(c) for a, c in self._clients.items()}

    @property
    def pid(self) -> int:
        return self._proc.pid

    def close(self, timeout_s: float = 5.0) -> None:
        """End the relay (it closes every viewer's connection) and keep its final counts."""
        self._close_stdin()
        self._reader.join(timeout_s)
        self._end(timeout_s)

    # -- internals ------------------------------------------------------------------------
    def _first_line(self, timeout_s: float) -> dict:
        fd = self._proc.stdout.fileno()
        buf, deadline = b"", time.monotonic() + timeout_s
        while b"\n" not in buf:
            left = deadline - time.monotonic()
            if left <= 0:
                return {"why": f"no answer within {timeout_s:g} s"}
            ready, _, _ = select.select([fd], [], [], left)
            if ready:
                chunk = self._proc.stdout.read(1)  # byte by byte: the rest is the reader's
                if not chunk:
                    return {"why": f"it exited with status {self._proc.wait()}"}
                buf += chunk
        try:
            return json.loads(buf)
        except ValueError:
            return {"why": f"unexpected answer {buf[:80]!r}"}

    def _read(self) -> None:
        for line in io.BufferedReader(self._proc.stdout):  # nothing is buffered before
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            if isinstance(msg, dict) and isinstance(msg.get("clients"), dict):
                with self._lock:
                    self._clients = msg["clients"]

    def _close_stdin(self) -> None:
        if self._proc.stdin is not None and not self._proc.stdin.closed:
            try:
                self._proc.stdin.close()
            except OSError:
                pass

    def _end(self, timeout_s: float = 5.0) -> None:
        self._close_stdin()
        try:
            self._proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        for f in (self._proc.stdin, self._proc.stdout):
            if f is not None:
                try:
                    f.close()
                except OSError:
                    pass


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
