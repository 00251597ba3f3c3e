"""Emulated devices that speak the bytes of :mod:`ptinav.protocols` (docs/devices.md).

Each emulator runs its protocol state machine in a background thread (``start()`` /
``stop()``), on a pseudo-terminal (the P3-DX also on TCP), and takes its data from
callbacks, so a simulator can stand behind it: ``scan_source()`` for the LMS 2xx,
``on_command(v, ω)`` and ``state()`` for the P3-DX, ``rates_source()`` for the gyro.
An emulator imports its device's codec, never a driver of :mod:`ptinav.devices` nor the
simulator; the simulated robot that stands behind all three is
:mod:`ptinav.emulated_robot`.
"""

from ptinav.emulators.gyro import VG700Emulator
from ptinav.emulators.lms200 import LMS200Emulator
from ptinav.emulators.p3dx import P3DXEmulator, P3DXState, UnicycleModel
from ptinav.emulators.pty import DeviceEmulator, FaultConfig, PtyLink, TcpLink

__all__ = [
    "VG700Emulator",
    "LMS200Emulator",
    "P3DXEmulator",
    "P3DXState",
    "UnicycleModel",
    "DeviceEmulator",
    "FaultConfig",
    "PtyLink",
    "TcpLink",
]
