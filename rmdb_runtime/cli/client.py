"""Client commands: gesture, stop, status, hear, say, person, rules status. Each resolves
only the socket path and sends one request; none imports numerics, the config schema or
the planner, so `rmdb stop` works however broken the config or heavy the install."""

from __future__ import annotations

import json
import math
import sys

from ..client import request
from ..errors import RmdbError
from .options import REQUEST_TIMEOUT_S, WAIT_TIMEOUT_S, UsageError, parse_params
from .output import add_json_option, emit_json
from .socket_path import resolve_socket_path
from .status_text import status_lines

EMOTIONS = ("NORMAL", "SAD", "ANGRY", "JOYFUL", "HAPPY")


def call(args, cmd: str, payload: dict | None = None, waits: bool = False) -> dict:
    """One request to the daemon; every failure is one clear line (NoDaemonError: exit 3,
    RmdbError: exit 1), never a traceback."""
    timeout_s = getattr(args, "timeout", None) or (WAIT_TIMEOUT_S if waits else REQUEST_TIMEOUT_S)
    reply = request(resolve_socket_path(args), cmd, payload, timeout_s=timeout_s)
    if not reply.get("ok"):
        err = reply.get("error", {})
        raise RmdbError(f"daemon refused {cmd}: {err.get('message')} ({err.get('code')})")
    return reply["result"]


def call_unless_json(args, cmd: str, payload: dict | None = None, waits: bool = False) -> dict | None:
    """`call`, but with --json the reply is written as JSON here and None returned: the
    caller prints its text form only when it gets a reply back."""
    result = call(args, cmd, payload, waits=waits)
    if args.json:
        emit_json(result, args.json)
        return None
    return result


def position_m(text: str) -> list[float]:
    """'x,y,z' in metres, robot frame -> three finite floats."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise RmdbError(f"expected x,y,z in metres (finite numbers), got {text!r}")
    return values


# ---- commands ----------------------------------------------------------------------------------
def cmd_gesture(args) -> int:
    if args.list:
        return _list_gestures(args)
    if not args.name:
        raise UsageError("give a gesture NAME or --list")
    params = parse_params(args.param)
    result = call_unless_json(args, "gesture", {"name": args.name, "params": params, "wait": args.wait,
                                                "layer": args.layer}, waits=bool(args.wait))
    if result is not None:
        extra = f" -> {result['outcome']}" if "outcome" in result else ""
        print(f"{result['gesture']} on {result['layer']} ({result['duration_s']:.2f} s) "
              f"{json.dumps(result['params'])}{extra}")
    return 0


def _list_gestures(args) -> int:
    result = call_unless_json(args, "gestures")
    if result is None:
        return 0
    for g in result["gestures"]:
        fmt = (lambda v, p: f"{int(v)}" if p["integer"] else f"{v:g}")
        params = ", ".join(f"{k} [{fmt(p['min'], p)}, {fmt(p['max'], p)}] = {fmt(p['default'], p)}"
                           for k, p in g["parameters"].items())
        print(f"{g['name']:<14} {g['layer']:<8} {g['description']}" + (f"\n{'':23}{params}" if params else ""))
    for name, why in result.get("rejected", {}).items():
        print(f"rejected {name}: {why}", file=sys.stderr)
    return 0


def _gesture_list(entries) -> str:
    return ", ".join(f"{g['name']}{json.dumps(g['params']) if g['params'] else ''}" for g in entries)


def cmd_hear(args) -> int:
    payload = {"sentence": args.sentence, "speaker": args.speaker}
    if args.speaker_at:
        payload["speaker_at"] = position_m(args.speaker_at)
    rec = call_unless_json(args, "hear", payload, waits=True)
    if rec is None:
        return 0
    entries = rec.get("gestures", [])
    played = _gesture_list(g for g in entries if g.get("played", True))  # absent: queued behind one playing
    refused = [g for g in entries if g.get("played") is False]
    reasons = "; ".join(dict.fromkeys(g["not_played"] for g in refused))
    print(f"rule {rec['rule']} (score {rec['score']:.0f}): \"{rec['sentence']}\" [{rec['emotion']}]"
          + (f" with {played}" if played else "") + (" (interrupting)" if rec["interrupted"] else "")
          + (f"; not played: {_gesture_list(refused)} ({reasons})" if refused else ""))
    return 0


def cmd_person(args) -> int:
    payload = {"id": args.id}
    if args.action == "leave":
        payload["leave"] = True
    else:
        payload["at"] = position_m(args.at or "")
    print(json.dumps(call(args, "person", payload)))
    return 0


def cmd_say(args) -> int:
    reply = call(args, "say", {"sentence": args.sentence, "emotion": args.emotion}, waits=True)
    if reply.get("errors"):
        raise RmdbError(f"speech failed: {'; '.join(reply['errors'])}")
    print(f"speaking ({args.emotion.lower()})")
    return 0


def cmd_stop(args) -> int:
    call(args, "stop")
    print("holding")
    return 0


def cmd_resume(args) -> int:
    resumed = call(args, "resume")["resumed"]
    print("resumed" if resumed else "not holding")
    return 0


def cmd_status(args) -> int:
    st = call_unless_json(args, "status")
    if st is None:
        return 0
    print("\n".join(status_lines(st)))
    return 0


def cmd_rules_status(args) -> int:
    """The running daemon's rules: loaded, file errors, time budget, overruns, disabled."""
    st = call_unless_json(args, "rules")
    if st is None:
        return 0
    budget = st.get("budget", {})
    print(f"{len(st['rules'])} rules loaded (generation {st.get('generation')}), "
          f"{len(st.get('errors', {}))} files with errors")
    for err in st.get("errors", {}).values():
        print(f"error {err}")
    if budget:
        print(f"budget {budget.get('budget_s')} s per event, {budget.get('rule_budget_s')} s per rule; "
              f"{budget.get('overruns', 0)} overruns")
        for name, n in (budget.get("overruns_by_rule") or {}).items():
            print(f"overrun {name}: {n}")
        for name, why in (budget.get("disabled") or {}).items():
            print(f"disabled {name}: {why}")
    return 0


# ---- parsers -----------------------------------------------------------------------------------
def register(sub, common) -> None:
    g = sub.add_parser("gesture", help="play a gesture on the running daemon", parents=[common])
    g.add_argument("name", nargs="?")
    g.add_argument("--param", "-p", action="append", metavar="KEY=VALUE")
    g.add_argument("--list", action="store_true", help="list gestures and their parameters")
    g.add_argument("--layer", help="layer to play on (default: the gesture's own)")
    g.add_argument("--wait", action="store_true", help="return when the gesture ends")
    add_json_option(g)
    g.set_defaults(func=cmd_gesture)

    h = sub.add_parser("hear", help="inject an utterance as if recognised", parents=[common])
    h.add_argument("sentence")
    h.add_argument("--speaker-at", metavar="X,Y,Z", help="speaker position, metres, robot frame")
    h.add_argument("--speaker", default="speaker", help="speaker id")
    add_json_option(h)
    h.set_defaults(func=cmd_hear)

    pe = sub.add_parser("person", help="a person arrives, moves or leaves", parents=[common])
    pe.add_argument("action", choices=["at", "leave"])
    pe.add_argument("id")
    pe.add_argument("at", nargs="?", metavar="X,Y,Z")
    pe.set_defaults(func=cmd_person)

    sy = sub.add_parser("say", help="speak a sentence now (interrupts current speech)", parents=[common])
    sy.add_argument("sentence")
    sy.add_argument("--emotion", default="NORMAL", type=str.upper, choices=list(EMOTIONS))
    sy.set_defaults(func=cmd_say)

    s = sub.add_parser("stop", help="immediate safe hold; it sticks until `rmdb resume`", parents=[common])
    s.set_defaults(func=cmd_stop)

    r = sub.add_parser("resume", help="lift a hold (operator stop, cleared driver fault)", parents=[common])
    r.set_defaults(func=cmd_resume)

    st = sub.add_parser("status", help="daemon status", parents=[common])
    add_json_option(st)
    st.set_defaults(func=cmd_status)


def register_rules_status(rules_sub, common) -> None:
    """`rmdb rules status`, a client command under the `rules` group (rules.py owns it)."""
    rs = rules_sub.add_parser("status", help="the running daemon's rules, budget and overruns",
                              parents=[common])
    add_json_option(rs)
    rs.set_defaults(func=cmd_rules_status)
