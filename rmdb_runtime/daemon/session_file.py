"""Session recordings: the state stream's messages as MCAP with JSON schemas (Foxglove opens it).

One channel per topic (`/joints`, `/rule`, ...), message encoding `json`, each with a schema
in the `jsonschema` encoding (SCHEMAS below). A message is the stream message's `data` with
its `t_s` (the daemon's clock) beside the fields, so Foxglove's plots address
`/joints.commanded[3]` or `/ticks.lateness_ms.p99`; log and publish times are wall-clock
nanoseconds since the Unix epoch at recording. Chunks are zstd-compressed and closed, flushed
and fsynced every `chunk_s`: a crash loses at most the chunk in progress, and `read_session`
reads a file that never got its summary (it stops at the torn tail and says so).

Light on purpose (the standard library and mcap): `rmdb record` and `rmdb replay` use it
without the daemon's numerics.
"""

from __future__ import annotations

import json
import os
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from ..errors import RmdbError
from ..extras import require
from ..wire import dumps_strict

PROFILE = ""                 # no ROS profile: plain JSON channels
LIBRARY = "rmdb-runtime"
SCHEMA_PREFIX = "rmdb."
DEFAULT_CHUNK_S = 1.0        # at most this much of a session is lost in a crash
CHUNK_BYTES_MAX = 4 << 20    # a chunk is also closed when this large (bounded memory)

_NUM = {"type": "number"}
_NUM_OR_NULL = {"type": ["number", "null"]}
_STR_OR_NULL = {"type": ["string", "null"]}
_PCTS = {"type": "object", "properties": {"p50": _NUM, "p99": _NUM, "max": _NUM},
         "required": ["p50", "p99", "max"]}
_VECTOR = {"type": "array", "items": _NUM_OR_NULL}


def _obj(properties: dict, required: tuple = ()) -> dict:
    props = {"t_s": _NUM, **properties}
    return {"type": "object", "properties": props, "required": ["t_s", *required]}


SCHEMAS = {   # one per stream topic (state_stream.py documents the fields)
    "joints": _obj({"names": {"type": "array", "items": {"type": "string"}}, "commanded": _VECTOR,
                    "measured": {"type": ["array", "null"], "items": _NUM_OR_NULL},
                    "holding": {"type": "boolean"}, "hold_reason": _STR_OR_NULL},
                   ("names", "commanded", "measured", "holding")),
    "gestures": _obj({"layers": {"type": "object", "additionalProperties": {
        "type": "object", "properties": {"gesture": _STR_OR_NULL, "params": {"type": ["object", "null"]},
                                         "frame": _NUM, "frames": _NUM, "progress": _NUM_OR_NULL,
                                         "transition": _STR_OR_NULL, "held": {"type": "boolean"},
                                         "pending": _STR_OR_NULL},
        "required": ["gesture", "progress"]}}, "holding": {"type": "boolean"}}, ("layers",)),
    "people": _obj({"people": {"type": "array", "items": {
        "type": "object", "properties": {"id": {"type": "string"},
                                         "position_m": {"type": "array", "items": _NUM, "minItems": 3,
                                                        "maxItems": 3}},
        "required": ["id", "position_m"]}}, "speaker": _STR_OR_NULL, "last_speaker": _STR_OR_NULL},
        ("people",)),
    "speech": _obj({"speaking": {"type": "boolean"}, "face": _STR_OR_NULL, "emotion": _STR_OR_NULL},
                   ("speaking",)),
    "ticks": _obj({"ticks": _NUM, "missed": _NUM, "rate_hz": _NUM, "lateness_ms": _PCTS, "compute_ms": _PCTS,
                   "clamped_ticks": _NUM, "write_failures": _NUM, "plans_late": _NUM},
                  ("ticks", "missed", "lateness_ms")),
    "driver": _obj({"backend": {"type": "string"}, "state": {"type": "string"}, "reconnects": _NUM,
                    "errors": _NUM, "last_error": _STR_OR_NULL, "faulted": {"type": "boolean"}},
                   ("backend", "state")),
    "utterance": _obj({"sentence": {"type": "string"}, "speaker": _STR_OR_NULL,
                       "keywords": {"type": "object", "additionalProperties": _NUM},
                       "people": _NUM, "utterance_end_s": _NUM}, ("sentence", "keywords")),
    "rule": _obj({"rule": {"type": "string"}, "score": _NUM_OR_NULL, "utterance": _STR_OR_NULL,
                  "speaker": _STR_OR_NULL, "sentence": _STR_OR_NULL, "emotion": _STR_OR_NULL,
                  "gestures": {"type": ["array", "null"]}, "interrupted": {"type": ["boolean", "null"]},
                  "event": _STR_OR_NULL}, ("rule", "score")),
    "interaction": _obj({"event": {"type": "string"}}, ("event",)),
}


def channel_topic(topic: str) -> str:
    return f"/{topic}"


class SessionWriter:
    """Appends stream messages to an MCAP file; see the module docstring. Not thread-safe:
    one thread writes (the daemon's recorder thread, or `rmdb record`'s main thread)."""

    def __init__(self, path: str | Path, chunk_s: float = DEFAULT_CHUNK_S, overwrite: bool = False):
        writer_mod = require("mcap.writer", "recording a session")
        self.path = Path(path).expanduser()
        self.chunk_s = chunk_s
        if self.path.exists() and not overwrite:
            raise RmdbError(f"{self.path}: already exists; choose another --out (recordings are never "
                            f"overwritten)")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._fh = open(self.path, "wb")
        except OSError as exc:
            raise RmdbError(f"{self.path}: cannot create the recording: {exc.strerror or exc}") from None
        self._writer = writer_mod.Writer(self._fh, chunk_size=CHUNK_BYTES_MAX,
                                         compression=writer_mod.CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._channels: dict[str, int] = {}
        self._last_flush_s = time.monotonic()
        self.messages = 0
        self.chunks = 0
        self.closed = False
        self._sync()   # the header is on disk: even an empty crashed session is a valid prefix

    def _channel(self, topic: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            schema = SCHEMAS.get(topic, {"type": "object"})
            sid = self._writer.register_schema(SCHEMA_PREFIX + topic, "jsonschema",
                                               json.dumps(schema).encode())
            cid = self._writer.register_channel(channel_topic(topic), "json", sid)
            self._channels[topic] = cid
        return cid

    def write(self, message: dict, log_time_ns: int | None = None) -> None:
        """One stream message ({"topic", "t_s", "data"})."""
        topic = message["topic"]
        body = {"t_s": message["t_s"], **message["data"]}
        stamp = time.time_ns() if log_time_ns is None else int(log_time_ns)
        self._writer.add_message(self._channel(topic), stamp, dumps_strict(body).encode(), stamp,
                                 sequence=self.messages)
        self.messages += 1
        if time.monotonic() - self._last_flush_s >= self.chunk_s:
            self.flush()

    def flush(self) -> None:
        """Close the chunk in progress and put it on disk (fsync)."""
        self._writer.flush()
        self._sync()
        self.chunks += 1
        self._last_flush_s = time.monotonic()

    def _sync(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        """The last chunk, the summary and the footer (idempotent)."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.finish()
            self._sync()
        finally:
            self._fh.close()


@dataclass
class Recorded:
    """One recorded message: the stream message and its wall-clock log time (ns)."""

    message: dict
    log_time_ns: int


@dataclass
class ReadReport:
    messages: int = 0
    truncated: str | None = None   # why reading stopped early (a session cut by a crash)


def read_session(path: str | Path, topics=None, report: ReadReport | None = None) -> Iterator[Recorded]:
    """The messages of an MCAP session in file order, as stream messages. A file without its
    summary (the recorder crashed) is read up to its torn tail; `report.truncated` says so.
    RmdbError (naming the file) when it is not an MCAP file."""
    records = require("mcap.records", "reading a session")
    path = Path(path).expanduser()
    report = report if report is not None else ReadReport()
    wanted = set(topics) if topics else None
    with _open_recording(path) as fh:
        channels: dict[int, str] = {}
        for rec in _mcap_records(path, fh, report, "reading a session"):
            if isinstance(rec, records.Channel):
                channels[rec.id] = rec.topic.lstrip("/")
            elif isinstance(rec, records.Message):
                topic = channels.get(rec.channel_id)
                if topic is None or (wanted is not None and topic not in wanted):
                    continue
                try:
                    body = json.loads(rec.data)
                except (UnicodeDecodeError, json.JSONDecodeError):
                    raise RmdbError(f"{path}: message {report.messages} on /{topic} is not JSON") from None
                t_s = body.pop("t_s", None)
                report.messages += 1
                yield Recorded({"topic": topic, "t_s": t_s, "data": body}, rec.log_time)
        if report.truncated is not None and report.messages == 0 and not channels:
            raise RmdbError(f"{path}: not a readable MCAP file ({report.truncated})")


def recover_session(path: str | Path, out: str | Path) -> dict:
    """Rewrite a recording cut by a crash (no summary, no footer: a seeking reader such as
    mcap's `make_reader` refuses it) into a complete MCAP file at `out`: the schemas,
    channels and messages of every whole chunk, then a summary and footer; written
    atomically, never over an existing file. Returns {"messages", "channels", "truncated"}."""
    records = require("mcap.records", "recovering a session")
    writer_mod = require("mcap.writer", "recovering a session")
    from ..atomic import atomic_open

    path, out = Path(path).expanduser(), Path(out).expanduser()
    if out.exists():
        raise RmdbError(f"{out}: already exists; choose another output (recordings are never overwritten)")
    fh = _open_recording(path)
    schemas: dict[int, records.Schema] = {}
    ids: dict[int, int] = {}   # the cut file's channel id -> the new file's
    messages, started, cut = 0, False, ReadReport()
    with fh, atomic_open(out, "wb") as dst:
        writer = writer_mod.Writer(dst, chunk_size=CHUNK_BYTES_MAX, compression=writer_mod.CompressionType.ZSTD)
        new_schema: dict[int, int] = {}
        for rec in _mcap_records(path, fh, cut, "recovering a session"):
            if isinstance(rec, records.Header):
                writer.start(profile=rec.profile, library=rec.library or LIBRARY)
                started = True
            elif isinstance(rec, records.Schema) and rec.id not in schemas and started:
                schemas[rec.id] = rec
                new_schema[rec.id] = writer.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, records.Channel) and rec.id not in ids and started:
                ids[rec.id] = writer.register_channel(rec.topic, rec.message_encoding,
                                                      new_schema.get(rec.schema_id, 0), rec.metadata)
            elif isinstance(rec, records.Message) and rec.channel_id in ids:
                writer.add_message(ids[rec.channel_id], rec.log_time, rec.data, rec.publish_time,
                                   sequence=rec.sequence)
                messages += 1
        if not started or (not ids and messages == 0 and cut.truncated is not None):
            raise RmdbError(f"{path}: not a readable MCAP file ({cut.truncated})")
        writer.finish()
    return {"messages": messages, "channels": len(ids), "truncated": cut.truncated}


def _open_recording(path: Path):
    try:
        return open(path, "rb")
    except OSError as exc:
        raise RmdbError(f"{path}: cannot open the recording: {exc.strerror or exc}") from None


def _mcap_records(path: Path, fh, report: ReadReport, purpose: str) -> Iterator:
    """The records of the MCAP file open in `fh`, in file order, up to its end or its torn
    tail (a session cut by a crash): then `report.truncated` says why reading stopped.
    RmdbError when the file is not MCAP at all (no magic)."""
    stream_reader = require("mcap.stream_reader", purpose)
    exceptions = require("mcap.exceptions", purpose)
    it = iter(stream_reader.StreamReader(fh, skip_magic=False).records)
    while True:
        try:
            rec = next(it)
        except StopIteration:
            return
        except exceptions.InvalidMagic:
            raise RmdbError(f"{path}: not an MCAP file") from None
        except (exceptions.McapError, struct.error, EOFError, ValueError) as exc:
            report.truncated = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            return
        yield rec
