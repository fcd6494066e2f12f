"""Rule code under a time budget: a selection round that a slow or looping rule cannot stall.

Why: preconditions, interactions and posteffects are code the lab edits while the robot runs;
on the event loop a `time.sleep(5)` costs 150 ticks and a `while True` kills the daemon. Here a
round (every precondition, then the chosen interaction) runs on a `BoundedWorker` with
`budget_s`, the posteffect with its own `budget_s`. The worker records which rule is running,
so a timeout blames that rule; a rule that returns but took longer than `rule_budget_s` is
over budget too. A rule over budget is reported and skipped for the round (the round goes on
with the other rules, or answers with the fallback); after `max_overruns`, or at once if it
never came back, it is disabled until its file changes (its digest).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

from ..bounded import BoundedWorker, BudgetExceeded
from .rules import (FALLBACK_SENTENCE, Choice, Context, Rule, checked_interaction, fallback_choice,
                    rule_name)

log = logging.getLogger("rmdb.rules")

DEFAULT_BUDGET_S = 0.2  # a whole round; 200 keyword rules take well under 1 ms
DEFAULT_RULE_BUDGET_S = 0.05  # one rule's call
DEFAULT_MAX_OVERRUNS = 3


@dataclass
class Disabled:
    digest: str | None  # of the rule's file when it was disabled: a new version comes back
    reason: str


class _Round:
    """One round's progress, written by the worker and read by the loop once the worker has
    returned, been interrupted or been given up on. `at` is the index of the rule whose code
    runs (-1: the winner's interaction), None between rules: a timeout blames exactly that rule. `attempt` fences off a
    worker that was abandoned and comes back later: it sees a newer attempt and stops.
    Plain attribute writes, no lock per rule: 200 rules must stay well under a millisecond."""

    def __init__(self, rules: list[Rule], ctx: Context):
        self.rules = rules
        self.ctx = ctx
        self.attempt = 0
        self.index = 0  # next precondition to evaluate
        self.at: int | None = None
        self.phase = "precondition"
        self.scores: dict[str, float] = {}
        self.best: Rule | None = None
        self.best_key: tuple | None = None
        self.interaction = None
        self.errors: list[tuple[Rule, BaseException]] = []
        self.slow: list[tuple[Rule, float]] = []


def _evaluate(rnd: _Round, attempt: int, rule_budget_s: float) -> None:
    """Runs on the worker: the preconditions from rnd.index on, then the winner's interaction."""
    ctx, rules, perf = rnd.ctx, rnd.rules, time.perf_counter
    scores, best, best_key = rnd.scores, rnd.best, rnd.best_key
    for order in range(rnd.index, len(rules)):
        rule = rules[order]
        rnd.at = order
        t0 = perf()
        err = None
        try:
            score = float(rule.precondition(ctx))
            if not math.isfinite(score):
                raise ValueError(f"precondition returned {score}")
        except Exception as exc:  # noqa: BLE001 - a bad rule must not stop selection
            err = exc
        took_s = perf() - t0
        if rnd.attempt != attempt:
            return
        if took_s > rule_budget_s:
            rnd.slow.append((rule, took_s))
        elif err is not None:
            rnd.errors.append((rule, err))
        else:
            scores[rule_name(rule)] = score
            key = (score, rule.priority, -order)
            if score > 0 and (best_key is None or key > best_key):
                best, best_key = rule, key
                rnd.best, rnd.best_key = best, best_key
        rnd.index = order + 1
        rnd.at = None
    if best is None:
        return
    rnd.phase = "interaction"
    rnd.at = -1
    t0 = perf()
    err, interaction = None, None
    try:
        interaction = checked_interaction(best.interaction(ctx))
    except Exception as exc:  # noqa: BLE001
        err = exc
    took_s = perf() - t0
    if rnd.attempt != attempt:
        return
    rnd.at = None
    if took_s > rule_budget_s:
        rnd.slow.append((best, took_s))
    elif err is not None:
        rnd.errors.append((best, err))
    else:
        rnd.interaction = interaction


def _timed(fn, ctx) -> float:
    t0 = time.perf_counter()
    fn(ctx)
    return time.perf_counter() - t0


class RuleGuard:
    """Runs rule code on a bounded worker, counts overruns, disables repeat offenders."""

    def __init__(self, budget_s: float = DEFAULT_BUDGET_S, rule_budget_s: float = DEFAULT_RULE_BUDGET_S,
                 max_overruns: int = DEFAULT_MAX_OVERRUNS, worker: BoundedWorker | None = None):
        self.budget_s = budget_s
        self.rule_budget_s = rule_budget_s
        self.max_overruns = max_overruns
        self.worker = worker or BoundedWorker("rmdb-rules")
        self.overruns = 0  # every rule call over budget, ever
        self.overruns_by_rule: dict[str, int] = {}  # since the rule's file last changed
        self.disabled: dict[str, Disabled] = {}
        self.last_overrun: str | None = None

    @classmethod
    def from_config(cls, rules_config) -> "RuleGuard":
        return cls(rules_config.budget_s, rules_config.rule_budget_s, rules_config.max_overruns)

    def active(self, rules: list[Rule]) -> list[Rule]:
        """`rules` without the disabled ones; a disabled rule whose file changed comes back."""
        if not self.disabled:
            return rules
        out = []
        for rule in rules:
            name = rule_name(rule)
            entry = self.disabled.get(name)
            if entry is not None:
                if entry.digest == getattr(rule, "_rmdb_digest", None):
                    continue
                del self.disabled[name]
                self.overruns_by_rule.pop(name, None)
                log.info("rule %s enabled again: its file changed", name)
            out.append(rule)
        return out

    async def select(self, rules: list[Rule], ctx: Context, clock, fallback: str = FALLBACK_SENTENCE,
                     on_error=None) -> Choice | None:
        """rules.select's round (argmax of preconditions, then the interaction), bounded."""
        rnd = _Round([r for r in self.active(rules) if ctx.event in r.events], ctx)
        for _ in range(len(rnd.rules) + 2):  # each retry skips a rule or ends the round
            try:
                await clock.run_blocking(_evaluate, rnd, rnd.attempt, self.rule_budget_s,
                                         worker=self.worker, budget_s=self.budget_s)
                break
            except BudgetExceeded as exc:
                rnd.attempt += 1  # the worker is back (interrupted) or abandoned: fenced off
                at, phase, rnd.at = rnd.at, rnd.phase, None
                if at is None:  # time ran out between two rules: go on where it stopped
                    log.warning("rule round over budget between rules (%s); continuing", exc)
                    continue
                culprit = rnd.best if at < 0 else rnd.rules[at]
                self._overrun(culprit, f"{phase} did not finish within the round's {self.budget_s} s",
                              exc.abandoned)
                if phase != "precondition":
                    break  # the winner's interaction failed: the fallback answers
                rnd.index = at + 1  # skip it; the others still compete
        for rule, took_s in rnd.slow:
            self._overrun(rule, f"took {took_s * 1e3:.0f} ms, over its {self.rule_budget_s * 1e3:.0f} ms "
                          "share", False)
        for rule, err in rnd.errors:
            if on_error:
                on_error(rule, err)
        if rnd.best is not None and rnd.interaction is not None:
            return Choice(rnd.best, rnd.best_key[0], rnd.interaction, rnd.scores)
        return fallback_choice(ctx, fallback, rnd.scores)

    async def posteffect(self, rule: Rule, ctx: Context, clock) -> bool:
        """Run rule.posteffect(ctx) bounded; False when it was over budget (its writes must
        be dropped). Exceptions of the posteffect itself propagate."""
        try:
            took_s = await clock.run_blocking(_timed, rule.posteffect, ctx, worker=self.worker,
                                              budget_s=self.budget_s)
        except BudgetExceeded as exc:
            self._overrun(rule, f"posteffect did not finish within {self.budget_s} s", exc.abandoned)
            return False
        if took_s > self.rule_budget_s:  # it finished: its writes stand, the overrun counts
            self._overrun(rule, f"posteffect took {took_s * 1e3:.0f} ms, over its "
                          f"{self.rule_budget_s * 1e3:.0f} ms share", False)
        return True

    def _overrun(self, rule: Rule, why: str, never_returned: bool) -> None:
        name = rule_name(rule)
        self.overruns += 1
        n = self.overruns_by_rule[name] = self.overruns_by_rule.get(name, 0) + 1
        self.last_overrun = f"{name}: {why}"
        where = getattr(rule, "_rmdb_file", None)
        log.error("rule %s over budget (%s)%s: skipped this round", name, why,
                  f" [{where}]" if where else "")
        if never_returned or n >= self.max_overruns:
            reason = (f"{why}; it never returned (its worker was abandoned)" if never_returned
                      else f"over budget {n} times (last: {why})")
            self.disabled[name] = Disabled(getattr(rule, "_rmdb_digest", None), reason)
            log.error("rule %s disabled until its file changes: %s", name, reason)

    def status(self) -> dict:
        return {"budget_s": self.budget_s, "rule_budget_s": self.rule_budget_s,
                "overruns": self.overruns, "overruns_by_rule": dict(self.overruns_by_rule),
                "last_overrun": self.last_overrun,
                "disabled": {name: d.reason for name, d in self.disabled.items()},
                "worker": self.worker.status()}
