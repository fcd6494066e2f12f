"""One suite, both backends: in-memory and a real redis-server."""

import asyncio
import json
import uuid

import pytest

from rmdb_runtime.kv import ConflictError, KVError, KVStore, KVUnavailable, open_store


@pytest.fixture(params=["memory", "redis"])
def store_factory(request):
    def factory(namespace=None, **kw):
        ns = namespace or f"t{uuid.uuid4().hex[:10]}"
        if request.param == "redis":
            return open_store("redis", ns, url=request.getfixturevalue("redis_url"), **kw)
        return open_store("memory", ns, **kw)

    factory.backend = request.param
    return factory


def run(coro):
    return asyncio.run(coro)


def test_get_set_delete_increment(store_factory):
    async def main():
        kv = await store_factory()
        assert await kv.get("robot.name") is None
        await kv.set("robot.name", "Actroid")
        assert await kv.get("robot.name") == "Actroid"
        assert await kv.increment("visitors") == 1
        assert await kv.increment("visitors", 4) == 5
        assert await kv.delete("robot.name") is True
        assert await kv.delete("robot.name") is False
        assert await kv.get("robot.name") is None
        await kv.close()

    run(main())


def test_typed_helpers_round_trip(store_factory):
    async def main():
        kv = await store_factory()
        await kv.set_bool("hri.alreadyAskedName", True)
        await kv.set_float("speaker.x_m", 0.25)
        await kv.set_json("people", [{"id": 1, "x": 0.5}])
        assert await kv.get_bool("hri.alreadyAskedName") is True
        assert await kv.get_bool("hri.missing") is False
        assert await kv.get_float("speaker.x_m") == 0.25
        assert await kv.get_json("people") == [{"id": 1, "x": 0.5}]
        assert await kv.get_str("nothing", "default") == "default"
        await kv.set("bad", "not-a-number")
        with pytest.raises(KVError, match="not a number"):
            await kv.get_float("bad")
        await kv.close()

    run(main())


def test_transaction_applies_all_writes_atomically(store_factory):
    async def main():
        kv = await store_factory()
        async with kv.transaction() as tx:
            n = await tx.get_int("count", 0)
            tx.set_int("count", n + 1)
            tx.set_bool("flag", True)
            tx.set("name", "Ken")
            assert await tx.get("name") == "Ken"  # a transaction sees its own writes
        assert await kv.snapshot() == {"count": "1", "flag": "true", "name": "Ken"}
        with pytest.raises(RuntimeError):
            async with kv.transaction() as tx:
                tx.set("name", "Never")
                raise RuntimeError("posteffect failed")
        assert await kv.get("name") == "Ken"  # nothing of an aborted transaction lands
        await kv.close()

    run(main())


def test_conflicting_concurrent_write_fails_the_transaction_cleanly(store_factory):
    async def main():
        kv = await store_factory()
        # another client on the same keys: its own connection to Redis, or the same dict
        other = await store_factory(namespace=kv.namespace) if store_factory.backend == "redis" \
            else KVStore(kv.backend, kv.namespace)
        await kv.set("count", "1")
        with pytest.raises(ConflictError):
            async with kv.transaction() as tx:
                n = await tx.get_int("count")
                await other.set("count", "10")  # someone else writes in between
                tx.set_int("count", n + 1)
                tx.set("touched", "yes")
        assert await kv.get("count") == "10"
        assert await kv.get("touched") is None  # no partial commit
        await kv.close()
        await other.close()

    run(main())


def test_watch_yields_changes_under_a_prefix(store_factory):
    async def main():
        kv = await store_factory()
        seen = []

        async def watcher():
            async for change in kv.watch("hri."):
                seen.append(change)
                if len(seen) == 3:
                    return

        task = asyncio.create_task(watcher())
        await asyncio.sleep(0.2)  # let the subscription settle
        await kv.set_bool("hri.a", True)
        await kv.set("other", "ignored")
        async with kv.transaction() as tx:
            tx.set("hri.b", "2")
        await kv.delete("hri.a")
        await asyncio.wait_for(task, 5)
        assert [(c.key, c.value) for c in seen] == [("hri.a", "true"), ("hri.b", "2"), ("hri.a", None)]
        await kv.close()

    run(main())


def test_namespaces_separate_robots_and_share_the_shared_one(store_factory):
    async def main():
        a = await store_factory()
        b = await store_factory()
        await a.set("robot.name", "A")
        await b.set("robot.name", "B")
        tag = uuid.uuid4().hex
        await a.shared.set(f"visitor.{tag}", "Ken")
        assert await a.get("robot.name") == "A" and await b.get("robot.name") == "B"
        if store_factory.backend == "redis":  # separate processes share only through Redis
            assert await b.shared.get(f"visitor.{tag}") == "Ken"
        await a.shared.delete(f"visitor.{tag}")
        with pytest.raises(KVError, match="namespace"):
            await open_store("memory", "bad:ns")
        await a.close()
        await b.close()

    run(main())


def test_memory_snapshot_is_written_atomically_and_reloaded(tmp_path):
    async def main():
        path = tmp_path / "kv.json"
        kv = await open_store("memory", "r1", snapshot_path=path)
        await kv.set_bool("hri.knowSpeakerName", True)
        await kv.close()
        assert json.loads(path.read_text()) == {"r1:hri.knowSpeakerName": "true"}
        assert [p.name for p in tmp_path.iterdir()] == ["kv.json"]
        again = await open_store("memory", "r1", snapshot_path=path)
        assert await again.get_bool("hri.knowSpeakerName")
        path.write_text("{broken")
        with pytest.raises(KVError, match="kv.json: cannot load KV snapshot"):
            await open_store("memory", "r1", snapshot_path=path)

    run(main())


def test_redis_going_away_gives_clear_errors_then_recovers(redis_server):
    async def main():
        kv = await open_store("redis", "r1", url=redis_server.url)
        await kv.set("k", "v")
        redis_server.stop()
        with pytest.raises(KVUnavailable, match=f"redis at {redis_server.url} unreachable"):
            await kv.get("k")
        with pytest.raises(KVUnavailable):
            async with kv.transaction() as tx:
                await tx.get("k")
        redis_server.start()  # a restarted Redis (empty: no persistence configured)
        for _ in range(50):
            try:
                await kv.set("k", "again")
                break
            except KVUnavailable:
                await asyncio.sleep(0.1)
        assert await kv.get("k") == "again"
        await kv.close()

    run(main())


def test_unreachable_redis_at_open_is_named():
    async def main():
        with pytest.raises(KVUnavailable, match="redis at redis://127.0.0.1:1/0 unreachable"):
            await open_store("redis", "r1", url="redis://127.0.0.1:1/0")

    run(main())
