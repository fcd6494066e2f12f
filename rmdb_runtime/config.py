"""Typed configuration, validated in one place; every error names the file, key and line.

Unknown keys are errors too (a misspelt `rat_hz` silently ignored is how robots misbehave).
Relative paths are resolved against the directory of the config file.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from .errors import ConfigError
from .paths import shipped
from .daemon.executor import LAYER_PARTS, ExecutorConfig
from .yamlio import MAX_YAML_BYTES, YamlDocument, format_key_path, load_strict_yaml

DEFAULT_CONFIG = shipped("config.yaml")   # the checkout's, or the wheel's packaged copy

MAX_CONFIG_BYTES = MAX_YAML_BYTES   # a config is a few KB; more is a mistake or an attack
DRIVERS = ("mock", "can", "serial")
LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")

# key -> (type, default, check) per section; a check returns None, an error message, or
# (sub-keys, message) for an error at a leaf inside the value (a list item, a mapping entry)
_positive = (lambda v: None if v > 0 else "must be positive")
_non_negative = (lambda v: None if v >= 0 else "must not be negative")

EXECUTOR_SCHEMA = {
    "rate_hz": (float, 30.0, _positive),
    "blend_frames": (int, 10, _non_negative),
    "handback_s": (float, 0.5, _positive),
    "shutdown_ease_s": (float, 2.0, _non_negative),
    "interruptible": (bool, True, None),
    "layers": (list, ["gaze", "gesture", "face"], lambda v: _layers_check(v)),
    "stats_window_ticks": (int, 9000, _positive),
    "clamp_log_interval_s": (float, 5.0, _non_negative),
    "planner": (str, "process", lambda v: None if v in ("process", "thread", "inline", "blend")
                else "must be process, thread, inline or blend"),
    "plan_lookahead_ticks": (int, 2, _positive),
}
TRANSITION_SCHEMA = {
    "blend_threshold_rad": (float, 0.35, _non_negative),
    "search_tolerance_m": (float, 0.02, _positive),
    "verify_tolerance_m": (float, 0.005, _positive),
    "budget_s": (float, 0.1, _positive),
    "rrt_step_rad": (float, 0.5, _positive),
    "rrt_connect_rad": (float, 0.5, _positive),
    "rrt_subtrees": (int, 4, lambda v: None if v >= 2 else "must be at least 2"),
    "rrt_max_nodes": (int, 1500, _positive),
    "rrt_margin_rad": (float, 0.6, _positive),
}
MOCK_SCHEMA = {
    "time_constant_s": (float, 0.12, _positive),
    "damping_ratio": (float, 0.9, _positive),
    "rate_limit_scale": (float, 1.2, _positive),
    "substep_s": (float, 0.002, _positive),
    "record_frames": (int, 18000, _positive),
    "record_path": (str, None, None),
}
_RECONNECT = {
    "reconnect_initial_s": (float, 0.1, _positive),
    "reconnect_max_s": (float, 5.0, _positive),
    "channel_map": (str, None, None),  # None: the packaged map (drivers/channel_map.yaml)
}
CAN_SCHEMA = {
    "interface": (str, "socketcan", None),
    "channel": (str, "can0", None),
    "bitrate": (int, 1000000, _positive),
    **_RECONNECT,
}
SERIAL_SCHEMA = {
    "url": (str, "/dev/ttyUSB0", None),
    "baudrate": (int, 115200, _positive),
    "write_timeout_s": (float, 0.02, _positive),
    **_RECONNECT,
}
CONTROL_SCHEMA = {
    "socket_path": (str, "~/.cache/rmdb/control.sock", None),
    "max_line_bytes": (int, 65536, lambda v: None if v >= 1024 else "must be at least 1024"),
    "idle_timeout_s": (float, 60.0, _positive),   # a silent or half-open connection is closed
}


KV_SCHEMA = {
    "backend": (str, "memory", lambda v: None if v in ("memory", "redis") else "must be 'memory' or 'redis'"),
    "url": (str, "redis://127.0.0.1:6379/0", None),
    "namespace": (str, "actroid1", lambda v: None if v and ":" not in v else "must be non-empty, without ':'"),
    "snapshot_path": (str, None, None),
}


def _is_number(c) -> bool:
    return isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)


def _strings_check(what: str):
    """Every item a non-empty string; the error names the item."""
    def check(v):
        for i, n in enumerate(v):
            if not (isinstance(n, str) and n):
                return (i,), f"expected {what} (a non-empty string)"
        return None
    return check


def _layers_check(v):
    bad = _strings_check("a layer name")(v)
    if bad:
        return bad
    if v and all(x in LAYER_PARTS for x in v) and len(set(v)) == len(v):
        return None
    return f"must list distinct layers from {sorted(LAYER_PARTS)}"


def _locations_check(v):
    for name, loc in v.items():
        if not isinstance(name, str) or not name:
            return (str(name),), "location names must be non-empty strings"
        if not (isinstance(loc, list) and len(loc) == 3 and all(_is_number(c) for c in loc)):
            return (name,), "expected [x, y, z] in metres (finite numbers)"
    return None


_names_check = _strings_check("a gesture name")


GESTURES_SCHEMA = {
    "directory": (str, "database/gestures", None),   # gesture declarations and keyframes
    "database": (str, "database/motion", None),      # motion database (null: keyframes only)
    "correction": (list, None, _names_check),   # key-pose IK after the blend; null: as the gesture files declare
}


RULES_SCHEMA = {
    "directory": (str, "rules", None),
    "poll_s": (float, 0.25, _positive),
    "idle_s": (float, 8.0, _positive),
    "parametric": (bool, True, None),
    "language": (str, "en", None),
    "stopwords_file": (str, None, None),      # function words of your own; default stopwords/<language>.txt
    "fallback_sentence": (str, "Can you say it one more time, please?", None),
    "robot_name": (str, "Actroid", None),
    "locations": (dict, {}, _locations_check),
    "budget_s": (float, 0.2, _positive),        # wall time of one selection round (and of a posteffect)
    "rule_budget_s": (float, 0.05, _positive),  # one rule's call: slower counts as an overrun
    "max_overruns": (int, 3, _positive),        # overruns before a rule is disabled until its file changes
    "import_budget_s": (float, 2.0, _positive), # one rule file's import at (re)load
}
def _hsv_ranges_check(v):
    if not isinstance(v, dict) or not v:
        return "must map colour names to [h_lo, s_lo, v_lo, h_hi, s_hi, v_hi]"
    for name, r in v.items():
        if not (isinstance(r, list) and len(r) == 6
                and all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255 for c in r)):
            return (str(name),), "expected six integers 0-255 (OpenCV HSV: hue 0-179)"
    return None


def _vec_check(n):
    def check(v):
        if not (isinstance(v, list) and len(v) == n and all(_is_number(c) for c in v)):
            return f"expected a list of {n} finite numbers"
        return None
    return check


SPEECH_SCHEMA = {
    "backend": (str, "text", lambda v: None if v in ("text", "pocketsphinx", "vosk")
                else "must be 'text', 'pocketsphinx' or 'vosk'"),
    "vosk_model": (str, None, None),
    "device": (str, None, None),             # sounddevice input device (name or index); None: default
    "vad_window_s": (float, 0.3, _positive),
    "vad_ratio": (float, 0.9, lambda v: None if 0 < v < 1 else "must be within (0, 1)"),
    "vad_mode": (int, 1, lambda v: None if 0 <= v <= 3 else "must be 0-3"),
    "names": (list, [], _strings_check("a name")),   # words scored as names (Table 5.1: 100)
}
GAZE_SCHEMA = {
    "track_speaker": (bool, True, None),      # the gaze layer follows whoever speaks
    "update_s": (float, 0.1, _positive),
    "min_change_rad": (float, 0.05, _positive),   # smaller target moves are not chased
    "alpha": (float, 0.5, lambda v: None if 0 <= v <= 1 else "must be within [0, 1]"),  # eq. B.3
    "approach_s": (float, 0.5, _positive),
}
TTS_SCHEMA = {
    "backend": (str, "silent", lambda v: None if v in ("silent", "espeak") else "must be 'silent' or 'espeak'"),
    "voice": (str, "en", None),              # espeak-ng voice
    "output": (str, "wav", lambda v: None if v in ("sounddevice", "wav", "none")
               else "must be 'sounddevice', 'wav' or 'none'"),
    "wav_dir": (str, "~/.cache/rmdb/speech", None),   # output wav: each sentence as a WAV file
    "words_per_s": (float, 2.5, _positive),   # the silent voice's pace
}
CAMERA_SCHEMA = {
    "backend": (str, "none", lambda v: None if v in ("none", "opencv") else "must be 'none' or 'opencv'"),
    "source": (str, "0", None),               # device index, device path or video/image file
    "width_px": (int, 640, _positive),
    "height_px": (int, 480, _positive),
    "fps": (float, 30.0, _positive),          # frames analysed per second (a file is paced to it)
    "focal_px": (float, 600.0, _positive),    # pinhole intrinsics; principal point at the centre
    "position_m": (list, [0.0, 1.15, 0.12], _vec_check(3)),   # camera in the robot frame
    "yaw_rad": (float, 0.0, None),
    "pitch_rad": (float, 0.0, None),          # positive: looking down
    "face_width_m": (float, 0.15, _positive), # distance from face size
    "scale_factor": (float, 1.15, lambda v: None if v > 1 else "must be above 1"),
    "min_neighbors": (int, 5, _positive),
    "min_face_px": (int, 40, _positive),
    "detect_width_px": (int, 400, _positive), # frames are downscaled to this for detection
    "equalize": (str, "none", lambda v: None if v in ("none", "global", "clahe") else "must be none, global or clahe"),
    "tape_hsv": (dict, {"yellow": [24, 120, 150, 35, 255, 255], "blue": [100, 150, 80, 125, 255, 255]},
                 _hsv_ranges_check),
    "min_tape_px": (int, 150, _positive),
    "track_max_jump_m": (float, 0.5, _positive),
    "retry_s": (float, 2.0, _positive),
}
LOG_SCHEMA = {
    "level": (str, "INFO", lambda x: None if x.upper() in LOG_LEVELS else f"must be one of {LOG_LEVELS}"),
    "interactions_path": (str, None, None),
}


@dataclass
class KVConfig:
    backend: str = "memory"
    url: str = "redis://127.0.0.1:6379/0"
    namespace: str = "actroid1"
    snapshot_path: Path | None = None


@dataclass
class RulesConfig:
    directory: Path = Path("rules")
    poll_s: float = 0.25
    idle_s: float = 8.0
    parametric: bool = True
    language: str = "en"
    fallback_sentence: str = "Can you say it one more time, please?"
    robot_name: str = "Actroid"
    locations: dict = field(default_factory=dict)
    stopwords_file: str | None = None
    budget_s: float = 0.2
    rule_budget_s: float = 0.05
    max_overruns: int = 3
    import_budget_s: float = 2.0


@dataclass
class SpeechConfig:
    backend: str = "text"
    vosk_model: str | None = None
    device: str | None = None
    vad_window_s: float = 0.3
    vad_ratio: float = 0.9
    vad_mode: int = 1
    names: list = field(default_factory=list)

    @property
    def backend_for_files(self) -> str:
        """What `rmdb sense speech` uses when the daemon's backend hears no audio."""
        return "pocketsphinx" if self.backend == "text" else self.backend


@dataclass
class GazeConfig:
    track_speaker: bool = True
    update_s: float = 0.1
    min_change_rad: float = 0.05
    alpha: float = 0.5
    approach_s: float = 0.5


@dataclass
class TTSConfig:
    backend: str = "silent"
    voice: str = "en"
    output: str = "wav"
    wav_dir: str | None = "~/.cache/rmdb/speech"
    words_per_s: float = 2.5


@dataclass
class CameraConfig:
    backend: str = "none"
    source: str = "0"
    width_px: int = 640
    height_px: int = 480
    fps: float = 30.0
    focal_px: float = 600.0
    position_m: list = field(default_factory=lambda: [0.0, 1.15, 0.12])
    yaw_rad: float = 0.0
    pitch_rad: float = 0.0
    face_width_m: float = 0.15
    scale_factor: float = 1.15
    min_neighbors: int = 5
    min_face_px: int = 40
    detect_width_px: int = 400
    equalize: str = "none"
    tape_hsv: dict = field(default_factory=lambda: {"yellow": [24, 120, 150, 35, 255, 255],
                                                    "blue": [100, 150, 80, 125, 255, 255]})
    min_tape_px: int = 150
    track_max_jump_m: float = 0.5
    retry_s: float = 2.0


@dataclass
class ControlConfig:
    socket_path: Path
    max_line_bytes: int = 65536
    idle_timeout_s: float = 60.0


@dataclass
class Config:
    path: Path
    robot_description: Path
    clock: str
    executor: ExecutorConfig
    driver_name: str
    driver_options: dict[str, dict]
    control: ControlConfig
    gestures_directory: Path
    gestures_database: Path | None = None
    gesture_correction: tuple[str, ...] | None = None   # None: the gesture files' database.key_pose_correction
    log_level: str = "INFO"
    kv: KVConfig = field(default_factory=KVConfig)
    rules: RulesConfig = field(default_factory=RulesConfig)
    interactions_path: Path | None = None
    transition: "TransitionConfig | None" = None
    speech: SpeechConfig = field(default_factory=SpeechConfig)
    tts: TTSConfig = field(default_factory=TTSConfig)
    gaze: GazeConfig = field(default_factory=GazeConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    raw: dict = field(default_factory=dict, repr=False)

    @property
    def driver(self) -> dict:
        """Options of the selected driver."""
        return self.driver_options[self.driver_name]


class _Validator:
    def __init__(self, doc: YamlDocument):
        self.path = doc.path
        self.doc = doc

    def error(self, keys: tuple, msg: str) -> ConfigError:
        line = self.doc.line(keys)
        where = f"{self.path}:{line}" if line else str(self.path)
        return ConfigError(f"{where}: key '{format_key_path(keys)}': {msg}")

    def section(self, doc: dict, keys: tuple[str, ...], schema: dict) -> dict:
        block = doc.get(keys[-1]) if keys else doc
        if block is None:
            block = {}
        if not isinstance(block, dict):
            raise self.error(keys, f"expected a mapping, got {type(block).__name__}")
        for k in block:
            if k not in schema:
                raise self.error(keys + (str(k),), f"unknown key (known: {', '.join(schema)})")
        out = {}
        for k, (typ, default, check) in schema.items():
            v = block.get(k, default)
            out[k] = self.value(keys + (k,), v, typ, check)
        return out

    def value(self, keys, v, typ, check):
        if v is None:
            return None
        if typ is bool:
            if not isinstance(v, bool):
                raise self.error(keys, f"expected true or false, got {v!r}")
        elif typ is int:
            if isinstance(v, bool) or not isinstance(v, int):
                raise self.error(keys, f"expected an integer, got {v!r}")
        elif typ is float:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise self.error(keys, f"expected a number, got {v!r}")
            v = float(v)
            if v != v or v in (float("inf"), float("-inf")):
                raise self.error(keys, f"expected a finite number, got {v!r}")
        elif typ is str:
            if not isinstance(v, (str, int, float)) or isinstance(v, bool):
                raise self.error(keys, f"expected a string, got {v!r}")
            v = str(v)
        elif typ is list:
            if not isinstance(v, list):
                raise self.error(keys, f"expected a list, got {v!r}")
        elif typ is dict:
            if not isinstance(v, dict):
                raise self.error(keys, f"expected a mapping, got {v!r}")
        if check is not None and (msg := check(v)):
            if isinstance(msg, tuple):  # an error at a leaf inside the value
                sub, msg = msg
                leaf = v
                for k in sub:
                    leaf = leaf[k]
                raise self.error(tuple(keys) + tuple(sub), f"{msg}, got {leaf!r}")
            raise self.error(keys, f"{msg} (got {v!r})")
        return v


def _resolve(base: Path, p: str | None) -> Path | None:
    if p is None:
        return None
    p = Path(os.path.expandvars(os.path.expanduser(p)))
    return p if p.is_absolute() else (base / p).resolve()


def load_config(path: str | os.PathLike | None = None, driver: str | None = None) -> Config:
    """Load and validate a config file (default: the shipped config.yaml)."""
    path = Path(path) if path is not None else DEFAULT_CONFIG
    parsed = load_strict_yaml(path, "config", ConfigError, max_bytes=MAX_CONFIG_BYTES)
    doc = parsed.data
    if doc is None:
        doc = {}
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    v = _Validator(parsed)
    known = {"robot", "clock", "executor", "driver", "control", "gestures", "logging", "kv", "rules",
             "transition", "speech", "camera", "tts", "gaze"}
    for k in doc:
        if k not in known:
            raise v.error((str(k),), f"unknown section (known: {', '.join(sorted(known))})")
    base = path.resolve().parent

    robot = v.section(doc, ("robot",), {"description": (str, "database/robot.yaml", None)})
    clock = v.value(("clock",), doc.get("clock", "real"), str,
                    lambda x: None if x in ("real", "virtual") else "must be 'real' or 'virtual'")
    ex = v.section(doc, ("executor",), EXECUTOR_SCHEMA)
    ex["layers"] = tuple(ex["layers"])

    drv = doc.get("driver") or {}
    if not isinstance(drv, dict):
        raise v.error(("driver",), "expected a mapping")
    for k in drv:
        if k not in ("name", *DRIVERS):
            raise v.error(("driver", str(k)), f"unknown key (known: name, {', '.join(DRIVERS)})")
    name = driver or drv.get("name", "mock")
    if name not in DRIVERS:
        raise v.error(("driver", "name"), f"unknown driver {name!r}; choose one of {DRIVERS}")
    options = {
        "mock": v.section(drv, ("driver", "mock"), MOCK_SCHEMA),
        "can": v.section(drv, ("driver", "can"), CAN_SCHEMA),
        "serial": v.section(drv, ("driver", "serial"), SERIAL_SCHEMA),
    }
    for opts in options.values():
        for key in ("channel_map", "record_path"):
            if opts.get(key):
                opts[key] = str(_resolve(base, opts[key]))

    control = v.section(doc, ("control",), CONTROL_SCHEMA)
    gestures = v.section(doc, ("gestures",), GESTURES_SCHEMA)
    logging_ = v.section(doc, ("logging",), LOG_SCHEMA)
    tr = v.section(doc, ("transition",), TRANSITION_SCHEMA)
    from .motion.planning.rrt import RRTConfig
    from .motion.planning.transition import TransitionConfig

    transition = TransitionConfig(
        blend_threshold_rad=tr["blend_threshold_rad"], search_tolerance_m=tr["search_tolerance_m"],
        verify_tolerance_m=tr["verify_tolerance_m"], budget_s=tr["budget_s"],
        rrt=RRTConfig(step=tr["rrt_step_rad"], connect=tr["rrt_connect_rad"], n_subtrees=tr["rrt_subtrees"],
                      max_nodes=tr["rrt_max_nodes"], margin=tr["rrt_margin_rad"]))
    kv = v.section(doc, ("kv",), KV_SCHEMA)
    kv["snapshot_path"] = _resolve(base, kv["snapshot_path"])
    rules = v.section(doc, ("rules",), RULES_SCHEMA)
    rules["directory"] = _resolve(base, rules["directory"])
    rules["locations"] = {k: tuple(float(c) for c in loc) for k, loc in rules["locations"].items()}
    if rules["stopwords_file"]:
        rules["stopwords_file"] = str(_resolve(base, rules["stopwords_file"]))
    from .interaction.keywords import load_stop_words

    try:
        load_stop_words(rules["language"], rules["stopwords_file"])
    except ConfigError as exc:
        raise v.error(("rules", "language"), str(exc).split(": ", 1)[-1]) from None
    speech = v.section(doc, ("speech",), SPEECH_SCHEMA)
    if speech["vosk_model"]:
        speech["vosk_model"] = str(_resolve(base, speech["vosk_model"]))
    camera = v.section(doc, ("camera",), CAMERA_SCHEMA)
    tts = v.section(doc, ("tts",), TTS_SCHEMA)
    gaze = v.section(doc, ("gaze",), GAZE_SCHEMA)
    if tts["wav_dir"]:
        tts["wav_dir"] = str(_resolve(base, tts["wav_dir"]))

    return Config(
        path=path,
        robot_description=_resolve(base, robot["description"]),
        clock=clock,
        executor=ExecutorConfig(**ex),
        driver_name=name,
        driver_options=options,
        control=ControlConfig(_resolve(base, control["socket_path"]), control["max_line_bytes"],
                              control["idle_timeout_s"]),
        gestures_directory=_resolve(base, gestures["directory"]),
        gestures_database=_resolve(base, gestures["database"]),
        gesture_correction=(None if gestures["correction"] is None
                            else tuple(n.upper() for n in gestures["correction"])),
        log_level=logging_["level"].upper(),
        kv=KVConfig(**kv),
        rules=RulesConfig(**rules),
        interactions_path=_resolve(base, logging_["interactions_path"]),
        transition=transition,
        speech=SpeechConfig(**speech),
        camera=CameraConfig(**camera),
        tts=TTSConfig(**tts),
        gaze=GazeConfig(**gaze),
        raw=doc,
    )
