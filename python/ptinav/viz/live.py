"""Live remote view of a run (docs/visualisation.md): pose, each cycle's laser
points, the local map, the PTI histogram, the chosen heading and the commands, streamed
over the Foxglove WebSocket protocol (foxglove-sdk) and optionally recorded to MCAP.

The stream is read-only: the server advertises no capability that lets a client publish,
set parameters or call services, so nothing a viewer sends can reach the robot. It
listens on 127.0.0.1 unless an address is named. Publishing never waits: every
``publish_*`` call copies its data into a bounded queue and returns; a background thread
drains the queue into the SDK. When the queue is full the item is dropped and counted
(:attr:`LiveView.dropped`). Viewers connect through a relay in a process of its own
(:class:`ptinav.viz.ws_relay.RelayProcess`) that gives each viewer its own queue of
``backlog`` frames: a viewer slower than the stream loses the oldest data frames of its
queue, counted for it alone (``stats()["clients"]``), and never blocks the publisher;
the relay takes nothing of this process's interpreter.

Topics (``fixed_frame`` is ``world`` in the simulator, ``nav`` on the robot):

==============  =========================  ===========================================
topic           schema                     content
==============  =========================  ===========================================
/tf             foxglove.FrameTransform    fixed_frame → base_link (robot pose)
/pose           foxglove.PoseInFrame       the same pose, for plots and the 3-D path
/scan           foxglove.PointCloud        the cycle's registered points: x, y, z,
                                           reflectivity (float32) in fixed_frame
/map            foxglove.Grid              local window: elevation [m], traversability
/pti            JSON (ptinav.Pti)          histogram, thresholds, valleys, Kt, Kh, heading
/cmd            JSON (ptinav.Command)      v [m/s], omega [rad/s], heading [rad]
==============  =========================  ===========================================
"""

from __future__ import annotations

import math
import queue
import threading
import time
from pathlib import Path
from typing import Optional, Sequence, Tuple

import numpy as np

from ptinav.frames import quaternion_from_euler
from ptinav.viz import require

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765

PTI_SCHEMA = {
    "title": "ptinav.Pti",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "time [s]"},
        "histogram": {"type": "array", "items": {"type": "number"}, "description": "PTI h_k [TI²·m], Eq. 20"},
        "sector_deg": {"type": "number", "description": "sector width ξ [deg]"},
        "frame_yaw_deg": {"type": "number", "description": "direction of sector 0 in fixed_frame [deg]"},
        "blocked": {"type": "array", "items": {"type": "boolean"}},
        "valleys": {"type": "array", "items": {"type": "array", "items": {"type": "integer"}}},
        "winning_valley": {"type": "integer"},
        "threshold_low": {"type": "number"},
        "threshold_high": {"type": "number"},
        "target_direction": {"type": "number", "description": "Kt [rad], fixed_frame"},
        "heading": {"type": "number", "description": "chosen heading [rad], fixed_frame"},
        "yaw": {"type": "number", "description": "Kh, robot yaw [rad], fixed_frame"},
    },
}
COMMAND_SCHEMA = {
    "title": "ptinav.Command",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "time [s]"},
        "v": {"type": "number", "description": "linear velocity command [m/s]"},
        "omega": {"type": "number", "description": "turn rate command [rad/s], counter-clockwise"},
        "heading": {"type": "number", "description": "chosen heading [rad], fixed_frame"},
    },
}


def parse_address(text: Optional[str], default_port: int = DEFAULT_PORT) -> Tuple[str, int]:
    """``HOST:PORT``, ``HOST``, ``:PORT`` or ``PORT`` → (host, port); empty → 127.0.0.1:8765.

    Raises ``ValueError`` naming the problem for a malformed address or a port outside
    0 … 65535 (0 picks a free port).
    """
    if text is None or text.strip() == "":
        return DEFAULT_HOST, default_port
    s = text.strip()
    if s.startswith("["):  # [::1]:8765
        host, _, rest = s[1:].partition("]")
        port_s = rest[1:] if rest.startswith(":") else ""
    elif s.count(":") == 1:
        host, port_s = s.split(":")
    elif s.isdigit():
        host, port_s = "", s
    else:
        host, port_s = s, ""
    host = host or DEFAULT_HOST
    if port_s == "":
        return host, default_port
    if not port_s.isdigit() or not 0 <= int(port_s) <= 65535:
        raise ValueError(f"--live: port must be an integer in 0 … 65535, got {port_s!r}")
    return host, int(port_s)


_STOP = object()

#: Backlog of the SDK's server toward the relay [messages] (the SDK's default): the relay
#: reads at once, so it fills only if the relay's process gets no processor for seconds.
UPSTREAM_BACKLOG = 1024


def describe_viewers(clients: dict) -> str:
    """What each viewer lost, for the summary: ``2 viewers: 127.0.0.1:40312 lost 57 of
    477 frames, 127.0.0.1:40318 lost 0 of 477 frames`` (``earlier``: viewers no longer
    listed, summed)."""
    if not clients:
        return "no viewer connected"
    n = sum(1 for a in clients if a != "earlier")
    parts = [f"{a} lost {c['dropped']} of {c['forwarded'] + c['dropped']} frames" for a, c in clients.items()]
    return f"{n} viewer{'s' if n != 1 else ''}: " + ", ".join(parts)


class LiveView:
    """Publisher of the live view (see the module docstring for topics and guarantees).

    Parameters
    ----------
    host, port : str, int
        Where the WebSocket server listens (127.0.0.1:8765; port 0 picks a free one).
    record : path, optional
        Also write every message to this MCAP file (opened in the Foxglove app).
    serve : bool
        Start the WebSocket server (False: record only).
    fixed_frame : str
        Frame of poses, points and grids: ``world`` (simulator) or ``nav`` (robot).
    queue_size : int
        Capacity of the publishing queue [items]; beyond it items are dropped and counted.
    backlog : int
        Per-viewer queue [frames]; a slow viewer loses its oldest data frames, counted.

    Examples
    --------
    The navigation loop calls, once per cycle (``t`` in seconds)::

        live = LiveView(record="run.mcap")          # listens on 127.0.0.1:8765
        live.publish_pose(t, pose)                  # ptinav.core.Pose in fixed_frame
        live.publish_scan_points(t, xyz, refl)      # (n, 3) [m], (n,) device units
        live.publish_histogram(t, h, heading, valleys, (tau_low, tau_high), ...)
        live.publish_command(t, v, omega)
        live.publish_map_update(t, origin_xy, cell_size, elevation, traversability)
        ...
        live.close()                                # drains, then reports live.dropped
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        record=None,
        serve: bool = True,
        fixed_frame: str = "world",
        queue_size: int = 256,
        backlog: int = 64,
        name: str = "ptinav",
    ) -> None:
        fg = require("foxglove", "the live view (Foxglove)")
        if int(queue_size) != queue_size or queue_size < 1:
            raise ValueError("queue_size: must be an integer >= 1")
        if not serve and record is None:
            raise ValueError("LiveView: nothing to do (serve=False and no record file)")
        from foxglove import channels as fch

        self._fg = fg
        self._msgs = require("foxglove.messages", "the live view (Foxglove)")
        self.fixed_frame = str(fixed_frame)
        self._ctx = fg.Context()
        self._ch = {
            "tf": fch.FrameTransformChannel("/tf", context=self._ctx),
            "pose": fch.PoseInFrameChannel("/pose", context=self._ctx),
            "scan": fch.PointCloudChannel("/scan", context=self._ctx),
            "map": fch.GridChannel("/map", context=self._ctx),
            "pti": fg.Channel("/pti", schema=PTI_SCHEMA, context=self._ctx),
            "cmd": fg.Channel("/cmd", schema=COMMAND_SCHEMA, context=self._ctx),
        }
        if int(backlog) != backlog or backlog < 1:
            raise ValueError("backlog: must be an integer >= 1")
        self._mcap = None
        self._server = None
        self._relay = None
        self._clients_at_close: Optional[dict] = None
        try:
            if record is not None:
                self._mcap = fg.open_mcap(str(Path(record)), allow_overwrite=True, context=self._ctx)
            if serve:
                require("websockets", "the live view's per-viewer queues")
                from ptinav.viz.ws_relay import RelayProcess

                # Read-only: no capability lets a client publish, set parameters or call
                # services, and no service or listener is registered. On loopback, behind
                # the relay, which reads each of its connections as soon as the SDK sends.
                self._server = fg.start_server(
                    name=name,
                    host="127.0.0.1",
                    port=0,
                    capabilities=[],
                    context=self._ctx,
                    message_backlog_size=UPSTREAM_BACKLOG,
                )
                self._relay = RelayProcess(host, int(port), self._server.port, int(backlog))
        except Exception:
            self._close_sinks()
            raise
        self.host = host
        self.backlog = int(backlog)
        self.port = self._relay.port if self._relay is not None else None
        self.record_path = Path(record) if record is not None else None
        self._queue: "queue.Queue" = queue.Queue(maxsize=int(queue_size))
        self._lock = threading.Lock()
        self.dropped = 0  # items dropped because the queue was full
        self.published = 0  # items handed to the SDK
        self.accepted = 0  # items queued
        self.last_error: Optional[str] = None
        self._t0: Optional[float] = None
        self._epoch_ns = time.time_ns()
        self._closed = False
        self._worker = threading.Thread(target=self._drain, name="ptinav-live", daemon=True)
        self._worker.start()

    # -- the publishing API ---------------------------------------------------------------
    def publish_pose(self, t: float, pose) -> bool:
        """Robot pose (``ptinav.core.Pose`` or any object with x, y, z, roll, pitch, yaw) in
        ``fixed_frame`` at time ``t`` [s]. Returns False if the item was dropped."""
        return self._put(
            (
                "pose",
                float(t),
                (
                    float(pose.x),
                    float(pose.y),
                    float(pose.z),
                    float(pose.roll),
                    float(pose.pitch),
                    float(pose.yaw),
                ),
            )
        )

    def publish_scan_points(self, t: float, xyz, reflectivity=None) -> bool:
        """Registered points (n, 3) [m] in ``fixed_frame`` with their reflectivity (n,)
        [device units]."""
        p = np.asarray(xyz, dtype=np.float32).reshape(-1, 3)
        r = (
            np.zeros(p.shape[0], np.float32)
            if reflectivity is None
            else np.asarray(reflectivity, dtype=np.float32).reshape(-1)
        )
        if r.shape[0] != p.shape[0]:
            raise ValueError(f"reflectivity: expected {p.shape[0]} values, got {r.shape[0]}")
        return self._put(("scan", float(t), np.column_stack([p, r]).astype(np.float32)))

    def publish_scans(self, t: float, ranges, reflectivity, valid, poses, params) -> bool:
        """Raw scans of a cycle with the pose of each scan (``fixed_frame``): the
        background thread registers them as the navigator does (segmentation, mixed-pixel
        removal, Eq. 11; :func:`ptinav.viz.points.register_scans`) and publishes the
        points, so the control loop only copies the arrays. ``params`` is the cycle's
        ``NavigationParams``."""
        item = (
            np.array(ranges, dtype=np.float64),
            np.array(reflectivity, dtype=np.float64),
            np.array(valid, dtype=bool),
            tuple(poses),
            params,
        )
        return self._put(("rawscan", float(t), item))

    def publish_histogram(
        self,
        t: float,
        histogram,
        heading: float,
        valleys: Sequence = (),
        thresholds: Tuple[float, float] = (math.nan, math.nan),
        *,
        target_direction: float = math.nan,
        yaw: float = math.nan,
        blocked=None,
        winning_valley: int = -1,
        frame_yaw: float = 0.0,
    ) -> bool:
        """The PTI histogram (Eq. 20) with what the steering made of it: the chosen
        ``heading``, candidate ``valleys`` as (start, end) sectors, ``thresholds`` (τ_low,
        τ_high), the target direction Kt and the robot yaw Kh; angles [rad] in
        ``fixed_frame``; ``frame_yaw`` is the direction of sector 0 there."""
        h = np.asarray(histogram, dtype=float).reshape(-1)
        msg = {
            "histogram": [float(v) for v in h],
            "sector_deg": 360.0 / max(h.size, 1),
            "frame_yaw_deg": math.degrees(frame_yaw),
            "blocked": [bool(b) for b in (blocked if blocked is not None else np.zeros(h.size, bool))],
            "valleys": [[int(a), int(b)] for a, b in valleys],
            "winning_valley": int(winning_valley),
            "threshold_low": float(thresholds[0]),
            "threshold_high": float(thresholds[1]),
            "target_direction": float(target_direction),
            "heading": float(heading),
            "yaw": float(yaw),
        }
        return self._put(("pti", float(t), msg))

    def publish_command(self, t: float, v: float, omega: float, heading: float = math.nan) -> bool:
        """The motion command: v [m/s], ω [rad/s], and the chosen heading [rad]."""
        return self._put(("cmd", float(t), {"v": float(v), "omega": float(omega), "heading": float(heading)}))

    def publish_map_update(
        self, t: float, origin_xy, cell_size: float, elevation, traversability=None, yaw: float = 0.0
    ) -> bool:
        """A square of the terrain map: ``elevation[r, c]`` [m] (NaN unseen) is the cell
        whose corner is at ``origin_xy`` + (c, r)·cell_size along axes turned by ``yaw``
        [rad] in ``fixed_frame`` (docs/conventions.md); ``traversability`` (same shape, NaN
        unknown) is optional."""
        e = np.asarray(elevation, dtype=np.float32)
        if e.ndim != 2:
            raise ValueError(f"elevation: expected a 2-D grid, got shape {e.shape}")
        ti = (
            np.full(e.shape, np.nan, np.float32)
            if traversability is None
            else np.asarray(traversability, dtype=np.float32)
        )
        if ti.shape != e.shape:
            raise ValueError(f"traversability: expected shape {e.shape}, got {ti.shape}")
        return self._put(
            (
                "map",
                float(t),
                (
                    float(origin_xy[0]),
                    float(origin_xy[1]),
                    float(cell_size),
                    float(yaw),
                    np.stack([e, ti], axis=-1),
                ),
            )
        )

    def publish_cycle(self, rec, points=None, window=None, frame_yaw: float = 0.0) -> None:
        """Everything of one simulator cycle (``ptinav.sim.run.CycleRecord``): pose,
        histogram, command, and the cycle's points (``ScanPoints``) and local ``window``
        (dict of ``origin_xy``, ``cell_size``, ``elevation``, ``ti``, ``yaw``) if given;
        ``frame_yaw`` [rad] is the world yaw of the navigation frame (of sector 0)."""
        self.publish_pose(rec.t, rec.true_pose)
        if points is not None and len(points):
            self.publish_scan_points(rec.t, points.xyz, points.reflectivity)
        self.publish_histogram(
            rec.t,
            rec.histogram,
            rec.heading_cmd,
            rec.valleys,
            (rec.threshold_low, rec.threshold_high),
            target_direction=rec.target_direction,
            yaw=rec.true_pose.yaw,
            blocked=rec.blocked_sectors,
            winning_valley=rec.winning_valley,
            frame_yaw=frame_yaw,
        )
        self.publish_command(rec.t, rec.v_cmd, rec.omega_cmd, rec.heading_cmd)
        if window is not None:
            self.publish_map_update(
                rec.t,
                window["origin_xy"],
                window["cell_size"],
                window["elevation"],
                window.get("ti"),
                window.get("yaw", 0.0),
            )

    # -- life cycle -----------------------------------------------------------------------
    def stats(self) -> dict:
        """Counters: ``accepted``, ``published``, ``dropped`` (queue full or unpublishable),
        and when serving, per viewer (``clients``: ``host:port`` of its connection →
        frames ``forwarded`` to it, data frames ``dropped`` for it, ``connected``), as the
        relay last reported them (at most 0.2 s old; final after :meth:`close`)."""
        with self._lock:
            out = {"accepted": self.accepted, "published": self.published, "dropped": self.dropped}
        if self._relay is not None:
            out["clients"] = self._relay.clients()
        elif self._clients_at_close is not None:
            out["clients"] = {a: dict(c) for a, c in self._clients_at_close.items()}
        return out

    def summary(self) -> str:
        """One line for the end of a run."""
        s = self.stats()
        where = []
        if self.port is not None:
            where.append(f"ws://{self.host}:{self.port}")
        if self.record_path is not None:
            where.append(str(self.record_path))
        line = (
            f"live view ({', '.join(where)}): {s['published']} items published, "
            f"{s['dropped']} dropped before the server (queue full or unpublishable)"
        )
        if "clients" in s:
            line += "; " + describe_viewers(s["clients"])
        return line

    def close(self, timeout_s: float = 5.0) -> None:
        """Publish what is queued (up to ``timeout_s``), stop the server, finish the MCAP."""
        if self._closed:
            return
        self._closed = True
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self._queue.put(_STOP, timeout=0.05)
                break
            except queue.Full:
                if time.monotonic() > deadline:
                    break
        self._worker.join(max(0.0, deadline - time.monotonic()))
        self._close_sinks()

    def __enter__(self) -> "LiveView":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- internals ------------------------------------------------------------------------
    def _close_sinks(self) -> None:
        if self._relay is not None:
            self._relay.close()
            self._clients_at_close = self._relay.clients()
            self._relay = None
        if self._server is not None:
            self._server.stop()
            self._server = None
        if self._mcap is not None:
            self._mcap.close()
            self._mcap = None

    def _put(self, item) -> bool:
        if self._closed:
            raise RuntimeError("LiveView: publish after close()")
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            with self._lock:
                self.dropped += 1
            return False
        with self._lock:
            self.accepted += 1
        return True

    def _stamp_ns(self, t: float) -> int:
        # Message times follow the caller's clock, anchored at the wall time of the view's
        # start, so a simulated run shows today's date and the simulated pace.
        if self._t0 is None:
            self._t0 = t
        return self._epoch_ns + int(round((t - self._t0) * 1e9))

    def _drain(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            try:
                self._log(*item)
            except Exception as exc:  # a bad item must not end the stream
                with self._lock:
                    self.dropped += 1
                    self.last_error = f"{type(exc).__name__}: {exc}"
                continue
            with self._lock:
                self.published += 1

    def _log(self, kind: str, t: float, data) -> None:
        m = self._msgs
        ns = self._stamp_ns(t)
        stamp = m.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)
        if kind == "pose":
            x, y, z, roll, pitch, yaw = data
            qx, qy, qz, qw = quaternion_from_euler(roll, pitch, yaw)
            pos, rot = m.Vector3(x=x, y=y, z=z), m.Quaternion(x=qx, y=qy, z=qz, w=qw)
            self._ch["tf"].log(
                m.FrameTransform(
                    timestamp=stamp,
                    parent_frame_id=self.fixed_frame,
                    child_frame_id="base_link",
                    translation=pos,
                    rotation=rot,
                ),
                log_time=ns,
            )
            self._ch["pose"].log(
                m.PoseInFrame(
                    timestamp=stamp, frame_id=self.fixed_frame, pose=m.Pose(position=pos, orientation=rot)
                ),
                log_time=ns,
            )
        elif kind in ("scan", "rawscan"):
            if kind == "rawscan":
                from ptinav.viz.points import register_scans

                pts = register_scans(*data)
                data = np.column_stack([pts.xyz, pts.reflectivity.astype(np.float32)]).astype(np.float32)
            f32 = m.PackedElementFieldNumericType.Float32
            fields = [
                m.PackedElementField(name=n, offset=4 * k, type=f32)
                for k, n in enumerate(("x", "y", "z", "reflectivity"))
            ]
            self._ch["scan"].log(
                m.PointCloud(
                    timestamp=stamp,
                    frame_id=self.fixed_frame,
                    point_stride=16,
                    fields=fields,
                    data=data.tobytes(),
                ),
                log_time=ns,
            )
        elif kind == "map":
            ox, oy, cs, yaw, cells = data
            f32 = m.PackedElementFieldNumericType.Float32
            rows, cols = cells.shape[:2]
            qx, qy, qz, qw = quaternion_from_euler(0.0, 0.0, yaw)
            self._ch["map"].log(
                m.Grid(
                    timestamp=stamp,
                    frame_id=self.fixed_frame,
                    pose=m.Pose(
                        position=m.Vector3(x=ox, y=oy, z=0.0),
                        orientation=m.Quaternion(x=qx, y=qy, z=qz, w=qw),
                    ),
                    column_count=cols,
                    cell_size=m.Vector2(x=cs, y=cs),
                    row_stride=8 * cols,
                    cell_stride=8,
                    fields=[
                        m.PackedElementField(name="elevation", offset=0, type=f32),
                        m.PackedElementField(name="traversability", offset=4, type=f32),
                    ],
                    data=np.ascontiguousarray(cells, dtype=np.float32).tobytes(),
                ),
                log_time=ns,
            )
        else:  # JSON channels
            msg = dict(data)
            msg["t"] = t
            self._ch[kind].log(msg, log_time=ns)


def window_for_live(cycle, nav_pose, frame=None) -> dict:
    """The cycle's local window (elevation and polar TI around the RGC) for
    :meth:`LiveView.publish_map_update`. ``nav_pose`` is the cycle's pose in the
    navigation frame (the RGC's cell is ⌊x/cs⌋, ⌊y/cs⌋ of it, docs/terrain-map.md); the
    navigation ``frame`` (``ptinav.sim.robot.NavFrame``; None: stay in frame n) places
    the window in the world."""
    w = cycle.window()
    ti = np.asarray(w["ti"], dtype=float)
    elev = np.where(w["seen"], w["elevation"], np.nan)
    # The elevation window is ws + 2L wide, the TI window ws: crop to the TI's cells.
    m = (elev.shape[0] - ti.shape[0]) // 2
    elev = elev[m : m + ti.shape[0], m : m + ti.shape[1]]
    cs = cycle.params.map.cell_size_m
    half = ti.shape[0] // 2
    ci, cj = math.floor(nav_pose.x / cs), math.floor(nav_pose.y / cs)
    corner_n = np.array([(ci - half) * cs, (cj - half) * cs, 0.0])
    yaw = 0.0
    if frame is not None:
        corner_w = frame.points_to_world(corner_n[None, :])[0]
        yaw = frame.origin.yaw
        corner = (float(corner_w[0]), float(corner_w[1]))
    else:
        corner = (float(corner_n[0]), float(corner_n[1]))
    return {"origin_xy": corner, "cell_size": cs, "elevation": elev, "ti": ti, "yaw": yaw}


class SimLiveBridge:
    """Feeds a :class:`LiveView` from ``run_simulation``: pass :meth:`on_scans` as its
    ``on_scans`` hook and call :meth:`on_cycle` from its ``on_cycle`` callback.

    Parameters
    ----------
    live : LiveView
    recorder : ptinav.viz.points.ScanPointRecorder, optional
        Also records the points for ``points.npz`` (registered once for both).
    map_every : int
        Publish the local map window every n-th cycle (1: every cycle).
    """

    def __init__(self, live: LiveView, recorder=None, map_every: int = 1) -> None:
        if int(map_every) != map_every or map_every < 1:
            raise ValueError("map_every: must be an integer >= 1")
        self.live, self.recorder, self.map_every = live, recorder, int(map_every)
        self._points = self._cycle = self._frame = None
        self._n = 0

    def on_scans(self, times, ranges, reflectivity, valid, cycle, frame=None):
        from ptinav.viz.points import register_cycle_points

        if self.recorder is not None:
            self._points = self.recorder(times, ranges, reflectivity, valid, cycle, frame)
        else:
            self._points = register_cycle_points(times, ranges, reflectivity, valid, cycle, frame)
        self._cycle, self._frame = cycle, frame
        return self._points

    def on_cycle(self, rec) -> None:
        window = None
        if self._cycle is not None and self._n % self.map_every == 0:
            nav_pose = (
                self._frame.to_nav(rec.estimated_pose) if self._frame is not None else rec.estimated_pose
            )
            window = window_for_live(self._cycle, nav_pose, self._frame)
        self._n += 1
        frame_yaw = self._frame.origin.yaw if self._frame is not None else 0.0
        self.live.publish_cycle(rec, self._points, window, frame_yaw)
        self._points = None


class RobotLiveTap:
    """Feeds a :class:`LiveView` from the real-time loop (``ptinav run``) without changing
    it: :meth:`wrap_cycle` and :meth:`wrap_base` return stand-ins that forward every call
    to the navigation cycle and to the base, and publish what passes through them.

    Per cycle the control thread only copies: the scans and their poses, the window, the
    histogram and the command go into the view's queue; registering the points happens
    on the view's thread. Poses, points and the map are in the navigation frame
    (``fixed_frame="nav"``); the command is what was sent to the base (after the loop's
    limits).
    """

    def __init__(self, live: LiveView, map_every: int = 1, clock=time.monotonic) -> None:
        if int(map_every) != map_every or map_every < 1:
            raise ValueError("map_every: must be an integer >= 1")
        self.live, self.map_every, self.clock = live, int(map_every), clock
        self.errors = 0

    def wrap_cycle(self, cycle) -> "_ObservedCycle":
        return _ObservedCycle(cycle, self)

    def wrap_base(self, base) -> "_ObservedBase":
        return _ObservedBase(base, self)


class _ObservedCycle:
    def __init__(self, inner, tap: RobotLiveTap) -> None:
        self._inner, self._tap, self._n = inner, tap, 0

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def run(self, scan_times, ranges, reflectivity, valid, **kwargs):
        command, diag = self._inner.run(scan_times, ranges, reflectivity, valid, **kwargs)
        try:  # observing must never stop the robot
            self._publish(scan_times, ranges, reflectivity, valid, command, diag)
        except Exception:
            self._tap.errors += 1
        return command, diag

    def _publish(self, scan_times, ranges, reflectivity, valid, command, diag) -> None:
        live, inner = self._tap.live, self._inner
        t = float(diag.t)
        live.publish_pose(t, diag.pose)
        live.publish_scans(
            t, ranges, reflectivity, valid, [inner.pose_at(float(ts)) for ts in scan_times], inner.params
        )
        live.publish_histogram(
            t,
            diag.histogram,
            command.heading_rad,
            command.valleys,
            (command.threshold_low, command.threshold_high),
            target_direction=command.target_direction_rad,
            yaw=diag.pose.yaw,
            blocked=command.blocked_sectors,
            winning_valley=command.winning_valley,
        )
        if self._n % self._tap.map_every == 0:
            w = window_for_live(inner, diag.pose)
            live.publish_map_update(t, w["origin_xy"], w["cell_size"], w["elevation"], w["ti"])
        self._n += 1


class _ObservedBase:
    def __init__(self, inner, tap: RobotLiveTap) -> None:
        self._inner, self._tap = inner, tap

    def __getattr__(self, name):
        attr = getattr(self._inner, name)  # a base without emergency_stop stays without
        if name != "emergency_stop":
            return attr

        def emergency_stop() -> None:
            attr()
            self._publish(0.0, 0.0)

        return emergency_stop

    def set_velocity(self, v_mps: float, omega_radps: float):
        sent = self._inner.set_velocity(v_mps, omega_radps)
        self._publish(*(sent if sent is not None else (v_mps, omega_radps)))
        return sent

    def _publish(self, v: float, w: float) -> None:
        try:
            self._tap.live.publish_command(self._tap.clock(), float(v), float(w))
        except Exception:
            self._tap.errors += 1
