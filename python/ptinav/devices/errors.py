"""Typed errors of the device layer (docs/devices.md).

Every driver fault is one of these, with a message that names the port and says what
happened, so that ``ptinav run`` can print one line instead of a traceback.

``DeviceError`` is the common base; ``ProtocolError`` covers everything a device sent that
contradicts its protocol, and ``DeviceRefused`` a request the device understood but
declined. The first two are defined with the codecs (:mod:`ptinav.protocols.errors`),
which raise ``ProtocolError`` without importing any driver; they are re-exported here so
that this module names every error of the device layer.
"""

from __future__ import annotations

from ptinav.protocols.errors import DeviceError, ProtocolError

__all__ = [
    "DeviceError",
    "ProtocolError",
    "PortNotFound",
    "DeviceTimeout",
    "WrongDevice",
    "DeviceRefused",
    "ConnectionLost",
]


class PortNotFound(DeviceError):
    """The serial port (or TCP address) does not exist or cannot be opened."""

    def __init__(self, port: str, reason: str = "no such port") -> None:
        super().__init__(f"{port}: {reason}")
        self.port = port


class DeviceTimeout(DeviceError):
    """The device did not answer (or stopped sending) within the allowed time."""


class WrongDevice(DeviceError):
    """Something answers on the port, but it is not the device the driver is for."""


class DeviceRefused(ProtocolError):
    """The device understood a request and declined it (NAK, or a refusal code)."""


class ConnectionLost(DeviceError):
    """The port went away while it was open (cable, adapter, or the far end closed it)."""
