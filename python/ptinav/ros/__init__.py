"""ptinav on ROS 2 (docs/ros.md): ``ptinav ros``, ``ptinav sim --bag`` and ``ptinav replay``.

- :mod:`ptinav.ros.codec`: ROS 2 messages ↔ ptinav samples and outputs, as CDR bytes
  (no I/O; the rosbags type store, so the node, the recorder and the replay share one
  encoding);
- :mod:`ptinav.ros.grids`: the traversability and elevation layers of the map;
- :mod:`ptinav.ros.params`: the node's ``ros__parameters`` YAML, checked as the robot TOML;
- :mod:`ptinav.ros.devices`: the laser, the gyro and the base of :mod:`ptinav.nav.interfaces`
  fed by decoded messages, so that :class:`ptinav.nav.NavigationLoop` drives a ROS robot
  as it drives the P3-DX;
- :mod:`ptinav.ros.node`: the rclpy node (needs the ``ros`` extra);
- :mod:`ptinav.ros.simbridge`: the simulated robot as a ROS 2 robot (tests, latency);
- :mod:`ptinav.ros.bag`, :mod:`ptinav.ros.replay`: rosbag2 recording and offline replay
  (rosbags only, no ROS needed).
"""
