"""Action rules: what the robot does when nobody speaks (thesis 5.3.2)."""

from rmdb_runtime.rules import Interaction, Rule, gesture, location_to_angle


class IdleGaze(Rule):
    """Look around at the people present, one after another."""

    events = ("idle",)

    def precondition(self, ctx):
        return 10 if ctx.people else 0

    def interaction(self, ctx):
        turn = int(ctx.kv.get_float("hri.idleTurn", 0.0))
        person = sorted(ctx.people, key=lambda p: p.id)[turn % len(ctx.people)]
        phi, theta = location_to_angle(person.position_m)
        self.next_turn = turn + 1
        return Interaction([gesture("GAZE", phi=phi, theta=theta)])

    def posteffect(self, ctx):
        ctx.set_float("hri.idleTurn", getattr(self, "next_turn", 0))


class IdleAlone(Rule):
    """Nobody there: look ahead, now and then at the clock."""

    events = ("idle",)

    def precondition(self, ctx):
        return 5 if not ctx.people else 0

    def interaction(self, ctx):
        n = int(ctx.kv.get_float("hri.idleAlone", 0.0))
        self.n = n + 1
        if n % 3 == 2:
            return Interaction([gesture("LOOK_AT_CLOCK", speed=0.7)])
        return Interaction([gesture("GAZE", phi=0.0, theta=0.0)])

    def posteffect(self, ctx):
        ctx.set_float("hri.idleAlone", getattr(self, "n", 0))
