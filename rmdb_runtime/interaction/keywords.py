"""Scored keywords of an utterance (thesis Table 5.1): content words score high, function
words low, the whole sentence is added as a low-priority keyword, and the recogniser's word
confidence scales each score, names (config `speech.names`) score 100. Stop-word lists are
files per language (`stopwords/<rules.language>.txt`, or `rules.stopwords_file`).
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

from ..errors import ConfigError

STOP_WORD_DIR = Path(__file__).resolve().parent / "stopwords"


@functools.lru_cache(maxsize=16)
def load_stop_words(language: str = "en", path: str | None = None) -> frozenset[str]:
    """Function words of `language` from `stopwords/<language>.txt` (or a file of one's own,
    `rules.stopwords_file`): one word per line, '#' comments."""
    f = Path(path) if path else STOP_WORD_DIR / f"{language}.txt"
    if not f.is_file():
        known = ", ".join(sorted(p.stem for p in STOP_WORD_DIR.glob("*.txt")))
        raise ConfigError(f"rules.language {language!r}: no stop-word list at {f} (shipped: {known}; "
                          "or set rules.stopwords_file)")
    words = set()
    for line in f.read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip().lower()
        if line:
            words.add(line)
    return frozenset(words)


NAME_SCORE = 100.0       # Table 5.1: the speaker's name is the primary keyword
CONTENT_SCORE = 80.0
FUNCTION_SCORE = 30.0
SENTENCE_SCORE = 10.0
_WORD = re.compile(r"[A-Za-z][A-Za-z'\-]*")


def extract_keywords(sentence: str, language: str = "en",
                     confidences: dict[str, float] | None = None,
                     names: frozenset[str] | set[str] | None = None,
                     stopwords_file: str | None = None) -> dict[str, float]:
    """{keyword: score 0-100}. Names score highest (Table 5.1), content words high, function
    words low (appendix C rules still match "you", "what", "name"); the sentence itself scores
    lowest. A recogniser's word confidence (0-1) scales each word's score."""
    stop = load_stop_words(language, stopwords_file)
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
