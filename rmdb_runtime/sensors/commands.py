"""`rmdb sense speech|faces` and `rmdb bench speech`: the sensors run once, for calibration on
site and for measurement."""

from __future__ import annotations

import re
import time
from pathlib import Path

from ..errors import RmdbError
from ..interaction.keywords import extract_keywords
from .speech import SAMPLE_RATE_HZ, make_recognizer, read_pcm, recognize_pcm, word_error_rate


def sense_speech(path: str, backend: str, vosk_model: str | None = None, language: str = "en",
                 names=None) -> dict:
    if backend == "text":
        raise RmdbError("--backend text recognises no audio; use pocketsphinx or vosk")
    rec = make_recognizer(backend, vosk_model)
    pcm = read_pcm(path)
    t0 = time.perf_counter()
    utts = recognize_pcm(rec, pcm)
    wall_s = time.perf_counter() - t0
    audio_s = len(pcm) / (2 * SAMPLE_RATE_HZ)
    return {
        "file": str(path), "backend": backend, "audio_s": audio_s, "decode_s": wall_s,
        "real_time_factor": wall_s / audio_s if audio_s else None,
        "utterances": [dict(u.as_dict(), keywords=extract_keywords(u.text, language, u.confidences, names))
                       for u in utts],
    }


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


def bench_speech(data: str, backend: str = "pocketsphinx", vosk_model: str | None = None) -> dict:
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


def sense_faces(source: str, camera_cfg) -> dict:
    """One detection on an image file, or on one frame of a camera / video."""
    import cv2

    from .camera import open_capture
    from .faces import CameraError, SpeakerDetector

    if not source.isdigit() and not Path(source).exists():
        raise RmdbError(f"{source}: no such image, video or camera")
    frame = cv2.imread(source) if not source.isdigit() else None
    if frame is None:
        try:
            cap = open_capture(source, camera_cfg.width_px, camera_cfg.height_px)
        except CameraError:
            raise RmdbError(f"{source}: neither a readable image nor a camera/video OpenCV can open") from None
        ok, frame = cap.read()
        cap.release()
        if not ok or frame is None:
            raise RmdbError(f"{source}: opened, but delivered no frame")
    result = SpeakerDetector(camera_cfg).detect(frame, 0.0).as_dict()
    result["source"] = source
    result["frame_px"] = [int(frame.shape[1]), int(frame.shape[0])]
    return result
