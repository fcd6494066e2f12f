"""The appendix C trio: "What's your name?", "My name is ...", and the compliment."""

from rmdb_runtime.rules import SPEAKER, SPEAKER_DIRECTION, Emotion, Interaction, Rule, gesture


class WhatYourName(Rule):
    """Fig. C.1: answer with our name and ask theirs."""

    def precondition(self, ctx):
        if ctx.kv.get_bool("hri.alreadyAskedName"):
            return 0
        if not ctx.heard("your name", "who are you called", "what are you called"):
            return 0
        return ctx.score_any(["you", "your", "name", "what", "who"])

    def interaction(self, ctx):
        name = ctx.kv.get_str("robot.name", "Actroid")
        return Interaction([gesture("POINT_AT_MYSELF"), gesture("GAZE", at=SPEAKER_DIRECTION)],
                           f"My name is {name}. What's your name?")

    def posteffect(self, ctx):
        ctx.set_bool("hri.alreadyAskedName", True)


class MyNameIs(Rule):
    """Fig. C.2: "my name is Ken" after we asked: repeat the name back."""

    def precondition(self, ctx):
        if ctx.kv.get_bool("hri.knowSpeakerName"):
            return 0
        if not ctx.heard("my name is", "i am", "i'm", "call me"):
            return 0
        score = 100 if ctx.kv.get_bool("hri.alreadyAskedName") else 0
        return score + ctx.score_any(["i", "my", "name", "call"])

    def interaction(self, ctx):
        words = ctx.sentence.replace(",", " ").split()
        lowered = [w.lower() for w in words]
        name = ctx.prime_keyword()
        for marker in ("is", "am", "me", "i'm"):
            if marker in lowered and lowered.index(marker) + 1 < len(words):
                name = words[lowered.index(marker) + 1].strip(".!?")
        self.speaker_name = name.capitalize()
        return Interaction([gesture("SPREAD_BOTH", amplitude=0.7)],
                           f"Your name is {self.speaker_name}, isn't it? Nice to meet you.",
                           Emotion.JOYFUL)

    def posteffect(self, ctx):
        ctx.set_bool("hri.knowSpeakerName", True)
        ctx.set("speaker.name", getattr(self, "speaker_name", ""))


class YouAreCute(Rule):
    """Fig. C.3: shy denial, then point back at whoever said it."""

    phrases = ["cute", "beautiful", "pretty", "lovely"]

    def precondition(self, ctx):
        hit = [k for k in ctx.keywords if self.contains_any(k, self.phrases)]
        if not hit:
            return 0
        self.phrase = hit[0]
        return ctx.score_any(self.phrases) + ctx.score_any(["you", "your", "are"])

    def interaction(self, ctx):
        return Interaction([gesture("NO", amplitude=0.6), gesture("POINT", target=SPEAKER)],
                           f"Oh, no. You are the {getattr(self, 'phrase', 'cute')} one.", Emotion.JOYFUL)
