"""`rmdb bench speech`: word error rate and real-time factor on clips with transcripts."""

from __future__ import annotations

import re
import time
from pathlib import Path

from ..errors import RmdbError
from ..interaction.keywords import extract_keywords
from ..sensors.speech import SAMPLE_RATE_HZ, make_recognizer, read_pcm, recognize_pcm, word_error_rate


def _references(root: Path) -> list[tuple[Path, str]]:
    """(audio file, transcript) pairs of the pocketsphinx test clips in ../shared/data/speech."""
    out = []
    line = re.compile(r"^<s>\s*(.*?)\s*</s>\s*\((\S+)\)\s*$")
    for sub, listing in (("librivox", "transcription"), ("cards", "cards.transcription")):
        f = root / sub / listing
        if not f.exists():
            continue
        for row in f.read_text().splitlines():
            m = line.match(row.strip())
            if m and (root / sub / f"{m.group(2)}.wav").exists():
                out.append((root / sub / f"{m.group(2)}.wav", " ".join(m.group(1).split())))
    if (root / "goforward.raw").exists():
        out.append((root / "goforward.raw", "go forward ten meters"))
    return out


def run(data: str, backend: str = "pocketsphinx", vosk_model: str | None = None) -> dict:
    root = Path(data)
    pairs = _references(root)
    if not pairs:
        raise RmdbError(f"{root}: no clips with transcripts (librivox/transcription, cards/cards.transcription)")
    rec = make_recognizer(backend, vosk_model)
    clips, edits, words, audio_total, wall_total = [], 0, 0, 0.0, 0.0
    for path, ref in pairs:
        pcm = read_pcm(path)
        t0 = time.perf_counter()
        utts = recognize_pcm(rec, pcm)
        wall = time.perf_counter() - t0
        hyp = " ".join(u.text for u in utts)
        wer, dist, n = word_error_rate(ref, hyp)
        edits, words = edits + dist, words + n
        audio_s = len(pcm) / (2 * SAMPLE_RATE_HZ)
        audio_total, wall_total = audio_total + audio_s, wall_total + wall
        conf = {}
        for u in utts:
            conf.update(u.confidences)
        kw = extract_keywords(hyp, "en", conf)
        clips.append({"file": str(path.relative_to(root)), "reference": ref, "hypothesis": hyp, "wer": wer,
                      "utterance_end_s": [round(u.end_s, 3) for u in utts],
                      "keywords": dict(sorted(kw.items(), key=lambda kv: -kv[1])[:8]),
                      "audio_s": audio_s, "decode_s": wall})
    return {"backend": backend, "clips": clips, "wer": edits / words if words else None,
            "reference_words": words, "audio_s": audio_total,
            "real_time_factor": wall_total / audio_total if audio_total else None}
