import asyncio

from rmdb_runtime.clock import MonotonicClock, VirtualClock


def test_virtual_clock_wakes_sleepers_in_deadline_order():
    async def main():
        clock = VirtualClock()
        woke = []

        async def sleeper(name, t):
            await clock.sleep_until(t)
            woke.append((name, clock.now()))

        tasks = [asyncio.create_task(sleeper(n, t)) for n, t in (("c", 3.0), ("a", 1.0), ("b", 2.0), ("a2", 1.0))]
        await clock.advance(2.5)
        assert woke == [("a", 1.0), ("a2", 1.0), ("b", 2.0)]
        assert clock.now() == 2.5
        await clock.advance(1.0)
        await asyncio.gather(*tasks)
        assert woke[-1] == ("c", 3.0)

    asyncio.run(main())


def test_virtual_clock_run_mode_drives_time_by_itself():
    async def main():
        clock = VirtualClock()
        pump = asyncio.create_task(clock.run())
        await clock.sleep(600.0)  # ten minutes, instantly
        assert clock.now() == 600.0
        pump.cancel()

    asyncio.run(main())


def test_monotonic_clock_never_returns_before_the_deadline():
    async def main():
        clock = MonotonicClock()
        for _ in range(20):
            deadline = clock.now() + 0.003
            await clock.sleep_until(deadline)
            assert clock.now() >= deadline

    asyncio.run(main())


def test_virtual_clock_holds_time_while_a_chain_of_wake_ups_is_still_running():
    """A cancelled task ending and its successor starting take more loop turns than the
    fixed settle_yields: time must not jump to the next sleeper (a tick) meanwhile."""
    async def main():
        clock = VirtualClock(settle_yields=4)
        pump = asyncio.create_task(clock.run())
        tick = asyncio.create_task(clock.sleep_until(1.0))   # the next sleeper: a tick at 1.0
        seen = []

        async def chain():
            for _ in range(40):   # ten times the fixed turns
                await asyncio.sleep(0)
            seen.append(clock.now())

        await asyncio.gather(chain(), tick)
        assert seen == [0.0] and clock.now() == 1.0
        pump.cancel()

    asyncio.run(main())
