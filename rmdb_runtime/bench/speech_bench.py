"""`rmdb bench speech`: word error rate, keyword recall, false keywords and the latency from
the end of speech to scored keywords, on clips listed in an index of `id|text|keyword` lines.

Data sets:
  --data DIR        a directory with `index.txt` (id: the audio file relative to DIR), or the
                    shared clips (../shared/data/speech: the shipped `speech_sets/shared.index`)
  --espeak DIR      clips synthesised from `speech_sets/espeak.sentences` in several espeak-ng
                    voices, speeds and pitches, clean and with noise and room reverberation
                    (CONDITIONS); written to DIR with their index, reused when present

Measures per clip set and per voice condition:
  keyword recall    share of expected keywords (index column 3) among the scored keywords
  false keywords    share of sentences no rule listens for (empty column 3) whose hypothesis
                    has a keyword some rule listens for (no function word) that the spoken
                    sentence does not contain
  latency           end of speech (the endpointer's mark) to scored keywords, as on a live
                    stream fed in 0.1 s blocks in real time: a block is handled when it has
                    arrived and the recogniser is done with the ones before (so a decode that
                    outlasts a block, speculative ones included, delays what follows), plus the
                    wall time of scoring

  false rules       share of those sentences a shipped rule answers (not the fallback)

`--tune` chooses the keyword confidence threshold by cross-validation: for each voice fold,
the threshold that does best on the other folds (recall - 2 x false rules) is scored on it.
With `--grid`, each grid entry (decoding settings: whisper's prompt and window, the VAD
window, speculation) decodes every clip too, and the cross-validation chooses among the
entries as well. The language model's bias (`--phrase-weight`, `--general-share`) is set per run.
"""

from __future__ import annotations

import asyncio
import io
import subprocess
import tempfile
import time
import wave
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import RmdbError
from ..interaction.keywords import extract_keywords, load_stop_words, normalize
from ..interaction.rules import RuleSet
from ..interaction.vocabulary import build_vocabulary
from ..sensors.language_model import BiasSettings
from ..sensors.backends import make_recognizer
from ..sensors.speech import SAMPLE_RATE_HZ, EndpointConfig, read_pcm, word_error_rate
from ..sensors.whisper_recognizer import WhisperSettings

SETS = Path(__file__).resolve().parent / "speech_sets"
SHARED_INDEX = SETS / "shared.index"
ESPEAK_SENTENCES = SETS / "espeak.sentences"
BLOCK_S = 0.1
RULES_DIR = Path(__file__).resolve().parents[2] / "rules"
BENCH_LOCATIONS = ("bathroom", "exit", "reception", "elevator")
RULE_IMPORT_BUDGET_S = 60.0   # a loaded machine once took over the daemon's 2 s to import a rule file
BENCH_NAMES = ("Kondo",)      # a name configured (speech.names) or learned before it is heard


@dataclass(frozen=True)
class Condition:
    """One way of saying the sentences: an espeak-ng voice, speed, pitch, and the room."""

    name: str
    voice: str
    wpm: int
    pitch: int
    snr_db: float | None = None     # white noise at this signal-to-noise ratio
    rt60_s: float | None = None     # synthetic room reverberation time
    fold: int = 0                   # cross-validation fold (one voice family per fold)


CONDITIONS = (
    Condition("us_clean", "en-us", 160, 50, fold=0),
    Condition("us_f_fast_noisy", "en-us+f3", 190, 65, 15.0, 0.3, fold=0),
    Condition("gb_f_clean", "en-gb+f2", 140, 70, fold=1),
    Condition("gb_m_noisy_reverb", "en-gb+m3", 170, 40, 12.0, 0.5, fold=1),
    Condition("scotland_slow", "en-gb-scotland", 130, 45, fold=2),
    Condition("rp_reverb", "en-gb-x-rp+f4", 175, 60, None, 0.6, fold=2),
    Condition("caribbean_noisy", "en-029", 155, 55, 15.0, None, fold=3),
    Condition("nyc_m_fast", "en-us-nyc+m2", 185, 35, 20.0, 0.3, fold=3),
)


@dataclass(frozen=True)
class Clip:
    id: str
    path: Path
    text: str
    keywords: tuple[str, ...]
    condition: str = ""
    fold: int = 0


def read_index(path: Path, root: Path, condition: str = "", fold: int = 0,
               need_audio: bool = True) -> list[Clip]:
    """`id|text|keyword` lines ('#' comments); each id an audio file under `root`."""
    clips = []
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        parts = line.split("|")
        if len(parts) != 3 or not parts[0].strip() or not parts[1].strip():
            raise RmdbError(f"{path}:{n}: expected id|text|keyword (keyword may be empty), got {line!r}")
        cid, text, kw = (p.strip() for p in parts)
        audio = root / cid
        if need_audio and not audio.is_file():
            raise RmdbError(f"{path}:{n}: no audio file {audio}")
        clips.append(Clip(cid, audio, text, tuple(normalize(kw).split()), condition, fold))
    return clips


# ---- synthesis ------------------------------------------------------------------------------
def room_impulse(rt60_s: float, rate_hz: int, rng: np.random.Generator) -> np.ndarray:
    """A synthetic room: the direct sound, then noise decaying by 60 dB over `rt60_s`."""
    n = int(rt60_s * rate_hz)
    t = np.arange(n) / rate_hz
    tail = rng.standard_normal(n) * 10 ** (-3.0 * t / rt60_s) * 0.3
    tail[: int(0.003 * rate_hz)] = 0.0          # the first reflection after ~1 m of travel
    tail[0] = 1.0
    return tail / np.sqrt(np.sum(tail ** 2))


def degrade(x: np.ndarray, rate_hz: int, snr_db: float | None, rt60_s: float | None,
            seed: int) -> np.ndarray:
    """Speech `x` (float) in a reverberant room and/or with white noise at `snr_db`."""
    from scipy.signal import fftconvolve

    rng = np.random.default_rng(seed)
    y = x.astype(np.float64)
    if rt60_s:
        y = fftconvolve(y, room_impulse(rt60_s, rate_hz, rng))[: len(y) + int(rt60_s * rate_hz)]
        y *= np.sqrt(np.mean(x.astype(np.float64) ** 2) / max(1e-9, np.mean(y ** 2)))
    if snr_db is not None:
        p = np.mean(y[np.abs(y) > 0.05 * np.abs(y).max()] ** 2)
        y = y + rng.standard_normal(len(y)) * np.sqrt(p / 10 ** (snr_db / 10))
    return y


def wav_bytes(x: np.ndarray, rate_hz: int) -> bytes:
    """`x` (16-bit sample values, clipped) as a mono WAV file's bytes."""
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate_hz)
        w.writeframes(np.clip(np.round(x), -32768, 32767).astype("<i2").tobytes())
    return buf.getvalue()


def synthesize_clips(out: Path, conditions=CONDITIONS, sentences: Path = ESPEAK_SENTENCES) -> list[Clip]:
    """espeak-ng clips of `sentences` per condition under out/<condition>/, with an
    index.txt each; existing clips are kept."""
    from ..atomic import atomic_open

    base = read_index(sentences, out, need_audio=False)
    clips = []
    for ci, c in enumerate(conditions):
        d = out / c.name
        d.mkdir(parents=True, exist_ok=True)
        rows = []
        for si, s in enumerate(base):
            wav = d / f"{s.id}.wav"
            if not wav.is_file():
                with tempfile.TemporaryDirectory() as tmp:
                    raw = Path(tmp) / "espeak.wav"
                    subprocess.run(["espeak-ng", "-w", str(raw), "-v", c.voice, "-s", str(c.wpm),
                                    "-p", str(c.pitch), "--", s.text], capture_output=True, check=True, timeout=30)
                    with wave.open(str(raw), "rb") as w:
                        rate = w.getframerate()
                        x = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").astype(np.float64)
                pad = np.zeros(int(0.5 * rate))
                x = np.concatenate([pad, x, pad])
                if c.snr_db is not None or c.rt60_s is not None:
                    x = degrade(x, rate, c.snr_db, c.rt60_s, seed=1000 * ci + si)
                with atomic_open(wav, "wb") as fh:
                    fh.write(wav_bytes(x, rate))
            rows.append(f"{s.id}.wav|{s.text}|{' '.join(s.keywords)}")
        with atomic_open(d / "index.txt", "w") as fh:
            fh.write("\n".join(rows) + "\n")
        clips += read_index(d / "index.txt", d, c.name, c.fold)
    return clips


# ---- measuring ------------------------------------------------------------------------------
def stream_clip(rec, pcm: bytes, clock=time.perf_counter) -> tuple[list, list[float]]:
    """Utterances of `pcm` fed in BLOCK_S blocks, and per utterance the latency a live
    stream would see: a block is handled once it has arrived (stream time) and the
    recogniser has finished the blocks before; its utterances are out when it is done
    (`clock`: wall time, or time.process_time for the CPU time, which other processes do not
    inflate)."""
    step = int(BLOCK_S * SAMPLE_RATE_HZ) * 2
    rec.reset()
    utts, lat = [], []
    fed_s = 0.0
    free_s = 0.0      # stream time at which the recogniser is done with what it was given
    for k in range(0, len(pcm) + step, step):
        block = pcm[k:k + step]
        t0 = clock()
        if block:
            fed_s += len(block) / (2 * SAMPLE_RATE_HZ)
            got = rec.accept(block)
        else:
            got = rec.finish()
        free_s = max(free_s, fed_s) + clock() - t0
        for u in got:
            utts.append(u)
            lat.append(max(0.0, free_s - u.end_s))
    return utts, lat


def decode_clips(clips: list[Clip], rec) -> list[dict]:
    """Each clip streamed through `rec`: hypothesis, word confidences, latencies."""
    rows = []
    for c in clips:
        pcm = read_pcm(c.path)
        t0 = time.perf_counter()
        utts, lat = stream_clip(rec, pcm)
        conf: dict[str, float] = {}
        for u in utts:
            for w, v in u.confidences.items():
                conf[w] = max(conf.get(w, 0.0), v)
        rows.append({"id": c.id, "condition": c.condition, "fold": c.fold, "reference": c.text,
                     "hypothesis": " ".join(u.text for u in utts), "confidences": conf,
                     "readings": [(u.lm_text or u.text if u.phrase_scores else u.text, u.confidences,
                                   u.phrase_text, u.phrase_agreement, u.phrase_scores) for u in utts],
                     "expected": list(c.keywords), "decode_latency_s": lat,
                     "decode_s": time.perf_counter() - t0, "audio_s": len(pcm) / (2 * SAMPLE_RATE_HZ)})
    return rows


def score_rows(rows: list[dict], vocabulary, rules, min_confidence: float = 0.0,
               language: str = "en") -> list[dict]:
    """Keywords of each decoded clip (Table 5.1 scoring), what was found and falsely heard,
    and which rule would answer (a fresh conversation; None: the fallback)."""
    from ..interaction.rules import Context, Snapshot, rule_name, select

    stop = load_stop_words(language)
    listened = (vocabulary.words | vocabulary.names) - stop
    places = dict.fromkeys(BENCH_LOCATIONS, (0.0, 1.0, 1.0))
    out = []
    for r in rows:
        t1 = time.perf_counter()
        kw = extract_keywords(r["hypothesis"], language, r["confidences"], vocabulary.names,
                              known=vocabulary.words, min_confidence=min_confidence)
        score_s = time.perf_counter() - t1
        ref_words = set(normalize(r["reference"]).split())
        choice = select(rules, Context("utterance", kw, r["hypothesis"], None, (), 0.0, Snapshot({}), places))
        wer, dist, n = word_error_rate(normalize(r["reference"]), normalize(r["hypothesis"]))
        out.append(dict(r, found=[k for k in r["expected"] if kw.get(k, 0.0) > 0],
                        false=sorted(w for w in kw if " " not in w and w in listened and w not in ref_words),
                        rule=rule_name(choice.rule) if choice and choice.rule else None,
                        wer=wer, edits=dist, words=n,
                        latency_s=[x + score_s for x in r["decode_latency_s"]]))
    return out


def summarize(rows: list[dict]) -> dict:
    expected = sum(len(r["expected"]) for r in rows)
    found = sum(len(r["found"]) for r in rows)
    quiet = [r for r in rows if not r["expected"]]
    asked = [r for r in rows if r["expected"]]
    lat = sorted(x for r in rows for x in r["latency_s"])
    words = sum(r["words"] for r in rows)
    audio = sum(r["audio_s"] for r in rows)
    return {"clips": len(rows),
            "keyword_recall": found / expected if expected else None, "expected_keywords": expected,
            "false_keyword_rate": (sum(bool(r["false"]) for r in quiet) / len(quiet)) if quiet else None,
            "false_rule_rate": (sum(r["rule"] is not None for r in quiet) / len(quiet)) if quiet else None,
            # a question heard with a listened-for word it did not say: answered by the wrong rule
            "wrong_keyword_rate": (sum(bool(r["false"]) for r in asked) / len(asked)) if asked else None,
            "unlistened_sentences": len(quiet),
            "wer": sum(r["edits"] for r in rows) / words if words else None,
            "latency_p50_s": lat[len(lat) // 2] if lat else None,
            "latency_p95_s": lat[min(len(lat) - 1, int(0.95 * len(lat)))] if lat else None,
            "real_time_factor": sum(r["decode_s"] for r in rows) / audio if audio else None}


def by_condition(rows: list[dict]) -> dict:
    return {name or "shared": summarize([r for r in rows if r["condition"] == name])
            for name in sorted({r["condition"] for r in rows})}


@dataclass(frozen=True)
class Decoding:
    """Everything that changes what the recogniser hears: one grid entry of `--tune --grid`."""

    backend: str = "pocketsphinx"
    vosk_model: str | None = None
    bias: BiasSettings = BiasSettings()
    endpoint: EndpointConfig = EndpointConfig()
    whisper: WhisperSettings = WhisperSettings()

    def label(self) -> str:
        e, w = self.endpoint, self.whisper
        out = f"{self.backend} vad={e.window_s}/{e.ratio} speculate={e.speculate_s}"
        if self.backend == "whisper":
            out += (f" prompt={w.prompt} window={w.window_min_frames}:{w.window_pad_frames} beam={w.beam_size}"
                    f" phrases={w.phrase_candidates}")
        return out


GRID_KEYS = {"prompt": ("whisper", "prompt", str), "beam": ("whisper", "beam_size", int),
             "window_min": ("whisper", "window_min_frames", int), "window_pad": ("whisper", "window_pad_frames", int),
             "speech_prob": ("whisper", "min_speech_prob", float),
             "phrases": ("whisper", "phrase_candidates", int),
             "vad_window": ("endpoint", "window_s", float), "vad_ratio": ("endpoint", "ratio", float),
             "speculate": ("endpoint", "speculate_s", float)}


def grid_entry(spec: str, base: Decoding) -> Decoding:
    """`base` with a grid entry's `key=value,...` (GRID_KEYS) applied."""
    parts: dict[str, dict] = {"whisper": {}, "endpoint": {}}
    for item in filter(None, (x.strip() for x in spec.split(","))):
        key, _, value = item.partition("=")
        if key not in GRID_KEYS or not value:
            raise RmdbError(f"bench speech --grid {spec!r}: {item!r} is not key=value with a key of "
                            f"{', '.join(GRID_KEYS)}")
        part, attr, kind = GRID_KEYS[key]
        try:
            parts[part][attr] = kind(value)
        except ValueError:
            raise RmdbError(f"bench speech --grid {spec!r}: {key} needs a {kind.__name__}, got {value!r}") from None
    return replace(base, whisper=replace(base.whisper, **parts["whisper"]),
                   endpoint=replace(base.endpoint, **parts["endpoint"]))


def make_bench_recognizer(d: Decoding, vocabulary):
    rec = make_recognizer(d.backend, d.vosk_model, d.endpoint, bias=d.bias, whisper=d.whisper)
    if vocabulary is not None:
        rec.set_vocabulary(vocabulary)
    return rec


def _decode_condition(args) -> list[dict]:
    clips, decoding, vocabulary = args
    return decode_clips(clips, make_bench_recognizer(decoding, vocabulary))


def decode_parallel(clips: list[Clip], decoding: Decoding, vocabulary, jobs: int) -> list[dict]:
    """decode_clips with one recogniser per worker process, clips split by condition."""
    if jobs <= 1:
        return decode_clips(clips, make_bench_recognizer(decoding, vocabulary))
    from concurrent.futures import ProcessPoolExecutor

    groups = [[c for c in clips if c.condition == name] for name in dict.fromkeys(c.condition for c in clips)]
    with ProcessPoolExecutor(jobs) as pool:
        parts = pool.map(_decode_condition, [(g, decoding, vocabulary) for g in groups])
        return [r for part in parts for r in part]


NEVER_KEEP = 2.0   # an agreement threshold no reading reaches: the language model's reading only


def with_agreement(rows: list[dict], min_agreement) -> list[dict]:
    """The rows as the recogniser would have read them with this `min_agreement`
    (sensors/phrase_grammar.py), or for whisper's forced scoring this (prior weight,
    minimum likelihood, greatest sound distance) (sensors/phrase_scoring.py): decoded once
    with the phrase reading (whisper: the phrases' scores) recorded, not kept."""
    from ..sensors.phrase_scoring import choose

    out = []
    for r in rows:
        texts, conf = [], {}
        for text, c, phrase, agree, scores in r["readings"]:
            if scores and isinstance(min_agreement, tuple):
                (phrase, agree), min_agreement_now = choose(scores, min_agreement[0], min_agreement[2]), min_agreement[1]
            else:
                min_agreement_now = min_agreement[1] if isinstance(min_agreement, tuple) else min_agreement
            if phrase and agree is not None and agree >= min_agreement_now:
                text, c = phrase, dict.fromkeys(phrase.split(), agree)
            texts.append(text)
            for w, v in c.items():
                conf[w] = max(conf.get(w, 0.0), v)
        out.append(dict(r, hypothesis=" ".join(texts), confidences=conf))
    return out


CONFIDENCE_GRID = (0.0, 0.1, 0.2, 0.3, 0.5)
AGREEMENT_GRID = (NEVER_KEEP, 1.0, 0.75, 0.5, 0.3, 0.0)
# whisper's forced scoring: (prior weight, the phrase's likelihood per token relative to the
# free reading's, the phrases' greatest sound distance) (sensors/phrase_scoring.choose)
LIKELIHOOD_GRID = (NEVER_KEEP,) + tuple((w, m, d) for w in (0.0, 0.25, 0.5, 1.0) for m in (0.7, 0.5, 0.4, 0.3)
                                        for d in (0.4, 0.6, 0.8))
FALSE_RULE_COST = 2.0   # tuning objective: recall - 2 x false-rule rate - 1 x wrong-keyword rate
# a phrase forced onto a question it is not ("hello i do not want to go on" -> "how do i find
# the information") answers the wrong rule: at least as bad as missing the question's keyword
WRONG_KEYWORD_COST = 1.0


def objective(s: dict) -> float:
    return ((s["keyword_recall"] or 0.0) - FALSE_RULE_COST * (s["false_rule_rate"] or 0.0)
            - WRONG_KEYWORD_COST * (s.get("wrong_keyword_rate") or 0.0))


def cross_validate(decoded: dict[str, list[dict]], vocabulary, rules, agreements=(NEVER_KEEP,)) -> list[dict]:
    """Leave one voice fold out: the (decoding, phrase agreement, minimum confidence) best
    on the other folds, scored on it (per condition too). `decoded`: the rows of each
    decoding (grid entry) by label. The shared real clips (fold -1) are never tuned on:
    they are scored with the setting best on all the voice folds."""
    grid = [(d, a, m) for d in decoded for a in agreements for m in CONFIDENCE_GRID]
    scored = {(d, a, m): score_rows(with_agreement(decoded[d], a), vocabulary, rules, m) for d, a, m in grid}
    out = []
    for f in sorted({r["fold"] for rows in decoded.values() for r in rows}):
        def train(key, f=f):
            return objective(summarize([r for r in scored[key] if r["fold"] not in (f, -1)]))
        best = max(grid, key=train)
        held = [r for r in scored[best] if r["fold"] == f]
        out.append({"held_out_fold": f, "conditions": sorted({r["condition"] for r in held}),
                    "tuned_on_folds": sorted({r["fold"] for r in scored[best]} - {f, -1}),
                    "decoding": best[0], "min_agreement": None if best[1] == NEVER_KEEP else best[1],
                    "min_confidence": best[2], **summarize(held), "per_condition": by_condition(held)})
    return out


def run(data: str | None = None, backend: str = "pocketsphinx", vosk_model: str | None = None,
        espeak: str | None = None, general: bool = False, tune: bool = False,
        rules_dir: str | Path = RULES_DIR, phrase_weight: float = BiasSettings.phrase_weight,
        general_share: float = BiasSettings.general_share, min_confidence: float = 0.0,
        live_dir: str | None = None, phrase_grammar: bool = False, min_agreement: float = 0.5,
        jobs: int = 1, endpoint: EndpointConfig = EndpointConfig(), whisper: WhisperSettings = WhisperSettings(),
        grid: tuple[str, ...] = ()) -> dict:
    """The report (module docstring). `general`: the shipped general model, no vocabulary;
    `grid`: more decodings for --tune to choose among (grid_entry specs)."""
    clips: list[Clip] = []
    if data:
        root = Path(data)
        index = root / "index.txt"
        if not index.is_file() and (root / "librivox").is_dir():
            index = SHARED_INDEX
        if not index.is_file():
            raise RmdbError(f"{root}: no index.txt (id|text|keyword lines) and not the shared clips")
        clips += read_index(index, root, "", -1)   # fold -1: never used for tuning
    if espeak:
        clips += synthesize_clips(Path(espeak))
    if not clips:
        raise RmdbError("bench speech: give --data DIR and/or --espeak DIR")
    ruleset = RuleSet(rules_dir, import_budget_s=RULE_IMPORT_BUDGET_S)
    if ruleset.errors:   # a bench on part of the rules would measure another vocabulary
        raise RmdbError("bench speech: rule files did not load: " + "; ".join(ruleset.errors.values()))
    rules = ruleset.rules()
    vocabulary = build_vocabulary(rules, BENCH_LOCATIONS, BENCH_NAMES)
    report = {"backend": backend, "model": "general" if general else "rules vocabulary",
              "vocabulary": {"words": len(vocabulary.words), "phrases": len(vocabulary.phrases),
                             "names": sorted(vocabulary.names)}}
    # the phrase reading is recorded, never kept, while decoding; each agreement threshold is
    # then applied afterwards (with_agreement), so one decoding pass serves the whole grid
    bias = BiasSettings(phrase_weight, general_share, phrase_grammar=phrase_grammar, min_agreement=NEVER_KEEP)
    forced = backend == "whisper" and whisper.phrase_candidates > 0
    if forced:   # whisper's scored phrase likewise: recorded, applied afterwards
        min_agreement = (whisper.prior_weight, whisper.min_likelihood, whisper.max_phrase_distance)
        whisper = replace(whisper, min_likelihood=NEVER_KEEP, max_phrase_distance=1.0)
    base = Decoding(backend, vosk_model, bias, endpoint, whisper)
    decodings = {d.label(): d for d in [base] + [grid_entry(spec, base) for spec in grid]}
    decoded = {label: decode_parallel(clips, d, None if general else vocabulary, jobs)
               for label, d in decodings.items()}
    rows = decoded[base.label()]
    scored = score_rows(with_agreement(rows, min_agreement), vocabulary, rules, min_confidence)
    report.update(summarize(scored))
    report["settings"] = dict(asdict(bias), min_confidence=min_confidence, decoding=base.label(),
                              endpoint=asdict(endpoint), whisper=asdict(whisper) if backend == "whisper" else None,
                              min_agreement=min_agreement if phrase_grammar or forced else None)
    report["per_condition"] = by_condition(scored)
    if len(decoded) > 1:
        report["grid"] = {label: summarize(score_rows(r, vocabulary, rules, min_confidence))
                          for label, r in decoded.items()}
    if tune:
        grid_of = LIKELIHOOD_GRID if forced else AGREEMENT_GRID if phrase_grammar else (NEVER_KEEP,)
        report["cross_validation"] = cross_validate(decoded, vocabulary, rules, grid_of)
        if phrase_grammar or forced:   # the same decoding pass without the phrase reading: the baseline
            report["cross_validation_model_only"] = cross_validate(decoded, vocabulary, rules)
    if live_dir:
        first = [c for c in clips if c.condition == CONDITIONS[0].name] or clips
        report["live"] = live(first, Path(live_dir), replace(base, whisper=replace(
            whisper, min_likelihood=min_agreement[1], max_phrase_distance=min_agreement[2])) if forced else base)
    report["clips_detail"] = [{k: r[k] for k in ("condition", "id", "hypothesis", "expected", "found", "false", "rule")}
                              | {"readings": r["readings"]}
                              for r in scored]
    return report


# ---- the live path: a daemon on the real clock hearing a recording ----------------------------
LIVE_GAP_S = 2.0          # silence between the utterances of the live recording
LIVE_DITHER = 2.0         # a microphone's noise floor (16-bit units) instead of digital silence


def live_recording(clips: list[Clip], out: Path) -> Path:
    """One WAV of `clips` one after another with LIVE_GAP_S pauses (16 kHz)."""
    from ..atomic import atomic_open

    rng = np.random.default_rng(0)
    parts = []
    for c in clips:
        parts.append(np.frombuffer(read_pcm(c.path), dtype="<i2").astype(np.float64))
        parts.append(np.zeros(int(LIVE_GAP_S * SAMPLE_RATE_HZ)))
    x = np.concatenate(parts)
    x = x + rng.standard_normal(len(x)) * LIVE_DITHER
    with atomic_open(out, "wb") as fh:
        fh.write(wav_bytes(x, SAMPLE_RATE_HZ))
    return out


def live(clips: list[Clip], workdir: Path, decoding: Decoding = Decoding()) -> dict:
    """The daemon (real clock, mock driver) listening to a recording through its file
    microphone: end of speech to scored keywords as the daemon measures it (listener
    status), and the executor's tick lateness meanwhile."""
    from ..config import load_config
    from ..daemon.app import Runtime
    from ..experiments.harness import config_copy

    workdir.mkdir(parents=True, exist_ok=True)
    wav = live_recording(clips, workdir / "live.wav")
    e, w = decoding.endpoint, decoding.whisper
    cfg = config_copy(workdir, {"speech.backend": decoding.backend, "speech.device": f"file:{wav}",
                                "speech.vad_window_s": e.window_s, "speech.vad_ratio": e.ratio,
                                "speech.speculate_s": e.speculate_s, "speech.whisper_prompt": w.prompt,
                                "speech.whisper_window_min_frames": w.window_min_frames,
                                "speech.whisper_window_pad_frames": w.window_pad_frames,
                                "speech.whisper_beam_size": w.beam_size,
                                "speech.whisper_phrase_candidates": w.phrase_candidates,
                                "speech.whisper_min_likelihood": w.min_likelihood,
                                "speech.whisper_prior_weight": w.prior_weight,
                                "speech.whisper_max_phrase_distance": w.max_phrase_distance, "rules.idle_s": 1e6})

    audio_s = len(read_pcm(wav)) / (2 * SAMPLE_RATE_HZ)

    async def main():
        rt = Runtime(load_config(cfg))
        task = asyncio.create_task(rt.run())
        await asyncio.wait_for(rt.ready.wait(), 120)
        await asyncio.sleep(audio_s + LIVE_GAP_S)      # the recording plays in real time
        status = rt.status()
        latencies = sorted(rt.listener.latencies_s) if rt.listener else []
        rt.shutdown()
        await asyncio.wait_for(task, 60)
        return status, latencies

    status, lat = asyncio.run(main())
    speech = status["sensors"]["speech"]
    return {"utterances": speech.get("utterances"), "gated_blocks": speech.get("gated_blocks"),
            "keyword_latency_p50_s": lat[len(lat) // 2] if lat else None,
            "keyword_latency_p95_s": lat[min(len(lat) - 1, int(0.95 * len(lat)))] if lat else None,
            "keyword_latency_max_s": lat[-1] if lat else None,
            "executor": {k: status["executor"].get(k) for k in ("ticks", "missed", "lateness_ms")
                         if k in status["executor"]}}
