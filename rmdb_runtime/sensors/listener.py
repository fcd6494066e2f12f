"""The speech coroutine: audio from a sounddevice callback stream (or a file, for tests and
demos: `speech.device: file:PATH`) goes through a queue to the recogniser in a worker thread;
finished utterances come back to the loop. The loop never decodes audio.

The robot must not hear itself: while `gate()` says the robot is speaking (and for
`echo_tail_s` after, the room's reverberation), microphone blocks reach the recogniser as
silence, so its own sentence is neither recognised nor taken for a barge-in.
A new vocabulary (`set_vocabulary`) is applied on the recogniser's thread between blocks."""

from __future__ import annotations

import asyncio
import logging
import queue
import threading
import time
from collections import deque
from typing import Callable

from ..config import FILE_MICROPHONE
from .speech import SAMPLE_RATE_HZ, Recognizer, SpeechError, Utterance, read_pcm

log = logging.getLogger("rmdb.speech")

BLOCK_S = 0.1            # one microphone callback's worth of audio
QUEUE_BLOCKS = 600       # a minute of audio may wait for the recogniser before blocks are dropped
ECHO_TAIL_S = 0.3        # the room still rings with the robot's voice this long after it stops
LATENCY_WINDOW = 200     # end-of-speech-to-keywords latencies kept for the status


class SpeechListener:
    def __init__(self, recognizer: Recognizer, deliver: Callable[[Utterance, float], None],
                 device: str | None = None, realtime_files: bool = True,
                 gate: Callable[[], bool] | None = None, echo_tail_s: float = ECHO_TAIL_S):
        self.recognizer = recognizer
        self.deliver = deliver          # called on the loop with (utterance, stream start monotonic s)
        self.device = device
        self.realtime_files = realtime_files
        self.gate = gate                # True while the robot speaks (called from the audio thread)
        self.echo_tail_s = echo_tail_s
        self.dropped_blocks = 0
        self.gated_blocks = 0
        self.utterances = 0
        self.latencies_s: deque[float] = deque(maxlen=LATENCY_WINDOW)
        self._vocabulary = None
        self._vocabulary_lock = threading.Lock()
        self._gate_until = 0.0

    def set_vocabulary(self, vocabulary) -> None:
        """Hand a new vocabulary to the recogniser (applied before its next block)."""
        with self._vocabulary_lock:
            self._vocabulary = vocabulary

    def record_latency(self, latency_s: float) -> None:
        self.latencies_s.append(latency_s)

    def latency_p95_s(self) -> float | None:
        if not self.latencies_s:
            return None
        xs = sorted(self.latencies_s)
        return xs[min(len(xs) - 1, int(0.95 * len(xs)))]

    def _apply_vocabulary(self) -> None:
        if self.recognizer.in_utterance:
            return          # a decoder cannot change its model mid-utterance: after it ends
        with self._vocabulary_lock:
            vocabulary, self._vocabulary = self._vocabulary, None
        if vocabulary is not None:
            t0 = time.perf_counter()
            self.recognizer.set_vocabulary(vocabulary)
            log.info("recogniser vocabulary: %d phrases, %d names (%.0f ms)", len(vocabulary.phrases),
                     len(vocabulary.names), 1e3 * (time.perf_counter() - t0))

    def gated(self, block: bytes) -> bytes:
        """`block`, or silence of its length while the robot speaks (and its echo tail)."""
        now = time.monotonic()
        if self.gate is not None and self.gate():
            self._gate_until = now + self.echo_tail_s
        if now < self._gate_until:
            self.gated_blocks += 1
            return bytes(len(block))
        return block

    async def run(self) -> None:
        """Owned by the runtime's TaskGroup: returns when a file source ends, raises when the
        audio device or the recogniser fails (the supervisor restarts it)."""
        loop = asyncio.get_running_loop()
        blocks: queue.Queue = queue.Queue(maxsize=QUEUE_BLOCKS)
        done = loop.create_future()
        stop = threading.Event()
        t0 = time.monotonic()

        def finish(exc: BaseException | None) -> None:
            if not done.done():
                done.set_exception(exc) if exc else done.set_result(None)

        def recognise() -> None:
            try:
                # a round trip to the recogniser's process: on this thread, not the loop's
                self.recognizer.reset()
                while not stop.is_set():
                    block = blocks.get()
                    self._apply_vocabulary()
                    utts = self.recognizer.finish() if block is None else self.recognizer.accept(block)
                    for u in utts:
                        self.utterances += 1
                        loop.call_soon_threadsafe(self.deliver, u, t0)
                    if block is None:
                        loop.call_soon_threadsafe(finish, None)
                        return
            except BaseException as exc:  # noqa: BLE001 - surfaces in run() and is supervised
                loop.call_soon_threadsafe(finish, exc)

        def push(block: bytes | None) -> None:
            if block is not None:
                block = self.gated(block)
            try:
                blocks.put_nowait(block)
            except queue.Full:
                self.dropped_blocks += 1

        worker = threading.Thread(target=recognise, name="speech-recogniser", daemon=True)
        worker.start()
        stream = None
        feeder = None
        try:
            if self.device and self.device.startswith(FILE_MICROPHONE):
                # read (and resampled: scipy.signal's import alone is ~1 s under load) on the
                # feeder's thread, never on the loop: it stalled the ticks 0.3 s at start-up
                path = self.device[len(FILE_MICROPHONE):]
                feeder = threading.Thread(target=self._feed_file, args=(path, push, stop, loop, finish),
                                          name="speech-file", daemon=True)
                feeder.start()
            else:
                stream = self._open_stream(push, loop, finish)
            await done
        finally:
            stop.set()
            if stream is not None:
                stream.stop()
                stream.close()
            push(None)

    def _feed_file(self, path: str, push, stop: threading.Event, loop, finish) -> None:
        """The file's audio in microphone-sized blocks (at its own pace with realtime_files);
        a file that cannot be read ends run() with its error."""
        try:
            pcm = read_pcm(path)
        except Exception as exc:  # noqa: BLE001 - surfaces in run() and is supervised
            loop.call_soon_threadsafe(finish, exc)
            return
        step = int(BLOCK_S * SAMPLE_RATE_HZ) * 2
        start = time.monotonic()
        for k, i in enumerate(range(0, len(pcm), step)):
            if stop.is_set():
                return
            if self.realtime_files:
                delay = start + k * BLOCK_S - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            push(pcm[i:i + step])
        push(None)

    def _open_stream(self, push, loop, finish):
        try:
            import sounddevice as sd
        except (ImportError, OSError) as exc:
            raise SpeechError(f"speech: no audio input ({exc}); install libportaudio2 and sounddevice, "
                              "or use speech.backend: text") from None
        device = self.device
        if device is not None and device.isdigit():
            device = int(device)

        def callback(indata, frames, time_info, status):
            if status:
                log.warning("audio input: %s", status)
            push(bytes(indata))

        try:
            stream = sd.RawInputStream(samplerate=SAMPLE_RATE_HZ, channels=1, dtype="int16",
                                       blocksize=int(BLOCK_S * SAMPLE_RATE_HZ), device=device,
                                       callback=callback,
                                       finished_callback=lambda: loop.call_soon_threadsafe(
                                           finish, SpeechError("audio input stream ended")))
            stream.start()
        except Exception as exc:
            raise SpeechError(f"speech.device {self.device!r}: cannot open the microphone: {exc}") from None
        return stream
