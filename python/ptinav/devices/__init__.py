"""Device drivers on pyserial (docs/devices.md): SICK LMS 2xx, Pioneer P3-DX (ARCOS), rate gyro.

Each module holds its protocol's framing and checksum once (the emulators in
:mod:`ptinav.emulators` import them) and a driver whose faults are the typed errors of
:mod:`ptinav.devices.errors`. Every timestamp is ``time.monotonic()`` at byte arrival.
"""

from ptinav.devices.errors import (ConnectionLost, DeviceError, DeviceRefused, DeviceTimeout,
                                   PortNotFound, ProtocolError, WrongDevice)
from ptinav.devices.gyro import CrossbowVG700, GyroSample, RateGyro
from ptinav.devices.lms200 import LMS200, Scan
from ptinav.devices.p3dx import P3DX, EncoderReading, P3DXParams, Sip, VelocityLimits

__all__ = [
    "ConnectionLost", "DeviceError", "DeviceRefused", "DeviceTimeout", "PortNotFound",
    "ProtocolError", "WrongDevice", "CrossbowVG700", "GyroSample", "RateGyro", "LMS200",
    "Scan", "P3DX", "EncoderReading", "P3DXParams", "Sip", "VelocityLimits",
]
