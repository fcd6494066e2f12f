"""Speech recognition: voice-activity endpointing, then a recogniser per utterance.

Backends, chosen by name (`speech.backend` in config; sensors/backends.py):
  whisper       Whisper tiny.en on CTranslate2, offline (sensors/whisper_recognizer.py)
  vosk          a Kaldi model directory from `speech.vosk_model`
  pocketsphinx  ships an English model
  text          no audio: utterances are typed or sent through the control socket

Audio is 16 kHz mono 16-bit PCM. One endpointer (pocketsphinx's WebRTC-style VAD) marks the
start and end of every utterance for all audio backends, so the end-of-utterance time that
response times are measured from (6.1) means the same thing whichever recogniser runs.
Each word carries a confidence: vosk's own, or for pocketsphinx the share of its n-best
hypotheses that contain the word (the decoder exposes no posteriors).
"""

from __future__ import annotations

import itertools
import json
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RmdbError

SAMPLE_RATE_HZ = 16000
VOSK_MODELS_URL = "https://alphacephei.com/vosk/models"


class SpeechError(RmdbError):
    """A recogniser cannot start (missing model, missing package) or audio is unreadable."""


@dataclass(frozen=True)
class Word:
    text: str
    confidence: float     # 0..1
    start_s: float        # stream time
    end_s: float


@dataclass(frozen=True)
class Utterance:
    text: str
    words: tuple[Word, ...]
    start_s: float
    end_s: float          # the end-of-utterance mark (stream time)
    phrase_text: str = ""                 # the phrase grammar's reading (sensors/phrase_grammar.py)
    phrase_agreement: float | None = None  # its word agreement with the language model's reading
    lm_text: str = ""                     # the language model's reading, when the phrase was kept
    phrase_scores: object = None          # whisper's forced scores (phrase_scoring.PhraseScores)

    @property
    def confidences(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for w in self.words:
            out[w.text] = max(out.get(w.text, 0.0), w.confidence)
        return out

    def as_dict(self) -> dict:
        return {"text": self.text, "start_s": self.start_s, "end_s": self.end_s,
                "words": [{"word": w.text, "confidence": round(w.confidence, 3),
                           "start_s": round(w.start_s, 3), "end_s": round(w.end_s, 3)} for w in self.words]}


@dataclass(frozen=True)
class EndpointConfig:
    window_s: float = 0.3         # VAD decision window
    ratio: float = 0.9            # share of the window that must agree to switch
    vad_mode: int = 1             # 0 (lenient) .. 3 (aggressive)
    speculate_s: float = 0.0      # this much silence inside an utterance starts a speculative decode (0: off)


class Segmenter:
    """Feeds PCM bytes through the endpointer; yields (start_s, end_s, pcm) per utterance.
    A `sink` (begin(start_s), audio(pcm)) sees each utterance's audio as it arrives, so a
    streaming recogniser has decoded all but the last block when the utterance ends.

    A `speculator` (speculate(pcm)) is handed the utterance so far as soon as `speculate_s`
    of silence follows speech, while the endpointer still waits out its window: the decode
    runs during that wait. `speculation_holds` stays true while no speech frame came after
    it, so the recogniser can answer the utterance's end with the speculative result."""

    def __init__(self, cfg: EndpointConfig = EndpointConfig(), sink=None, speculator=None):
        from ..extras import require

        ps = require("pocketsphinx", "the speech endpointer")
        self._ep = ps.Endpointer(window=cfg.window_s, ratio=cfg.ratio, vad_mode=cfg.vad_mode,
                                 sample_rate=SAMPLE_RATE_HZ)
        self.frame_bytes = self._ep.frame_bytes
        self._window_s = cfg.window_s
        self._pending = b""
        self._speech = bytearray()
        self._start_s = 0.0
        self._t_s = 0.0
        self.sink = sink
        self.speculator = speculator if cfg.speculate_s > 0 else None
        if self.speculator is not None:
            self._vad = ps.Vad(mode=cfg.vad_mode, sample_rate=SAMPLE_RATE_HZ, frame_length=self._ep.frame_length)
            self._speculate_frames = max(1, round(cfg.speculate_s / self._ep.frame_length))
            # the raw audio since before the endpointer's speech start (it marks the start
            # up to one window late): its window plus a margin of pre-roll
            self._preroll_bytes = 2 * int(SAMPLE_RATE_HZ * (cfg.window_s + 0.2))
        self._raw = bytearray()
        self._raw_t0 = 0.0
        self._silent_frames = 0
        self.speculation_holds = False

    def _watch(self, frame: bytes) -> None:
        """Speculation: raw audio kept, silence after speech counted frame by frame."""
        self._raw += frame
        if not self._ep.in_speech and len(self._raw) > self._preroll_bytes:
            cut = len(self._raw) - self._preroll_bytes
            del self._raw[:cut]
            self._raw_t0 += cut / (2 * SAMPLE_RATE_HZ)
        if self._vad.is_speech(frame):
            self._silent_frames = 0
            self.speculation_holds = False
            return
        self._silent_frames += 1
        if self._ep.in_speech and self._silent_frames == self._speculate_frames:
            k = 2 * max(0, int((self._start_s - self._raw_t0) * SAMPLE_RATE_HZ))
            self.speculator.speculate(bytes(self._raw[k:len(self._raw) - len(frame) * self._silent_frames]))
            self.speculation_holds = True

    def feed(self, pcm: bytes) -> list[tuple[float, float, bytes]]:
        out = []
        data = self._pending + pcm
        n = self.frame_bytes
        k = 0
        while k + n <= len(data):
            out.extend(self._frame(data[k:k + n]))
            k += n
        self._pending = data[k:]
        return out

    def _frame(self, frame: bytes):
        was = self._ep.in_speech
        speech = self._ep.process(frame)
        self._t_s += len(frame) / (2 * SAMPLE_RATE_HZ)
        if speech is not None:
            if not was:
                self._start_s = self._ep.speech_start
                self._speech = bytearray()
                self.speculation_holds = False
                if self.sink is not None:
                    self.sink.begin(self._start_s)
            self._speech += speech
            if self.sink is not None:
                self.sink.audio(speech)
        if self.speculator is not None:
            self._watch(frame)
        if was and not self._ep.in_speech:
            yield self._start_s, self._ep.speech_end, bytes(self._speech)
            self._speech = bytearray()

    def finish(self) -> list[tuple[float, float, bytes]]:
        """End of stream: trailing silence closes an utterance still open."""
        was_t = self._t_s
        out = self.feed(b"\0" * int(2 * SAMPLE_RATE_HZ * (self._window_s + 0.3)))
        if self._ep.in_speech:
            out.append((self._start_s, was_t, bytes(self._speech)))
        return out


class Recognizer:
    """Streaming recogniser: `accept(pcm)` and `finish()` return finished utterances."""

    name = "base"

    streaming = False   # True: begin()/audio() decode while the utterance is spoken
    speculates = False  # True: speculate() decodes at the first silence (EndpointConfig.speculate_s)

    def __init__(self, endpoint: EndpointConfig = EndpointConfig()):
        self.endpoint = endpoint
        self.in_utterance = False
        self.segmenter = self._segmenter()

    def _segmenter(self) -> Segmenter:
        return Segmenter(self.endpoint, self if self.streaming else None, self if self.speculates else None)

    def reset(self) -> None:
        """A new stream: stream time starts again at zero."""
        self.abandon()
        self.segmenter = self._segmenter()

    def begin(self, start_s: float) -> None:
        """An utterance starts (streaming recognisers)."""

    def audio(self, pcm: bytes) -> None:
        """More of the current utterance's audio (streaming recognisers)."""

    def abandon(self) -> None:
        """Drop an utterance still open (a new stream starts)."""

    def accept(self, pcm: bytes) -> list[Utterance]:
        return [u for seg in self.segmenter.feed(pcm) if (u := self.decode(*seg)) is not None]

    def finish(self) -> list[Utterance]:
        return [u for seg in self.segmenter.finish() if (u := self.decode(*seg)) is not None]

    def decode(self, start_s: float, end_s: float, pcm: bytes) -> Utterance | None:
        raise NotImplementedError

    def set_vocabulary(self, vocabulary) -> None:
        """Listen for what the rules listen for (interaction/vocabulary.py); called between
        utterances, on the recogniser's thread."""


class PocketsphinxRecognizer(Recognizer):
    """pocketsphinx with its English acoustic model. Without a vocabulary it decodes with the
    shipped general language model; `set_vocabulary` swaps in a model biased toward the
    rules' phrases that keeps the common English words (sensors/language_model.py), and
    gives words the dictionary lacks (names) a pronunciation (sensors/pronounce.py)."""

    name = "pocketsphinx"
    NBEST = 20
    SEARCH = "rules"

    def __init__(self, endpoint: EndpointConfig = EndpointConfig(), bias=None, streaming: bool = False,
                 **decoder_options):
        try:
            import pocketsphinx as ps
        except ImportError:
            raise SpeechError("speech backend 'pocketsphinx' needs the pocketsphinx package "
                              "(pip install pocketsphinx)") from None
        from .language_model import BiasSettings

        # streaming: audio is decoded while it is spoken (the end costs one block), with live
        # cepstral mean normalisation; off (the default): each utterance decoded whole at its
        # end with the utterance's own mean: measured more accurate ("what is your name" came
        # out "what is your you" streamed), slower to answer
        self.streaming = streaming
        super().__init__(endpoint)
        self.decoder = ps.Decoder(loglevel="ERROR", **decoder_options)
        self.frame_s = 1.0 / float(self.decoder.config["frate"])
        self.bias = bias or BiasSettings()
        self._general: dict[str, float] | None = None
        self.vocabulary_key = None
        self.added_words: dict[str, str] = {}     # word -> ArpaBet phones from G2P
        self._initial_cmn = self.decoder.get_cmn(False)
        # the phrase grammar decodes in a decoder of its own: switching searches on one
        # decoder would rebuild them per utterance
        self._ps = ps
        self.grammar_decoder = None

    def reset(self) -> None:
        """A new stream: also forget the cepstral mean the last stream's room and voice left
        (measured: the same clips scored differently after noisy ones)."""
        super().reset()
        self.decoder.set_cmn(self._initial_cmn)

    def set_vocabulary(self, vocabulary) -> None:
        import tempfile

        from .language_model import build_arpa, general_words
        from .pronounce import g2p

        if vocabulary.key() == self.vocabulary_key:
            return
        d = self.decoder
        new = [w for w in sorted(vocabulary.words | vocabulary.names)
               if d.lookup_word(w) is None and w not in self.added_words]
        for k, w in enumerate(new):
            phones = g2p(w)
            if phones:
                d.add_word(w, phones, update=k == len(new) - 1)
                self.added_words[w] = phones
        if self._general is None:
            self._general = general_words(self.bias.general_words, lambda w: d.lookup_word(w) is not None)
        phrases = [p for p in vocabulary.sentences() if all(d.lookup_word(w) is not None for w in p)]
        text = build_arpa(phrases, self._general, self.bias)
        with tempfile.NamedTemporaryFile("w", suffix=".lm", prefix="rmdb-rules-") as f:
            f.write(text)
            f.flush()
            d.add_lm_file(self.SEARCH, f.name)
        d.activate_search(self.SEARCH)
        self.grammar_decoder = self._grammar_decoder(vocabulary) if self.bias.phrase_grammar else None
        self.vocabulary_key = vocabulary.key()

    def _grammar_decoder(self, vocabulary):
        from . import phrase_grammar

        g = self._ps.Decoder(loglevel="ERROR")
        for k, (w, phones) in enumerate(self.added_words.items()):
            if g.lookup_word(w) is None:
                g.add_word(w, phones, update=k == len(self.added_words) - 1)
        text = phrase_grammar.jsgf(vocabulary.declared_sentences(), lambda w: g.lookup_word(w) is not None)
        if text is None:
            return None
        g.add_jsgf_string(phrase_grammar.SEARCH, text)
        g.activate_search(phrase_grammar.SEARCH)
        return g

    def _phrase_reading(self, pcm: bytes) -> list[str]:
        """The grammar's reading of the utterance (empty: it reached no final state)."""
        g = self.grammar_decoder
        g.start_utt()
        g.process_raw(pcm, full_utt=True)
        g.end_utt()
        hyp = g.hyp()
        if hyp is None:
            return []
        return [s.word.split("(")[0] for s in g.seg() if not s.word.startswith(("<", "["))]

    def begin(self, start_s: float) -> None:
        if self.in_utterance:
            self.decoder.end_utt()
        self.decoder.start_utt()
        self.in_utterance = True

    def audio(self, pcm: bytes) -> None:
        self.decoder.process_raw(pcm, full_utt=False)

    def abandon(self) -> None:
        if self.in_utterance:
            self.decoder.end_utt()
            self.in_utterance = False

    def decode(self, start_s, end_s, pcm) -> Utterance | None:
        """The utterance's hypothesis: its audio went in as it arrived (begin/audio), so only
        the search's end is left here."""
        d = self.decoder
        if not self.in_utterance:   # called without the stream (a whole clip at once)
            d.start_utt()
            d.process_raw(pcm, full_utt=True)
        d.end_utt()
        self.in_utterance = False
        hyp = d.hyp()
        if hyp is None or not hyp.hypstr.strip():
            return None
        nbest = [h.hypstr.split() for h in itertools.islice(d.nbest(), self.NBEST) if h is not None]
        nbest = nbest or [hyp.hypstr.split()]
        words = []
        for seg in d.seg():
            text = seg.word.split("(")[0]
            if text.startswith("<") or text.startswith("["):
                continue
            conf = sum(text in h for h in nbest) / len(nbest)
            words.append(Word(text, conf, start_s + seg.start_frame * self.frame_s,
                              start_s + (seg.end_frame + 1) * self.frame_s))
        lm_text = " ".join(w.text for w in words)
        if self.grammar_decoder is None:
            return Utterance(lm_text, tuple(words), start_s, end_s)
        from .phrase_grammar import agreement

        reading = self._phrase_reading(pcm)
        agree = agreement(reading, lm_text.split())
        if not reading or agree < self.bias.min_agreement:
            return Utterance(lm_text, tuple(words), start_s, end_s, " ".join(reading), agree)
        # the phrase kept: its words carry the agreement as their confidence, timed over the utterance
        kept = tuple(Word(w, agree, start_s, end_s) for w in reading)
        return Utterance(" ".join(reading), kept, start_s, end_s, " ".join(reading), agree, lm_text)


class VoskRecognizer(Recognizer):
    name = "vosk"

    def __init__(self, model_path: str | Path | None, endpoint: EndpointConfig = EndpointConfig()):
        if not model_path or not Path(model_path).is_dir():
            raise SpeechError(f"speech.vosk_model: no Vosk model at {model_path!r}; download one "
                              f"(e.g. vosk-model-small-en-us-0.15) from {VOSK_MODELS_URL}, unpack it and "
                              "point speech.vosk_model at the directory, or use speech.backend: pocketsphinx")
        try:
            import vosk
        except ImportError:
            raise SpeechError("speech backend 'vosk' needs the vosk package (pip install vosk)") from None
        super().__init__(endpoint)
        vosk.SetLogLevel(-1)
        try:
            self.model = vosk.Model(str(model_path))
        except Exception as exc:
            raise SpeechError(f"speech.vosk_model: {model_path} is not a usable Vosk model: {exc}") from None
        self._vosk = vosk
        self.grammar: str | None = None

    def set_vocabulary(self, vocabulary) -> None:
        """Vosk's grammar list: the rules' phrases and words, and "[unk]" so that speech
        outside them comes out as unknown instead of being forced onto a keyword."""
        self.grammar = vosk_grammar(vocabulary)

    def decode(self, start_s, end_s, pcm) -> Utterance | None:
        if self.grammar is not None:
            rec = self._vosk.KaldiRecognizer(self.model, SAMPLE_RATE_HZ, self.grammar)
        else:
            rec = self._vosk.KaldiRecognizer(self.model, SAMPLE_RATE_HZ)
        rec.SetWords(True)
        rec.AcceptWaveform(pcm)
        result = json.loads(rec.FinalResult())
        words = tuple(Word(w["word"], float(w.get("conf", 1.0)), start_s + w["start"], start_s + w["end"])
                      for w in result.get("result", []) if w["word"] != UNKNOWN_WORD)
        if not words:
            return None
        return Utterance(" ".join(w.text for w in words), words, start_s, end_s)


UNKNOWN_WORD = "[unk]"


def vosk_grammar(vocabulary) -> str:
    """The JSON grammar list KaldiRecognizer takes: every phrase with its name slots filled,
    every single word and name, and "[unk]" for everything else."""
    items = {" ".join(p) for p in vocabulary.sentences()} | set(vocabulary.grammar_words())
    return json.dumps(sorted(items) + [UNKNOWN_WORD])


def load_resampler():
    """scipy.signal's resample_poly, which read_pcm uses for a WAV not at 16 kHz: its import
    takes ~1 s on a loaded machine, so the daemon loads it before it ticks (any thread that
    imports it later holds the GIL long enough to stall the tick loop: 0.2 s measured)."""
    from scipy.signal import resample_poly

    return resample_poly


def read_pcm(path: str | Path) -> bytes:
    """A WAV (any rate, mono or stereo, 16-bit) or a headerless .raw (16 kHz mono 16-bit LE)
    -> 16 kHz mono 16-bit PCM bytes."""
    path = Path(path)
    if not path.is_file():
        raise SpeechError(f"{path}: no such audio file")
    if path.suffix.lower() == ".raw":
        return path.read_bytes()
    try:
        with wave.open(str(path), "rb") as w:
            rate, channels, width = w.getframerate(), w.getnchannels(), w.getsampwidth()
            frames = w.readframes(w.getnframes())
    except (wave.Error, EOFError) as exc:
        raise SpeechError(f"{path}: not a readable WAV file ({exc})") from None
    if width != 2:
        raise SpeechError(f"{path}: {8 * width}-bit samples; 16-bit PCM is needed")
    x = np.frombuffer(frames, dtype="<i2").reshape(-1, channels).mean(axis=1)
    if rate != SAMPLE_RATE_HZ:
        from math import gcd

        g = gcd(rate, SAMPLE_RATE_HZ)
        x = load_resampler()(x, SAMPLE_RATE_HZ // g, rate // g)
    return np.clip(np.round(x), -32768, 32767).astype("<i2").tobytes()


def recognize_pcm(recognizer: Recognizer, pcm: bytes, chunk_s: float = 0.1) -> list[Utterance]:
    """Stream PCM through a recogniser in chunks the size a microphone callback delivers."""
    step = int(chunk_s * SAMPLE_RATE_HZ) * 2
    recognizer.reset()
    out = []
    for k in range(0, len(pcm), step):
        out.extend(recognizer.accept(pcm[k:k + step]))
    out.extend(recognizer.finish())
    return out


def word_error_rate(reference: str, hypothesis: str) -> tuple[float, int, int]:
    """(WER, edit distance, reference length) over lower-cased words (Levenshtein)."""
    ref, hyp = reference.lower().split(), hypothesis.lower().split()
    d = np.arange(len(hyp) + 1)
    for i, r in enumerate(ref, start=1):
        prev, d[0] = d[0], i
        for j, h in enumerate(hyp, start=1):
            cur = min(d[j] + 1, d[j - 1] + 1, prev + (r != h))
            prev, d[j] = d[j], cur
    dist = int(d[len(hyp)])
    return (dist / len(ref) if ref else float(len(hyp) > 0)), dist, len(ref)
