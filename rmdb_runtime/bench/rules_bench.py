"""`rmdb bench rules`: selection latency (every precondition on one snapshot, argmax,
interaction) over a synthetic rule set of N keyword rules, the thesis' size being ~200."""

from __future__ import annotations

import time

import numpy as np

from ..keywords import extract_keywords
from ..rules import Context, Interaction, Rule, Snapshot, gesture, select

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


def run(n_rules: int = 200, events: int = 2000) -> dict:
    rng = np.random.default_rng(0)
    rules = _make_rules(n_rules, rng)
    kv = {f"hri.flag{i}": "true" if i % 7 == 0 else "false" for i in range(50)}
    sentences = [" ".join(rng.choice(VOCAB + ["the", "you", "what"], size=8)) for _ in range(events)]
    lat = []
    chosen = 0
    for s in sentences:
        t0 = time.perf_counter()
        ctx = Context("utterance", extract_keywords(s), s, None, (), 0.0, Snapshot(kv))
        choice = select(rules, ctx)
        lat.append(time.perf_counter() - t0)
        chosen += choice.rule is not None
    a = np.array(lat) * 1e3
    return {"rules": n_rules, "events": events, "selected_a_rule": chosen,
            "latency_ms": {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
                           "max": float(a.max())},
            "goal_p99_under_1ms": bool(np.percentile(a, 99) < 1.0),
            "includes": "keyword extraction, context, all preconditions, argmax, interaction"}
