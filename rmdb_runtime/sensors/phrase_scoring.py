"""Which of the rules' phrases an utterance may have been, for forced scoring (Whisper).

Whisper's free decode of a synthetic or noisy voice often mis-hears a phrase a rule listens
for as words that sound alike ("who are you" -> "thank you", "this is Kondo" -> "visit can
go"). The recogniser then scores a few of the declared phrases against the audio itself
(whisper_recognizer.py). Scoring all of them costs one decoder pass each, so the few are
chosen here, cheaply, by how they sound: the phone edit distance between a phrase and the
whole free reading, per phone of the phrase. Whole: a phrase must account for everything
heard, since the scores per token that then decide say nothing about the audio a short
phrase leaves out ("hello" scores well on "How old are you?", read "hello do not you", and
"bathroom" on "The train to Boston leaves at noon.", read "welcome to the room"); a
visitor's lead-in ("excuse me") costs its phones.

Phones: ArpaBet without stress, from the CMU dictionary pocketsphinx ships, and for a word
it lacks (names) from espeak-ng's grapheme-to-phoneme step (pronounce.py). Pure apart from
reading the dictionary once.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import NamedTuple, Sequence

@functools.lru_cache(maxsize=1)
def cmu_dictionary() -> dict[str, tuple[str, ...]]:
    """{word: its first pronunciation} from pocketsphinx's CMU dictionary ({} without pocketsphinx)."""
    try:
        import pocketsphinx
    except ImportError:
        return {}
    path = Path(pocketsphinx.get_model_path()) / "en-us" / "cmudict-en-us.dict"
    out: dict[str, tuple[str, ...]] = {}
    if not path.is_file():
        return out
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        word, _, phones = line.partition(" ")
        if word and "(" not in word and word not in out:
            out[word] = tuple(phones.split())
    return out


@functools.lru_cache(maxsize=65536)
def word_phones(word: str) -> tuple[str, ...]:
    """ArpaBet phones of one normalised word (its letters when no pronunciation can be made)."""
    from .pronounce import PronunciationError, g2p

    known = cmu_dictionary().get(word)
    if known:
        return tuple(p.rstrip("012") for p in known)
    try:
        made = g2p(word)
    except PronunciationError:
        made = ""
    return tuple(made.split()) if made else tuple(word.upper())


def phones(words: Sequence[str]) -> tuple[str, ...]:
    return tuple(p for w in words for p in word_phones(w))


def edit_distance(target: Sequence[str], heard: Sequence[str]) -> int:
    """Levenshtein distance: insertions, deletions and substitutions turning `heard` into `target`."""
    prev = list(range(len(heard) + 1))
    for i, x in enumerate(target, start=1):
        cur = [i]
        for j, y in enumerate(heard, start=1):
            cur.append(min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (x != y)))
        prev = cur
    return prev[-1]


def sound_distance(phrase: Sequence[str], heard: Sequence[str]) -> float:
    """0 (sounds the same) .. 1 (or farther): phone edits between `phrase` and the whole of
    the `heard` words' phones, per phone of the phrase, at most 1."""
    target = phones(phrase)
    if not target:
        return 1.0
    return min(1.0, edit_distance(target, phones(heard)) / len(target))


def nearest_phrases(heard: Sequence[str], phrases: Sequence[Sequence[str]], k: int,
                    max_distance: float = 1.0) -> list[tuple[float, tuple[str, ...]]]:
    """(sound distance, phrase) of the `k` phrases that sound most like the free reading
    `heard` and no farther than `max_distance` (ties: shorter first, then alphabetical)."""
    heard = tuple(heard)
    ranked = sorted((sound_distance(p, heard), len(p), tuple(p)) for p in {tuple(p) for p in phrases if p})
    return [(d, p) for d, _, p in ranked if d <= max_distance][:k]


class PhraseScores(NamedTuple):
    """Forced scoring of one utterance: mean log-probability per token given the audio and
    given silence (the decoder's prior: what it writes when nothing is said), of the free
    reading and of each phrase scored (phrase, given audio, given silence, sound distance)."""

    free: tuple[float, float]
    phrases: tuple[tuple[str, float, float, float], ...]


def choose(scores, prior_weight: float, max_distance: float = 1.0) -> tuple[str, float]:
    """(the phrase that best explains the audio, its likelihood per token relative to the
    free reading's, capped at 1). Each text's score is log p(text | audio) - prior_weight x
    log p(text | silence): with weight 0 plain likelihood, which favours what Whisper writes
    anyway ("Thank you." for a short unclear question); with 1 the pointwise mutual
    information, which favours rare wordings; the weight is chosen by cross-validation.
    Only phrases no farther in sound than `max_distance` compete. `scores`: a PhraseScores
    or its JSON form (lists)."""
    (free_audio, free_prior), phrases = scores
    phrases = [p for p in phrases if p[3] <= max_distance]
    if not phrases:
        return "", 0.0
    best = max(phrases, key=lambda p: p[1] - prior_weight * p[2])
    gain = (best[1] - prior_weight * best[2]) - (free_audio - prior_weight * free_prior)
    return best[0], math.exp(min(0.0, gain))
