"""`rmdb sense speech|faces`: a sensor run once on a file or a camera, for calibration on site."""

from __future__ import annotations

import time
from pathlib import Path

from ..errors import RmdbError
from .options import load_config
from .output import add_json_option, emit_json


def sense_speech(path: str, backend: str, vosk_model: str | None = None, language: str = "en",
                 names=None, vocabulary=None, whisper=None) -> dict:
    """Words, confidences and keywords of one WAV/RAW file, with the decoding speed;
    `vocabulary`: what the rules listen for (interaction/vocabulary.py), or the general model."""
    from ..interaction.keywords import extract_keywords
    from ..sensors.backends import make_recognizer
    from ..sensors.speech import SAMPLE_RATE_HZ, read_pcm, recognize_pcm

    if backend == "text":
        raise RmdbError("--backend text recognises no audio; use whisper, pocketsphinx or vosk")
    # a file: decode each utterance whole
    rec = make_recognizer(backend, vosk_model, streaming=False, whisper=whisper)
    if vocabulary is not None:
        rec.set_vocabulary(vocabulary)
        names = set(names or ()) | vocabulary.names
    pcm = read_pcm(path)
    t0 = time.perf_counter()
    utts = recognize_pcm(rec, pcm)
    wall_s = time.perf_counter() - t0
    audio_s = len(pcm) / (2 * SAMPLE_RATE_HZ)
    return {
        "file": str(path), "backend": backend, "audio_s": audio_s, "decode_s": wall_s,
        "real_time_factor": wall_s / audio_s if audio_s else None,
        "model": "general" if vocabulary is None else "rules vocabulary",
        "utterances": [dict(u.as_dict(), keywords=extract_keywords(
            u.text, language, u.confidences, names, known=vocabulary.words if vocabulary else None))
            for u in utts],
    }


def sense_faces(source: str, camera_cfg) -> dict:
    """One detection on an image file, or on one frame of a camera / video."""
    import cv2

    from ..sensors.camera import open_capture
    from ..sensors.faces import CameraError, SpeakerDetector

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


def cmd_speech(args) -> int:
    from ..sensors.backends import whisper_settings

    cfg = load_config(args)
    if not Path(args.file).is_file():   # before the vocabulary and the model are built
        raise RmdbError(f"{args.file}: no such audio file")
    vocabulary = None
    if cfg.speech.rules_vocabulary and not args.general:
        from ..interaction.rules import RuleSet
        from ..interaction.vocabulary import build_vocabulary

        vocabulary = build_vocabulary(RuleSet(cfg.rules.directory).rules(), cfg.rules.locations, cfg.speech.names)
    result = sense_speech(args.file, args.backend or cfg.speech.backend_for_files,
                          cfg.speech.vosk_model, cfg.rules.language, cfg.speech.names, vocabulary,
                          whisper_settings(cfg.speech))
    if args.json:
        emit_json(result, args.json)
        return 0
    for u in result["utterances"]:
        words = " ".join(f"{w['word']}({w['confidence']:.2f})" for w in u["words"])
        top = sorted(u["keywords"].items(), key=lambda kv: -kv[1])[:6]
        print(f"[{u['start_s']:.2f}-{u['end_s']:.2f} s] {words}")
        print("  keywords: " + ", ".join(f"{k}={v:.0f}" for k, v in top))
    return 0


def cmd_faces(args) -> int:
    result = sense_faces(args.source, load_config(args).camera)
    if args.json:
        emit_json(result, args.json)
        return 0
    print(f"{len(result['people'])} people; speaker: {result['speaker'] or 'none'}")
    for p in result["people"]:
        x, y, z = p["position_m"]
        print(f"  {p['id']}: at ({x:+.2f}, {y:+.2f}, {z:+.2f}) m, face {p['face_px'][2]} px")
    return 0


def register(sub, common) -> None:
    se = sub.add_parser("sense", help="run a sensor once (calibration on site)", parents=[common])
    sesub = se.add_subparsers(dest="sense_cmd", required=True)
    ss = sesub.add_parser("speech", help="recognise a WAV/RAW file: words, confidences, keywords",
                          parents=[common])
    ss.add_argument("file")
    ss.add_argument("--backend", choices=["whisper", "vosk", "pocketsphinx"],
                    help="default: speech.backend (whisper when it is text)")
    ss.add_argument("--general", action="store_true",
                    help="the general language model, not the rules' vocabulary (speech.rules_vocabulary)")
    add_json_option(ss)
    ss.set_defaults(func=cmd_speech)
    sf = sesub.add_parser("faces", help="speaker detection on an image file or a camera", parents=[common])
    sf.add_argument("source", help="image file, or a camera device index / path")
    add_json_option(sf)
    sf.set_defaults(func=cmd_faces)
