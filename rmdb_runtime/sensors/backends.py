"""The speech backends by name (`speech.backend`): one recogniser class each."""

from __future__ import annotations

from .speech import EndpointConfig, PocketsphinxRecognizer, Recognizer, SpeechError, VoskRecognizer
from .whisper_recognizer import WhisperRecognizer, WhisperSettings

BACKENDS = ("whisper", "vosk", "pocketsphinx", "text")


def make_recognizer(backend: str, vosk_model: str | None = None,
                    endpoint: EndpointConfig = EndpointConfig(), bias=None,
                    streaming: bool = False, whisper=None) -> Recognizer | None:
    """The named backend; None for `text` (utterances arrive as text, no audio). `bias`:
    language_model.BiasSettings for pocketsphinx's vocabulary model; `streaming`: decode
    pocketsphinx's audio while it is spoken; `whisper`: whisper_recognizer.WhisperSettings."""
    if backend == "whisper":
        return WhisperRecognizer(endpoint, whisper)
    if backend == "pocketsphinx":
        return PocketsphinxRecognizer(endpoint, bias, streaming)
    if backend == "vosk":
        return VoskRecognizer(vosk_model, endpoint)
    if backend == "text":
        return None
    raise SpeechError(f"speech.backend: unknown {backend!r}; one of {', '.join(BACKENDS)}")


def whisper_settings(sc) -> WhisperSettings:
    """The whisper backend's settings from the `speech` config section."""
    return WhisperSettings(str(sc.whisper_model) if sc.whisper_model else None, sc.whisper_prompt,
                           sc.whisper_window_min_frames, sc.whisper_window_pad_frames,
                           sc.whisper_beam_size, sc.whisper_threads, sc.whisper_min_speech_prob,
                           sc.whisper_phrase_candidates, sc.whisper_min_likelihood, sc.whisper_prior_weight,
                           sc.whisper_max_phrase_distance)
