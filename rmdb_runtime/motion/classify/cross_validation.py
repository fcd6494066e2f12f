"""Settings chosen by cross-validation over persons (nested leave-one-person-out).

For each held-out person: every candidate setting of a method is evaluated under the protocol
on the other persons only (their recordings are the whole database, their queries the only
queries: nothing of the held-out person is seen), the setting with the best mean average
precision there is kept, and it is scored on the held-out person's queries against the
protocol's database (leave-one-person-out: the other persons; thesis: everyone; within-person:
the held-out person's own recordings). The reported figure pools the held-out queries of every
fold; the tuning figures are reported beside it and never mixed in.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .evaluation import TaggedRecording, evaluate, summarise
from .retrieval import RetrievalConfig, describe

# Each method's candidates: what issue 5 and this one measured as worth choosing between. The
# histogram methods choose their assignment (and bomf its query expansion, or refining the best
# 400 spans instead of 200: twice the DP work per query); Match Web has only its frame
# distance's weights.
GRIDS: dict[str, list[dict]] = {
    "bomf": [{"soft": 0.0}, {"soft": 5.0}, {"soft": 5.0, "expand": 3}, {"soft": 5.0, "refine_top": 400}],
    "matchweb-f": [{"dp_movement_weight": 0.25}, {"dp_movement_weight": 0.5}],
    "matchweb-p": [{}],
    "bof-p": [{"soft_p": 0.0}, {"soft_p": 5.0}],
}


def setting_name(setting: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in sorted(setting.items())) or "defaults"


def nested_person_cv(recs: list[TaggedRecording], method: str, protocol: str, per_gesture: int,
                     seed: int = 0, base: RetrievalConfig = RetrievalConfig(), grid: list[dict] | None = None,
                     progress=None, feature_cache: dict | None = None, examples: int = 1) -> dict:
    """-> {"folds": [...], held-out summary, per setting the mean tuning score over folds}."""
    grid = GRIDS[method] if grid is None else grid
    persons = sorted({r.person for r in recs})
    if len(persons) < (3 if protocol == "leave-one-person-out" else 2):
        raise ValueError(f"nested cross-validation over persons needs more persons, got {persons}")
    cache = {} if feature_cache is None else feature_cache
    folds, held_rows = [], []
    tuning: dict[str, list[float]] = {setting_name(s): [] for s in grid}
    for n, held in enumerate(persons):
        inner = [r for r in recs if r.person != held]
        scores = []
        for setting in (grid if len(grid) > 1 else []):      # one candidate: nothing to choose
            cfg = replace(base, **setting)
            res = evaluate(inner, [method], per_gesture, seed, cfg, protocol=protocol, feature_cache=cache,
                           examples=examples)
            m = res["methods"][method]
            scores.append((m["mean_average_precision"], m["mean_recall_at_0fp"]))
            tuning[setting_name(setting)].append(m["mean_average_precision"])
        best = int(np.argmax([s[0] for s in scores])) if scores else 0
        cfg = replace(base, **grid[best])
        res = evaluate(recs, [method], per_gesture, seed, cfg, protocol=protocol, query_persons=[held],
                       feature_cache=cache, keep_queries=True, examples=examples)
        m = res["methods"][method]
        held_rows += m["per_query"]
        folds.append({"tuned_on": [p for p in persons if p != held], "scored_on": [held],
                      "chosen": setting_name(grid[best]), "config": describe(method, cfg),
                      "tuning": {setting_name(s): {"mean_average_precision": a, "mean_recall_at_0fp": r}
                                 for s, (a, r) in zip(grid, scores)},
                      "held_out": {"mean_average_precision": m["mean_average_precision"],
                                   "mean_recall_at_0fp": m["mean_recall_at_0fp"], "queries": res["queries"]},
                      "query_ms_p50": m["query_ms"]["p50"]})
        if progress is not None:
            progress(n + 1, len(persons))
    out = summarise(held_rows)
    out["gestures"] = {g: {k: v for k, v in row.items() if k != "persons"} for g, row in out["gestures"].items()}
    out.update({"method": method, "protocol": protocol, "persons": persons, "folds": folds, "examples": examples,
                "queries": len(held_rows), "grid": [setting_name(s) for s in grid],
                "tuning_mean_average_precision": {k: float(np.mean(v)) for k, v in tuning.items() if v},
                "query_ms_p50": float(np.median([f["query_ms_p50"] for f in folds]))})
    return out
