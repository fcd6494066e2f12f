"""systemd's notify protocol (sd_notify(3)), for `Type=notify` with `WatchdogSec=`.

READY=1 once the daemon serves, WATCHDOG=1 while the executor keeps ticking, STOPPING=1 at
shutdown. Without $NOTIFY_SOCKET (not run by systemd) every call is a no-op. The datagram
socket is the whole protocol; no libsystemd needed.
"""

from __future__ import annotations

import logging
import os
import socket

log = logging.getLogger("rmdb.runtime")


class SystemdNotifier:
    def __init__(self, environ=os.environ):
        addr = environ.get("NOTIFY_SOCKET", "")
        if addr.startswith("@"):  # abstract namespace
            addr = "\0" + addr[1:]
        self.address = addr or None
        usec = environ.get("WATCHDOG_USEC", "")
        # WATCHDOG_PID, when set, names the process meant to feed the watchdog
        pid = environ.get("WATCHDOG_PID", "")
        mine = not pid or pid == str(os.getpid())
        self.watchdog_s = int(usec) / 1e6 if usec.isdigit() and int(usec) > 0 and mine else None
        self._sock: socket.socket | None = None

    @property
    def enabled(self) -> bool:
        return self.address is not None

    def notify(self, message: str) -> bool:
        if self.address is None:
            return False
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
                self._sock.setblocking(False)
            self._sock.sendto(message.encode(), self.address)
            return True
        except OSError as exc:  # systemd gone or socket full: the daemon keeps running
            log.warning("sd_notify %s failed: %s", message.split("=")[0], exc)
            return False

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
