"""Runs as rosbag2 (docs/ros.md, "Record and replay"): :class:`SimRecorder` writes what
``ptinav sim --bag`` feeds the navigator, :func:`read_bag` reads any rosbag2 (MCAP or
sqlite3) back. rosbags only: no ROS installation needed.

A recording holds the raw streams as a ROS robot's drivers publish them (``/scan``
sensor_msgs/LaserScan with the reflectivity as intensities, ``/imu`` sensor_msgs/Imu,
``/odom`` nav_msgs/Odometry), the goal (``/goal_pose``, odom frame) and the navigator's
commands (``/cmd_vel`` geometry_msgs/Twist), each with its header stamp; the bag's log
time is the time the message became available (a scan: the end of its sweep; a command:
the end of its cycle), made strictly increasing in the order the navigator used them,
so that reading in log-time order is reading in that order.

The bag's ``custom_data`` (metadata.yaml) holds what a replay needs to reproduce the
run exactly: ``ptinav.start`` (JSON: the task's start time and log time [ns], the start
pose and the goal in the navigation frame, the gyro bias) and ``ptinav.params`` (JSON:
every navigator parameter). Floats are written with ``repr``, which reads back exactly.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Dict, Iterator, Optional, Tuple

import numpy as np

from ptinav.frames import xy_from_frame
from ptinav.ros import codec

TOPICS = {
    "scan": ("/scan", codec.LASER_SCAN),
    "imu": ("/imu", codec.IMU),
    "odom": ("/odom", codec.ODOMETRY),
    "cmd_vel": ("/cmd_vel", codec.TWIST),
    "goal": ("/goal_pose", codec.POSE_STAMPED),
}


class BagError(ValueError):
    """A bag that cannot be read or written; the message is one line."""


# --- parameters as JSON -----------------------------------------------------------------


def params_to_json(params) -> str:
    return json.dumps(dataclasses.asdict(params))


def params_from_json(text: str, cls=None):
    """The dataclass ``cls`` (default NavigationParams) of :func:`params_to_json`'s text."""
    from ptinav.core import NavigationParams

    cls = cls or NavigationParams
    return _rebuild(cls(), json.loads(text))


def _rebuild(default, data):
    kwargs = {}
    for f in dataclasses.fields(default):
        if f.name not in data:
            continue
        cur = getattr(default, f.name)
        v = data[f.name]
        if dataclasses.is_dataclass(cur):
            kwargs[f.name] = _rebuild(cur, v)
        elif isinstance(cur, tuple):
            kwargs[f.name] = tuple(v)
        else:
            kwargs[f.name] = v
    return dataclasses.replace(default, **kwargs)


# --- recording ---------------------------------------------------------------------------


class _BagWriter:
    """A rosbag2 MCAP being written: each sample goes in as its message and comes back
    decoded from the bytes written, which is what the navigator then gets (so a replay
    reproduces the run bit for bit). :class:`SimRecorder` and :class:`RunRecorder` feed it.

    Parameters
    ----------
    path : path
        The bag directory to create (must not exist).
    scan_layout : ScanLayout
        The navigator's scan layout (the LaserScan's angles).
    track_m : float
        Wheel track of the simulated base (its wheel odometry).
    frames : tuple of str
        odom, base_link and laser frame names.
    """

    def __init__(self, path, scan_layout, track_m: float, frames=("odom", "base_link", "laser")) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        self.path = Path(path)
        self.layout = scan_layout
        self.odom_frame, self.base_frame, self.laser_frame = frames
        try:
            self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise BagError(f"{self.path}: cannot create the bag: {exc}") from None
        self._conn = {
            k: self._writer.add_connection(topic, msgtype, typestore=codec.TYPESTORE)
            for k, (topic, msgtype) in TOPICS.items()
        }
        self._wheels = codec.WheelOdometry(track_m, self.odom_frame, self.base_frame)
        self._travel = codec.OdometryTravel()
        self._last_log = -1
        self._last_enc_t: Optional[float] = None
        self.counts: Dict[str, int] = {k: 0 for k in TOPICS}
        self.closed = False

    def _write(self, kind: str, msg, log_ns: int) -> bytes:
        log_ns = max(int(log_ns), self._last_log + 1)
        self._last_log = log_ns
        data = codec.serialize(msg)
        self._writer.write(self._conn[kind], log_ns, data)
        self.counts[kind] += 1
        return data

    def _imu(self, t, rates) -> Tuple[np.ndarray, np.ndarray]:
        ts, ws = [], []
        for tg, w in zip(t, rates):
            ns = codec.seconds_to_ns(tg)
            r = codec.decode_imu(
                codec.deserialize(self._write("imu", codec.encode_imu(ns, w, self.base_frame), ns), codec.IMU)
            )
            ts.append(r.t_monotonic)
            ws.append(r.rates_radps)
        return np.array(ts, dtype=float), np.array(ws, dtype=float).reshape(-1, 3)

    def _odom(self, t, inc) -> Tuple[np.ndarray, np.ndarray]:
        ts, ds = [], []
        for te, (dl, dr) in zip(t, inc):
            ns = codec.seconds_to_ns(te)
            dt = 0.0 if self._last_enc_t is None else float(te) - self._last_enc_t
            self._last_enc_t = float(te)
            data = self._write("odom", self._wheels.step(ns, float(dl), float(dr), dt), ns)
            tr = self._travel.feed(codec.deserialize(data, codec.ODOMETRY))
            ts.append(tr.t_monotonic)
            ds.append((tr.d_left_m, tr.d_right_m))
        return np.array(ts, dtype=float), np.array(ds, dtype=float).reshape(-1, 2)

    def command(self, t, v, omega) -> None:
        self._write("cmd_vel", codec.encode_twist(v, omega), codec.seconds_to_ns(t))

    def close(self) -> None:
        if not self.closed:
            self._writer.close()
            self.closed = True

    def start(self, t: float, pose, navigator) -> None:
        """The task starts at ``t`` [s] at ``pose`` (navigation frame): the goal is written
        (odom frame) and what a replay needs goes into the bag's metadata."""
        ns = codec.seconds_to_ns(t)
        goal_xy, gyro_bias = navigator.goal_n, navigator.calibration.bias_radps
        # the navigation frame starts at the robot, heading as it heads: in the odometry's
        # frame that is its pose now (the origin, after the standstill)
        x0, y0, _, yaw0 = self._travel.pose if self._travel.pose is not None else (0.0, 0.0, 0.0, 0.0)
        gx, gy = goal_xy
        self._write("goal", codec.encode_goal(ns, *xy_from_frame(gx, gy, x0, y0, yaw0), self.odom_frame), ns)
        start = {
            "t_ns": ns,
            "log_ns": self._last_log,
            "t": repr(float(t)),
            "pose": [repr(float(v)) for v in (pose.x, pose.y, pose.z, pose.roll, pose.pitch, pose.yaw)],
            "goal": [repr(float(v)) for v in goal_xy],
            "gyro_bias": [repr(float(v)) for v in np.asarray(gyro_bias).reshape(3)],
        }
        self._writer.set_custom_data("ptinav.start", json.dumps(start))
        # what the cycle runs with (the goal margin applied) and the task's rules
        self._writer.set_custom_data("ptinav.params", params_to_json(navigator.params))
        self._writer.set_custom_data("ptinav.task", params_to_json(navigator.task))


class SimRecorder(_BagWriter):
    """The ``tap`` of :func:`ptinav.sim.run.run_simulation` (``ptinav sim --bag``)."""

    # -- the tap --------------------------------------------------------------------------
    def calibration(self, step) -> np.ndarray:
        """A standstill step before the task: its gyro and encoder samples; returns the
        gyro rates as recorded."""
        _, w = self._imu(step.gyro.t, step.gyro.rates)
        if step.encoders.t.size:
            n = step.encoders.t.size
            self._odom(step.encoders.t, np.zeros((n, 2)))
        return w

    def sensors(self, t0, step, scan, t_mid, enc_t, enc_inc):
        """One scan period: gyro samples, odometry, then the scan (available at the end of
        the step). Returns (t_mid, ranges, reflectivity, valid, gyro_t, gyro_rates,
        encoder_t, encoder_lr) as recorded."""
        gt, gw = self._imu(step.gyro.t, step.gyro.rates)
        et, el = self._odom(enc_t, enc_inc)
        ns = codec.seconds_to_ns(t0)
        msg = codec.encode_scan(
            ns,
            scan.ranges,
            scan.reflectivity,
            scan.valid,
            self.layout,
            time_increment_s=scan.beam_interval_s,
            scan_time_s=float(step.t - t0),
            frame_id=self.laser_frame,
        )
        data = self._write("scan", msg, codec.seconds_to_ns(step.t))
        s = codec.decode_scan(codec.deserialize(data, codec.LASER_SCAN), self.layout)
        return s.t_scan, s.ranges_m, s.reflectivity, s.valid, gt, gw, et, el


class RunRecorder(_BagWriter):
    """What ``ptinav run --bag`` hands the navigator (:class:`ptinav.nav.NavigationLoop`'s
    ``recorder``): the samples as the drivers dated them, written when the loop hands
    them over (each cycle's gyro and encoder samples, then its K scans, then the
    navigator's command), so that reading in log-time order groups them as the loop did.
    The gyro's gravity goes into the Imu's linear acceleration.

    Parameters
    ----------
    path : path
        The bag directory to create (must not exist).
    scan_layout : ScanLayout
        The navigator's scan layout.
    track_m : float
        Wheel track of the base (its wheel odometry in the bag).
    beam_interval_s : float
        Time between two beams of a scan [s] (the LMS 200 at 1°: 1/(360 · 75) s).
    """

    def __init__(
        self, path, scan_layout, track_m: float, beam_interval_s: float, frames=("odom", "base_link", "laser")
    ) -> None:
        super().__init__(path, scan_layout, track_m, frames)
        self.beam_interval_s = float(beam_interval_s)

    def gyro(self, samples) -> list:
        """Gyro samples (:class:`ptinav.nav.interfaces.RateSample`) as recorded."""
        from ptinav.nav.interfaces import RateSample

        out = []
        for g in samples:
            ns = codec.seconds_to_ns(g.t)
            msg = codec.encode_imu(ns, g.rates, self.base_frame, gravity=g.gravity)
            r = codec.decode_imu(codec.deserialize(self._write("imu", msg, ns), codec.IMU))
            out.append(RateSample(r.t_monotonic, r.rates_radps, r.gravity_body, g.t_arrival))
        return out

    def encoders(self, samples) -> list:
        """Encoder samples (:class:`ptinav.nav.interfaces.EncoderSample`) as recorded."""
        from ptinav.nav.interfaces import EncoderSample

        t, d = self._odom([e.t for e in samples], [(e.d_left_m, e.d_right_m) for e in samples])
        return [
            EncoderSample(float(ti), float(dl), float(dr)) for ti, (dl, dr) in zip(t.tolist(), d.tolist())
        ]

    def scans(self, samples) -> list:
        """Scans (:class:`ptinav.nav.interfaces.ScanSample`, dated at their middle beam)
        as recorded: stamped at their first beam, logged when they arrived."""
        from ptinav.nav.interfaces import ScanSample

        out = []
        half = 0.5 * (self.layout.beams - 1) * self.beam_interval_s
        sweep = (self.layout.beams - 1) * self.beam_interval_s
        for sc in samples:
            ns = codec.seconds_to_ns(sc.t - half)
            msg = codec.encode_scan(
                ns,
                sc.ranges_m,
                sc.reflectivity,
                sc.valid,
                self.layout,
                time_increment_s=self.beam_interval_s,
                scan_time_s=sweep,
                frame_id=self.laser_frame,
            )
            data = self._write("scan", msg, codec.seconds_to_ns(sc.arrived))
            d = codec.decode_scan(codec.deserialize(data, codec.LASER_SCAN), self.layout)
            out.append(ScanSample(d.t_scan, d.ranges_m, d.reflectivity, d.valid, sc.t_arrival))
        return out


# --- reading ----------------------------------------------------------------------------


class Bag:
    """An open rosbag2: :meth:`messages` in log-time order, ``custom_data``, ``topics``
    (name → (type, count))."""

    def __init__(self, reader) -> None:
        self._reader = reader
        self.topics = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        meta = getattr(getattr(reader, "storage", None), "metadata", None)
        self.custom_data = dict(getattr(meta, "custom", None) or {})
        self.duration_ns = int(reader.duration)

    def messages(self, topics) -> Iterator[Tuple[str, int, Any]]:
        """(topic, log time [ns], decoded message) of ``topics``, in log-time order."""
        conns = [c for c in self._reader.connections if c.topic in topics]
        for conn, log_ns, data in self._reader.messages(connections=conns):
            yield conn.topic, log_ns, codec.deserialize(data, conn.msgtype)


def read_bag(path):
    """Open a rosbag2 directory (MCAP or sqlite3); a context manager yielding a
    :class:`Bag`. Raises BagError (one line) for what is not a readable bag."""
    from contextlib import contextmanager

    from rosbags.rosbag2 import Reader

    @contextmanager
    def _open():
        p = Path(path)
        if not p.exists():
            raise BagError(f"{p}: no such bag")
        try:
            reader = Reader(p)
            reader.open()
        except Exception as exc:  # rosbags raises its own kinds, and OSError, for broken bags
            raise BagError(f"{p}: not a readable rosbag2: {' '.join(str(exc).split())}") from None
        try:
            yield Bag(reader)
        finally:
            reader.close()

    return _open()
