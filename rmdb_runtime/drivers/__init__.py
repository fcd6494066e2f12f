"""Hardware abstraction: one small protocol (`base.Driver`), one module per backend.

Backends are picked by name from config (`driver.name`), like python-can's interfaces:

    mock     mock.py         a simulation of the pneumatic robot (lag, rate limits, saturation)
    can      canbus.py       python-can, any interface it supports
    serial   serial_port.py  pyserial, any URL it supports (/dev/ttyUSB0, loop://, socket://)

Each backend declares its options as a frozen dataclass (`MockOptions`, `CanOptions`,
`SerialOptions`); config's `driver.<name>` sections are parsed from them. The channel map
(`channel_map.yaml`) holds the calibration between joint units and actuator values and the
wire layout of each bus.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from .base import DEFAULT_RATE_HZ, Driver, DriverOptions, Health

BACKENDS = {   # the one list of backend names: config's driver.name, driver.<name> sections
    "mock": ("rmdb_runtime.drivers.mock", "MockDriver"),
    "can": ("rmdb_runtime.drivers.canbus", "CanDriver"),
    "serial": ("rmdb_runtime.drivers.serial_port", "SerialDriver"),
}

DEFAULT_CHANNEL_MAP = Path(__file__).resolve().parent / "channel_map.yaml"


def driver_class(name: str) -> type[Driver]:
    try:
        module, cls = BACKENDS[name]
    except KeyError:
        raise ValueError(f"unknown driver {name!r}; choose one of {sorted(BACKENDS)}") from None
    return getattr(importlib.import_module(module), cls)


def options_class(name: str) -> type[DriverOptions]:
    """The options dataclass of backend `name` (imports the backend's module)."""
    return driver_class(name).Options


def make_driver(name: str, robot, options: DriverOptions | dict | None = None, clock=None,
                rate_hz: float = DEFAULT_RATE_HZ) -> Driver:
    """Build the backend `name` for `robot` with its options (the config's, or a dict checked
    the same way; missing keys take the declared defaults); `rate_hz` is the setpoint
    stream's rate (the wire-level velocity limit is per frame at that rate)."""
    return driver_class(name)(robot, options, clock=clock, rate_hz=rate_hz)


__all__ = ["BACKENDS", "DEFAULT_CHANNEL_MAP", "Driver", "DriverOptions", "Health", "driver_class",
           "make_driver", "options_class"]
