"""The serial backend, over pyserial (any URL it supports: /dev/ttyUSB0, loop://,
socket://host:port, rfc2217://...). Frame (see channel_map.yaml):

    0xA5 0x5A | type | seq | len | payload[len] | crc16 big-endian

CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over type, seq, len and payload. Options:
`SerialOptions` (config `driver.serial`).
"""

from __future__ import annotations

import binascii
from dataclasses import dataclass

import numpy as np
import serial

from ..schema import setting
from . import DEFAULT_CHANNEL_MAP
from .base import DEFAULT_RATE_HZ, ReconnectingDriver, ReconnectOptions
from .calibration import load_channel_map


@dataclass(frozen=True)
class SerialOptions(ReconnectOptions):
    """The port pyserial opens (config `driver.serial`)."""

    url: str = setting("/dev/ttyUSB0", "any pyserial URL: /dev/ttyUSB0, loop://, socket://host:port")
    baudrate: int = setting(115200, "bits per second", gt=0)
    write_timeout_s: float = setting(0.02, "a write blocked longer than this is an I/O failure", gt=0.0)


def crc16(data: bytes) -> int:
    return binascii.crc_hqx(data, 0xFFFF)


def encode_frame(header: bytes, frame_type: int, seq: int, payload: bytes) -> bytes:
    body = bytes([frame_type, seq & 0xFF, len(payload)]) + payload
    return header + body + crc16(body).to_bytes(2, "big")


class FrameParser:
    """Incremental decoder of the frame format; resynchronises on the header after garbage."""

    def __init__(self, header: bytes):
        self.header = header
        self.buffer = bytearray()
        self.bad_crc = 0

    def feed(self, data: bytes) -> list[tuple[int, int, bytes]]:
        self.buffer += data
        out = []
        while True:
            start = self.buffer.find(self.header)
            if start < 0:
                del self.buffer[:max(0, len(self.buffer) - len(self.header) + 1)]
                return out
            del self.buffer[:start]
            h = len(self.header)
            if len(self.buffer) < h + 3:
                return out
            length = self.buffer[h + 2]
            end = h + 3 + length + 2
            if len(self.buffer) < end:
                return out
            body = bytes(self.buffer[h:h + 3 + length])
            crc = int.from_bytes(self.buffer[end - 2:end], "big")
            if crc == crc16(body):
                out.append((body[0], body[1], body[3:]))
                del self.buffer[:end]
            else:
                self.bad_crc += 1
                del self.buffer[:1]


class SerialDriver(ReconnectingDriver):
    backend = "serial"
    Options = SerialOptions

    def __init__(self, robot, options: SerialOptions | dict | None = None, clock=None,
                 rate_hz: float = DEFAULT_RATE_HZ):
        super().__init__(robot, options, clock, rate_hz)
        options = self.options
        self.map = load_channel_map(options.channel_map or DEFAULT_CHANNEL_MAP, robot)
        layout = self.map.serial
        self.header = bytes(layout.get("header", [0xA5, 0x5A]))
        self.type_setpoint = int(layout.get("type_setpoint", 0x01))
        self.type_hold = int(layout.get("type_hold", 0x02))
        self.type_feedback = int(layout.get("type_feedback", 0x81))
        self.url = options.url
        self.baudrate = options.baudrate
        self.write_timeout_s = options.write_timeout_s
        self.port: serial.SerialBase | None = None
        self.parser = FrameParser(self.header)
        self._seq = 0
        self._feedback: np.ndarray | None = None

    def _connect(self) -> None:
        self.port = serial.serial_for_url(self.url, baudrate=self.baudrate, timeout=0,
                                          write_timeout=self.write_timeout_s)

    def _disconnect(self) -> None:
        if self.port is not None:
            try:
                self.port.close()
            except Exception:  # noqa: BLE001 - the port is already gone
                pass
            self.port = None

    def _send(self, frame: np.ndarray) -> None:
        payload = self.map.to_raw(frame).tobytes()
        self.port.write(encode_frame(self.header, self.type_setpoint, self._seq, payload))
        self._seq = (self._seq + 1) & 0xFF

    def _send_hold(self) -> None:
        self.port.write(encode_frame(self.header, self.type_hold, self._seq, b""))

    def read(self) -> np.ndarray | None:
        """Parse pending bytes; the latest measured frame the controller reported, if any."""
        with self._io_lock:
            if not self._connected:
                return None
            try:
                waiting = self.port.in_waiting
                data = self.port.read(waiting) if waiting else b""
            except Exception as exc:  # noqa: BLE001
                self._fault(exc)
                return None
        for frame_type, _seq, payload in self.parser.feed(data):
            if frame_type == self.type_feedback and len(payload) == self.map.n_channels:
                self._feedback = self.map.from_raw(np.frombuffer(payload, dtype=np.uint8))
        return None if self._feedback is None else self._feedback.copy()
