import math
import shutil
import textwrap

import pytest

from rmdb_runtime.interaction.keywords import extract_keywords
from rmdb_runtime.interaction.rules import (FALLBACK_SENTENCE, Context, Person, Rule, RuleError, RuleSet, Snapshot,
                                contains_any, load_rule_file, location_to_angle, prime_keyword, select)

from conftest import REPO

TABLE_3_2 = {"GAZE", "YES", "NO", "BOW", "SHAKE_NECK", "THINK", "FLEX_MUSCLE", "POINT_AT_MYSELF", "BYEBYE",
             "BYEBYE_BOTH", "SWING", "SWING_BOTH", "LOOK_AT_CLOCK", "SHAKE", "SHAKE_BOTH", "SPREAD_BOTH",
             "PUNCH", "POINT"}
LOCATIONS = {"bathroom": (1.6, 0.9, 0.8), "exit": (-1.8, 1.0, 1.2), "reception": (0.3, 0.8, 2.5),
             "elevator": (-1.0, 1.0, 2.0)}
KEN = Person("ken", (0.5, 1.2, 1.5))


def ctx_for(sentence, kv=None, event="utterance", speaker=KEN, people=(KEN,)):
    return Context(event, extract_keywords(sentence), sentence, speaker, tuple(people), 0.0,
                   Snapshot(kv or {}), LOCATIONS)


@pytest.fixture(scope="module")
def shipped():
    rs = RuleSet(REPO / "rules")
    assert rs.errors == {}
    return rs.rules()


def choose(rules, sentence, kv=None, **kw):
    return select(rules, ctx_for(sentence, kv, **kw))


def test_the_receptionist_set_has_30_rules_using_every_gesture(shipped, robot):
    from rmdb_runtime.motiondb.library import GestureLibrary

    assert len(shipped) >= 30
    lib = GestureLibrary(robot, REPO / "database" / "gestures", 30.0)
    used = set()
    for rule in shipped:
        ctx = ctx_for("hello you are cute strong where is the bathroom exit reception elevator again")
        ctx.newcomer = KEN
        rule.precondition(ctx)
        used |= {g.name for g in rule.interaction(ctx).gestures}
    assert TABLE_3_2 <= used
    assert used <= set(lib.names())


@pytest.mark.parametrize("sentence, rule, gesture", [
    ("What is your name?", "WhatYourName", "POINT_AT_MYSELF"),
    ("You are so cute", "YouAreCute", "NO"),
    ("How old are you?", "HowOldAreYou", "POINT_AT_MYSELF"),
    ("Where is the bathroom?", "WhereBathroom", "POINT"),
    ("Where is the exit", "WhereExit", "POINT"),
    ("How do I get out?", "WhereExit", "POINT"),
    ("Which way is the door?", "WhereExit", "POINT"),
    ("Good morning", "GoodMorning", "BOW"),
    ("goodbye", "Goodbye", "GAZE"),
    ("you are strong", "YouAreStrong", "FLEX_MUSCLE"),
    ("what time is it", "WhatTime", "LOOK_AT_CLOCK"),
    ("can we dance", "Dance", "SWING_BOTH"),
])
def test_utterances_select_the_expected_rule(shipped, sentence, rule, gesture):
    choice = choose(shipped, sentence)
    assert type(choice.rule).__name__ == rule
    assert choice.interaction.gestures[0].name == gesture
    assert choice.score > 0


@pytest.mark.parametrize("sentence", ["The train to Boston leaves at noon.", "the train to boston leave network",
                                      "I left my coat by the door", "we are out of coffee"])
def test_leave_out_or_door_without_a_question_is_not_asked_for_the_exit(shipped, sentence):
    # tester's report item 5: "leave" alone sent the visitor to the exit
    choice = choose(shipped, sentence)
    assert choice.rule is None or type(choice.rule).__name__ != "WhereExit"


def test_the_appendix_c_trio_follows_the_kv_flags(shipped):
    asked = choose(shipped, "what is your name")
    ctx = ctx_for("what is your name")
    asked.rule.posteffect(ctx)
    assert ctx.writes == {"hri.alreadyAskedName": "true"}
    kv = {"hri.alreadyAskedName": "true"}
    assert type(choose(shipped, "what is your name", kv).rule).__name__ != "WhatYourName"
    named = choose(shipped, "my name is Ken", kv)
    assert type(named.rule).__name__ == "MyNameIs"
    assert "Ken" in named.interaction.sentence
    ctx = ctx_for("my name is Ken", kv)
    named.rule.posteffect(ctx)
    assert ctx.writes["speaker.name"] == "Ken" and ctx.writes["hri.knowSpeakerName"] == "true"


def test_directions_point_at_the_configured_location(shipped):
    choice = choose(shipped, "where is the toilet please")
    assert choice.interaction.gestures[0].params["target"] == LOCATIONS["bathroom"]


def test_zero_everywhere_answers_with_the_fallback_facing_the_speaker(shipped):
    choice = choose(shipped, "blorp fizzle wum")
    assert choice.rule is None and choice.interaction.sentence == FALLBACK_SENTENCE
    g = choice.interaction.gestures[0]
    assert g.name == "GAZE" and math.isclose(g.params["phi"], location_to_angle(KEN.position_m)[0])


def test_action_rules_fire_only_on_their_events(shipped):
    idle = select(shipped, ctx_for("", event="idle"))
    assert type(idle.rule).__name__ == "IdleGaze"
    alone = select(shipped, ctx_for("", event="idle", speaker=None, people=()))
    assert type(alone.rule).__name__ == "IdleAlone"
    c = ctx_for("", event="arrival")
    c.newcomer = KEN
    assert type(select(shipped, c).rule).__name__ == "GreetNewcomer"
    assert select(shipped, ctx_for("", event="departure")) is None


def test_ties_go_to_the_higher_priority_then_the_earlier_rule():
    class A(Rule):
        def precondition(self, ctx):
            return 50

        def interaction(self, ctx):
            from rmdb_runtime.interaction.rules import Interaction
            return Interaction([], "A")

    class B(A):
        priority = 2

        def interaction(self, ctx):
            from rmdb_runtime.interaction.rules import Interaction
            return Interaction([], "B")

    class C(A):
        def interaction(self, ctx):
            from rmdb_runtime.interaction.rules import Interaction
            return Interaction([], "C")

    assert select([A(), B(), C()], ctx_for("x")).interaction.sentence == "B"
    assert select([A(), C()], ctx_for("x")).interaction.sentence == "A"


def test_helpers_of_appendix_c():
    assert contains_any("Name", ["you", "name"]) and not contains_any("named", ["name"])
    phi, theta = location_to_angle((1.0, 0.67, 1.0))
    assert math.isclose(phi, math.pi / 4) and abs(theta) < 1e-12
    assert location_to_angle((-1.0, 0.67, 1.0))[0] < 0  # to the robot's right
    assert prime_keyword({"my": 30, "name": 80, "ken": 80, "my name is ken": 10}) in ("ken", "name")


def _write(path, text):
    path.write_text(textwrap.dedent(text))


def test_a_syntax_error_is_reported_with_file_and_line(tmp_path):
    _write(tmp_path / "broken.py", """
        from rmdb_runtime.interaction.rules import Rule

        class Broken(Rule):
            def precondition(self, ctx)
                return 1
    """)
    with pytest.raises(RuleError, match=r"broken.py:5: SyntaxError"):
        load_rule_file(tmp_path / "broken.py")


def test_a_rule_raising_at_load_is_reported_with_its_line(tmp_path):
    _write(tmp_path / "bad_init.py", """
        from rmdb_runtime.interaction.rules import Rule

        class Bad(Rule):
            def __init__(self):
                self.x = 1 / 0
    """)
    with pytest.raises(RuleError, match=r"bad_init.py:6: ZeroDivisionError"):
        load_rule_file(tmp_path / "bad_init.py")


def test_a_rule_raising_at_selection_is_reported_and_skipped(tmp_path):
    _write(tmp_path / "r.py", """
        from rmdb_runtime.interaction.rules import Interaction, Rule

        class Raises(Rule):
            def precondition(self, ctx):
                return ctx.keywords["missing"]

        class Works(Rule):
            def precondition(self, ctx):
                return 10

            def interaction(self, ctx):
                return Interaction([], "still here")
    """)
    errors = []
    rules = load_rule_file(tmp_path / "r.py")
    from rmdb_runtime.interaction.rules import rule_error

    choice = select(rules, ctx_for("hi"), on_error=lambda r, e: errors.append(rule_error(r, e)))
    assert choice.interaction.sentence == "still here"
    assert len(errors) == 1 and "r.py:6: KeyError" in errors[0]


def test_poll_reloads_edits_adds_and_deletes_and_keeps_the_last_good_version(tmp_path):
    d = tmp_path / "rules"
    d.mkdir()
    body = """
        from rmdb_runtime.interaction.rules import Interaction, Rule

        class Greet(Rule):
            def precondition(self, ctx):
                return 10

            def interaction(self, ctx):
                return Interaction([], "{text}")
    """
    _write(d / "greet.py", body.format(text="version one"))
    rs = RuleSet(d)
    say = lambda: select(rs.rules(), ctx_for("hi")).interaction.sentence  # noqa: E731
    assert say() == "version one"
    _write(d / "greet.py", body.format(text="version two, a longer line"))
    assert rs.poll() and say() == "version two, a longer line"
    (d / "greet.py").write_text((d / "greet.py").read_text() + "\n    def broken(:\n")
    assert not rs.poll()
    assert say() == "version two, a longer line"  # the broken edit keeps the previous version
    assert "greet.py:" in rs.errors[d / "greet.py"] and "SyntaxError" in rs.errors[d / "greet.py"]
    shutil.copy(REPO / "rules" / "goodbye.py", d / "goodbye.py")
    assert rs.poll() and len(rs.rules()) == 3
    (d / "goodbye.py").unlink()
    (d / "greet.py").unlink()
    assert rs.poll() and rs.rules() == [] and rs.errors == {}
