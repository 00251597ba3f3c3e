"""The laser, the gyro and the base of :mod:`ptinav.nav.interfaces`, fed by ROS messages.

:class:`ptinav.nav.NavigationLoop` reads devices through ``read_scan``, ``read`` and
``read_encoders`` (each blocking at most its timeout) and writes ``set_velocity`` and
``emergency_stop``. Here the readings come from subscriptions: each ``offer_*`` method is
called from the ROS executor with the message's CDR bytes, decodes it
(:mod:`ptinav.ros.codec`), stamps its arrival on the node's clock and queues it; the
loop's reader threads take them out. The commands go to a ``publish(v, ω, stamp_ns)``
callable. Nothing here imports rclpy.

While a device is closed (no task running) messages are counted and the newest odometry
pose kept, but nothing is queued. A full queue drops its oldest message (counted); a
message that does not decode is counted and its reason kept (``last_error``).
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Deque, Optional, Tuple

from ptinav.devices.errors import DeviceTimeout
from ptinav.ros import codec


@dataclass
class StreamCounters:
    """Per subscription: messages received, queued, dropped (queue full), rejected (do not
    decode or do not fit the parameters), the last rejection's reason, the newest arrival
    on the node's clock [s]."""

    received: int = 0
    queued: int = 0
    dropped: int = 0
    rejected: int = 0
    last_error: Optional[str] = None
    last_arrival_s: float = float("nan")


class _Inbox:
    """A bounded queue of decoded messages with a blocking ``take``."""

    def __init__(self, depth: int) -> None:
        self._items: Deque[Any] = deque()
        self._depth = int(depth)
        self._cond = threading.Condition()
        self.is_open = False
        self.counters = StreamCounters()

    def put(self, item: Any, t_arrival: float) -> None:
        c = self.counters
        with self._cond:
            c.received += 1
            c.last_arrival_s = t_arrival
            if not self.is_open:
                return
            if len(self._items) >= self._depth:
                self._items.popleft()
                c.dropped += 1
            self._items.append(item)
            c.queued += 1
            self._cond.notify()

    def reject(self, reason: str) -> None:
        with self._cond:
            self.counters.received += 1
            self.counters.rejected += 1
            self.counters.last_error = reason

    def take(self, timeout_s: float) -> Any:
        with self._cond:
            if not self._items:
                self._cond.wait(timeout_s)
            if not self._items:
                raise DeviceTimeout("no message")
            return self._items.popleft()

    def open(self) -> None:
        with self._cond:
            self._items.clear()
            self.is_open = True

    def close(self) -> None:
        with self._cond:
            self.is_open = False
            self._items.clear()
            self._cond.notify_all()


class RosLaser:
    """A :class:`ptinav.nav.interfaces.Laser` fed by sensor_msgs/LaserScan.

    Parameters
    ----------
    layout : ptinav.core.ScanLayout
        The scan the navigator expects; a message that does not match is rejected.
    clock : callable
        The node's clock [s] (arrival times).
    depth : int
        Queue length [scans].
    """

    def __init__(self, layout, clock: Callable[[], float], depth: int = 20) -> None:
        self.layout, self._clock = layout, clock
        self._inbox = _Inbox(depth)
        self._stamps: Deque[Tuple[float, int]] = deque(maxlen=256)  # (t_scan, header stamp)

    @property
    def counters(self) -> StreamCounters:
        return self._inbox.counters

    def offer(self, data: bytes) -> None:
        t = self._clock()
        try:
            scan = codec.decode_scan(codec.deserialize(data, codec.LASER_SCAN), self.layout, t)
        except ValueError as exc:
            self._inbox.reject(str(exc))
            return
        self._inbox.put(scan, t)

    def open(self) -> None:
        self._inbox.open()

    def close(self) -> None:
        self._inbox.close()

    def read_scan(self, timeout_s: float) -> codec.RosScan:
        scan = self._inbox.take(timeout_s)
        self._stamps.append((scan.t_scan, scan.stamp_ns))
        return scan

    def stamp_of(self, t_scan: float) -> Optional[int]:
        """The header stamp [ns] of the scan the loop knows by ``t_scan`` [s] (None when it
        is no longer remembered)."""
        for t, ns in reversed(self._stamps):
            if t == t_scan:
                return ns
        return None


class RosImu:
    """A :class:`ptinav.nav.interfaces.Gyro` fed by sensor_msgs/Imu (angular velocity)."""

    def __init__(self, clock: Callable[[], float], depth: int = 100) -> None:
        self._clock = clock
        self._inbox = _Inbox(depth)

    @property
    def counters(self) -> StreamCounters:
        return self._inbox.counters

    def offer(self, data: bytes) -> None:
        try:
            rates = codec.decode_imu(codec.deserialize(data, codec.IMU))
        except ValueError as exc:
            self._inbox.reject(str(exc))
            return
        self._inbox.put(rates, self._clock())

    def open(self) -> None:
        self._inbox.open()

    def close(self) -> None:
        self._inbox.close()

    def read(self, timeout_s: float) -> codec.RosRates:
        return self._inbox.take(timeout_s)


class RosBase:
    """A :class:`ptinav.nav.interfaces.Base`: encoder readings from nav_msgs/Odometry
    (:class:`ptinav.ros.codec.OdometryTravel`), commands to ``publish``.

    Parameters
    ----------
    publish : callable
        ``publish(v [m/s], ω [rad/s], stamp_ns or None)``; None: the node's clock now.
    clock : callable
        The node's clock [s].
    """

    def __init__(
        self,
        publish: Callable[[float, float, Optional[int]], None],
        clock: Callable[[], float],
        depth: int = 100,
    ) -> None:
        self._publish, self._clock = publish, clock
        self._inbox = _Inbox(depth)
        self._travel = codec.OdometryTravel()
        self._pose_lock = threading.Lock()
        self._pose: Optional[Tuple[float, float, float, float]] = None
        #: Stamp [ns] for the next command (the scan that completed the cycle), used once.
        self.next_stamp_ns: Optional[int] = None
        self.commands = 0

    @property
    def counters(self) -> StreamCounters:
        return self._inbox.counters

    @property
    def pose(self) -> Optional[Tuple[float, float, float, float]]:
        """Newest odometry pose (x, y, z, yaw) in the odom frame, or None."""
        with self._pose_lock:
            return self._pose

    def offer_odometry(self, data: bytes) -> None:
        try:
            msg = codec.deserialize(data, codec.ODOMETRY)
            p = msg.pose.pose
            pose = (
                float(p.position.x),
                float(p.position.y),
                float(p.position.z),
                codec.yaw_of(p.orientation),
            )
        except (ValueError, AttributeError) as exc:
            self._inbox.reject(str(exc))
            return
        with self._pose_lock:
            self._pose = pose
        self._inbox.put(msg, self._clock())

    def open(self) -> None:
        self._travel.reset()
        self._inbox.open()

    def close(self) -> None:
        self._inbox.close()

    def read_encoders(self, timeout_s: float) -> codec.RosTravel:
        while True:
            msg = self._inbox.take(timeout_s)
            try:
                return self._travel.feed(msg)
            except ValueError as exc:
                self._inbox.reject(str(exc))

    def set_velocity(self, v_mps: float, omega_radps: float) -> Tuple[float, float]:
        stamp, self.next_stamp_ns = self.next_stamp_ns, None
        self._publish(float(v_mps), float(omega_radps), stamp)
        self.commands += 1
        return float(v_mps), float(omega_radps)

    def emergency_stop(self) -> None:
        self.set_velocity(0.0, 0.0)
