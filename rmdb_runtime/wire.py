"""What crosses the control socket: strict JSON in and out, request fields checked to the leaf.

Python's json accepts NaN, Infinity, 1e400 (as inf) and integers of any size, and recurses
once per nesting level; each of those reached the daemon's tasks as a crash. Here a request
line is refused before it is parsed when nested too deeply, parsed with finite numbers and
bounded integers only, and every field a handler reads is checked by one of the helpers below,
which raise `WireError` (code bad_params) naming the key. Replies and logs are strict JSON.
"""

from __future__ import annotations

import json
import math
import re

from .errors import RmdbError

MAX_DEPTH = 32                 # requests are 3 levels deep; more is garbage or an attack
MAX_INT = 2 ** 53              # integers beyond what a double holds exactly are refused
MAX_NUMBER_CHARS = 40          # a number's text; longer never is a sensible value
MAX_TEXT_CHARS = 2000          # a sentence to say or hear
MAX_ID_CHARS = 64              # person ids, gesture and layer names, parameter names
MAX_PARAMS = 16                # gesture parameters per request
MAX_POSITION_M = 100.0         # a person or target further than this from the robot is a typo

_SPECIAL = re.compile(rb'\\.|["\[\]{}]', re.S)   # an escape pair, a quote or a bracket


class WireError(RmdbError):
    """A request refused at the wire: `code` goes into the reply (bad_json or bad_params)."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code


def _bad_json(message: str) -> WireError:
    return WireError("bad_json", message)


def _parse_constant(name: str):
    raise _bad_json(f"{name} is not allowed: numbers must be finite")


def _parse_int(text: str) -> int:
    if len(text) > MAX_NUMBER_CHARS:
        raise _bad_json(f"integer of {len(text)} digits is out of range (|n| <= 2**53)")
    n = int(text)
    if abs(n) > MAX_INT:
        raise _bad_json(f"integer {text} is out of range (|n| <= 2**53)")
    return n


def _parse_float(text: str) -> float:
    x = float(text) if len(text) <= MAX_NUMBER_CHARS else math.inf
    if not math.isfinite(x):
        shown = text if len(text) <= MAX_NUMBER_CHARS else text[:MAX_NUMBER_CHARS] + "..."
        raise _bad_json(f"number {shown} is out of range: numbers must be finite")
    return x


def _unique_keys(pairs: list[tuple[str, object]]) -> dict:
    """An object's members, refusing a key given twice ({"cmd": "ping", "cmd": "stop"} would
    otherwise run whichever came last)."""
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise _bad_json(f"key {key!r} appears twice in one object")
        out[key] = value
    return out


def nesting_depth(line: bytes) -> int:
    """Deepest [ / { nesting of a JSON text, brackets inside strings skipped (stops counting
    once past MAX_DEPTH). One linear scan of the special bytes: no recursion, no backtracking."""
    depth = deepest = 0
    in_string = False
    for m in _SPECIAL.finditer(line):
        tok = m.group()
        if in_string:
            in_string = tok != b'"'       # an escape (\" too) or a bracket is just text
        elif tok == b'"':
            in_string = True
        elif tok in b"[{" and len(tok) == 1:
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > MAX_DEPTH:
                    break
        elif tok in b"]}" and len(tok) == 1:
            depth -= 1
    return deepest


def parse_request_line(line: bytes):
    """One JSON value from a request line, strictly; WireError("bad_json") otherwise."""
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _bad_json(f"not a JSON line: not UTF-8 ({exc.reason} at byte {exc.start})") from None
    if nesting_depth(line) > MAX_DEPTH:
        raise _bad_json(f"nested deeper than {MAX_DEPTH} levels")
    try:
        return json.loads(text, parse_constant=_parse_constant, parse_int=_parse_int,
                          parse_float=_parse_float, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise _bad_json(f"not a JSON line: {exc}") from None
    except RecursionError:  # the depth check makes this unreachable; belt and braces
        raise _bad_json(f"nested deeper than {MAX_DEPTH} levels") from None


def _finite(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def _jsonable(obj):
    tolist = getattr(obj, "tolist", None)
    return _finite(tolist()) if tolist is not None else str(obj)


def dumps_strict(obj) -> str:
    """JSON that any strict parser reads: a non-finite number becomes null, never NaN."""
    try:
        return json.dumps(obj, default=_jsonable, allow_nan=False)
    except ValueError:
        return json.dumps(_finite(obj), default=_jsonable, allow_nan=False)


# ---- request fields --------------------------------------------------------------------------

def _bad(key: str, message: str) -> WireError:
    return WireError("bad_params", f"'{key}' {message}")


def _shown(value) -> str:
    r = repr(value)
    return r if len(r) <= 80 else r[:77] + "..."


def is_finite_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def known_keys(args: dict, known, cmd: str) -> None:
    """Refuse an argument `cmd` does not take, naming it and the ones it does: a misspelt or
    misplaced key (a gesture parameter beside `params`) must not be dropped without a word."""
    unknown = sorted(set(args) - set(known))
    if unknown:
        takes = ", ".join(sorted(known)) or "no arguments"
        raise _bad(unknown[0], f"is not an argument of {cmd}; it takes: {takes}")


def text_field(args: dict, key: str, max_chars: int = MAX_TEXT_CHARS) -> str:
    """A required non-empty string of at most `max_chars` characters."""
    v = args.get(key)
    if not isinstance(v, str) or not v.strip():
        raise _bad(key, f"must be a non-empty string, got {_shown(v)}")
    if len(v) > max_chars:
        raise _bad(key, f"is {len(v)} characters, over the {max_chars}-character limit")
    return v


def name_field(args: dict, key: str, default: str | None = None, required: bool = True) -> str | None:
    """An id or name: a non-empty printable string of at most MAX_ID_CHARS; `default` when
    absent (None when absent and not required)."""
    if key not in args or args[key] is None:
        if default is not None or not required:
            return default
    v = args.get(key)
    if not isinstance(v, str) or not v or not v.isprintable():
        raise _bad(key, f"must be a non-empty printable string, got {_shown(v)}")
    if len(v) > MAX_ID_CHARS:
        raise _bad(key, f"is {len(v)} characters, over the {MAX_ID_CHARS}-character limit")
    return v


def flag_field(args: dict, key: str, default: bool) -> bool:
    """true or false (absent or null: `default`)."""
    v = args.get(key)
    if v is None:
        return default
    if not isinstance(v, bool):
        raise _bad(key, f"must be true or false, got {_shown(v)}")
    return v


def position_m(value, key: str = "position") -> tuple[float, float, float]:
    """[x, y, z] in metres: three finite numbers within MAX_POSITION_M of the robot."""
    if not (isinstance(value, (list, tuple)) and len(value) == 3 and all(is_finite_number(c) for c in value)):
        raise _bad(key, f"must be [x, y, z] in metres (finite numbers), got {_shown(value)}")
    if any(abs(c) > MAX_POSITION_M for c in value):
        raise _bad(key, f"must be within {MAX_POSITION_M:g} m of the robot, got {_shown(value)}")
    return tuple(float(c) for c in value)


def gesture_params(value, key: str = "params") -> dict:
    """{name: finite number}, at most MAX_PARAMS of them (the library checks names and ranges)."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise _bad(key, f"must be an object of parameter values, got {_shown(value)}")
    if len(value) > MAX_PARAMS:
        raise _bad(key, f"has {len(value)} entries, over the limit of {MAX_PARAMS}")
    for name, v in value.items():
        if not name or len(name) > MAX_ID_CHARS or not name.isprintable():
            raise _bad(key, f"has a bad parameter name {_shown(name)}")
        if not is_finite_number(v):
            raise _bad(f"{key}.{name}", f"must be a finite number, got {_shown(v)}")
    return dict(value)
