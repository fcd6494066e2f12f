"""Rules that cannot stall the daemon: bounded rounds, bounded imports, the directory fence."""

import asyncio
import os
import shutil
import time

from rmdb_runtime.clock import VirtualClock
from rmdb_runtime.interaction.budget import RuleGuard
from rmdb_runtime.interaction.rules import FALLBACK_SENTENCE, Context, RuleSet, Snapshot

from conftest import REPO, start_runtime as _start, stop_runtime as _stop, write_config

HEADER = "import time\nfrom rmdb_runtime.rules import Interaction, Rule, gesture\n"
HELLO = HEADER + (
    "class Hello(Rule):\n"
    "    def precondition(self, ctx):\n"
    "        return ctx.score_any(['hello'])\n"
    "    def interaction(self, ctx):\n"
    "        return Interaction([gesture('YES')], 'Hello there.')\n")


def _bad(body: str, where: str = "precondition") -> str:
    """A rule file whose precondition (or interaction) runs `body` first (line 5)."""
    pre = body if where == "precondition" else "pass"
    inter = body if where == "interaction" else "pass"
    return HEADER + (
        "class Bad(Rule):\n"
        "    def precondition(self, ctx):\n"
        f"        {pre}\n"
        "        return 100\n"
        "    def interaction(self, ctx):\n"
        f"        {inter}\n"
        "        return Interaction([], 'bad')\n"
        "    def posteffect(self, ctx):\n"
        "        ctx.set('touched', 1)\n")


def ctx_for(sentence: str) -> Context:
    kw = {w: 1.0 for w in sentence.split()}
    return Context("utterance", kw, sentence, None, (), 0.0, Snapshot({}))


def _round(guard, rs, sentence="hello"):
    async def main():
        return await guard.select(rs.rules(), ctx_for(sentence), VirtualClock())
    return asyncio.run(main())


def test_a_sleeping_precondition_is_skipped_the_round_answers_and_it_is_disabled(tmp_path):
    (tmp_path / "a_sleepy.py").write_text(_bad("time.sleep(5)"))
    (tmp_path / "hello.py").write_text(HELLO)
    rs = RuleSet(tmp_path)
    guard = RuleGuard(budget_s=0.1, rule_budget_s=0.05)
    t0 = time.perf_counter()
    choice = _round(guard, rs)
    assert time.perf_counter() - t0 < 1.0  # budget + grace, not 5 s
    assert choice.interaction.sentence == "Hello there."
    assert guard.overruns == 1
    assert "a_sleepy.Bad" in guard.status()["disabled"]  # it never came back: disabled at once
    assert "never returned" in guard.status()["disabled"]["a_sleepy.Bad"]
    t0 = time.perf_counter()
    assert _round(guard, rs).interaction.sentence == "Hello there."
    assert time.perf_counter() - t0 < 0.05 and guard.overruns == 1  # not run again


def test_a_while_true_precondition_is_interrupted_each_round_then_disabled(tmp_path):
    (tmp_path / "a_loopy.py").write_text(_bad("while True: pass"))
    (tmp_path / "hello.py").write_text(HELLO)
    rs = RuleSet(tmp_path)
    guard = RuleGuard(budget_s=0.1, rule_budget_s=0.05, max_overruns=3)
    for n in (1, 2, 3):
        assert _round(guard, rs).interaction.sentence == "Hello there."
        assert guard.overruns_by_rule.get("a_loopy.Bad", 0) == n or "a_loopy.Bad" in guard.disabled
    assert "over budget 3 times" in guard.status()["disabled"]["a_loopy.Bad"]
    assert guard.worker.abandoned == 0  # interrupted, never abandoned
    # edited: it comes back (and is judged afresh)
    (tmp_path / "a_loopy.py").write_text(_bad("pass"))
    assert rs.poll()
    assert _round(guard, rs).interaction.sentence == "bad"
    assert guard.disabled == {}


def test_an_only_rule_that_loops_gets_the_fallback(tmp_path):
    (tmp_path / "loopy.py").write_text(_bad("while True: pass"))
    guard = RuleGuard(budget_s=0.05, rule_budget_s=0.05)
    choice = _round(guard, RuleSet(tmp_path))
    assert choice.rule is None and "one more time" in choice.interaction.sentence


def test_a_slow_rule_over_its_share_counts_and_is_disabled_after_max_overruns(tmp_path):
    (tmp_path / "slow.py").write_text(_bad("time.sleep(0.03)"))
    (tmp_path / "hello.py").write_text(HELLO)
    rs = RuleSet(tmp_path)
    guard = RuleGuard(budget_s=0.5, rule_budget_s=0.01, max_overruns=2)
    assert _round(guard, rs).interaction.sentence == "Hello there."  # its 100 is ignored
    assert guard.overruns_by_rule == {"slow.Bad": 1} and "share" in guard.last_overrun
    _round(guard, rs)
    assert "slow.Bad" in guard.disabled


def test_a_looping_interaction_falls_back(tmp_path):
    (tmp_path / "loopy.py").write_text(_bad("while True: pass", where="interaction"))
    guard = RuleGuard(budget_s=0.05, rule_budget_s=0.05)
    choice = _round(guard, RuleSet(tmp_path))
    assert choice.rule is None and guard.overruns_by_rule == {"loopy.Bad": 1}


def test_a_looping_posteffect_is_reported_and_its_writes_dropped(tmp_path):
    (tmp_path / "p.py").write_text(_bad("pass").replace(
        "ctx.set('touched', 1)", "ctx.set('touched', 1)\n        while True: pass"))
    guard = RuleGuard(budget_s=0.05, rule_budget_s=0.05)
    rs = RuleSet(tmp_path)
    ctx = ctx_for("x")

    async def main():
        clock = VirtualClock()
        choice = await guard.select(rs.rules(), ctx, clock)
        return await guard.posteffect(choice.rule, ctx, clock)

    assert asyncio.run(main()) is False
    assert guard.overruns_by_rule == {"p.Bad": 1} and "posteffect" in guard.last_overrun


def test_import_time_while_true_is_that_files_error_and_others_still_load(tmp_path):
    (tmp_path / "hello.py").write_text(HELLO)
    (tmp_path / "hang.py").write_text("x = 0\nwhile True:\n    x += 1\n")
    (tmp_path / "nap.py").write_text("import time\ntime.sleep(5)\n")
    t0 = time.perf_counter()
    rs = RuleSet(tmp_path, import_budget_s=0.1)
    assert time.perf_counter() - t0 < 2.0
    assert [type(r).__name__ for r in rs.rules()] == ["Hello"]
    err = rs.errors[tmp_path / "hang.py"]
    assert "hang.py:" in err and "import did not finish within 0.1 s" in err
    assert "nap.py:2" in rs.errors[tmp_path / "nap.py"]  # the line it was blocked on
    assert not rs.poll()  # unchanged files are not retried
    (tmp_path / "later.py").write_text(HELLO.replace("Hello", "Later"))
    assert rs.poll() and len(rs.rules()) == 2  # a later new file still loads
    (tmp_path / "hang.py").write_text(HELLO.replace("Hello", "Fixed"))
    assert rs.poll() and tmp_path / "hang.py" not in rs.errors


def test_a_symlink_pointing_outside_the_rule_directory_is_refused(tmp_path):
    rules, outside = tmp_path / "rules", tmp_path / "elsewhere"
    rules.mkdir()
    outside.mkdir()
    (outside / "evil.py").write_text(HELLO.replace("Hello", "Evil"))
    (rules / "hello.py").write_text(HELLO)
    os.symlink(outside / "evil.py", rules / "evil.py")
    os.symlink(rules / "hello.py", rules / "alias.py")  # inside: fine
    rs = RuleSet(rules)
    assert sorted(type(r).__name__ for r in rs.rules()) == ["Hello", "Hello"]
    err = rs.errors[rules / "evil.py"]
    assert "refused" in err and "outside the rule directory" in err


def test_a_runtime_with_a_sleeping_and_a_looping_rule_still_answers(tmp_path):
    rules = tmp_path / "rules"
    shutil.copytree(REPO / "rules", rules)
    (rules / "zz_sleepy.py").write_text(_bad("time.sleep(5)"))
    (rules / "zz_loopy.py").write_text(_bad("while True: pass"))
    cfg = write_config(tmp_path, clock="virtual", **{"rules.directory": str(rules),
                                                     "rules.budget_s": 0.1})

    async def main():
        rt, task = await _start(cfg)
        names = []
        for _ in range(4):
            rec = await rt.hear("what is your name", at=[0.4, 1.2, 1.5])
            names.append(rec["rule"])
        status = rt.status()
        rules_status = rt.rules_status()
        await _stop(rt, task)
        return names, status, rules_status

    names, status, rules_status = asyncio.run(main())
    assert names[0] == "name.WhatYourName"  # the others still answer
    assert status["rules"]["overruns"] == 4  # sleepy once (then disabled), loopy three times
    assert set(status["rules"]["disabled"]) == {"zz_sleepy.Bad", "zz_loopy.Bad"}
    assert rules_status["budget"]["disabled"] == status["rules"]["disabled"]


def test_the_audit_names_powerful_modules_and_calls_by_line():
    from rmdb_runtime.interaction.audit import scan_source

    found = scan_source(
        "import os\n"
        "import subprocess as sp\n"
        "from socket import create_connection\n"
        "from pathlib import Path\n"
        "def f(ctx):\n"
        "    os.system('ls')\n"
        "    sp.run(['ls'])\n"
        "    create_connection(('x', 1))\n"
        "    open('/tmp/x', 'w')\n"
        "    open('/tmp/y')\n"
        "    Path('/tmp/z').write_text('hi')\n"
        "    eval('1')\n"
        "    'a'.replace('a', 'b')\n"
        "    os.path.join('a', 'b')\n")
    text = "\n".join(found)
    for expected in ("line 1: import os", "line 2: import subprocess", "line 6: os.system()",
                     "line 7: subprocess.run()", "line 8: socket.create_connection()",
                     "line 9: open() for writing", "line 11: .write_text()", "line 12: eval()"):
        assert expected in text, (expected, found)
    assert "line 10" not in text and "line 13" not in text and "line 14" not in text


def test_rules_check_lists_powers_and_says_rules_are_trusted(tmp_path):
    from conftest import rmdb

    (tmp_path / "hello.py").write_text(HELLO)
    (tmp_path / "shell.py").write_text(HELLO.replace("Hello", "Shell").replace(
        "return ctx.score_any", "__import__('os').system('true')\n        return ctx.score_any").replace(
        "import time\n", "import os\n"))
    r = rmdb("rules", "check", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "uses  shell.py line 1: import os" in r.stdout
    assert "uses  shell.py line 5: __import__() (runs code from a string)" in r.stdout
    assert "uses  hello.py" not in r.stdout
    assert "rules are trusted code" in r.stdout


def test_virtual_time_stands_still_while_a_round_runs_over_budget(tmp_path):
    (tmp_path / "loopy.py").write_text(_bad("while True: pass"))
    rs = RuleSet(tmp_path)
    guard = RuleGuard(budget_s=0.1)

    async def main():
        clock = VirtualClock()
        pump = asyncio.create_task(clock.run())
        woke = []

        async def sleeper():
            await clock.sleep(0.001)  # due at once: the pump would jump to it if it could
            woke.append(clock.now())

        task = asyncio.create_task(sleeper())
        before = clock.now()
        await guard.select(rs.rules(), ctx_for("hi"), clock)  # ~0.1 s of wall time
        during = (clock.now(), list(woke))
        await task
        pump.cancel()
        return before, during, woke

    before, (after_round, woke_during), woke = asyncio.run(main())
    assert after_round == before and woke_during == []  # deterministic: no simulated time passed
    assert woke == [0.001]


def test_an_interaction_of_the_wrong_type_is_the_rules_error_and_the_fallback_answers(tmp_path):
    from rmdb_runtime.interaction.rules import FALLBACK_SENTENCE, Context, Rule, Snapshot, select

    class Wrong(Rule):
        def precondition(self, ctx):
            return 1000

        def interaction(self, ctx):
            return 42

    errors = []
    ctx = Context("utterance", {"x": 1.0}, "x", None, (), 0.0, Snapshot({}))
    choice = select([Wrong()], ctx, on_error=lambda rule, exc: errors.append(str(exc)))
    assert choice.rule is None and choice.interaction.sentence == FALLBACK_SENTENCE
    assert errors == ["interaction() returned int, not an Interaction"]


def test_the_daemons_guarded_round_answers_a_wrong_type_interaction_with_the_fallback(tmp_path):
    (tmp_path / "wrong.py").write_text(
        "from rmdb_runtime.rules import Rule\n"
        "class Wrong(Rule):\n"
        "    def precondition(self, ctx):\n"
        "        return 1000\n"
        "    def interaction(self, ctx):\n"
        "        return 42\n")
    rs = RuleSet(tmp_path)
    guard = RuleGuard(budget_s=0.5, rule_budget_s=0.5)
    choice = _round(guard, rs)
    assert choice.rule is None and choice.interaction.sentence == FALLBACK_SENTENCE
