"""`rmdb bench rules`: selection latency (every precondition on one snapshot, argmax,
interaction) over a synthetic rule set of N keyword rules, the thesis' size being ~200.

Two figures: through the budgeted worker path the daemon uses (rule_budget.RuleGuard on a
BoundedWorker, awaited from an asyncio loop on the real clock: thread hand-off included),
and the old in-loop call of rules.select beside it."""

from __future__ import annotations

import asyncio
import time

import numpy as np

from ..clock import MonotonicClock
from ..interaction.keywords import extract_keywords
from ..interaction.budget import RuleGuard
from ..interaction.rules import Context, Interaction, Rule, Snapshot, gesture, select

# 400 distinct letter-only words (the keyword extractor keeps letters only)
VOCAB = ["w" + "".join(chr(97 + (i // 26 ** k) % 26) for k in range(3)) for i in range(400)]


def _make_rules(n: int, rng) -> list[Rule]:
    rules = []
    for i in range(n):
        words = list(rng.choice(VOCAB, size=4, replace=False))
        flag = f"hri.flag{i % 50}"

        class Synthetic(Rule):
            priority = int(i % 3)

            def precondition(self, ctx, words=words, flag=flag):
                if ctx.kv.get_bool(flag):
                    return 0
                return ctx.score_any(words)

            def interaction(self, ctx, i=i):
                return Interaction([gesture("YES")], f"rule {i}")

        rules.append(Synthetic())
    return rules


def _percentiles(lat_s: list[float]) -> dict:
    a = np.array(lat_s) * 1e3
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


async def _measure(rules, kv, sentences, budget_s: float) -> dict:
    """Each event both ways, interleaved, so both see the same machine; plus an empty call
    through the worker: the thread hand-off floor on this machine, in the same run."""
    guard, clock = RuleGuard(budget_s=budget_s), MonotonicClock()
    lat = {"worker": [], "in_loop": [], "handoff": []}
    same = chosen = 0
    for s in sentences:
        t0 = time.perf_counter()
        ctx = Context("utterance", extract_keywords(s), s, None, (), 0.0, Snapshot(kv))
        budgeted = await guard.select(rules, ctx, clock)
        t1 = time.perf_counter()
        ctx = Context("utterance", extract_keywords(s), s, None, (), 0.0, Snapshot(kv))
        direct = select(rules, ctx)
        t2 = time.perf_counter()
        await guard.worker.run(int, budget_s=budget_s)
        t3 = time.perf_counter()
        lat["worker"].append(t1 - t0)
        lat["in_loop"].append(t2 - t1)
        lat["handoff"].append(t3 - t2)
        chosen += budgeted.rule is not None
        same += budgeted.rule is direct.rule
    return {"lat": lat, "chosen": chosen, "same": same, "guard": guard.status()}


def run(n_rules: int = 200, events: int = 2000, budget_s: float = 0.2) -> dict:
    import sys

    from ..daemon.app import GIL_SWITCH_INTERVAL_S

    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)  # as the daemon does
    rng = np.random.default_rng(0)
    rules = _make_rules(n_rules, rng)
    kv = {f"hri.flag{i}": "true" if i % 7 == 0 else "false" for i in range(50)}
    sentences = [" ".join(rng.choice(VOCAB + ["the", "you", "what"], size=8)) for _ in range(events)]
    m = asyncio.run(_measure(rules, kv, sentences, budget_s))
    p99 = float(np.percentile(np.array(m["lat"]["worker"]) * 1e3, 99))
    return {"rules": n_rules, "events": events, "selected_a_rule": m["chosen"],
            "same_choice_both_ways": m["same"] == events,
            "latency_ms": _percentiles(m["lat"]["worker"]),
            "in_loop_latency_ms": _percentiles(m["lat"]["in_loop"]),
            "worker_handoff_ms": _percentiles(m["lat"]["handoff"]),
            "budget_s": budget_s, "overruns": m["guard"]["overruns"],
            "goal_p99_under_1ms": bool(p99 < 1.0),
            "includes": "keyword extraction, context, all preconditions, argmax, interaction; "
                        "latency_ms through the budgeted worker (what the daemon runs), "
                        "in_loop_latency_ms the old direct call on the loop (no budget), "
                        "worker_handoff_ms an empty call through the worker (the floor)"}
