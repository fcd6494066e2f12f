"""Bad input, fuzzed: every malformed file or message gets a clear error of the expected kind
(never a crash, never another exception type), and nothing is written half-way."""

import asyncio
import json
import random
import string

from hypothesis import HealthCheck, given, settings, strategies as st

from rmdb_runtime.config import load_config
from rmdb_runtime.errors import ConfigError, MocapError
from rmdb_runtime.motion.mocap import load_capture
from rmdb_runtime.interaction.rules import RuleSet
from rmdb_runtime.experiments.scenario import ScenarioError, load_scenario

from conftest import REPO, start_runtime, stop_runtime, write_config

FUZZ = settings(max_examples=int(__import__("os").environ.get("RMDB_FUZZ_EXAMPLES", 60)), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
0 90 0 0 0 0 0 0 0
0 90 0 5 0 0 10 0 0
0 90 0 10 0 0 20 0 0
"""


def _mutate(text: str, data) -> str:
    """Delete, duplicate, replace or truncate a span of the text."""
    n = len(text)
    a = data.draw(st.integers(0, n))
    b = data.draw(st.integers(a, min(n, a + 40)))
    op = data.draw(st.sampled_from(["delete", "dup", "replace", "truncate", "junk"]))
    if op == "delete":
        return text[:a] + text[b:]
    if op == "dup":
        return text[:b] + text[a:b] + text[b:]
    if op == "truncate":
        return text[:a]
    junk = data.draw(st.text(alphabet=string.printable, max_size=12))
    return text[:a] + junk + (text[b:] if op == "replace" else text[a:])


@FUZZ
@given(st.data())
def test_mutated_bvh_loads_or_raises_a_mocap_error_naming_the_file(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("bvh") / "m.bvh"
    path.write_text(_mutate(BVH, data))
    try:
        load_capture(path, "bvh", __import__("rmdb_runtime.motion.mocap.load", fromlist=["x"]).LoadOptions(
            register=False, skeleton=str(tmp_path_factory.getbasetemp() / "none.yaml")))
    except MocapError as exc:
        assert str(path) in str(exc) or "none.yaml" in str(exc)


_CONFIG_TEXT = {}


@FUZZ
@given(st.data())
def test_mutated_config_loads_or_raises_a_config_error_with_file(tmp_path_factory, data):
    if "text" not in _CONFIG_TEXT:   # one text for every example: hypothesis replays draws
        _CONFIG_TEXT["text"] = write_config(tmp_path_factory.mktemp("cfg0")).read_text()
    text = _CONFIG_TEXT["text"]
    tmp = tmp_path_factory.mktemp("cfg")
    path = tmp / "config.yaml"
    path.write_text(_mutate(text, data))
    try:
        load_config(path)
    except ConfigError as exc:
        assert str(path) in str(exc)


@FUZZ
@given(st.data())
def test_mutated_rule_files_never_break_the_rule_set(tmp_path_factory, data):
    d = tmp_path_factory.mktemp("rules")
    src = (REPO / "rules" / "smalltalk.py").read_text()
    (d / "smalltalk.py").write_text(_mutate(src, data))
    rs = RuleSet(d)
    rs.poll()
    for err in rs.errors.values():
        assert "smalltalk.py" in err


@FUZZ
@given(st.data())
def test_mutated_scenarios_load_or_raise_a_scenario_error(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("scn") / "s.yaml"
    path.write_text(_mutate((REPO / "scenarios" / "reception.yaml").read_text(), data))
    try:
        s = load_scenario(path)
        assert all(e.t_s >= 0 for e in s.events)
    except ScenarioError as exc:
        assert str(path) in str(exc)


def _fuzz_messages(n: int, seed: int) -> list[bytes]:
    rng = random.Random(seed)
    cmds = ["ping", "status", "gesture", "gestures", "stop", "hear", "person", "rules", "say", "nope", ""]
    values = [None, True, 0, -1, 1e308, float("nan"), "", "x" * 300, [], {}, [1, 2], [0.1, "a", None],
              {"a": 1}, "GAZE", "YES", "gesture", "face"]
    keys = ["name", "params", "layer", "wait", "sentence", "speaker", "speaker_at", "id", "at", "leave",
            "emotion", "phi", "repeats"]
    out = []
    for _ in range(n):
        r = rng.random()
        if r < 0.15:
            out.append(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 60))))
            continue
        args = {rng.choice(keys): rng.choice(values) for _ in range(rng.randrange(4))}
        if rng.random() < 0.3:
            args["params"] = {rng.choice(["phi", "theta", "repeats", "x", "bogus"]): rng.choice(values)}
        req = {"cmd": rng.choice(cmds), "args": args, "id": rng.choice([1, "a", None, [], 2.5])}
        if rng.random() < 0.1:
            req["args"] = rng.choice(values)
        text = json.dumps(req, allow_nan=True)
        if rng.random() < 0.1:
            text = text[:rng.randrange(len(text))]
        out.append(text.encode())
    return out


def test_fuzzed_control_messages_get_error_replies_and_never_an_internal_error(tmp_path):
    cfg = write_config(tmp_path, clock="virtual", **{"executor.planner": "inline"})

    async def main():
        rt, task = await start_runtime(cfg)
        replies = []
        for msg in _fuzz_messages(400, seed=7):
            rep = await asyncio.wait_for(rt.control.handle_line(msg), 30)
            replies.append(rep)
        alive = (await rt.control.handle_line(b'{"cmd": "ping"}'))["ok"]
        await stop_runtime(rt, task)
        return replies, alive

    replies, alive = asyncio.run(main())
    assert alive
    assert all(isinstance(r, dict) and "ok" in r for r in replies)
    internal = [r for r in replies if not r["ok"] and r["error"]["code"] == "internal"]
    assert not internal, internal[:3]
    assert sum(not r["ok"] for r in replies) > 200
