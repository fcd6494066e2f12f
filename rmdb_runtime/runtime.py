"""The daemon: builds every component from config and runs them in one asyncio TaskGroup.

Owned tasks: the executor's tick loop, the control socket server, and the virtual clock's
pump when the clock is virtual. SIGTERM/SIGINT ease the robot to neutral, then everything
shuts down in order (tasks, driver, socket). A second signal during the ease holds at once.
"""

from __future__ import annotations

import asyncio
import logging
import os
import signal
import time

from drivers import make_driver

from .clock import VirtualClock, make_clock
from .config import Config
from .control import ControlServer, RequestError
from .executor import Executor
from .gesture_library import GestureLibrary
from .robot import load_description

log = logging.getLogger("rmdb.runtime")


def _rss_mb() -> float:
    """Resident set size of this process (Linux /proc), MB."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


class Runtime:
    def __init__(self, config: Config):
        self.config = config
        self.robot = load_description(config.robot_description)
        self.clock = make_clock(config.clock)
        self.driver = make_driver(config.driver_name, self.robot, config.driver, clock=self.clock)
        self.executor = Executor(self.robot, self.driver, self.clock, config.executor)
        self.library = GestureLibrary(self.robot, config.gestures_directory, config.executor.rate_hz)
        self.control = ControlServer(config.control.socket_path, {
            "ping": self._ping,
            "status": self._status,
            "gesture": self._gesture,
            "gestures": self._gestures,
            "stop": self._stop,
            "shutdown": self._shutdown_cmd,
        }, config.control.max_line_bytes)
        self.started_s = time.monotonic()
        self._shutdown = asyncio.Event()
        self._signals = 0

    async def run(self) -> int:
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, self._on_signal, sig)
        self.driver.open()
        self.driver.warm_up()  # numba kernels compile (or load from cache) before the first tick
        try:
            await self.control.start()
            async with asyncio.TaskGroup() as tg:
                tasks = [tg.create_task(self.executor.run(), name="executor")]
                if isinstance(self.clock, VirtualClock):
                    tasks.append(tg.create_task(self.clock.run(speed=1.0), name="virtual-clock"))
                log.info("ready: driver %s, %d gestures, control socket %s",
                         self.config.driver_name, len(self.library.names()), self.control.path)
                await self._shutdown.wait()
                await self.control.close()  # no new commands while we ease out
                if self._signals < 2:
                    log.info("shutting down: easing to the neutral pose")
                    ease = asyncio.ensure_future(self.executor.ease_to_neutral())
                    stop = asyncio.ensure_future(self._second_signal())
                    await asyncio.wait({ease, stop}, return_when=asyncio.FIRST_COMPLETED)
                    stop.cancel()
                    if not ease.done():
                        ease.cancel()
                        self.executor.stop("second signal during shutdown")
                for t in tasks:
                    t.cancel()
        finally:
            await self.control.close()
            self.driver.close()
            for sig in (signal.SIGTERM, signal.SIGINT):
                loop.remove_signal_handler(sig)
        s = self.executor.status()
        log.info("stopped after %d ticks (%d missed, %d clamped)", s["ticks"], s["missed"],
                 s["clamped_ticks"])
        return 0

    def _on_signal(self, sig) -> None:
        self._signals += 1
        log.info("received %s", signal.Signals(sig).name)
        self._shutdown.set()

    async def _second_signal(self) -> None:
        while self._signals < 2:
            await asyncio.sleep(0.05)

    # ---- control commands ------------------------------------------------------------------
    async def _ping(self, args: dict) -> dict:
        return {"pid": os.getpid()}

    async def _status(self, args: dict) -> dict:
        return {
            "pid": os.getpid(),
            "uptime_s": time.monotonic() - self.started_s,
            "config": str(self.config.path),
            "driver": self.driver.health().as_dict(),
            "executor": self.executor.status(),
            "gestures": len(self.library.names()),
            "control": {"requests": self.control.requests, "errors": self.control.errors},
            "rss_mb": _rss_mb(),
            "clock": "virtual" if isinstance(self.clock, VirtualClock) else "real",
        }

    async def _gestures(self, args: dict) -> dict:
        return {"gestures": [self.library.info(n) for n in self.library.names()],
                "rejected": self.library.rejected}

    async def _gesture(self, args: dict) -> dict:
        name = args.get("name")
        params = args.get("params", {})
        if not isinstance(name, str) or not name:
            raise RequestError("bad_params", "'name' must be a non-empty string")
        if not isinstance(params, dict):
            raise RequestError("bad_params", "'params' must be an object")
        layer = args.get("layer") or self.library.layer_of(name)
        # synthesis off the loop: the executor keeps ticking meanwhile
        traj = await asyncio.to_thread(self.library.synthesize, name, params)
        previous = self.executor.current()["layers"].get(layer)
        handle = self.executor.play(traj, layer)
        result = {"gesture": traj.name, "layer": layer, "params": traj.params,
                  "duration_s": traj.duration_s + traj.approach_s, "replaces": previous,
                  "queued": handle.started_tick is None}
        if args.get("wait"):
            result["outcome"] = await handle.wait()
        return result

    async def _stop(self, args: dict) -> dict:
        self.executor.stop("stop command")
        return {"holding": True}

    async def _shutdown_cmd(self, args: dict) -> dict:
        self._signals = max(self._signals, 1)
        self._shutdown.set()
        return {"shutting_down": True}


def run_daemon(config: Config) -> int:
    return asyncio.run(Runtime(config).run())

