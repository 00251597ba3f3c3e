#!/usr/bin/env python3
"""Scan-to-cmd_vel latency of `ptinav ros` on this machine (docs/ros.md, "Latency").

Starts `ptinav ros` as its own process (TwistStamped commands, system clock) and, in this
process, the simulated robot in real time (ptinav.ros.simbridge, lockstep off): 75 Hz
LaserScans, 100 Hz Imu, 10 Hz Odometry, following cmd_vel. The node stamps each cycle's
command with the stamp of the scan that completed the cycle, so every command is matched
to its scan: the latency is from the scan's publication to the command's arrival here,
both on this process's clock, through DDS both ways (the figure a robot's driver sees,
less its own serial time). Discovery stays on this host, on a domain of its own.

    python scripts/ros_latency.py --scenario fig7 --time 70
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="fig7")
    ap.add_argument("--time", type=float, default=70.0, help="simulated (= wall) seconds at most")
    ap.add_argument("--domain", type=int, default=1 + os.getpid() % 100)
    ap.add_argument("--json", type=Path, help="write the figures here too")
    args = ap.parse_args(argv)
    os.environ.update(ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")

    import numpy as np
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from ptinav.ros.simbridge import SimRobotBridge, goal_in_odom
    from ptinav.sim import load_scenario

    scn = load_scenario(args.scenario)
    with tempfile.TemporaryDirectory() as tmp:
        params = Path(tmp) / "ptinav.yaml"
        params.write_text(
            "ptinav:\n  ros__parameters:\n    ros: {cmd_vel_stamped: true}\n"
            f"    steering: {{goal_tolerance_m: {0.7 * scn.goal.tolerance}}}\n"
            "    loop: {status_rate_hz: 0.0}\n"
        )
        log = open(Path(tmp) / "node.log", "w+")
        node = subprocess.Popen(
            [sys.executable, "-m", "ptinav.cli", "ros", "--params-file", str(params)],
            env={**os.environ, "PYTHONFAULTHANDLER": "1"},
            stdout=log,
            stderr=subprocess.STDOUT,
            text=True,
        )
        rclpy.init(domain_id=args.domain, signal_handler_options=SignalHandlerOptions.NO)
        bridge = SimRobotBridge(scn, lockstep=False)
        try:
            if not bridge.wait_for_peers(60.0):
                print("ptinav ros did not come up", file=sys.stderr)
                return 1
            gx, gy = goal_in_odom(scn)
            bridge.publish_goal(gx, gy)
            wall = time.monotonic()
            p = scn.goal.xy

            def done():
                q = bridge.robot.true_pose
                return (
                    bridge.robot.t > 10.0
                    and abs(bridge.v_cmd) + abs(bridge.omega_cmd) == 0.0
                    and ((q.x - p[0]) ** 2 + (q.y - p[1]) ** 2) ** 0.5 < scn.goal.tolerance
                )

            res = bridge.run(time_s=args.time, done=done)
            wall = time.monotonic() - wall
            node.send_signal(signal.SIGINT)
            try:
                node.wait(20)
            except subprocess.TimeoutExpired:
                node.send_signal(signal.SIGABRT)
                node.wait(5)
                log.seek(0)
                print(log.read()[-6000:], file=sys.stderr)
                raise
            bridge.spin(0.5)
        finally:
            if node.poll() is None:
                node.kill()
            bridge.close()
            rclpy.shutdown()
            log.seek(0)
            node_log = [line.rstrip() for line in log if line.startswith("ptinav")]
            log.close()
    lat = np.asarray(res.latencies_s) * 1e3
    q = res.final_pose
    out = {
        "scenario": scn.name,
        "cycles_matched": int(lat.size),
        "steps": res.steps,
        "wall_s": round(wall, 1),
        "latency_ms": {
            "median": float(np.median(lat)),
            "p99": float(np.percentile(lat, 99)),
            "max": float(lat.max()),
        }
        if lat.size
        else None,
        "distance_to_goal_m": float(((q.x - scn.goal.xy[0]) ** 2 + (q.y - scn.goal.xy[1]) ** 2) ** 0.5),
        "last_command": [bridge.v_cmd, bridge.omega_cmd],
        "node_exit": node.returncode,
        "node_log": node_log,
        "cpus": os.cpu_count(),
        "load_1min": os.getloadavg()[0],
    }
    print(json.dumps(out, indent=2))
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
