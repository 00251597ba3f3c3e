"""Live remote view (docs/visualisation.md): a Foxglove WebSocket round trip on loopback read by a
minimal client of the protocol, the drop counter of the bounded queue, MCAP recording,
the read-only server, and the simulator bridge.

The client speaks the Foxglove WebSocket protocol (subprotocol foxglove.sdk.v1, falling
back to foxglove.websocket.v1): the server sends the JSON text frames "serverInfo" and
"advertise"; the client answers with "subscribe"; message data arrive as binary frames
of opcode 0x01: u32 LE subscription id, u64 LE log time [ns], payload.
"""

from __future__ import annotations

import contextlib
import json
import math
import struct
import threading
import time

import numpy as np
import pytest

from ptinav.core import Pose
from ptinav.viz.live import DEFAULT_HOST, DEFAULT_PORT, LiveView, SimLiveBridge, parse_address

pytest.importorskip(
    "foxglove", reason="foxglove-sdk (extra 'viz': pip install 'ptinav[viz]') is not installed"
)
ws_sync = pytest.importorskip(
    "websockets.sync.client", reason="the test client needs 'websockets' (extra 'test')"
)


class FoxgloveWsClient:
    """Subscribes to advertised topics and keeps (topic, log time, payload) in order."""

    def __init__(self, port: int, topics=None):
        self._stack = contextlib.ExitStack()
        self.ws = self._stack.enter_context(
            ws_sync.connect(
                f"ws://127.0.0.1:{port}",
                subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                open_timeout=5,
                max_size=None,
            )
        )
        self.topics, self.channels, self.subs, self.messages = topics, {}, {}, []
        self.server_info, self.bytes_received = None, 0

    def poll(self, timeout_s: float) -> None:
        try:
            frame = self.ws.recv(timeout=timeout_s)
        except TimeoutError:
            return
        self.bytes_received += len(frame)
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg["op"] == "serverInfo":
                self.server_info = msg
            elif msg["op"] == "advertise":
                subs = []
                for ch in msg["channels"]:
                    self.channels[ch["id"]] = ch
                    if self.topics is None or ch["topic"] in self.topics:
                        sid = len(self.subs) + 1
                        self.subs[sid] = ch
                        subs.append({"id": sid, "channelId": ch["id"]})
                self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        elif frame[0] == 0x01:
            sid, log_time = struct.unpack_from("<IQ", frame, 1)
            self.messages.append((self.subs[sid]["topic"], log_time, bytes(frame[13:])))

    def run_until(self, predicate, timeout_s: float = 5.0) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.poll(0.05)
            if predicate():
                return True
        return False

    def close(self) -> None:
        self._stack.close()


def decode_protobuf(data: bytes) -> dict:
    """Protobuf wire format → {field number: [values]}: varints as int, 64-bit as double,
    length-delimited as bytes (nested messages stay bytes)."""
    out, i = {}, 0

    def varint():
        nonlocal i
        shift = val = 0
        while True:
            b = data[i]
            i += 1
            val |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                return val

    while i < len(data):
        key = varint()
        num, wire = key >> 3, key & 7
        if wire == 0:
            v = varint()
        elif wire == 1:
            v = struct.unpack_from("<d", data, i)[0]
            i += 8
        elif wire == 2:
            n = varint()
            v, i = data[i : i + n], i + n
        elif wire == 5:
            v = struct.unpack_from("<f", data, i)[0]
            i += 4
        else:
            raise ValueError(f"unexpected wire type {wire}")
        out.setdefault(num, []).append(v)
    return out


def pose_of(payload: bytes) -> tuple:
    """(frame_id, x, y, z, qx, qy, qz, qw) of a foxglove.PoseInFrame (fields: 2 frame_id,
    3 pose; Pose: 1 position, 2 orientation; Vector3 x y z = 1 2 3, Quaternion x y z w =
    1 2 3 4; proto3 leaves zeros out)."""
    m = decode_protobuf(payload)
    pose = decode_protobuf(m[3][0])
    pos = decode_protobuf(pose.get(1, [b""])[0])
    q = decode_protobuf(pose.get(2, [b""])[0])
    return (
        (m[2][0].decode(),)
        + tuple(pos.get(k, [0.0])[0] for k in (1, 2, 3))
        + tuple(q.get(k, [0.0])[0] for k in (1, 2, 3, 4))
    )


def test_parse_address_defaults_to_loopback():
    assert (DEFAULT_HOST, DEFAULT_PORT) == ("127.0.0.1", 8765)
    assert parse_address(None) == ("127.0.0.1", 8765)
    assert parse_address("") == ("127.0.0.1", 8765)
    assert parse_address("0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert parse_address(":9001") == ("127.0.0.1", 9001)
    assert parse_address("9002") == ("127.0.0.1", 9002)
    assert parse_address("robot-laptop") == ("robot-laptop", 8765)
    assert parse_address("[::1]:9003") == ("::1", 9003)
    for bad in ("host:port", "host:70000", "host:-1"):
        with pytest.raises(ValueError, match="port"):
            parse_address(bad)


def test_round_trip_pose_and_histogram_arrive_in_the_order_sent():
    live = LiveView(port=0)
    assert live.host == "127.0.0.1" and live.port > 0
    client = FoxgloveWsClient(live.port, topics={"/pose", "/pti"})
    try:
        assert client.run_until(lambda: len(client.subs) == 2)
        # Read-only server: it advertises no capability (no client publishing, parameters
        # or services).
        assert client.server_info["capabilities"] == []
        # Warm up until the subscription is live, then send the numbered sequence.
        for _ in range(100):
            live.publish_pose(0.0, Pose(-1.0, 0.0, 0.0, 0.0, 0.0, 0.0))
            if client.run_until(lambda: client.messages, 0.05):
                break
        n0 = len(client.messages)
        sent = []
        for k in range(20):
            live.publish_pose(1.0 + 0.1 * k, Pose(k, 2.0 * k, 0.01 * k, 0.0, 0.0, 0.1 * k))
            live.publish_histogram(
                1.0 + 0.1 * k,
                np.arange(72) * k,
                0.05 * k,
                [(k, k + 3)],
                (1.1e5, 1.45e5),
                target_direction=0.5,
                yaw=0.1 * k,
            )
            sent += [("/pose", k), ("/pti", k)]
        assert client.run_until(lambda: len(client.messages) >= n0 + 40)
        got = []
        for topic, _, payload in client.messages[n0:]:
            if topic == "/pose":
                frame, x, y, z, qx, qy, qz, qw = pose_of(payload)
                k = int(round(x))
                assert frame == "world" and (y, z) == pytest.approx((2.0 * k, 0.01 * k))
                assert (qz, qw) == pytest.approx((math.sin(0.05 * k), math.cos(0.05 * k)))
            else:
                msg = json.loads(payload)
                k = int(round(msg["histogram"][1]))
                assert msg["histogram"] == pytest.approx(list(np.arange(72.0) * k))
                assert msg["valleys"] == [[k, k + 3]] and msg["threshold_high"] == 1.45e5
                assert msg["heading"] == pytest.approx(0.05 * k) and msg["t"] == pytest.approx(1.0 + 0.1 * k)
            got.append((topic, k))
        assert got == sent
        log_times = [lt for _, lt, _ in client.messages[n0:]]
        assert log_times == sorted(log_times)
    finally:
        client.close()
        live.close()
    assert live.stats()["dropped"] == 0


def test_a_full_queue_drops_and_counts_without_blocking(tmp_path):
    live = LiveView(serve=False, record=tmp_path / "drop.mcap", queue_size=3)
    gate, taken = threading.Event(), threading.Event()
    real_log = live._log

    def slow_log(*item):  # the viewer side stalls on the first item
        taken.set()
        gate.wait(5.0)
        real_log(*item)

    live._log = slow_log
    assert live.publish_command(0.0, 0.1, 0.0)
    assert taken.wait(5.0)  # the worker holds item 1; the queue is empty
    t0 = time.perf_counter()
    results = [live.publish_command(0.1 * k, 0.1, 0.0) for k in range(1, 11)]
    assert time.perf_counter() - t0 < 1.0  # generous: a blocking put would take 5 s
    assert results == [True] * 3 + [False] * 7
    assert live.stats() == {"accepted": 4, "published": 0, "dropped": 7}
    gate.set()
    live.close()
    assert live.stats() == {"accepted": 4, "published": 4, "dropped": 7}
    assert "7 dropped" in live.summary()


def viewer_key(client) -> str:
    """How the relay names a viewer: the host:port of its connection."""
    host, port = client.ws.local_address[:2]
    return f"{host}:{port}"


def settled_clients(live, timeout_s: float = 10.0) -> dict:
    """stats()["clients"] once the relay's counts stop changing for 1 s (it reports them
    from its own process, at most every 0.2 s)."""
    last, since, end = None, time.monotonic(), time.monotonic() + timeout_s
    while time.monotonic() < end:
        now = live.stats()["clients"]
        if now != last:
            last, since = now, time.monotonic()
        elif time.monotonic() - since >= 1.0:
            break
        time.sleep(0.05)
    return last


def test_a_viewer_that_stops_reading_loses_data_frames_counted_for_it_alone():
    # Two viewers subscribe to /scan; one stops reading. Each point cloud (320 kB) is
    # published once the reading viewer has the one before, so that one never falls
    # behind. The stalled viewer's socket buffers fill, then its queue of 8 frames: the
    # oldest data frames are dropped and counted for it, not for the other; when it reads
    # again it gets exactly the frames not counted as dropped, in order.
    live = LiveView(port=0, backlog=8)
    reading = FoxgloveWsClient(live.port, topics={"/scan"})
    stalled = FoxgloveWsClient(live.port, topics={"/scan"})
    key_r, key_s = viewer_key(reading), viewer_key(stalled)
    n = 120
    try:
        assert reading.run_until(lambda: len(reading.subs) == 1)
        assert stalled.run_until(lambda: len(stalled.subs) == 1)
        pts = np.zeros((20000, 3))
        for w in range(100):  # warm up: both subscriptions live
            live.publish_scan_points(0.001 * w, pts[:10])
            if reading.run_until(lambda: reading.messages, 0.2) and stalled.run_until(
                lambda: stalled.messages, 0.2
            ):
                break
        for c in (reading, stalled):  # everything of the warm-up read
            c.run_until(lambda: False, 0.5)
        base_r, base_s = len(reading.messages), len(stalled.messages)
        clients = settled_clients(live)
        assert base_r and base_s and set(clients) == {key_r, key_s}
        assert all(c["dropped"] == 0 and c["connected"] for c in clients.values())
        for k in range(1, n + 1):
            assert live.publish_scan_points(1.0 + 0.1 * k, pts)
            assert reading.run_until(lambda: len(reading.messages) == base_r + k, 20.0)
        clients = settled_clients(live)
        lost = clients[key_s]["dropped"]
        assert clients[key_r]["dropped"] == 0 and lost > 0
        assert f"{key_s} lost {lost} of" in live.summary()
        assert f"{key_r} lost 0 of" in live.summary()
        # the stalled viewer reads again: what it gets plus what was dropped for it is all
        assert stalled.run_until(lambda: len(stalled.messages) == base_s + n - lost, 30.0)
        stalled.run_until(lambda: False, 0.5)  # and nothing more comes
        assert len(stalled.messages) == base_s + n - lost
        assert settled_clients(live)[key_s]["dropped"] == lost
        times = [m[1] for m in stalled.messages]
        assert times == sorted(times) and len(set(times)) == len(times)
        assert live.stats()["dropped"] == 0
    finally:
        reading.close()
        stalled.close()
        live.close()
    clients = live.stats()["clients"]  # the final counts stay readable
    assert clients[key_s]["dropped"] == lost
    assert not any(c["connected"] for c in clients.values())


def test_the_summary_names_each_viewer_or_says_none_connected(tmp_path):
    live = LiveView(port=0)
    try:
        assert live.summary().endswith(
            "0 dropped before the server (queue full or unpublishable); no viewer connected"
        )
        client = FoxgloveWsClient(live.port)
        try:
            assert client.run_until(lambda: client.subs)
            clients = settled_clients(live)
            assert list(clients) == [viewer_key(client)] and clients[viewer_key(client)]["connected"]
            assert f"1 viewer: {viewer_key(client)} lost 0 of " in live.summary()
        finally:
            client.close()
    finally:
        live.close()
    rec = LiveView(serve=False, record=tmp_path / "r.mcap")  # no server: no viewer clause
    rec.close()
    assert "clients" not in rec.stats() and rec.summary().endswith("(queue full or unpublishable)")


def test_the_relay_is_a_process_of_its_own_and_ends_with_its_parent(tmp_path):
    # The relay takes nothing of the interpreter that runs the control loop: it is a
    # child process. It ends with close(), and also when its parent is killed (-9) and
    # can close nothing: the end of its standard input is the signal.
    import os
    import signal
    import subprocess
    import sys

    live = LiveView(port=0)
    pid = live._relay.pid
    assert pid != os.getpid() and os.path.exists(f"/proc/{pid}")
    os.kill(pid, signal.SIGINT)  # Ctrl-C reaches it too; the parent decides its end
    client = FoxgloveWsClient(live.port)
    try:
        assert client.run_until(lambda: client.server_info is not None)
    finally:
        client.close()
    assert not _is_zombie_or_gone(pid)
    live.close()
    assert live._relay is None and _is_zombie_or_gone(pid)

    script = tmp_path / "parent.py"
    script.write_text(
        "import os, signal, sys\n"
        "from ptinav.viz.live import LiveView\n"
        "live = LiveView(port=0)\n"
        "print(live._relay.pid, flush=True)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    env = dict(os.environ, SKBUILD_EDITABLE_VERBOSE="0")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == -9, proc.stderr[-2000:]
    orphan = int(proc.stdout.split()[0])
    end = time.monotonic() + 10.0
    while time.monotonic() < end and not _is_zombie_or_gone(orphan):
        time.sleep(0.05)
    assert _is_zombie_or_gone(orphan)


def _is_zombie_or_gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as f:
            return any(line.startswith("State:") and "Z" in line.split()[1] for line in f)
    except FileNotFoundError:
        return True


def test_at_most_16_viewers_at_once_and_each_one_listed():
    from websockets.exceptions import ConnectionClosed

    from ptinav.viz.ws_relay import MAX_VIEWERS_CONNECTED

    live = LiveView(port=0)
    viewers = []
    try:
        for _ in range(MAX_VIEWERS_CONNECTED):
            viewers.append(FoxgloveWsClient(live.port))
            assert viewers[-1].run_until(lambda: viewers[-1].server_info is not None)
        extra = FoxgloveWsClient(live.port)
        with pytest.raises(ConnectionClosed) as info:
            extra.ws.recv(timeout=5)
        assert info.value.rcvd.code == 1013
        extra.close()
        assert set(settled_clients(live)) == {viewer_key(v) for v in viewers}
    finally:
        for v in viewers:
            v.close()
        live.close()


def test_a_busy_address_is_a_one_line_error_naming_it():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(OSError, match=f"cannot listen on 127.0.0.1:{port}") as info:
            LiveView(port=port)
    assert "\n" not in str(info.value)


def test_serving_without_websockets_names_the_pip_command(monkeypatch, tmp_path):
    # The relay needs 'websockets' (extra 'viz'); recording alone does not.
    import importlib

    from ptinav.viz import MissingExtra

    real = importlib.import_module

    def no_websockets(name, *a, **k):
        if name == "websockets" or name.startswith("websockets."):
            raise ImportError("No module named 'websockets'")
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", no_websockets)
    with pytest.raises(MissingExtra, match=r"'websockets'.*pip install 'ptinav\[viz\]'"):
        LiveView(port=0)
    LiveView(serve=False, record=tmp_path / "r.mcap").close()


def test_mcap_recording_holds_every_topic_with_its_schema(tmp_path):
    mcap_reader = pytest.importorskip("mcap.reader", reason="reading MCAP needs 'mcap' (extra 'test')")
    path = tmp_path / "run.mcap"
    elev = np.arange(55 * 55, dtype=np.float32).reshape(55, 55) / 1000.0
    with LiveView(serve=False, record=path) as live:
        for k in range(5):
            live.publish_pose(0.1 * k, Pose(k, 0, 0, 0, 0, 0))
            live.publish_scan_points(0.1 * k, np.full((10 + k, 3), k, np.float32), np.arange(10 + k))
            live.publish_histogram(0.1 * k, np.full(72, float(k)), 0.0)
            live.publish_command(0.1 * k, 0.3, -0.1 * k, 1.0)
            live.publish_map_update(0.1 * k, (1.0, 2.0), 0.08, elev, -elev, yaw=0.5)
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics == {
            "/tf": "foxglove.FrameTransform",
            "/pose": "foxglove.PoseInFrame",
            "/scan": "foxglove.PointCloud",
            "/map": "foxglove.Grid",
            "/pti": "ptinav.Pti",
            "/cmd": "ptinav.Command",
        }
        counts = {summary.channels[i].topic: n for i, n in summary.statistics.channel_message_counts.items()}
        assert set(counts.values()) == {5}
        f.seek(0)
        cmds, scans, grids = [], [], []
        for _, channel, message in mcap_reader.make_reader(f).iter_messages():
            if channel.topic == "/cmd":
                cmds.append(json.loads(message.data))
            elif channel.topic == "/scan":
                scans.append(message.data)
            elif channel.topic == "/map":
                grids.append(message.data)
    assert [c["omega"] for c in cmds] == pytest.approx([0.0, -0.1, -0.2, -0.3, -0.4])
    # The point cloud's packed data: 16 bytes a point (x, y, z, reflectivity as float32).
    for k, payload in enumerate(scans):
        blobs = [v for vs in decode_protobuf(payload).values() for v in vs if isinstance(v, bytes)]
        data = max(blobs, key=len)
        pts = np.frombuffer(data, np.float32).reshape(-1, 4)
        assert (
            pts.shape == (10 + k, 4) and np.all(pts[:, :3] == k) and pts[:, 3].tolist() == list(range(10 + k))
        )
    # The grid's cells interleave elevation and traversability, row by row (+y).
    cells = np.stack([elev, -elev], axis=-1).astype(np.float32).tobytes()
    assert all(cells in [v for vs in decode_protobuf(g).values() for v in vs] for g in grids)


def test_bad_input_is_refused_before_it_is_queued(tmp_path):
    live = LiveView(serve=False, record=tmp_path / "x.mcap")
    with pytest.raises(ValueError, match="reflectivity"):
        live.publish_scan_points(0.0, np.zeros((5, 3)), np.zeros(4))
    with pytest.raises(ValueError, match="elevation"):
        live.publish_map_update(0.0, (0, 0), 0.08, np.zeros(5))
    live.close()
    with pytest.raises(RuntimeError, match="after close"):
        live.publish_command(0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="nothing to do"):
        LiveView(serve=False)


def test_the_simulator_bridge_streams_every_cycle(tmp_path):
    mcap_reader = pytest.importorskip("mcap.reader", reason="reading MCAP needs 'mcap' (extra 'test')")
    from ptinav.sim import scenario_from_dict
    from ptinav.sim.run import run_simulation
    from ptinav.viz import ScanPointRecorder

    scn = scenario_from_dict(
        {
            "name": "flat",
            "world": {"size": [6.0, 4.0], "resolution": 0.02, "seed": 1},
            "start": {"xy": [1.0, 2.0], "yaw": 0.0},
            "goal": {"xy": [5.0, 2.0]},
            "limits": {"time": 8.0},
        }
    )
    rec = ScanPointRecorder()
    path = tmp_path / "sim.mcap"
    with LiveView(serve=False, record=path) as live:
        bridge = SimLiveBridge(live, rec)
        result = run_simulation(scn, on_cycle=bridge.on_cycle, on_scans=bridge.on_scans)
    assert live.stats()["dropped"] == 0
    n_points, n = 0, {}
    with open(path, "rb") as f:
        for _, channel, message in mcap_reader.make_reader(f).iter_messages():
            n[channel.topic] = n.get(channel.topic, 0) + 1
            if channel.topic == "/scan":
                blobs = [
                    v for vs in decode_protobuf(message.data).values() for v in vs if isinstance(v, bytes)
                ]
                n_points += len(max(blobs, key=len)) // 16
    assert n == {t: result.cycles for t in ("/tf", "/pose", "/scan", "/pti", "/cmd", "/map")}
    assert n_points == rec.registered > 0


FLAT_RUN = {
    "name": "flat",
    "world": {"size": [8.0, 5.0], "resolution": 0.02, "roughness": 0.003, "seed": 3},
    "start": {"xy": [1.0, 2.5], "yaw": 0.0},
    "goal": {"xy": [3.3, 2.5], "tolerance": 0.3},
    "limits": {"time": 40.0},
}


def run_emulated_with_live_view(tmp_path, extra_args=(), on_start=None):
    """`ptinav run --record` (and ``extra_args``) against the emulated devices, as in
    test_robot_e2e; ``on_start(stderr_lines)`` is called once its stderr names the live
    view's address (for viewers to connect). Returns (exit status, stderr, run_metrics,
    the recording's per-topic counts, /scan z values, /cmd messages)."""
    import os
    import subprocess
    import sys

    pytest.importorskip("mcap.reader", reason="reading MCAP needs 'mcap' (extra 'test')")
    from ptinav.emulated_robot import EmulatedRobot
    from ptinav.sim import scenario_from_dict

    env = dict(os.environ, SKBUILD_EDITABLE_VERBOSE="0", PYTHONUNBUFFERED="1")
    subprocess.run(
        [sys.executable, "-c", "import ptinav.core"], env=env, timeout=900, capture_output=True, check=True
    )
    rec = tmp_path / "live.mcap"
    with EmulatedRobot(scenario_from_dict(FLAT_RUN), tmp_path / "ports", tcp_port=None) as world:
        cfg = world.robot_config().replace(loop={"time_limit_s": 40.0, "status_rate_hz": 1.0})
        cfg.save(tmp_path / "robot.toml")
        gx, gy = world.goal_nav
        args = [
            sys.executable,
            "-m",
            "ptinav.cli",
            "run",
            "--config",
            str(tmp_path / "robot.toml"),
            "--goal",
            repr(gx),
            repr(gy),
            "--out",
            str(tmp_path / "out"),
            "--record",
            str(rec),
            *extra_args,
        ]
        if on_start is None:  # as the test always ran it
            done = subprocess.run(args, capture_output=True, text=True, timeout=60, env=env)
            world.raise_if_failed()
            return _drive_record(done.returncode, done.stderr, tmp_path, rec)
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        lines = []
        reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
        try:
            end = time.monotonic() + 30.0
            while time.monotonic() < end and proc.poll() is None:
                line = proc.stderr.readline()
                lines.append(line)
                if "live view on ws://" in line:
                    break
            on_start(lines)
            reader.start()
            proc.wait(60)
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            reader.join(5.0)
        world.raise_if_failed()
    return _drive_record(proc.returncode, "".join(lines), tmp_path, rec)


def _drive_record(code, stderr, tmp_path, rec):
    mcap_reader = pytest.importorskip("mcap.reader", reason="reading MCAP needs 'mcap' (extra 'test')")
    m = json.loads((tmp_path / "out" / "run_metrics.json").read_text())
    counts, zs, cmds = {}, [], []
    with open(rec, "rb") as f:
        for _, channel, message in mcap_reader.make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/scan":
                blobs = [
                    v for vs in decode_protobuf(message.data).values() for v in vs if isinstance(v, bytes)
                ]
                data = max(blobs, key=len)
                zs.append(np.frombuffer(data, np.float32).reshape(-1, 4)[:, 2])
            elif channel.topic == "/cmd":
                cmds.append(json.loads(message.data))
    return code, stderr, m, counts, np.concatenate(zs) if zs else np.zeros(0), cmds


def check_the_drive(code, stderr, m, counts, z, cmds) -> None:
    assert code == 0, stderr[-3000:]
    assert counts["/pose"] == counts["/pti"] == counts["/map"] == counts["/scan"] == m["cycles"] > 10
    assert counts["/cmd"] >= m["cycles"]
    assert cmds[-1]["v"] == 0.0 and cmds[-1]["omega"] == 0.0  # it stopped at the goal
    assert max(c["v"] for c in cmds) > 0.1
    # Flat ground lies one wheel radius (0.0975 m) below the axle, the origin of frame n:
    # the recorded points are the scans in that frame. 5 cm, not 2: on a loaded machine
    # the gyro packets reach the real-time loop in bunches and are dated on arrival, which
    # tilts the estimated attitude by up to about 1° (4.6 cm here; docs/visualisation.md,
    # "Under load"). The live view records what the loop estimated; a
    # wrong frame or scale would be off by decimetres.
    assert z.size > 1000 and np.median(z) == pytest.approx(-0.0975, abs=0.05)


def test_ptinav_run_records_the_live_view_of_the_emulated_robot(tmp_path):
    """`ptinav run --record` against the emulated devices (as in test_robot_e2e): the
    robot still reaches its goal, and the recording holds one pose, histogram and map
    per cycle, the sent commands, and points on the ground of the navigation frame."""
    code, stderr, m, counts, z, cmds = run_emulated_with_live_view(tmp_path)
    check_the_drive(code, stderr, m, counts, z, cmds)
    assert "0 dropped" in stderr


def test_ptinav_run_with_a_stalled_viewer_records_whole_and_names_its_losses(tmp_path):
    """The same drive with the live server on and a viewer that subscribes to every topic
    and then never reads (its receive buffer small): the run ends by itself, the recording
    is whole, and the summary names the viewer and what it lost."""
    import re
    import socket

    viewers = []

    def connect_stalled_viewer(lines):
        port = int(re.search(r"live view on ws://127\.0\.0\.1:(\d+)", "".join(lines)).group(1))
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.connect(("127.0.0.1", port))
        client = FoxgloveWsClient.__new__(FoxgloveWsClient)
        client._stack = contextlib.ExitStack()
        client.ws = client._stack.enter_context(
            ws_sync.connect(
                f"ws://127.0.0.1:{port}",
                sock=sock,
                subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                open_timeout=5,
                close_timeout=1,
                max_size=None,
            )
        )  # a stalled viewer: no closing handshake
        client.topics, client.channels, client.subs, client.messages = None, {}, {}, []
        client.server_info, client.bytes_received = None, 0
        assert client.run_until(lambda: len(client.subs) == 6, 10.0)  # then it reads no more
        viewers.append((client, viewer_key(client)))

    try:
        code, stderr, m, counts, z, cmds = run_emulated_with_live_view(
            tmp_path, ["--live-address", "127.0.0.1:0"], on_start=connect_stalled_viewer
        )
    finally:
        for v, _ in viewers:
            v.close()
    # What the live view answers for: the run ends by itself and writes its metrics, the
    # recording holds every cycle whole, and the summary names the viewer and its losses.
    # Whether the drive is as good as without a viewer is measured, not asserted here
    # (docs/visualisation.md, "Under load"): on a busy machine the drive's own pose
    # estimate tilts with or without the live view, which the record-only test checks.
    assert code in (0, 1, 3) and m["cycles"] > 10, stderr[-3000:]
    assert counts["/pose"] == counts["/pti"] == counts["/map"] == counts["/scan"] == m["cycles"]
    assert counts["/cmd"] >= m["cycles"] and z.size > 1000
    assert len(viewers) == 1
    lost = re.search(re.escape(viewers[0][1]) + r" lost (\d+) of (\d+) frames", stderr)
    assert lost is not None and "1 viewer: " in stderr, stderr[-3000:]
    # it was sent at least a frame a cycle, and lost some: its socket buffers and its
    # queue of 64 frames hold about 0.6 MB, less than the drive streams
    assert int(lost.group(2)) >= m["cycles"] and int(lost.group(1)) > 0
