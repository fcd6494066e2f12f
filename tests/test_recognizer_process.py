"""The recogniser's child process, spawned before the daemon ticks and awaited on its pipe by
the event loop (`ProcessRecognizer(wait=False)` then `ready()`)."""

import asyncio
import threading

import pytest

from rmdb_runtime.sensors.recognizer_process import ProcessRecognizer
from rmdb_runtime.sensors.speech import SpeechError


def test_a_recogniser_that_fails_to_start_is_a_speech_error_naming_the_backend_when_awaited():
    rec = ProcessRecognizer("no_such_backend", wait=False)   # the spawn returns at once
    threads = threading.active_count()

    async def wait():
        return await rec.ready(timeout_s=60)

    with pytest.raises(SpeechError, match="speech.backend no_such_backend: .*unknown 'no_such_backend'"):
        asyncio.run(wait())
    assert threading.active_count() == threads    # the loop watched the pipe: no thread waited
    assert not rec._proc.is_alive()               # and the failed child is gone


def test_a_recogniser_that_does_not_answer_in_time_is_closed_with_an_error():
    rec = ProcessRecognizer("no_such_backend", wait=False)

    async def wait():
        return await rec.ready(timeout_s=0.001)   # before the child could have imported anything

    with pytest.raises(SpeechError, match="did not start within"):
        asyncio.run(wait())
    assert not rec._proc.is_alive()
