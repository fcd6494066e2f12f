"""Directions: point at places whose positions come from config `rules.locations`."""

from rmdb_runtime.rules import Interaction, Rule, gesture

QUESTION_WORDS = ("where", "which way", "how do i", "how can i", "find")


class _Directions(Rule):
    place = ""
    words: tuple = ()
    # words that name the place only in a question ("leave" in "the train leaves at noon" is not the exit)
    needs_question: tuple = ()
    reply = ""
    questions = ("where is the", "where is a", "how do i find the", "where can i find the",
                 "which way to the", "how do i get to the")

    @property
    def listens_for(self):
        return tuple(f"{q} {w}" for w in self.words for q in self.questions)

    def precondition(self, ctx):
        if self.place not in ctx.locations:
            return 0
        if not any(self.contains_any(k, self.words) for k in ctx.keywords):
            return 0
        plain = [w for w in self.words if w not in self.needs_question]
        if not any(self.contains_any(k, plain) for k in ctx.keywords) and not ctx.heard(*QUESTION_WORDS):
            return 0
        return ctx.score_any(self.words) + ctx.score_any(["where", "way", "find", "go"])

    def interaction(self, ctx):
        target = ctx.locations[self.place]
        return Interaction([gesture("POINT", target=target)], self.reply)

    def posteffect(self, ctx):
        ctx.set("hri.lastDirections", self.place)


class WhereBathroom(_Directions):
    place, words = "bathroom", ("bathroom", "toilet", "restroom", "washroom")
    reply = "The restroom is over there, on the left."


class WhereExit(_Directions):
    place, words = "exit", ("exit", "out", "leave", "door")
    needs_question = ("out", "leave", "door")
    reply = "The exit is that way, behind you on the right."


class WhereReception(_Directions):
    place, words = "reception", ("reception", "desk", "information", "counter")
    reply = "The reception desk is straight ahead."


class WhereElevator(_Directions):
    place, words = "elevator", ("elevator", "lift", "stairs")
    reply = "The elevator is over there."


class DirectionsAgain(Rule):
    """"Where again?": point once more at the last place we showed."""

    def precondition(self, ctx):
        last = ctx.kv.get_str("hri.lastDirections")
        if not last or last not in ctx.locations or not ctx.heard("again", "once more", "which way"):
            return 0
        return ctx.score_any(["again", "where", "which", "way"])

    def interaction(self, ctx):
        last = ctx.kv.get_str("hri.lastDirections")
        if last not in ctx.locations:
            return Interaction([gesture("THINK")], "Which place did you mean?")
        return Interaction([gesture("POINT", target=ctx.locations[last], speed=0.8)],
                           f"The {last} is right there.")
