"""`rmdb bench recogniser-latency`: how long after the end of speech the recogniser hands an
utterance over, against the utterance's length; the fit latency = base_s + per_speech_s x
length is what the virtual clock charges (`speech.virtual_latency`).

The utterances are espeak-ng sentences of 1 to 14 words (0.4-5 s), made at run time in two
voices, each trimmed to its voiced samples, shuffled and separated by GAP_S of a
microphone's noise floor, fed in the microphone's 0.1 s blocks through the endpointer.
Latency is taken as the daemon takes it (daemon/app.py `_on_utterance`): from the
endpointer's end-of-speech mark to the utterance; the latency from the clip's last voiced
sample is kept beside it (the mark falls ~0.2 s before espeak-ng's quiet last phoneme ends).

Two measures per model:
  cpu    (always; the fit) stream time fed after the mark (the endpointer's silence window
         and the block) + the CPU time of the call that returned the utterance, in this
         process: the latency a robot whose recogniser has a core has, which other
         processes on a shared machine do not inflate (the virtual clock charges CPU time
         the same way)
  live   (--live) the daemon's path on the real clock: a file microphone played in real time
         (sensors/listener.SpeechListener), pocketsphinx in its own process
         (sensors/recognizer_process), arrival wall time minus the mark: what this machine
         shows now, load included

Models:
  pocketsphinx            speech.streaming false (the default): each utterance decoded whole
                          after its end mark
  pocketsphinx-streaming  speech.streaming true: decoded block by block while it is spoken
  whisper                 the daemon's whisper backend (sensors/whisper_recognizer: tiny.en,
                          its shipped decoding, one thread), each endpointed utterance decoded
                          whole; the speculative decode is off here (its CPU time is spent
                          before the mark, which this fit does not see)
Both listen with the shipped rules' vocabulary (as the daemon does).
"""

from __future__ import annotations

import asyncio
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from ..errors import RmdbError
from ..sensors.speech import SAMPLE_RATE_HZ, Utterance, read_pcm

MODELS = ("pocketsphinx", "pocketsphinx-streaming", "whisper")
GAP_S = 3.0                 # between utterances: longer than any decode seen, so none waits for another
NOISE_FLOOR = 2.0           # a microphone's noise (16-bit units), as speech_bench.LIVE_DITHER
VOICED_LEVEL = 300.0        # |sample| above this is voice (espeak-ng's silence is digital zero)
VOICES = (("en-us", 160), ("en-gb+f2", 140))    # (espeak-ng voice, words per minute)
SENTENCES = (
    "hello",
    "good morning",
    "where is it",
    "what is your name",
    "where is the exit please",
    "can you show me the elevator",
    "I would like to go to the reception desk",
    "my name is kondo and I am looking for the bathroom",
    "could you tell me where the elevator is on this floor",
    "excuse me I came here for a meeting with the professor today",
    "thank you very much for showing me the way to the reception desk",
    "I am sorry but I do not understand where the exit of this building is",
)
PLAY_SLACK_S = 2.0          # after the recording ends: the last decode finishes
WHISPER_THREADS = 1         # its process time is then its latency on a core of its own


def espeak_clip(text: str, voice: str, wpm: int) -> np.ndarray:
    """`text` spoken by espeak-ng, 16 kHz, trimmed to its voiced samples."""
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / "espeak.wav"
        subprocess.run(["espeak-ng", "-w", str(raw), "-v", voice, "-s", str(wpm), "--", text],
                       capture_output=True, check=True, timeout=30)
        x = np.frombuffer(read_pcm(raw), dtype="<i2").astype(np.float64)
    voiced = np.flatnonzero(np.abs(x) > VOICED_LEVEL)
    if not voiced.size:
        raise RmdbError(f"espeak-ng said nothing for {text!r} ({voice})")
    return x[voiced[0]:voiced[-1] + 1]


def recording(clips: list[np.ndarray], gap_s: float = GAP_S, seed: int = 0) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """The clips one after another with gaps of noise floor, and each clip's (start_s, end_s)."""
    rng = np.random.default_rng(seed)
    gap = int(gap_s * SAMPLE_RATE_HZ)
    parts, spans, n = [np.zeros(gap)], [], gap
    for c in clips:
        spans.append((n / SAMPLE_RATE_HZ, (n + len(c)) / SAMPLE_RATE_HZ))
        parts += [c, np.zeros(gap)]
        n += len(c) + gap
    x = np.concatenate(parts)
    return x + rng.standard_normal(len(x)) * NOISE_FLOOR, spans


def write_wav(x: np.ndarray, path: Path) -> Path:
    from ..atomic import atomic_open
    from .speech_bench import wav_bytes

    with atomic_open(path, "wb") as fh:
        fh.write(wav_bytes(x, SAMPLE_RATE_HZ))
    return path


def make_model_recognizer(model: str, vocabulary=None, own_process: bool = False):
    """The recogniser of `model` (whisper: see the docstring); pocketsphinx in a process of
    its own as the daemon runs it when `own_process`."""
    from ..sensors.backends import make_recognizer
    from ..sensors.language_model import BiasSettings

    if model == "whisper":
        from ..sensors.whisper_recognizer import WhisperSettings

        rec = make_recognizer("whisper", whisper=WhisperSettings(cpu_threads=WHISPER_THREADS))
        if vocabulary is not None:
            rec.set_vocabulary(vocabulary)
        return rec

    streaming = model == "pocketsphinx-streaming"
    if own_process:
        from ..sensors.recognizer_process import ProcessRecognizer

        return ProcessRecognizer("pocketsphinx", None, None, BiasSettings(), streaming)
    rec = make_recognizer("pocketsphinx", bias=BiasSettings(), streaming=streaming)
    if vocabulary is not None:
        rec.set_vocabulary(vocabulary)
    return rec


def listen(recognizer, wav: Path, vocabulary, duration_s: float) -> list[tuple[Utterance, float]]:
    """(utterance, latency after its end mark) for `wav` played in real time through the
    daemon's listener, the latency as the daemon measures it."""
    from ..sensors.listener import SpeechListener

    heard: list[tuple[Utterance, float]] = []
    listener = SpeechListener(recognizer, lambda u, t0: heard.append((u, time.monotonic() - (t0 + u.end_s))),
                              device=f"file:{wav}")
    if vocabulary is not None:
        listener.set_vocabulary(vocabulary)

    async def main():
        await asyncio.wait_for(listener.run(), duration_s + PLAY_SLACK_S + 60.0)

    asyncio.run(main())
    return heard


def cpu_latencies(recognizer, pcm: bytes) -> list[tuple[Utterance, float]]:
    """(utterance, latency after its end mark) with the decode's CPU time (module docstring)."""
    from .speech_bench import stream_clip

    utts, lat = stream_clip(recognizer, pcm, clock=time.process_time)
    return list(zip(utts, lat))


def match(heard: list[tuple[Utterance, float]], spans) -> list[dict]:
    """Per clip, the last utterance whose end mark falls in it or its gap (the hand-over after
    the end of speech), with both latencies; a clip nothing was heard of has heard None."""
    rows = []
    for i, (start_s, end_s) in enumerate(spans):
        nxt = spans[i + 1][0] if i + 1 < len(spans) else float("inf")
        got = [(u, lat) for u, lat in heard if start_s - 0.5 <= u.end_s < nxt]
        if not got:
            rows.append({"clip": i, "speech_s": end_s - start_s, "heard": None})
            continue
        u, lat = got[-1]
        rows.append({"clip": i, "speech_s": end_s - start_s, "heard": u.text, "pieces": len(got),
                     "mark_end_s": u.end_s - end_s, "latency_s": lat,
                     "from_voice_end_s": lat + (u.end_s - end_s)})
    return rows


def summary(rows: list[dict]) -> dict:
    return {"fit": fit(rows), "fit_from_voice_end": fit(rows, "from_voice_end_s"),
            "heard": sum(r["heard"] is not None for r in rows), "utterances": len(rows)}


def fit(rows: list[dict], key: str = "latency_s") -> dict:
    """Least squares latency = base_s + per_speech_s x speech_s, with its residual SD."""
    pts = [(r["speech_s"], r[key]) for r in rows if r.get("heard") is not None]
    if len(pts) < 3:
        raise RmdbError(f"recogniser latency: only {len(pts)} utterances heard, too few to fit")
    x, y = np.array(pts).T
    b, a = np.polyfit(x, y, 1)
    resid = y - (a + b * x)
    return {"base_s": float(a), "per_speech_s": float(b), "n": len(pts),
            "residual_sd_s": float(resid.std(ddof=2)) if len(pts) > 2 else 0.0,
            "r2": float(1 - resid.var() / y.var()) if y.var() > 0 else None}


def measure(model: str, workdir: Path, vocabulary, repeats: int = 1, seed: int = 0, live: bool = False) -> dict:
    """One model: every sentence in every voice, `repeats` times in shuffled order."""
    rng = np.random.default_rng(seed)
    base = [espeak_clip(s, v, wpm) for v, wpm in VOICES for s in SENTENCES]
    order = [int(k) for _ in range(repeats) for k in rng.permutation(len(base))]
    x, spans = recording([base[k] for k in order], seed=seed)
    wav = write_wav(x, workdir / f"{model}.wav")
    vocab = vocabulary
    out = {"model": model, "audio_s": len(x) / SAMPLE_RATE_HZ,
           "sentences": [{"text": SENTENCES[k % len(SENTENCES)], "voice": VOICES[k // len(SENTENCES)][0]}
                         for k in order]}
    runs = {"cpu": lambda rec: cpu_latencies(rec, read_pcm(wav))}
    if live:
        runs["live"] = lambda rec: listen(rec, wav, vocab, len(x) / SAMPLE_RATE_HZ)
    for name, run_one in runs.items():
        rec = make_model_recognizer(model, vocab, own_process=name == "live")
        try:
            rows = match(run_one(rec), spans)
        finally:
            if hasattr(rec, "close"):
                rec.close()
        out[name] = {**summary(rows), "rows": rows}
    return out


def run(models=MODELS, workdir: str | None = None, repeats: int = 1, seed: int = 0, live: bool = False) -> dict:
    """The report: per model the measurements and the fits, and the config lines to use the
    CPU-time fit."""
    import os

    from ..interaction.rules import RuleSet
    from ..interaction.vocabulary import build_vocabulary
    from .speech_bench import BENCH_LOCATIONS, BENCH_NAMES, RULE_IMPORT_BUDGET_S, RULES_DIR

    for m in models:
        if m not in MODELS:
            raise RmdbError(f"bench recogniser-latency: unknown model {m!r}; one of {', '.join(MODELS)}")
    ruleset = RuleSet(RULES_DIR, import_budget_s=RULE_IMPORT_BUDGET_S)
    vocabulary = build_vocabulary(ruleset.rules(), BENCH_LOCATIONS, BENCH_NAMES)
    out = {"load_average": list(os.getloadavg()), "gap_s": GAP_S, "voices": [list(v) for v in VOICES],
           "repeats": repeats, "seed": seed, "models": {}}
    with tempfile.TemporaryDirectory(prefix="rmdb-latency-") as tmp:
        d = Path(workdir) if workdir else Path(tmp)
        d.mkdir(parents=True, exist_ok=True)
        for m in models:
            res = measure(m, d, vocabulary, repeats, seed, live)
            res["config"] = {"speech": {"virtual_latency": {k: round(res["cpu"]["fit"][k], 3)
                                                            for k in ("base_s", "per_speech_s")}}}
            out["models"][m] = res
    out["load_average_after"] = list(os.getloadavg())
    return out
