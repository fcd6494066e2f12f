"""Scripted multi-party scenarios for `rmdb demo` and the thesis' experiments (chapter 6).

A scenario is a YAML file:

    name: reception
    description: two visitors, one interrupts the other
    duration_s: 40            # the run ends here (default: 8 s after the last event)
    events:                   # in time order; t in seconds from the start
      - {t: 0.5, arrive: amy, at: [0.6, 1.1, 1.4]}      # robot frame: x left, y up, z forward (m)
      - {t: 2.0, say: "Hello, who are you?", by: amy}
      - {t: 4.1, say: "Where is the bathroom?", by: bob} # while the robot still answers amy
      - {t: 9.0, say: "Where is the exit?", by: amy, heard: "wear is the eggs it"}
                                                          # `heard`: what the recogniser made of it
      - {t: 12.0, move: bob, to: [-0.4, 1.2, 1.2]}
      - {t: 20.0, leave: amy}

Errors name the file and line of the offending event.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .errors import RmdbError

ACTIONS = ("arrive", "say", "move", "leave")


class ScenarioError(RmdbError):
    """A scenario file is malformed; the message names file and line."""


@dataclass(frozen=True)
class ScenarioEvent:
    t_s: float
    action: str                      # arrive | say | move | leave
    person: str
    at_m: tuple[float, float, float] | None = None
    sentence: str | None = None      # what was said
    heard: str | None = None         # what the recogniser returned (None: heard right)
    line: int = 0


@dataclass
class Scenario:
    name: str
    description: str
    duration_s: float
    events: list[ScenarioEvent] = field(default_factory=list)
    path: str = ""


def _vec3(v, where):
    if not (isinstance(v, list) and len(v) == 3 and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)):
        raise ScenarioError(f"{where}: expected [x, y, z] in metres, got {v!r}")
    return tuple(float(c) for c in v)


def load_scenario(path: str | Path) -> Scenario:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read scenario: {exc.strerror or exc}") from None
    try:
        node = yaml.compose(text)
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(doc, dict):
        raise ScenarioError(f"{path}: a scenario is a mapping with 'events'")
    unknown = set(doc) - {"name", "description", "duration_s", "events"}
    if unknown:
        raise ScenarioError(f"{path}: unknown keys {sorted(unknown)} (known: name, description, duration_s, events)")
    events_raw = doc.get("events")
    if not isinstance(events_raw, list) or not events_raw:
        raise ScenarioError(f"{path}: 'events' must be a non-empty list")
    lines = []
    for k, v in node.value:
        if k.value == "events" and isinstance(v, yaml.SequenceNode):
            lines = [item.start_mark.line + 1 for item in v.value]
    events, people, last_t = [], set(), 0.0
    for n, raw in enumerate(events_raw):
        line = lines[n] if n < len(lines) else 0
        where = f"{path}:{line}: event {n + 1}"
        if not isinstance(raw, dict):
            raise ScenarioError(f"{where}: expected a mapping such as {{t: 1.0, say: ..., by: ...}}")
        t = raw.get("t")
        if not isinstance(t, (int, float)) or isinstance(t, bool) or t < 0:
            raise ScenarioError(f"{where}: 't' must be a number of seconds >= 0")
        if t < last_t:
            raise ScenarioError(f"{where}: t = {t} comes before the previous event's {last_t}")
        last_t = float(t)
        acts = [a for a in ACTIONS if a in raw]
        if len(acts) != 1:
            raise ScenarioError(f"{where}: exactly one of {', '.join(ACTIONS)} expected, got {acts or 'none'}")
        act = acts[0]
        extra = set(raw) - {"t", act, "at", "to", "by", "heard"}
        if extra:
            raise ScenarioError(f"{where}: unknown keys {sorted(extra)}")
        if act == "say":
            sentence, by = raw["say"], raw.get("by")
            if not isinstance(sentence, str) or not sentence.strip():
                raise ScenarioError(f"{where}: 'say' must be a non-empty sentence")
            if not isinstance(by, str) or by not in people:
                raise ScenarioError(f"{where}: 'by' must name a person who has arrived (got {by!r})")
            heard = raw.get("heard")
            if heard is not None and not isinstance(heard, str):
                raise ScenarioError(f"{where}: 'heard' must be text")
            events.append(ScenarioEvent(float(t), "say", by, sentence=sentence, heard=heard, line=line))
            continue
        pid = raw[act]
        if not isinstance(pid, str) or not pid:
            raise ScenarioError(f"{where}: '{act}' must name a person")
        if act == "arrive":
            if pid in people:
                raise ScenarioError(f"{where}: {pid} has already arrived")
            people.add(pid)
            events.append(ScenarioEvent(float(t), act, pid, at_m=_vec3(raw.get("at"), f"{where}: 'at'"), line=line))
        elif act == "move":
            if pid not in people:
                raise ScenarioError(f"{where}: {pid} has not arrived")
            events.append(ScenarioEvent(float(t), act, pid, at_m=_vec3(raw.get("to"), f"{where}: 'to'"), line=line))
        else:
            if pid not in people:
                raise ScenarioError(f"{where}: {pid} has not arrived")
            people.discard(pid)
            events.append(ScenarioEvent(float(t), act, pid, line=line))
    duration = doc.get("duration_s", last_t + 8.0)
    if not isinstance(duration, (int, float)) or duration < last_t:
        raise ScenarioError(f"{path}: 'duration_s' must be a number no earlier than the last event ({last_t} s)")
    return Scenario(str(doc.get("name", path.stem)), str(doc.get("description", "")), float(duration), events, str(path))
