"""A rule's gesture aimed at the speaker, resolved with and without a speaker seen."""

from rmdb_runtime.daemon.performer import resolve_params
from rmdb_runtime.interaction.rules import SPEAKER, Person, gesture
from rmdb_runtime.motiondb.library import GestureLibrary

from conftest import REPO


def test_a_point_at_the_speaker_with_no_speaker_seen_keeps_the_gestures_defaults(robot):
    """A file microphone and no camera: nobody's position is known. POINT at SPEAKER then plays
    at its defaults; it was skipped ("'NoneType' object has no attribute 'position_m'")."""
    info = GestureLibrary(robot, REPO / "database" / "gestures", 30.0).info("POINT")
    g = gesture("POINT", target=SPEAKER)
    assert resolve_params(g, info, None) == {}
    seen = resolve_params(g, info, Person("p1", (0.3, 0.8, 2.5)))
    assert (seen["x"], seen["y"], seen["z"]) == (0.3, 0.8, 2.5)
