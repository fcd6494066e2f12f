"""`rmdb bench soak --hours H`: H simulated hours of the whole system on the virtual clock.

People come and go at random positions and talk at random (rule-matching questions, small
talk, and gibberish the recogniser might produce), often over each other. Every frame the
executor sends is checked on the way to the driver: inside the joint limits, and free of
self-collision (the capsule model, batched). Reported: crashes (the runtime ending, or a
supervised component restarting), out-of-limit and colliding frames, tick statistics, and the
process's resident memory over simulated time with its growth per simulated hour.
"""

from __future__ import annotations

import asyncio
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..experiments.demo import configure_demo
from ..daemon.app import rss_mb

SENTENCES = [
    "Hello", "What is your name?", "My name is Ken", "Where is the bathroom?", "Where is the exit?",
    "Where is the elevator?", "Where is the reception?", "How old are you?", "Do you like sports?",
    "Thank you", "Goodbye", "Can you dance?", "You are beautiful", "Are you a robot?", "Nice to meet you",
]
GIBBERISH = ["hmm", "uh the of a", "wear is the hell of a tor", "mm mm", "gah"]
CHECK_EVERY_FRAMES = 3000
RSS_EVERY_S = 300.0


async def _soak(hours: float, seed: int, config_path) -> dict:
    from ..daemon.app import Runtime

    rng = np.random.default_rng(seed)
    with tempfile.TemporaryDirectory(prefix="rmdb-soak-") as tmp:
        tmp = Path(tmp)
        cfg = replace(configure_demo(config_path, "I+P", tmp, tmp),
                      interactions_path=None)   # a soak's log would only measure the disk
        rt = Runtime(cfg, clock_speed=None)
        robot, checker = rt.robot, rt.checker
        buf: list[np.ndarray] = []
        counts = {"frames": 0, "out_of_limits": 0, "colliding": 0}
        lower, upper = robot.lower - 1e-9, robot.upper + 1e-9
        write = rt.driver.write

        def flush():
            if buf:
                q = np.array(buf)
                counts["out_of_limits"] += int(np.count_nonzero(((q < lower) | (q > upper)).any(axis=1)))
                counts["colliding"] += int(checker.collides_batch(q).sum())
                buf.clear()

        def checked_write(frame):
            buf.append(np.array(frame, dtype=float))
            counts["frames"] += 1
            if len(buf) >= CHECK_EVERY_FRAMES:
                flush()
            return write(frame)

        rt.driver.write = checked_write
        task = asyncio.create_task(rt.run())
        ready = asyncio.create_task(rt.ready.wait())
        await asyncio.wait({ready, task}, return_when=asyncio.FIRST_COMPLETED)
        ready.cancel()
        t0 = rt.clock.now()
        end = t0 + hours * 3600.0
        rss = [(0.0, rss_mb())]
        next_rss = t0 + RSS_EVERY_S
        present: dict[str, list[float]] = {}
        said = interrupts = 0
        last_said = -1e9
        wall0 = time.perf_counter()
        while rt.clock.now() < end and not task.done():
            await rt.clock.sleep(float(rng.exponential(2.5)))
            now = rt.clock.now()
            if now >= next_rss:
                rss.append(((now - t0) / 3600.0, rss_mb()))
                next_rss += RSS_EVERY_S
            r = rng.random()
            if (r < 0.08 or not present) and len(present) < 4:
                pid = f"v{rng.integers(1000)}"
                pos = [float(rng.uniform(-1.0, 1.0)), float(rng.uniform(1.0, 1.4)), float(rng.uniform(0.8, 2.2))]
                if pid not in present:
                    present[pid] = pos
                    await rt.person_at(pid, pos)
            elif r < 0.12 and len(present) > 1:
                pid = list(present)[rng.integers(len(present))]
                del present[pid]
                await rt.leave(pid)
            else:
                pid = list(present)[rng.integers(len(present))]
                text = GIBBERISH[rng.integers(len(GIBBERISH))] if rng.random() < 0.1 \
                    else SENTENCES[rng.integers(len(SENTENCES))]
                if now - last_said < 1.5:
                    interrupts += 1
                await rt.hear(text, speaker=pid, wait=False)
                said += 1
                last_said = now
        crashed_early = task.done()
        wall_s = time.perf_counter() - wall0
        status = rt.executor.status()
        restarts = dict(rt.restarts)
        interactions = rt.selector.count if rt.selector else 0
        rule_errors = rt.selector.rule_errors if rt.selector else 0
        rt.shutdown()
        try:
            await asyncio.wait_for(task, 120)
            exit_ok = True
        except Exception:  # noqa: BLE001 - reported, not raised: the soak's verdict
            exit_ok = False
        flush()
    h = np.array([x for x, _ in rss])
    m = np.array([y for _, y in rss])
    slope = float(np.polyfit(h, m, 1)[0]) if len(h) >= 3 else float("nan")
    return {
        "simulated_hours": hours, "seed": seed, "wall_s": wall_s,
        "speed_x_real_time": hours * 3600.0 / wall_s if wall_s > 0 else None,
        "utterances": said, "overlapping_utterances": interrupts, "interactions": interactions,
        "frames": counts["frames"], "frames_out_of_limits": counts["out_of_limits"],
        "colliding_frames": counts["colliding"],
        "crashes": int(crashed_early) + int(not exit_ok), "component_restarts": restarts,
        "rule_errors": rule_errors,
        "ticks": status["ticks"], "missed_ticks": status["missed"], "clamped_ticks": status["clamped_ticks"],
        "rss_mb": {"start": float(m[0]), "end": float(m[-1]), "max": float(m.max())},
        "rss_growth_mb_per_simulated_hour": slope if slope == slope else None,
        "rss_samples": [[round(float(a), 3), round(float(b), 1)] for a, b in rss],
        "goals": {"zero_crashes": not crashed_early and exit_ok and not restarts,
                  "zero_frames_out_of_limits": counts["out_of_limits"] == 0,
                  "zero_colliding_frames": counts["colliding"] == 0,
                  "growth_under_20MB_per_hour": bool(slope < 20.0) if slope == slope else None},
    }


def run(hours: float = 1.0, seed: int = 0, config_path=None) -> dict:
    return asyncio.run(_soak(hours, seed, config_path))
