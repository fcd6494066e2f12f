"""Scored keywords of an utterance (thesis Table 5.1): content words score high, function
words low, the whole sentence is added as a low-priority keyword, and the recogniser's word
confidence scales each score. Stop-word lists are per language (config `rules.language`).

This is the interim extractor the control socket's `hear` command uses; the speech issue
refines the scoring (names, ASR confidences) behind the same call.
"""

from __future__ import annotations

import re

STOP_WORDS = {
    "en": set("""
        a an the and or but if of to in on at by for with from as is am are was were be been
        being do does did have has had i me my mine you your yours he him his she her it its we
        us our they them their this that these those there here what which who whom whose when
        where why how can could would should will shall may might must not no yes so than too
        very just please let's lets it's i'm you're don't isn't
    """.split()),
}
NAME_SCORE = 100.0       # Table 5.1: the speaker's name is the primary keyword
CONTENT_SCORE = 80.0
FUNCTION_SCORE = 30.0
SENTENCE_SCORE = 10.0
_WORD = re.compile(r"[A-Za-z][A-Za-z'\-]*")


def extract_keywords(sentence: str, language: str = "en",
                     confidences: dict[str, float] | None = None,
                     names: frozenset[str] | set[str] | None = None) -> dict[str, float]:
    """{keyword: score 0-100}. Names score highest (Table 5.1), content words high, function
    words low (appendix C rules still match "you", "what", "name"); the sentence itself scores
    lowest. A recogniser's word confidence (0-1) scales each word's score."""
    stop = STOP_WORDS.get(language, set())
    names = {n.lower() for n in names} if names else set()
    out: dict[str, float] = {}
    for raw in _WORD.findall(sentence):
        w = raw.lower().strip("'-")
        if not w:
            continue
        score = NAME_SCORE if w in names else FUNCTION_SCORE if w in stop else CONTENT_SCORE
        if confidences and w in confidences:
            score *= max(0.0, min(1.0, confidences[w]))
        out[w] = max(out.get(w, 0.0), score)
    text = " ".join(sentence.split())
    if text and " " in text:
        out[text.lower()] = SENTENCE_SCORE
    return out
