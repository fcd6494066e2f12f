"""`rmdb bench ...`: each benchmark's options, and its JSON result printed or written."""

from __future__ import annotations

from .db import SHARED_DATA
from .options import config_path
from .output import add_json_option, emit_json


def _drivers(args) -> dict:
    from ..bench.drivers_bench import run
    return run(seconds=args.seconds)


def _transitions(args) -> dict:
    from ..bench.transitions_bench import run
    return run(trials=args.trials, seed=args.seed, ompl=not args.no_ompl, config_path=config_path(args),
               study=not args.no_study)


def _synthesis(args) -> dict:
    from ..bench.synthesis_bench import run
    return run(args.database)


def _precision(args) -> dict:
    from ..bench.precision_bench import run
    ns = [int(x) for x in args.n.split(",")] if args.n else None
    correction = {"on": True, "off": False, None: None}[args.correction]
    return run(args.gesture, ns, args.samples, args.seed, config_path=config_path(args), correction=correction,
               examples=args.examples, database=args.database)


def _soak(args) -> dict:
    from ..bench.soak_bench import run
    return run(hours=args.hours, seed=args.seed, config_path=config_path(args))


def _realclock_soak(args) -> dict:
    from ..bench.realclock_soak import run
    return run(minutes=args.minutes, faults=not args.no_faults, seed=args.seed, keep_dir=args.keep,
               socat_period_s=args.socat_period_s, load_procs=args.load_procs)


def _startup(args) -> dict:
    from ..bench.startup_bench import run
    return run(gesture=args.gesture, repeats=args.repeats)


def _camera(args) -> dict:
    from ..bench.camera_bench import run
    return run(seconds=args.seconds, config_path=config_path(args), photo=args.photo)


def _speech(args) -> dict:
    from ..bench.speech_bench import run
    from ..sensors.speech import EndpointConfig
    from ..sensors.whisper_recognizer import WhisperSettings
    return run(args.data or None, args.backend, args.vosk_model, args.espeak, general=args.general,
               tune=args.tune, phrase_weight=args.phrase_weight, general_share=args.general_share,
               min_confidence=args.min_confidence, live_dir=args.live,
               phrase_grammar=args.phrase_grammar, min_agreement=args.min_agreement, jobs=args.jobs,
               endpoint=EndpointConfig(args.vad_window_s, args.vad_ratio, args.vad_mode, args.speculate_s),
               whisper=WhisperSettings(args.whisper_model, args.whisper_prompt, args.whisper_window_min,
                                       args.whisper_window_pad, args.whisper_beam,
                                       phrase_candidates=args.whisper_phrases, min_likelihood=args.min_likelihood,
                                       prior_weight=args.prior_weight, max_phrase_distance=args.max_phrase_distance),
               grid=tuple(args.grid or ()))


def _recogniser_latency(args) -> dict:
    from ..bench.recogniser_latency import run
    return run(args.models.split(","), args.workdir, args.repeats, args.seed, args.live)


def _rules(args) -> dict:
    from ..bench.rules_bench import run
    return run(n_rules=args.rules, events=args.events)


def _index_scaling(args) -> dict:
    from ..bench.index_scaling import run
    factors = tuple(int(x) for x in args.factors.split(","))
    return run(args.data, factors, jobs=args.jobs, keep=args.keep)


def _executor(args) -> dict:
    from ..bench.executor_bench import run
    return run(seconds=args.seconds, config_path=config_path(args))


def _stream(args) -> dict:
    from ..bench.stream_bench import run
    return run(seconds=args.seconds, rate_hz=args.rate_hz, config_path=config_path(args))


def _console(args) -> dict:
    from ..bench.console_bench import run
    return run(seconds=args.seconds, clicks=args.clicks, stream_minutes=args.stream_minutes, mode=args.client,
               config_path=config_path(args), client_nice=args.client_nice,
               realtime_priority=args.realtime_priority, realtime_ab=args.realtime_ab)


def cmd_bench(args) -> int:
    emit_json(args.bench(args), args.json or "-")
    return 0


def register(sub, common) -> None:
    b = sub.add_parser("bench", help="benchmarks (print JSON)", parents=[common])
    bsub = b.add_subparsers(dest="bench_cmd", required=True)

    def bench(name, run, **kw):
        p = bsub.add_parser(name, parents=[common], **kw)
        p.set_defaults(func=cmd_bench, bench=run)
        return p

    bx = bench("index-scaling", _index_scaling, help="the persistent retrieval index against capture hours "
               "(MSRC-12 replicated by time-shifted copies): build time, size, query latency, memory")
    bx.add_argument("--data", default=str(SHARED_DATA / "msrc12"), help="a directory of Kinect CSVs")
    bx.add_argument("--factors", default="1,2,4,8")
    bx.add_argument("--jobs", type=int, default=2)
    bx.add_argument("--keep", help="build in this directory and keep it (default: a temporary one, removed)")
    bd = bench("drivers", _drivers)
    bd.add_argument("--seconds", type=float, default=3.0, help="per backend")
    bt = bench("transitions", _transitions)
    bt.add_argument("--trials", type=int, default=100, help="random interrupts (then the 4.3 study)")
    bt.add_argument("--seed", type=int, default=0)
    bt.add_argument("--no-ompl", action="store_true", help="skip the OMPL RRTConnect comparison")
    bt.add_argument("--no-study", action="store_true", help="skip the 4.3 study (264 trials)")
    bsy = bench("synthesis", _synthesis, help="eq. 3.10 synthesis time per gesture from the motion database")
    bsy.add_argument("--database", help="database directory (default: database/motion)")
    bp = bench("precision", _precision, help="thesis 4.2: synthesis error against the number of examples")
    bp.add_argument("--gesture", default="GAZE", choices=["GAZE", "POINT"])
    bp.add_argument("--n", help="example counts, comma-separated (GAZE: 6,8,14)")
    bp.add_argument("--samples", type=int, default=1000)
    bp.add_argument("--correction", choices=["on", "off"],
                    help="POINT: only with (on) or without (off) the key-pose correction (default: both)")
    bp.add_argument("--seed", type=int, default=0)
    bp.add_argument("--examples", choices=["both", "authored", "captured"], default="both",
                    help="POINT: on the authored keyframes, the database's captured examples, or both (default)")
    bp.add_argument("--database", help="POINT: the motion database with the captured examples (default: shipped)")
    bk = bench("soak", _soak, help="simulated hours of random multi-party talk, every frame checked")
    bk.add_argument("--hours", type=float, default=1.0, help="simulated hours")
    bk.add_argument("--seed", type=int, default=0)
    brs = bench("realclock-soak", _realclock_soak, help="a real daemon on serial over socat and Redis, random "
                "commands and garbage, socat and redis killed and restarted; every frame checked")
    brs.add_argument("--minutes", type=float, default=30.0)
    brs.add_argument("--no-faults", action="store_true", help="the same load without killing socat or redis")
    brs.add_argument("--seed", type=int, default=0)
    brs.add_argument("--keep", metavar="DIR", help="keep the run's files (config, logs, interactions) here")
    brs.add_argument("--socat-period-s", type=float, default=120.0, help="socat is killed this often")
    brs.add_argument("--load-procs", type=int, default=0, help="busy-loop processes competing for the cores")
    bst = bench("startup", _startup, help="a real daemon's start-up and first-gesture latency, cold numba "
                "cache (an empty directory) then warm")
    bst.add_argument("--gesture", default="POINT", help="the first gesture (POINT: the key-pose IK)")
    bst.add_argument("--repeats", type=int, default=2, help="cold + warm pairs, each from an empty cache")
    bc = bench("camera", _camera, help="speaker detection fps with executor lateness")
    bc.add_argument("--seconds", type=float, default=10.0)
    bc.add_argument("--photo", help="face photo the test video is made from (default: the shared astronaut)")
    bs = bench("speech", _speech, help="WER, keyword recall, false keywords and keyword latency")
    bs.add_argument("--data", default=str(SHARED_DATA / "speech"),
                    help="clips with an index.txt of id|text|keyword (default: ../shared/data/speech, "
                         "with the shipped index); '' for none")
    bs.add_argument("--espeak", metavar="DIR", help="also espeak-ng clips in several voices, made in DIR")
    bs.add_argument("--backend", default="whisper", choices=["whisper", "vosk", "pocketsphinx"])
    bs.add_argument("--whisper-model", help="a CTranslate2 Whisper model directory (default: the bundled tiny.en)")
    bs.add_argument("--whisper-prompt", default="names", choices=["none", "names", "keywords", "phrases"],
                    help="what of the rules' vocabulary biases Whisper (speech.whisper_prompt)")
    bs.add_argument("--whisper-window-min", type=int, default=600, help="speech.whisper_window_min_frames")
    bs.add_argument("--whisper-window-pad", type=int, default=100, help="speech.whisper_window_pad_frames")
    bs.add_argument("--whisper-beam", type=int, default=1, help="speech.whisper_beam_size")
    bs.add_argument("--whisper-phrases", type=int, default=4,
                    help="speech.whisper_phrase_candidates: phrases scored against the audio (0: off)")
    bs.add_argument("--min-likelihood", type=float, default=0.5, help="speech.whisper_min_likelihood")
    bs.add_argument("--prior-weight", type=float, default=0.5, help="speech.whisper_prior_weight")
    bs.add_argument("--max-phrase-distance", type=float, default=0.8, help="speech.whisper_max_phrase_distance")
    bs.add_argument("--vad-window-s", type=float, default=0.3, help="speech.vad_window_s")
    bs.add_argument("--vad-ratio", type=float, default=0.9, help="speech.vad_ratio")
    bs.add_argument("--vad-mode", type=int, default=1, help="speech.vad_mode")
    bs.add_argument("--speculate-s", type=float, default=0.09, help="speech.speculate_s (whisper)")
    bs.add_argument("--grid", nargs="+", metavar="KEY=VALUE,...",
                    help="more decodings for --tune to choose among, e.g. prompt=none window_pad=0 "
                         "'vad_window=0.2,speculate=0.09' (keys: prompt, beam, window_min, window_pad, "
                         "speech_prob, vad_window, vad_ratio, speculate)")
    bs.add_argument("--vosk-model", help="a Vosk model directory (backend vosk)")
    bs.add_argument("--general", action="store_true", help="the general model, without the rules' vocabulary")
    bs.add_argument("--tune", action="store_true",
                    help="choose the keyword confidence threshold by cross-validation over voice folds")
    bs.add_argument("--phrase-weight", type=float, default=0.5, help="language model bias (speech.phrase_weight)")
    bs.add_argument("--general-share", type=float, default=0.2, help="language model bias (speech.general_share)")
    bs.add_argument("--min-confidence", type=float, default=0.0, help="keyword threshold (speech.min_confidence)")
    bs.add_argument("--phrase-grammar", action="store_true",
                    help="also decode with the declared phrases' grammar (speech.phrase_grammar)")
    bs.add_argument("--min-agreement", type=float, default=0.5,
                    help="keep the grammar's reading at this word agreement (speech.min_agreement)")
    bs.add_argument("--jobs", type=int, default=1, help="decoding processes (one recogniser each)")
    bs.add_argument("--live", metavar="DIR", help="also run the daemon on the real clock hearing the espeak "
                    "clips of the first condition through its file microphone (work files in DIR)")
    brl = bench("recogniser-latency", _recogniser_latency,
                help="end of speech -> recognised utterance on the live path vs utterance length, "
                     "fitted as speech.virtual_latency (base_s + per_speech_s x length)")
    brl.add_argument("--models", default="pocketsphinx,pocketsphinx-streaming,whisper",
                     help="comma-separated: pocketsphinx (speech.streaming false), pocketsphinx-streaming, "
                          "whisper (faster-whisper tiny.en behind the same endpointer)")
    brl.add_argument("--repeats", type=int, default=1, help="each sentence and voice this many times")
    brl.add_argument("--seed", type=int, default=0, help="order of the utterances")
    brl.add_argument("--workdir", help="keep the recordings here")
    brl.add_argument("--live", action="store_true", help="also on the daemon's path on the real clock (the "
                     "recording played in real time through the listener and the recogniser process)")
    br = bench("rules", _rules)
    br.add_argument("--rules", type=int, default=200, help="synthetic rule count")
    br.add_argument("--events", type=int, default=2000)
    be = bench("executor", _executor)
    be.add_argument("--seconds", type=float, default=10.0)
    bst = bench("stream", _stream, help="executor tick lateness with a watch subscriber vs without, one run")
    bst.add_argument("--seconds", type=float, default=30.0, help="of each: bare loop, without, with")
    bst.add_argument("--rate-hz", type=float, default=30.0, help="the subscriber's rate")
    bw = bench("console", _console, help="the web console's cost to the ticks, click latency, stream drops")
    bw.add_argument("--seconds", type=float, default=60.0, help="tick comparison, with and without the client")
    bw.add_argument("--clicks", type=int, default=30, help="gesture clicks timed to their first setpoint")
    bw.add_argument("--stream-minutes", type=float, default=0.0, help="page open this long, stream counted")
    bw.add_argument("--client", choices=["browser", "ws"], default="browser",
                    help="chromium with the page, or a bare WebSocket reader of the stream")
    bw.add_argument("--client-nice", type=int, default=0, choices=range(20), metavar="0..19",
                    help="the client and its chromium at this niceness (os.setpriority; 19: an "
                         "operator browser on the robot's PC)")
    bw.add_argument("--realtime-priority", type=int, default=0, choices=range(100), metavar="0..99",
                    help="the daemon's loop at SCHED_FIFO this priority throughout (executor.realtime_priority)")
    bw.add_argument("--realtime-ab", type=int, default=0, choices=range(100), metavar="0..99",
                    help="tick segments alternate the loop between the normal scheduler and SCHED_FIFO "
                         "at this priority (four conditions in one run)")
    for p in bsub.choices.values():
        add_json_option(p)
