"""The console bench's client, run as its own process (`python -m rmdb_runtime.bench.console_client
URL MODE [NICE]`) so that neither Playwright nor a stream reader shares the daemon's interpreter.

MODE `browser`: Debian's chromium headless (Playwright) with the console page; `ws`: a bare
WebSocket reader of the console's stream (aiohttp), the server's cost without a renderer.
NICE: this process and every process it starts (chromium's) run at that niceness (when above
their own); chromium re-prioritises its renderers itself (to 0 where allowed), so the client
re-applies it to its descendants every NICE_EVERY_S
(os.setpriority), as a lab running an operator browser on the robot's PC should run it.
Commands on stdin, one JSON reply per line on stdout:
    open            open the page / the stream; replies once it streams
    close           close it
    click NAME      (browser) play gesture NAME with its default parameters; replies with the
                    click's epoch time (ms, performance.timeOrigin + now())
    stats           what arrived: joints messages, the largest gap between them (ms) since
                    `open` (or the last `reset`), stream closes
    cpu             CPU seconds used so far by this process and every process below it
                    (chromium's), with this process' monotonic time
    reset           restart the gap statistics (after the page settled)
"""

from __future__ import annotations

import asyncio
import json
import os
import shutil
import sys
import threading
import time

CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]   # WebGL without a GPU
PAGE_READY = "window.rmdb && rmdb.robotLoaded && rmdb.gesturesLoaded && rmdb.jointsReceived > 3"
PAGE_TIMEOUT_MS = 60_000
NICE_EVERY_S = 0.25


def _descendants(pid: int) -> list[int]:
    """The processes below `pid` (from /proc's parent links)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    ppid = int(fh.read().rpartition(")")[2].split()[1])
            except (OSError, ValueError, IndexError):
                continue   # it ended meanwhile
            children.setdefault(ppid, []).append(int(entry))
    out, todo = [], [pid]
    while todo:
        kids = children.get(todo.pop(), [])
        out += kids
        todo += kids
    return out


def cpu_s(pids) -> float:
    """User + system CPU seconds of `pids` and of their children already waited for."""
    ticks_per_s = os.sysconf("SC_CLK_TCK")
    total = 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                fields = fh.read().rpartition(")")[2].split()
        except OSError:
            continue   # it ended meanwhile (its parent's cutime has it once waited for)
        total += sum(int(f) for f in fields[11:15])   # utime, stime, cutime, cstime
    return total / ticks_per_s


def cpu() -> dict:
    return {"cpu_s": cpu_s([os.getpid(), *_descendants(os.getpid())]), "clock_s": time.monotonic()}


def keep_nice(nice: int, stop: threading.Event) -> None:
    """Until `stop`: every process below this one at niceness `nice` at least."""
    while not stop.wait(NICE_EVERY_S):
        for pid in _descendants(os.getpid()):
            try:
                if os.getpriority(os.PRIO_PROCESS, pid) < nice:
                    os.setpriority(os.PRIO_PROCESS, pid, nice)
            except OSError:
                pass   # it ended meanwhile


class BrowserClient:
    def __init__(self, url: str):
        from playwright.sync_api import sync_playwright

        self._pw = sync_playwright().start()
        self._browser = self._pw.chromium.launch(executable_path=shutil.which("chromium"), headless=True,
                                                 args=CHROMIUM_ARGS)
        self.url = url
        self.page = None

    def open(self) -> dict:
        if self.page is not None:
            return {"open": True}
        self.page = self._browser.new_page(viewport={"width": 1024, "height": 640})
        self.page.goto(self.url)
        self.page.wait_for_function(PAGE_READY, timeout=PAGE_TIMEOUT_MS)
        return {"open": True}

    def close(self) -> dict:
        if self.page is not None:
            self.page.close()
            self.page = None
        return {"open": False}

    def click(self, name: str) -> dict:
        self.page.select_option("#gesture", name)
        n = self.page.evaluate("rmdb.clicks.length")
        self.page.click("#play", no_wait_after=True, force=True)   # a button: no navigation to wait for
        self.page.wait_for_function(f"rmdb.clicks.length > {n}")
        return {"epoch_ms": self.page.evaluate("rmdb.clicks[rmdb.clicks.length - 1].epoch_ms")}

    def stats(self) -> dict:
        return self.page.evaluate("({joints: rmdb.jointsReceived, max_gap_ms: rmdb.maxGapMs, "
                                  "closes: rmdb.closes.length, frames: rmdb.frames || 0})")

    def reset(self) -> dict:
        self.page.evaluate("rmdb.maxGapMs = 0; rmdb.lastJointsMs = null; rmdb.jointsReceived = 0")
        return {"reset": True}

    def shutdown(self) -> None:
        self.close()
        self._browser.close()
        self._pw.stop()


class StreamClient:
    """The stream alone, read in a thread's own event loop (a bare 30 Hz WebSocket reader)."""

    def __init__(self, url: str):
        import threading

        base, _, token = url.partition("?token=")
        self.ws_url = base.replace("http://", "ws://") + "ws?token=" + token
        self._loop = asyncio.new_event_loop()
        threading.Thread(target=self._loop.run_forever, daemon=True).start()
        self._task = None
        self.counts = {"joints": 0, "max_gap_ms": 0.0, "closes": 0}
        self._last = None

    async def _read(self, ready) -> None:
        import aiohttp

        async with aiohttp.ClientSession() as session:
            async with session.ws_connect(self.ws_url) as ws:
                ready.set()
                async for msg in ws:
                    if msg.type != aiohttp.WSMsgType.TEXT:
                        break
                    if json.loads(msg.data)["topic"] == "joints":
                        now = time.monotonic()
                        if self._last is not None:
                            self.counts["max_gap_ms"] = max(self.counts["max_gap_ms"], 1e3 * (now - self._last))
                        self._last = now
                        self.counts["joints"] += 1
        self.counts["closes"] += 1

    def open(self) -> dict:
        if self._task is not None:
            return {"open": True}

        async def start():
            ready = asyncio.Event()
            self._task = asyncio.create_task(self._read(ready))
            await ready.wait()

        asyncio.run_coroutine_threadsafe(start(), self._loop).result(30)
        return {"open": True}

    def close(self) -> dict:
        if self._task is not None:
            self._loop.call_soon_threadsafe(self._task.cancel)
            self._task = None
        return {"open": False}

    def stats(self) -> dict:
        return dict(self.counts)

    def reset(self) -> dict:
        self.counts.update(joints=0, max_gap_ms=0.0)
        self._last = None
        return {"reset": True}

    def shutdown(self) -> None:
        self.close()


def main(argv: list[str]) -> int:
    url, mode = argv[1], argv[2]
    nice = int(argv[3]) if len(argv) > 3 else 0
    stop = threading.Event()
    keeper = None
    if nice > os.getpriority(os.PRIO_PROCESS, 0):   # before chromium starts: its processes inherit it
        os.setpriority(os.PRIO_PROCESS, 0, nice)
        keeper = threading.Thread(target=keep_nice, args=(nice, stop), name="keep-nice", daemon=True)
        keeper.start()
    client = BrowserClient(url) if mode == "browser" else StreamClient(url)
    print(json.dumps({"ready": mode}), flush=True)
    try:
        for line in sys.stdin:
            cmd, _, arg = line.strip().partition(" ")
            if cmd == "quit":
                break
            try:
                reply = client.click(arg) if cmd == "click" else cpu() if cmd == "cpu" else getattr(client, cmd)()
            except Exception as exc:  # noqa: BLE001 - reported to the bench, which decides
                reply = {"error": f"{type(exc).__name__}: {exc}"}
            print(json.dumps(reply), flush=True)
    finally:
        stop.set()
        if keeper is not None:
            keeper.join()
        client.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
