"""The shared key-value store (thesis 5.3.1): one async interface, two backends.

    kv = await open_store(config.kv)        # memory (default) or redis
    await kv.set_bool("hri.alreadyAskedName", True)
    async with kv.transaction() as tx:      # optimistic: fails on a concurrent write
        n = await tx.get_int("visitors", 0)
        tx.set_int("visitors", n + 1)
    async for change in kv.watch("hri."):   # Change(key, value or None when deleted)
        ...

Keys are namespaced: a store opened for robot "actroid1" reads and writes "actroid1:<key>";
`kv.shared` is the view every robot sharing one Redis sees ("shared:<key>"). Values are
strings on the wire; the typed helpers encode bools as "true"/"false", numbers with repr and
JSON with json.dumps.

Memory backend: a dict with per-key versions; optional JSON snapshot written atomically and
reloaded at start. Redis backend (redis-py asyncio): WATCH/MULTI/EXEC transactions; every
write also PUBLISHes on "rmdb:chg:<full key>" inside the same MULTI, so watch() works across
daemons without keyspace-notification config. A Redis that goes away raises KVUnavailable
with the address; redis-py reconnects on the next command and watchers resubscribe.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import AsyncIterator

from .atomic import atomic_write_text
from .errors import RmdbError

log = logging.getLogger("rmdb.kv")

SHARED_NAMESPACE = "shared"
CHANGE_CHANNEL = "rmdb:chg:"


class KVError(RmdbError):
    """A key-value store operation failed."""


class KVUnavailable(KVError):
    """The backend cannot be reached (Redis down); the message names where it was looked for."""


class ConflictError(KVError):
    """A transaction's watched key was written by someone else before it committed."""


@dataclass(frozen=True)
class Change:
    key: str  # without the namespace
    value: str | None  # None: deleted


# ---- encoding helpers ----------------------------------------------------------------------
def encode_bool(v: bool) -> str:
    return "true" if v else "false"


def decode_bool(s: str | None, default: bool = False) -> bool:
    if s is None:
        return default
    return s.strip().lower() in ("true", "1", "yes", "on")


def decode_float(s: str | None, default: float = 0.0) -> float:
    if s is None:
        return default
    try:
        v = float(s)
    except ValueError:
        raise KVError(f"value {s!r} is not a number") from None
    return v if math.isfinite(v) else default


def decode_json(s: str | None, default=None):
    if s is None:
        return default
    try:
        return json.loads(s)
    except json.JSONDecodeError as exc:
        raise KVError(f"value is not JSON: {exc}") from None


class _Typed:
    """Typed getters over an async `get` and typed setters over a sync or async `set`."""

    async def get_bool(self, key: str, default: bool = False) -> bool:
        return decode_bool(await self.get(key), default)

    async def get_float(self, key: str, default: float = 0.0) -> float:
        return decode_float(await self.get(key), default)

    async def get_int(self, key: str, default: int = 0) -> int:
        return int(decode_float(await self.get(key), default))

    async def get_str(self, key: str, default: str = "") -> str:
        v = await self.get(key)
        return default if v is None else v

    async def get_json(self, key: str, default=None):
        return decode_json(await self.get(key), default)


# ---- backends --------------------------------------------------------------------------------
class Backend(ABC):
    """Operations on full (namespaced) keys."""

    @abstractmethod
    async def get(self, key: str) -> str | None: ...

    @abstractmethod
    async def mget(self, keys: list[str]) -> list[str | None]: ...

    @abstractmethod
    async def set(self, key: str, value: str) -> None: ...

    @abstractmethod
    async def delete(self, key: str) -> bool: ...

    @abstractmethod
    async def incr(self, key: str, by: int) -> int: ...

    @abstractmethod
    async def scan(self, prefix: str) -> dict[str, str]: ...

    @abstractmethod
    async def begin(self) -> "BackendTx": ...

    @abstractmethod
    def watch(self, prefix: str) -> AsyncIterator[tuple[str, str | None]]: ...

    async def close(self) -> None:
        pass


class BackendTx(ABC):
    @abstractmethod
    async def read(self, key: str) -> str | None:
        """Read and watch a key."""

    @abstractmethod
    async def commit(self, writes: list[tuple[str, str | None]]) -> None:
        """Apply writes atomically, or raise ConflictError if a watched key changed."""

    async def abort(self) -> None:
        pass


class MemoryBackend(Backend):
    """In-process dict; versions per key make transactions optimistic like Redis WATCH."""

    def __init__(self, snapshot_path: str | Path | None = None):
        self.data: dict[str, str] = {}
        self.versions: dict[str, int] = {}
        self.snapshot_path = Path(snapshot_path) if snapshot_path else None
        self._watchers: list[tuple[str, asyncio.Queue]] = []
        self.dirty = False
        if self.snapshot_path and self.snapshot_path.exists():
            self._load_snapshot()

    def _load_snapshot(self) -> None:
        try:
            doc = json.loads(self.snapshot_path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise KVError(f"{self.snapshot_path}: cannot load KV snapshot: {exc}") from None
        if not isinstance(doc, dict) or not all(isinstance(v, str) for v in doc.values()):
            raise KVError(f"{self.snapshot_path}: KV snapshot must map keys to strings")
        self.data = dict(doc)

    def snapshot_text(self) -> str:
        """The state as JSON; take it on the loop, write it anywhere (save_snapshot)."""
        self.dirty = False
        return json.dumps(self.data, indent=1, sort_keys=True)

    def save_snapshot(self, text: str | None = None) -> None:
        if self.snapshot_path:
            atomic_write_text(self.snapshot_path, self.snapshot_text() if text is None else text)

    def _write(self, key: str, value: str | None) -> None:
        if value is None:
            self.data.pop(key, None)
        else:
            self.data[key] = value
        self.versions[key] = self.versions.get(key, 0) + 1
        self.dirty = True
        for prefix, queue in self._watchers:
            if key.startswith(prefix):
                queue.put_nowait((key, value))

    async def get(self, key):
        return self.data.get(key)

    async def mget(self, keys):
        return [self.data.get(k) for k in keys]

    async def set(self, key, value):
        self._write(key, value)

    async def delete(self, key):
        existed = key in self.data
        if existed:
            self._write(key, None)
        return existed

    async def incr(self, key, by):
        try:
            v = int(self.data.get(key, "0")) + by
        except ValueError:
            raise KVError(f"{key}: value {self.data[key]!r} is not an integer") from None
        self._write(key, str(v))
        return v

    async def scan(self, prefix):
        return {k: v for k, v in self.data.items() if k.startswith(prefix)}

    async def begin(self):
        return _MemoryTx(self)

    async def watch(self, prefix):
        queue: asyncio.Queue = asyncio.Queue()
        entry = (prefix, queue)
        self._watchers.append(entry)
        try:
            while True:
                yield await queue.get()
        finally:
            self._watchers.remove(entry)

    async def close(self):
        if self.dirty:
            self.save_snapshot()


class _MemoryTx(BackendTx):
    def __init__(self, backend: MemoryBackend):
        self.b = backend
        self.seen: dict[str, int] = {}

    async def read(self, key):
        self.seen.setdefault(key, self.b.versions.get(key, 0))
        return self.b.data.get(key)

    async def commit(self, writes):
        # no await between check and apply: atomic on the event loop
        for key, version in self.seen.items():
            if self.b.versions.get(key, 0) != version:
                raise ConflictError(f"transaction conflict on {key!r}")
        for key, value in writes:
            self.b._write(key, value)


class RedisBackend(Backend):
    def __init__(self, url: str, timeout_s: float = 2.0):
        from .extras import require

        aioredis = require("redis.asyncio", "the Redis KV backend")

        self.url = url
        self._redis_mod = aioredis
        self.client = aioredis.from_url(url, decode_responses=True, socket_timeout=timeout_s,
                                        socket_connect_timeout=timeout_s,
                                        health_check_interval=10)

    def _unavailable(self, exc: Exception) -> KVUnavailable:
        return KVUnavailable(f"redis at {self.url} unreachable: {exc}")

    async def _call(self, coro):
        import redis.exceptions as rexc

        try:
            return await coro
        except (rexc.ConnectionError, rexc.TimeoutError, OSError) as exc:
            raise self._unavailable(exc) from None
        except rexc.ResponseError as exc:
            raise KVError(f"redis at {self.url}: {exc}") from None

    async def get(self, key):
        return await self._call(self.client.get(key))

    async def mget(self, keys):
        return await self._call(self.client.mget(keys)) if keys else []

    async def _write(self, key, value):
        pipe = self.client.pipeline(transaction=True)
        if value is None:
            pipe.delete(key)
        else:
            pipe.set(key, value)
        pipe.publish(CHANGE_CHANNEL + key, json.dumps(value))
        return await self._call(pipe.execute())

    async def set(self, key, value):
        await self._write(key, value)

    async def delete(self, key):
        res = await self._write(key, None)
        return bool(res[0])

    async def incr(self, key, by):
        pipe = self.client.pipeline(transaction=True)
        pipe.incrby(key, by)
        res = await self._call(pipe.execute())
        await self._call(self.client.publish(CHANGE_CHANNEL + key, json.dumps(str(res[0]))))
        return int(res[0])

    async def scan(self, prefix):
        async def collect():
            return [k async for k in self.client.scan_iter(match=_glob_escape(prefix) + "*", count=500)]

        keys = await self._call(collect())
        values = await self.mget(keys)
        return {k: v for k, v in zip(keys, values) if v is not None}

    async def begin(self):
        return _RedisTx(self)

    async def watch(self, prefix):
        import redis.exceptions as rexc

        backoff = 0.1
        while True:
            pubsub = self.client.pubsub()
            try:
                await pubsub.psubscribe(CHANGE_CHANNEL + _glob_escape(prefix) + "*")
                backoff = 0.1
                while True:
                    msg = await pubsub.get_message(ignore_subscribe_messages=True, timeout=1.0)
                    if msg is None:
                        continue
                    key = msg["channel"][len(CHANGE_CHANNEL):]
                    yield key, json.loads(msg["data"])
            except (rexc.ConnectionError, rexc.TimeoutError, OSError) as exc:
                log.warning("kv watch: redis at %s lost (%s); resubscribing in %.1f s", self.url, exc, backoff)
                await asyncio.sleep(backoff)
                backoff = min(backoff * 2, 5.0)
            finally:
                try:
                    await pubsub.aclose()
                except Exception:  # noqa: BLE001 - the connection is already gone
                    pass

    async def close(self):
        try:
            await self.client.aclose()
        except Exception:  # noqa: BLE001
            pass


def _glob_escape(s: str) -> str:
    return "".join("\\" + c if c in "*?[]\\" else c for c in s)


class _RedisTx(BackendTx):
    def __init__(self, backend: RedisBackend):
        self.b = backend
        self.pipe = backend.client.pipeline(transaction=True)

    async def read(self, key):
        await self.b._call(self.pipe.watch(key))
        return await self.b._call(self.pipe.get(key))

    async def commit(self, writes):
        import redis.exceptions as rexc

        try:
            self.pipe.multi()
            for key, value in writes:
                if value is None:
                    self.pipe.delete(key)
                else:
                    self.pipe.set(key, value)
                self.pipe.publish(CHANGE_CHANNEL + key, json.dumps(value))
            await self.b._call(self.pipe.execute())
        except rexc.WatchError:
            raise ConflictError("transaction conflict: a watched key changed") from None
        finally:
            await self.abort()

    async def abort(self):
        try:
            await self.pipe.reset()
        except Exception:  # noqa: BLE001
            pass


# ---- the store -----------------------------------------------------------------------------------
class Transaction(_Typed):
    """Reads watch their keys; writes are buffered and applied atomically on commit."""

    def __init__(self, store: "KVStore", btx: BackendTx):
        self.store = store
        self.btx = btx
        self.writes: dict[str, str | None] = {}

    async def get(self, key: str) -> str | None:
        if key in self.writes:
            return self.writes[key]
        return await self.btx.read(self.store._full(key))

    def set(self, key: str, value: str) -> None:
        self.writes[key] = str(value)

    def delete(self, key: str) -> None:
        self.writes[key] = None

    def set_bool(self, key: str, v: bool) -> None:
        self.set(key, encode_bool(v))

    def set_float(self, key: str, v: float) -> None:
        self.set(key, repr(float(v)))

    def set_int(self, key: str, v: int) -> None:
        self.set(key, str(int(v)))

    def set_json(self, key: str, v) -> None:
        self.set(key, json.dumps(v))

    async def __aenter__(self):
        return self

    async def __aexit__(self, exc_type, exc, tb):
        if exc_type is not None:
            await self.btx.abort()
            return False
        await self.btx.commit([(self.store._full(k), v) for k, v in self.writes.items()])
        return False


class KVStore(_Typed):
    def __init__(self, backend: Backend, namespace: str):
        if not namespace or ":" in namespace:
            raise KVError(f"namespace {namespace!r}: must be non-empty and contain no ':'")
        self.backend = backend
        self.namespace = namespace
        self._prefix = namespace + ":"

    def _full(self, key: str) -> str:
        if not isinstance(key, str) or not key:
            raise KVError(f"key {key!r}: must be a non-empty string")
        return self._prefix + key

    @property
    def shared(self) -> "KVStore":
        """The namespace every robot on the same backend shares."""
        return KVStore(self.backend, SHARED_NAMESPACE)

    async def get(self, key: str) -> str | None:
        return await self.backend.get(self._full(key))

    async def set(self, key: str, value) -> None:
        await self.backend.set(self._full(key), str(value))

    async def delete(self, key: str) -> bool:
        return await self.backend.delete(self._full(key))

    async def increment(self, key: str, by: int = 1) -> int:
        return await self.backend.incr(self._full(key), int(by))

    async def set_bool(self, key: str, v: bool) -> None:
        await self.set(key, encode_bool(v))

    async def set_float(self, key: str, v: float) -> None:
        await self.set(key, repr(float(v)))

    async def set_json(self, key: str, v) -> None:
        await self.set(key, json.dumps(v))

    async def snapshot(self, prefix: str = "") -> dict[str, str]:
        """Every key of this namespace (without the namespace) under `prefix`, at one moment."""
        raw = await self.backend.scan(self._full(prefix) if prefix else self._prefix)
        return {k[len(self._prefix):]: v for k, v in raw.items()}

    def transaction(self) -> "_TxContext":
        return _TxContext(self)

    async def watch(self, prefix: str = "") -> AsyncIterator[Change]:
        async for key, value in self.backend.watch(self._prefix + prefix):
            yield Change(key[len(self._prefix):], value)

    async def close(self) -> None:
        await self.backend.close()


class _TxContext:
    def __init__(self, store: KVStore):
        self.store = store
        self.tx: Transaction | None = None

    async def __aenter__(self) -> Transaction:
        self.tx = Transaction(self.store, await self.store.backend.begin())
        return self.tx

    async def __aexit__(self, *exc):
        return await self.tx.__aexit__(*exc)


async def open_store(backend: str = "memory", namespace: str = "robot", url: str | None = None,
                     snapshot_path: str | Path | None = None, check: bool = True) -> KVStore:
    """Open a store. For redis with check=True, KVUnavailable unless the server answers; with
    check=False the store is returned anyway and connects on first use (daemon start-up)."""
    if backend == "memory":
        return KVStore(MemoryBackend(snapshot_path), namespace)
    if backend == "redis":
        b = RedisBackend(url or "redis://127.0.0.1:6379/0")
        if check:
            await b._call(b.client.ping())
        return KVStore(b, namespace)
    raise KVError(f"unknown kv backend {backend!r} (memory or redis)")
