"""A recogniser in a child process. pocketsphinx's decoder holds the GIL while it decodes
(measured: a 1.2 s stretch without a switch on this machine), which stops the executor's
ticks even from a thread; in a process of its own it cannot. Same interface as
speech.Recognizer: each call sends one request over a pipe and waits for the reply."""

from __future__ import annotations

import asyncio
import multiprocessing as mp
import threading

from .backends import make_recognizer
from .speech import SpeechError

START_TIMEOUT_S = 120.0     # loading a model (and building a vocabulary) on a loaded machine


def _serve(conn, backend: str, vosk_model, endpoint, bias, streaming: bool, whisper) -> None:
    try:
        rec = make_recognizer(backend, vosk_model, endpoint, bias, streaming, whisper)
    except Exception as exc:  # noqa: BLE001 - reported to the parent
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", rec.name))
    while True:
        try:
            op, arg = conn.recv()
        except EOFError:
            return
        if op == "close":
            return
        try:
            result = getattr(rec, op)(*arg)
            conn.send(("ok", (result, rec.in_utterance)))
        except Exception as exc:  # noqa: BLE001
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


class ProcessRecognizer:
    """speech.Recognizer's interface, served by a child process."""

    def __init__(self, backend: str, vosk_model=None, endpoint=None, bias=None, streaming: bool = False,
                 whisper=None, wait: bool = True):
        """Spawn the child; with `wait`, also wait until its model is loaded (`wait_ready`).
        wait=False lets the daemon spawn before its loop ticks (the spawn's own pickling and
        exec run in this process, under the GIL) and wait off the loop later."""
        from .speech import EndpointConfig

        self.backend = backend
        ctx = mp.get_context("spawn")   # no fork of a process with threads and an event loop
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, name=f"rmdb-recogniser-{backend}",
                                 args=(child, backend, vosk_model, endpoint or EndpointConfig(), bias, streaming,
                                       whisper),
                                 daemon=True)
        self._proc.start()
        child.close()
        self.name = None                  # the recogniser's name, once it is ready
        self.in_utterance = False
        self._lock = threading.Lock()     # one request at a time (the listener's thread, close)
        if wait:
            self.wait_ready()

    def wait_ready(self, timeout_s: float = START_TIMEOUT_S) -> "ProcessRecognizer":
        """Block (without the GIL: a pipe poll) until the child has loaded its model; a child
        that failed or did not start within `timeout_s` is closed and raises SpeechError."""
        if self.name is None:
            if not self._conn.poll(timeout_s):
                self._not_started(timeout_s)
            self._take_ready()
        return self

    async def ready(self, timeout_s: float = START_TIMEOUT_S) -> "ProcessRecognizer":
        """wait_ready for an event loop: the loop watches the pipe, no thread waits (so a
        cancelled wait leaves nothing behind)."""
        if self.name is None:
            loop = asyncio.get_running_loop()
            readable = loop.create_future()
            fd = self._conn.fileno()
            loop.add_reader(fd, lambda: readable.done() or readable.set_result(None))
            try:
                await asyncio.wait_for(readable, timeout_s)
            except TimeoutError:
                self._not_started(timeout_s)
            finally:
                loop.remove_reader(fd)
            self._take_ready()
        return self

    def _not_started(self, timeout_s: float) -> None:
        self.close()
        raise SpeechError(f"speech.backend {self.backend}: the recogniser process did not start "
                          f"within {timeout_s:.0f} s")

    def _take_ready(self) -> None:
        """The child's first message (its pipe is readable): its name, or why it failed."""
        try:
            kind, value = self._conn.recv()
        except EOFError:
            kind, value = "error", f"the recogniser process exited (code {self._proc.exitcode}) before it was ready"
        if kind == "error":
            self.close()
            raise SpeechError(f"speech.backend {self.backend}: {value}")
        self.name = value

    def _call(self, op: str, *args):
        try:
            with self._lock:
                self._conn.send((op, args))
                kind, value = self._conn.recv()
        except (EOFError, OSError, BrokenPipeError) as exc:
            raise SpeechError(f"the recogniser process ended ({exc})") from None
        if kind == "error":
            raise SpeechError(f"recogniser: {value}")
        result, self.in_utterance = value
        return result

    def reset(self) -> None:
        self._call("reset")

    def accept(self, pcm: bytes):
        return self._call("accept", pcm)

    def finish(self):
        return self._call("finish")

    def set_vocabulary(self, vocabulary) -> None:
        self._call("set_vocabulary", vocabulary)

    def close(self) -> None:
        lock = getattr(self, "_lock", None)
        if lock is None or lock.acquire(timeout=START_TIMEOUT_S):
            try:
                self._conn.send(("close", ()))
            except (OSError, BrokenPipeError):
                pass
            finally:
                if lock is not None:
                    lock.release()
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=5)
