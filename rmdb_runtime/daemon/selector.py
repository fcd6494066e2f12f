"""The episode-rule selector loop (thesis Fig. 5.2).

For every event: a KV snapshot, every precondition on it, the argmax, perform, then the
posteffect. Posteffect writes commit in one transaction that first re-reads the keys the
chosen rule read: if another robot or component changed one since the snapshot, the
posteffect is dropped and logged (optimistic concurrency), never half-applied.

Each interaction becomes one record in the interaction log (interaction_log.py).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from .interaction_log import InteractionLog  # re-exported too: it lived here before
from ..kv import ConflictError, KVError, KVStore
from ..interaction.budget import RuleGuard
from ..interaction.rules import Context, Person, RuleSet, Snapshot, rule_error, rule_name

log = logging.getLogger("rmdb.selector")


@dataclass
class Event:
    kind: str  # utterance | idle | arrival
    t_s: float  # clock time the event ended (utterance end)
    sentence: str = ""
    keywords: dict[str, float] = field(default_factory=dict)
    speaker: Person | None = None
    people: tuple[Person, ...] = ()
    newcomer: Person | None = None


class Selector:
    def __init__(self, ruleset: RuleSet, kv: KVStore, performer, clock, interaction_log: InteractionLog,
                 locations: dict | None = None, fallback: str | None = None,
                 guard: RuleGuard | None = None):
        self.ruleset = ruleset
        self.guard = guard or RuleGuard()  # rule code runs bounded, off the loop
        self.kv = kv
        self.performer = performer
        self.clock = clock
        self.log = interaction_log
        self.locations = locations or {}
        self.fallback = fallback
        self.rule_errors = 0
        self.count = 0

    def _on_rule_error(self, rule, exc) -> None:
        self.rule_errors += 1
        log.error("rule %s raised: %s", rule_name(rule), rule_error(rule, exc))

    async def handle(self, event: Event) -> dict | None:
        try:
            data = await self.kv.snapshot()
        except KVError as exc:
            log.error("KV snapshot failed (%s); selecting on an empty snapshot", exc)
            data = {}
        snapshot = Snapshot(data)
        ctx = Context(event=event.kind, keywords=dict(event.keywords), sentence=event.sentence,
                      speaker=event.speaker, people=tuple(event.people), now_s=self.clock.now(),
                      kv=snapshot, locations=self.locations, newcomer=event.newcomer)
        kwargs = {"fallback": self.fallback} if self.fallback else {}
        choice = await self.guard.select(self.ruleset.rules(), ctx, self.clock,
                                         on_error=self._on_rule_error, **kwargs)
        if choice is None:
            return None
        selected_s = self.clock.now()
        perf = await self.performer.perform(choice.interaction, event.speaker)
        posteffect = "none"
        if choice.rule is not None:
            read_keys = set(snapshot.read_keys)
            ctx.writes.clear()
            try:
                if await self.guard.posteffect(choice.rule, ctx, self.clock):
                    posteffect = await self._commit(dict(ctx.writes), read_keys, data)
                else:
                    posteffect = "over_budget"  # its writes are dropped
            except Exception as exc:  # noqa: BLE001 - a posteffect that raises writes nothing
                self._on_rule_error(choice.rule, exc)
                posteffect = "error"
        self.count += 1
        record = {
            "event": event.kind,
            "utterance": event.sentence,
            "utterance_end_s": event.t_s,
            "speaker": event.speaker.id if event.speaker else None,
            "speaker_position_m": list(event.speaker.position_m) if event.speaker else None,
            "people": len(event.people),
            "rule": rule_name(choice.rule) if choice.rule else "fallback",
            "score": choice.score,
            "selected_s": selected_s,
            "first_setpoint_s": perf.first_setpoint_s,
            "speech_start_s": perf.speech_start_s,
            "interrupted": perf.interrupted,
            "overlapped": perf.overlapped,
            "gestures": perf.gestures,
            "sentence": choice.interaction.sentence,
            "emotion": choice.interaction.emotion.value,
            "posteffect": posteffect,
            "errors": perf.errors,
        }
        self.log.post(record)
        # on disk before the answer (off the loop: an fsync can take long under disk load)
        await self.clock.run_blocking(self.log.flush)
        return record

    async def _commit(self, writes: dict, read_keys: set, seen: dict) -> str:
        if not writes:
            return "none"
        try:
            async with self.kv.transaction() as tx:
                for key in sorted(read_keys):
                    if await tx.get(key) != seen.get(key):
                        raise ConflictError(f"{key!r} changed since the snapshot")
                for key, value in writes.items():
                    if value is None:
                        tx.delete(key)
                    else:
                        tx.set(key, value)
        except ConflictError as exc:
            log.warning("posteffect dropped: %s", exc)
            return "conflict"
        except KVError as exc:
            log.error("posteffect not written: %s", exc)
            return "kv_error"
        return "committed"
