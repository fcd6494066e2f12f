"""`rmdb`: every user-facing command.

    rmdb run [--config FILE] [--driver mock|can|serial]     the daemon
    rmdb gesture NAME [--param k=v ...] [--wait]            play a gesture on the daemon
    rmdb gesture --list                                     gestures and their parameters
    rmdb hear "SENTENCE" [--speaker-at x,y,z]               an utterance, as if recognised
    rmdb person at ID x,y,z | rmdb person leave ID          people arriving, moving, leaving
    rmdb rules check [DIR]                                  validate rule files
    rmdb stop                                               immediate safe hold
    rmdb status [--json]                                    health, motion, tick statistics
    rmdb robot info [--json]                                the robot description
    rmdb robot check POSE.yaml [--json]                     collisions and limit violations
    rmdb bench drivers [--json [OUT]]                       driver and collision benchmarks
    rmdb bench executor [--seconds N] [--json [OUT]]        tick timing against a bare loop
    rmdb bench rules [--rules N] [--json [OUT]]             selection latency over N rules
    rmdb bench transitions [--trials N] [--seed S] [--json [OUT]]   interruption planning
    rmdb plot transition [--from A --to B --at S] --out PNG  hand speed through a transition

Exit codes: 0 success, 1 the command failed (the message says why), 2 bad usage,
3 no daemon is running.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
from pathlib import Path

from .errors import RmdbError
from .paths import shipped

EXIT_FAILED, EXIT_USAGE, EXIT_NO_DAEMON = 1, 2, 3
LOG_FORMAT = "%(asctime)s %(levelname)-7s %(name)s: %(message)s"


def _config(args):
    from .config import load_config

    cfg = load_config(args.config or os.environ.get("RMDB_CONFIG"),
                      driver=getattr(args, "driver", None))
    if getattr(args, "socket", None):
        cfg.control.socket_path = Path(args.socket).resolve()
    return cfg


def _socket_path(args) -> Path:
    return _config(args).control.socket_path


def _emit_json(obj, dest: str) -> None:
    text = json.dumps(obj, indent=2, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
    if dest in (None, "-"):
        print(text)
    else:
        from .atomic import atomic_write_text

        atomic_write_text(dest, text + "\n")
        print(f"wrote {dest}", file=sys.stderr)


REQUEST_TIMEOUT_S = 10.0     # a daemon that answers nothing in this long is reported as hung
WAIT_TIMEOUT_S = 120.0       # ... unless the request waits for a gesture or an interaction


def _call(args, cmd: str, payload: dict | None = None, waits: bool = False) -> dict:
    """One request to the daemon; every failure is one clear line (NoDaemonError: exit 3,
    RmdbError: exit 1), never a traceback."""
    from .daemon.control import request

    timeout_s = getattr(args, "timeout", None) or (WAIT_TIMEOUT_S if waits else REQUEST_TIMEOUT_S)
    reply = request(_socket_path(args), cmd, payload, timeout_s=timeout_s)
    if not reply.get("ok"):
        err = reply.get("error", {})
        raise RmdbError(f"daemon refused {cmd}: {err.get('message')} ({err.get('code')})")
    return reply["result"]


def _parse_value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


# ---- commands ----------------------------------------------------------------------------------
def cmd_run(args) -> int:
    from .daemon.app import run_daemon

    cfg = _config(args)
    logging.getLogger().setLevel(cfg.log_level)
    return run_daemon(cfg)


def cmd_gesture(args) -> int:
    if args.list:
        result = _call(args, "gestures")
        if args.json:
            _emit_json(result, args.json)
            return 0
        for g in result["gestures"]:
            fmt = (lambda v, p: f"{int(v)}" if p["integer"] else f"{v:g}")
            params = ", ".join(f"{k} [{fmt(p['min'], p)}, {fmt(p['max'], p)}] = {fmt(p['default'], p)}"
                               for k, p in g["parameters"].items())
            print(f"{g['name']:<14} {g['layer']:<8} {g['description']}" + (f"\n{'':23}{params}" if params else ""))
        for name, why in result.get("rejected", {}).items():
            print(f"rejected {name}: {why}", file=sys.stderr)
        return 0
    if not args.name:
        print("rmdb gesture: give a gesture NAME or --list", file=sys.stderr)
        return EXIT_USAGE
    params = {}
    for item in args.param or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            print(f"rmdb gesture: --param expects key=value, got {item!r}", file=sys.stderr)
            return EXIT_USAGE
        params[key] = _parse_value(value)
    result = _call(args, "gesture", {"name": args.name, "params": params, "wait": args.wait,
                                     "layer": args.layer}, waits=bool(args.wait))
    if args.json:
        _emit_json(result, args.json)
    else:
        extra = f" -> {result['outcome']}" if "outcome" in result else ""
        print(f"{result['gesture']} on {result['layer']} ({result['duration_s']:.2f} s) "
              f"{json.dumps(result['params'])}{extra}")
    return 0


def _triple(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise RmdbError(f"expected x,y,z in metres (finite numbers), got {text!r}")
    return values


def cmd_hear(args) -> int:
    payload = {"sentence": args.sentence, "speaker": args.speaker}
    if args.speaker_at:
        payload["speaker_at"] = _triple(args.speaker_at)
    rec = _call(args, "hear", payload, waits=True)
    if args.json:
        _emit_json(rec, args.json)
        return 0
    gestures = ", ".join(f"{g['name']}{json.dumps(g['params']) if g['params'] else ''}"
                         for g in rec.get("gestures", []))
    print(f"rule {rec['rule']} (score {rec['score']:.0f}): \"{rec['sentence']}\" [{rec['emotion']}]"
          + (f" with {gestures}" if gestures else "") + (" (interrupting)" if rec["interrupted"] else ""))
    return 0


def cmd_person(args) -> int:
    payload = {"id": args.id}
    if args.action == "leave":
        payload["leave"] = True
    else:
        payload["at"] = _triple(args.at or "")
    print(json.dumps(_call(args, "person", payload)))
    return 0


def cmd_rules(args) -> int:
    from .interaction.audit import scan_file
    from .interaction.rules import RuleSet

    cfg = None if args.directory else _config(args)
    directory = Path(args.directory) if args.directory else cfg.rules.directory
    rs = RuleSet(directory, *([cfg.rules.import_budget_s] if cfg else []))
    rules = rs.rules()
    files = sorted(directory.glob("*.py")) if directory.is_dir() else []
    powers = {p.name: found for p in files if not p.name.startswith(("_", ".")) and (found := scan_file(p))}
    report = {"directory": str(directory), "rules": [f"{r._rmdb_file.name}:{type(r).__name__}" for r in rules],
              "errors": {str(k): v for k, v in rs.errors.items()}, "powers": powers,
              "note": RULES_ARE_TRUSTED}
    if args.json:
        _emit_json(report, args.json)
    else:
        for name in report["rules"]:
            print(f"ok    {name}")
        for err in report["errors"].values():
            print(f"error {err}")
        for name, found in powers.items():
            for what in found:
                print(f"uses  {name} {what}")
        print(f"{len(rules)} rules loaded, {len(rs.errors)} files with errors, "
              f"{len(powers)} files using powerful modules or calls")
        print(f"note: {RULES_ARE_TRUSTED}")
    return EXIT_FAILED if rs.errors else 0


RULES_ARE_TRUSTED = ("rules are trusted code: they run inside the daemon with its permissions; "
                     "rules.budget_s bounds how long they run, not what they can do")


def cmd_say(args) -> int:
    reply = _call(args, "say", {"sentence": args.sentence, "emotion": args.emotion}, waits=True)
    if reply.get("errors"):
        raise RmdbError(f"speech failed: {'; '.join(reply['errors'])}")
    print(f"speaking ({args.emotion.lower()})")
    return 0


def cmd_demo(args) -> int:
    from .experiments.demo import run_demo

    speed = args.speed if args.speed and args.speed > 0 else None
    summary = run_demo(args.scenario, args.config, speed, args.out, args.system, gif=not args.no_gif)
    if args.json:
        _emit_json(summary, args.json)
    bad = summary["colliding_frames"] or summary["missed_ticks"]
    return EXIT_FAILED if bad else 0


def cmd_report(args) -> int:
    from .experiments.report import format_table, report

    rep = report(args.logs, args.plots)
    print(format_table(rep), file=sys.stderr if args.json in (None, "-") and args.json is not None else sys.stdout)
    if args.json:
        _emit_json(rep, args.json)
    return 0


def cmd_experiment(args) -> int:
    """The four systems of chapter 6 on one scenario, then their report."""
    from .experiments.demo import SYSTEMS, run_demo
    from .experiments.report import format_table, report

    out = Path(args.out)
    logs = []
    for system in SYSTEMS:
        run_demo(args.scenario, args.config, None, out / system.replace("+", "_"), system,
                 echo=None, gif=False)
        logs.append(str(out / system.replace("+", "_") / "interactions.jsonl"))
    rep = report(logs, str(out))
    print(format_table(rep))
    _emit_json(rep, args.json or str(out / "report.json"))
    return 0


def cmd_stop(args) -> int:
    _call(args, "stop")
    print("holding")
    return 0


def cmd_status(args) -> int:
    st = _call(args, "status")
    if args.json:
        _emit_json(st, args.json)
        return 0
    ex, drv = st["executor"], st["driver"]
    layers = ", ".join(f"{k}={v or '-'}" for k, v in ex["layers"].items())
    print(f"daemon pid {st['pid']}, up {st['uptime_s']:.0f} s, {st['rss_mb']:.0f} MB, clock {st['clock']}")
    print(f"driver {drv['backend']}: {drv['state']}, {drv['frames_written']} frames written, "
          f"{drv['frames_dropped']} dropped, {drv['errors']} errors"
          + (f", last error: {drv['last_error']}" if drv["last_error"] else ""))
    print(f"motion: {layers}" + (f"; HOLDING ({ex['hold_reason']})" if ex["holding"] else ""))
    print(f"ticks {ex['ticks']} at {ex['rate_hz']:g} Hz, {ex['missed']} missed; lateness p50 "
          f"{ex['lateness_ms']['p50']:.2f} ms p99 {ex['lateness_ms']['p99']:.2f} ms; compute p99 "
          f"{ex['compute_ms']['p99']:.3f} ms; {ex['clamped_ticks']} clamped ticks")
    il = st.get("interaction_log")
    if il:
        print(f"interaction log {il['path'] or '(off)'}: {il['written']} written, {il['pending']} waiting, "
              f"{il['failed_writes']} failed writes, {il['dropped']} dropped"
              + (f", last error: {il['last_error']}" if il["last_error"] else ""))
    return 0


def cmd_robot(args) -> int:
    from .robot import load_description
    from .robot.collision import SelfCollisionChecker
    from .robot.pose_file import check_pose, load_pose_file

    robot = load_description(args.description or _config(args).robot_description)
    if args.robot_cmd == "info":
        info = {
            "name": robot.name, "description": str(robot.path), "channels": robot.n_channels,
            "model_dof": int(robot.model_channels.size),
            "by_part": {p: int(robot.part_indices(p).size) for p in
                        ("face", "neck", "torso", "arm_l", "arm_r", "hand_l", "hand_r")},
            "links": len(robot.links), "checked_pairs": int(SelfCollisionChecker(robot).pairs.shape[0]),
            "limits": [{"index": c.index, "name": c.name, "part": c.part, "unit": c.unit,
                        "lower": c.lower, "upper": c.upper, "velocity": c.velocity,
                        "neutral": c.neutral, "modelled": bool(c.index in set(robot.model_channels))}
                       for c in robot.channels],
        }
        if args.json:
            _emit_json(info, args.json)
            return 0
        print(f"{info['name']}: {info['channels']} channels, {info['model_dof']} model DOF, "
              f"{info['links']} collision capsules, {info['checked_pairs']} checked pairs")
        print("  " + ", ".join(f"{k} {v}" for k, v in info["by_part"].items()))
        print(f"  {'#':>2} {'channel':<20}{'part':<8}{'unit':<5}{'lower':>7}{'upper':>7}{'vel/s':>7}"
              f"{'neutral':>8}  model")
        for c in info["limits"]:
            print(f"  {c['index']:>2} {c['name']:<20}{c['part']:<8}{c['unit']:<5}{c['lower']:>7.2f}"
                  f"{c['upper']:>7.2f}{c['velocity']:>7.1f}{c['neutral']:>8.2f}  "
                  f"{'yes' if c['modelled'] else '-'}")
        return 0
    pose = load_pose_file(args.pose, robot)
    report = check_pose(robot, pose)
    if args.json:
        _emit_json(report, args.json)
    else:
        for v in report["limit_violations"]:
            print(f"limit: {v['channel']} = {v['value']:.3f} outside [{v['lower']}, {v['upper']}]")
        for c in report["collisions"]:
            print(f"collision: {c['links'][0]} / {c['links'][1]} ({-c['penetration_m'] * 1000:.1f} mm deep)")
        print("ok: no collision, within limits" if report["ok"] else
              f"{len(report['collisions'])} collisions, {len(report['limit_violations'])} limit violations")
    return 0 if report["ok"] else EXIT_FAILED


def cmd_bench(args) -> int:
    if args.bench_cmd == "drivers":
        from .bench.drivers_bench import run as bench
        result = bench(seconds=args.seconds)
    elif args.bench_cmd == "transitions":
        from .bench.transitions_bench import run as bench
        result = bench(trials=args.trials, seed=args.seed, ompl=not args.no_ompl, config_path=args.config)
    elif args.bench_cmd == "synthesis":
        from .bench.synthesis_bench import run as bench
        result = bench(args.database)
    elif args.bench_cmd == "precision":
        from .bench.precision_bench import run as bench
        ns = [int(x) for x in args.n.split(",")] if args.n else None
        corr = {"on": True, "off": False, None: None}[args.correction]
        result = bench(args.gesture, ns, args.samples, args.seed, config_path=args.config, correction=corr)
    elif args.bench_cmd == "soak":
        from .bench.soak_bench import run as bench
        result = bench(hours=args.hours, seed=args.seed, config_path=args.config)
    elif args.bench_cmd == "realclock-soak":
        from .bench.realclock_soak import run as bench
        result = bench(minutes=args.minutes, faults=not args.no_faults, seed=args.seed,
                       keep_dir=args.keep)
    elif args.bench_cmd == "camera":
        from .bench.camera_bench import run as bench
        result = bench(seconds=args.seconds, config_path=args.config, photo=args.photo)
    elif args.bench_cmd == "speech":
        from .sensors.commands import bench_speech
        result = bench_speech(args.data, args.backend)
    elif args.bench_cmd == "rules":
        from .bench.rules_bench import run as bench
        result = bench(n_rules=args.rules, events=args.events)
    else:
        from .bench.executor_bench import run as bench
        result = bench(seconds=args.seconds, config_path=args.config)
    _emit_json(result, args.json or "-")
    return 0


def cmd_render(args) -> int:
    """The robot model performing a gesture (or a retargeted capture), as an animated GIF."""
    import numpy as np

    from .config import load_config
    from .motiondb.library import library_from_config
    from .experiments.plots import robot_gif
    from .robot import load_description

    cfg = load_config(args.config)
    robot = load_description(cfg.robot_description)
    lib = library_from_config(cfg, robot)
    params = {}
    for item in args.param or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise RmdbError(f"--param expects key=value, got {item!r}")
        params[key] = _parse_value(value)
    traj = lib.synthesize(args.gesture, params)
    q = robot.full_frames(traj.channels, traj.positions)
    t = np.arange(len(q)) / traj.rate_hz
    robot_gif(Path(args.out), robot, t, q, fps=args.fps)
    print(f"wrote {args.out}: {traj.name} {traj.params}, {t[-1]:.1f} s")
    return 0


def cmd_db(args) -> int:
    from .motion.classify import commands as c

    if args.db_cmd == "retarget":
        result = _db_retarget(args)
        _emit_json(result, args.json or "-")
        return 0
    if args.db_cmd in ("build", "info"):
        from .config import load_config
        from .motiondb import build as db_build
        from .motiondb import store as database

        if args.db_cmd == "info":
            from .robot import load_description

            result = database.info(args.directory, load_description(load_config(args.config).robot_description))
            for name, why in result["rejected"].items():
                print(f"rejected {name}: {why}", file=sys.stderr)
            if not args.json:
                for name, g in result["gestures"].items():
                    ranges = ", ".join(f"{k} [{a:.2f}, {b:.2f}]" for k, (a, b) in g["parameters"].items())
                    print(f"{name:<16} {g['examples']:3d} examples, {g['frames']:4d} frames, key {g['key_frame']:3d}"
                          f"  {g['origin']:<9} {ranges}")
                return 0
        else:
            from .motiondb.library import GestureLibrary
            from .robot import load_description

            cfg = load_config(args.config)
            robot = load_description(cfg.robot_description)
            lib = GestureLibrary(robot, cfg.gestures_directory, cfg.executor.rate_hz)
            from .motiondb.build_spec import load_build_spec

            spec = load_build_spec(args.build_spec, args.data)
            result = db_build.build(args.out, spec, robot, lib, progress=lambda m: print(m, file=sys.stderr))
        _emit_json(result, args.json or "-")
        return 0
    if args.db_cmd == "evaluate":
        result = c.cmd_evaluate(args.data, args.persons, args.method, args.queries_per_gesture,
                                args.seed, refine=not args.no_refine, k_m=args.k_m, k_a=args.k_a,
                                levels=args.levels, expand=args.expand, protocol=args.protocol)
        for m, v in result["methods"].items():
            print(f"{m:11s} mAP {v['mean_average_precision']:.3f}  recall@0FP {v['mean_recall_at_0fp']:.3f} "
                  f"(min {v['min_recall_at_0fp']:.3f})  in top {v['top_n']} {v['mean_found_in_top']:.3f}  "
                  f"build {v['build_s']:.1f} s "
                  f"({v['build_frames_per_s']:.0f} frames/s)  query p50 {v['query_ms']['p50']:.1f} ms",
                  file=sys.stderr)
    elif args.db_cmd == "query":
        result = c.cmd_query(args.data, args.query, args.top, args.method, refine=not args.no_refine,
                             expand=args.expand)
    else:
        result = c.cmd_codebook(args.data, args.out, args.method)
    for item in result.get("skipped", []):
        print(f"skipped {item['file']}: {item['reason']}", file=sys.stderr)
    _emit_json(result, args.json or "-")
    return 0


def cmd_sense(args) -> int:
    from .config import load_config
    from .sensors import commands as c

    cfg = load_config(args.config)
    if args.sense_cmd == "speech":
        result = c.sense_speech(args.file, args.backend or cfg.speech.backend_for_files,
                                cfg.speech.vosk_model, cfg.rules.language)
        if not args.json:
            for u in result["utterances"]:
                words = " ".join(f"{w['word']}({w['confidence']:.2f})" for w in u["words"])
                top = sorted(u["keywords"].items(), key=lambda kv: -kv[1])[:6]
                print(f"[{u['start_s']:.2f}-{u['end_s']:.2f} s] {words}")
                print("  keywords: " + ", ".join(f"{k}={v:.0f}" for k, v in top))
            return 0
    else:
        result = c.sense_faces(args.source, cfg.camera)
        if not args.json:
            print(f"{len(result['people'])} people; speaker: {result['speaker'] or 'none'}")
            for p in result["people"]:
                x, y, z = p["position_m"]
                print(f"  {p['id']}: at ({x:+.2f}, {y:+.2f}, {z:+.2f}) m, face {p['face_px'][2]} px")
            return 0
    _emit_json(result, args.json)
    return 0


def _db_retarget(args) -> dict:
    import numpy as np

    from .atomic import atomic_open
    from .config import load_config
    from .motion.mocap.load import LoadOptions, load_capture, parse_source
    from .motion.mocap.skeleton_map import load_skeleton_map
    from .motion.retarget import retarget
    from .experiments.plots import robot_gif
    from .robot import load_description

    cfg = load_config(args.config)
    robot = load_description(cfg.robot_description)
    fmt, path = parse_source(args.capture)
    seq = load_capture(path, "kinect" if fmt == "msrc12" else fmt, LoadOptions(skeleton=args.skeleton))
    mapping = load_skeleton_map(args.skeleton or seq.skeleton)
    if not mapping.retarget:
        raise RmdbError(f"{mapping.path}: the skeleton mapping has no 'retarget' section")
    out = retarget(seq, robot, mapping.retarget)
    result = {"capture": str(path), "skeleton": mapping.name, "frames": int(len(out.q)),
              "rate_hz": out.rate_hz, "mean_error_m": out.mean_error_m,
              "max_error_m": float(np.nanmax(out.error_m))}
    if args.out:
        with atomic_open(args.out, "wb") as fh:
            np.savez(fh, q=out.q, error_m=out.error_m, rate_hz=np.array(out.rate_hz),
                     channels=np.array(robot.channel_names))
        result["out"] = args.out
    if args.gif:
        robot_gif(Path(args.gif), robot, np.arange(len(out.q)) / out.rate_hz, out.q)
        result["gif"] = args.gif
    return result


def cmd_plot(args) -> int:
    if args.plot_cmd in ("scalogram", "histogram"):
        from .motion.classify import commands as c

        if args.plot_cmd == "scalogram":
            info = c.plot_scalogram(args.capture, args.out)
        else:
            info = c.plot_histogram(args.capture, args.codebook, args.data, args.out)
        print(f"wrote {info['out']}")
        return 0
    if args.plot_cmd == "coverage":
        from .experiments.plots import plot_coverage

        info = plot_coverage(args.out, args.gesture, args.n, args.samples, config_path=args.config)
        print(f"wrote {info['out']} (n = {info['n']}, mean error {info['mean_error']:.3f} {info['unit']})")
        return 0
    from .experiments.plots import plot_transition

    info = plot_transition(args.out, args.from_, args.to, args.at, config_path=args.config)
    print(f"wrote {info['out']} ({info['method']}, {info['transition_frames']} frames)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rmdb", description="rmdb-runtime: android gesture runtime")
    p.add_argument("--config", help="config file (default: $RMDB_CONFIG or the shipped config.yaml)")
    p.add_argument("--socket", help="control socket path (overrides the config)")
    p.add_argument("--timeout", type=float, metavar="S",
                   help=f"seconds to wait for the daemon's reply (default {REQUEST_TIMEOUT_S:g}; "
                        f"{WAIT_TIMEOUT_S:g} for requests that wait)")
    sub = p.add_subparsers(dest="cmd", required=True)

    r = sub.add_parser("run", help="run the daemon")
    r.add_argument("--driver", choices=["mock", "can", "serial"], help="override driver.name")
    r.set_defaults(func=cmd_run)

    g = sub.add_parser("gesture", help="play a gesture on the running daemon")
    g.add_argument("name", nargs="?")
    g.add_argument("--param", "-p", action="append", metavar="KEY=VALUE")
    g.add_argument("--list", action="store_true", help="list gestures and their parameters")
    g.add_argument("--layer", help="layer to play on (default: the gesture's own)")
    g.add_argument("--wait", action="store_true", help="return when the gesture ends")
    g.add_argument("--json", nargs="?", const="-", metavar="OUT")
    g.set_defaults(func=cmd_gesture)

    h = sub.add_parser("hear", help="inject an utterance as if recognised")
    h.add_argument("sentence")
    h.add_argument("--speaker-at", metavar="X,Y,Z", help="speaker position, metres, robot frame")
    h.add_argument("--speaker", default="speaker", help="speaker id")
    h.add_argument("--json", nargs="?", const="-", metavar="OUT")
    h.set_defaults(func=cmd_hear)

    pe = sub.add_parser("person", help="a person arrives, moves or leaves")
    pe.add_argument("action", choices=["at", "leave"])
    pe.add_argument("id")
    pe.add_argument("at", nargs="?", metavar="X,Y,Z")
    pe.set_defaults(func=cmd_person)

    ru = sub.add_parser("rules", help="episode rules")
    rusub = ru.add_subparsers(dest="rules_cmd", required=True)
    rc_ = rusub.add_parser("check", help="load and validate every rule file")
    rc_.add_argument("directory", nargs="?")
    rc_.add_argument("--json", nargs="?", const="-", metavar="OUT")
    ru.set_defaults(func=cmd_rules)

    rn = sub.add_parser("render", help="the robot model performing a gesture, as a GIF")
    rn.add_argument("gesture")
    rn.add_argument("--param", "-p", action="append", metavar="KEY=VALUE")
    rn.add_argument("-o", "--out", required=True, help="GIF file")
    rn.add_argument("--fps", type=float, default=10.0)
    rn.set_defaults(func=cmd_render)

    dm = sub.add_parser("demo", help="a scripted multi-party scenario on the mock robot")
    dm.add_argument("--scenario", help="scenario YAML (default: scenarios/reception.yaml)")
    dm.add_argument("--speed", type=float, default=0.0,
                    help="times real time on the virtual clock (0, the default: as fast as possible)")
    dm.add_argument("--system", default="I+P", choices=["UI+NP", "I+NP", "UI+P", "I+P"],
                    help="thesis chapter 6: (un)interruptible x (non-)parametric")
    dm.add_argument("--out", help="report folder (default: demo-report-<scenario>)")
    dm.add_argument("--no-gif", action="store_true", help="skip the animated GIF")
    dm.add_argument("--json", nargs="?", const="-", metavar="OUT")
    dm.set_defaults(func=cmd_demo)

    rp = sub.add_parser("report", help="chapter-6 measures from interaction logs, per system")
    rp.add_argument("logs", nargs="+", metavar="LOG")
    rp.add_argument("--plots", metavar="DIR", help="write Fig. 6.2/6.4/6.5-style PNGs here")
    rp.add_argument("--json", nargs="?", const="-", metavar="OUT")
    rp.set_defaults(func=cmd_report)

    xp = sub.add_parser("experiment", help="one scenario under the four systems (UI+NP ... I+P), reported")
    xp.add_argument("--scenario", help="scenario YAML (default: scenarios/reception.yaml)")
    xp.add_argument("--out", default="experiment-report")
    xp.add_argument("--json", metavar="OUT", help="default: OUT/report.json")
    xp.set_defaults(func=cmd_experiment)

    sy = sub.add_parser("say", help="speak a sentence now (interrupts current speech)")
    sy.add_argument("sentence")
    sy.add_argument("--emotion", default="NORMAL", type=str.upper,
                    choices=["NORMAL", "SAD", "ANGRY", "JOYFUL", "HAPPY"])
    sy.set_defaults(func=cmd_say)

    s = sub.add_parser("stop", help="immediate safe hold")
    s.set_defaults(func=cmd_stop)

    st = sub.add_parser("status", help="daemon status")
    st.add_argument("--json", nargs="?", const="-", metavar="OUT")
    st.set_defaults(func=cmd_status)

    rb = sub.add_parser("robot", help="inspect the robot description")
    rb.add_argument("--description", help="robot description YAML (default: from config)")
    rsub = rb.add_subparsers(dest="robot_cmd", required=True)
    ri = rsub.add_parser("info")
    ri.add_argument("--json", nargs="?", const="-", metavar="OUT")
    rc = rsub.add_parser("check")
    rc.add_argument("pose", help="YAML mapping channel -> value (unlisted channels neutral)")
    rc.add_argument("--json", nargs="?", const="-", metavar="OUT")
    rb.set_defaults(func=cmd_robot)

    pl = sub.add_parser("plot", help="PNG plots")
    plsub = pl.add_subparsers(dest="plot_cmd", required=True)
    pt = plsub.add_parser("transition", help="hand speed through a transition (Fig. 4.19)")
    pt.add_argument("--from", dest="from_", default="FLEX_MUSCLE")
    pt.add_argument("--to", default="SPREAD_BOTH")
    pt.add_argument("--at", type=float, default=1.0, help="interrupt after this many seconds")
    pt.add_argument("--out", required=True)
    ps = plsub.add_parser("scalogram", help="movement features m of a capture (Fig. 3.3)")
    ps.add_argument("capture", help="FORMAT:FILE[@start_s-end_s] or a .bvh/.csv/.c3d path")
    ps.add_argument("--out", default="scalogram.png")
    ph = plsub.add_parser("histogram", help="Bag-of-motion-features histogram of a span (Fig. 4.3)")
    ph.add_argument("capture", help="FORMAT:FILE[@start_s-end_s]")
    ph.add_argument("--codebook", help="fitted codebooks (.npz from `rmdb db codebook`)")
    ph.add_argument("--data", help="fit the codebooks on FORMAT:DIR instead (default: the capture)")
    ph.add_argument("--out", default="histogram.png")
    pc = plsub.add_parser("coverage", help="synthesised parameters over the target area (Fig. 4.13, 4.15)")
    pc.add_argument("--gesture", default="POINT", choices=["POINT", "GAZE"])
    pc.add_argument("--n", type=int, default=9, help="database examples (POINT: 4, 5, 9, 16; GAZE: 6, 8, 14)")
    pc.add_argument("--samples", type=int, default=1000)
    pc.add_argument("--out", default="coverage.png")
    pl.set_defaults(func=cmd_plot)

    se = sub.add_parser("sense", help="run a sensor once (calibration on site)")
    sesub = se.add_subparsers(dest="sense_cmd", required=True)
    ss = sesub.add_parser("speech", help="recognise a WAV/RAW file: words, confidences, keywords")
    ss.add_argument("file")
    ss.add_argument("--backend", choices=["vosk", "pocketsphinx"], help="default: speech.backend")
    ss.add_argument("--json", nargs="?", const="-", metavar="OUT")
    sf = sesub.add_parser("faces", help="speaker detection on an image file or a camera")
    sf.add_argument("source", help="image file, or a camera device index / path")
    sf.add_argument("--json", nargs="?", const="-", metavar="OUT")
    se.set_defaults(func=cmd_sense)

    db = sub.add_parser("db", help="motion database: classification, retrieval, evaluation")
    dbsub = db.add_subparsers(dest="db_cmd", required=True)
    de = dbsub.add_parser("evaluate", help="leave-one-person-out retrieval on MSRC-12 (Table 4.1)")
    de.add_argument("--data", required=True, help="msrc12:DIR")
    de.add_argument("--persons", help="e.g. p01,p03-p05 (default: all)")
    de.add_argument("--method", help="bomf, matchweb-p, matchweb-f, bof-p, comma-separated (default: all)")
    de.add_argument("--queries-per-gesture", type=int, default=10)
    de.add_argument("--protocol", choices=("leave-one-person-out", "within-person"), default="leave-one-person-out",
                    help="search other persons' recordings (the default) or the query person's own")
    de.add_argument("--seed", type=int, default=0)
    de.add_argument("--no-refine", action="store_true", help="skip bomf's DP refinement")
    de.add_argument("--k-m", type=int, help="clusters per movement factor (default 4, thesis 4.1.1)")
    de.add_argument("--k-a", type=int, help="clusters per appearance factor (default 6)")
    de.add_argument("--levels", type=int, help="temporal pyramid levels L (default 2)")
    de.add_argument("--expand", type=int, help="bomf: re-rank with the K best spans as extra queries (default 0)")
    de.add_argument("--json", nargs="?", const="-", metavar="OUT")
    dq = dbsub.add_parser("query", help="ranked similar spans for one query span")
    dq.add_argument("--data", required=True, help="FORMAT:DIR or FORMAT:FILE (bvh, c3d, kinect, msrc12)")
    dq.add_argument("--query", required=True, help="FORMAT:FILE[@start_s-end_s]")
    dq.add_argument("--top", type=int, default=10)
    dq.add_argument("--method", default="bomf", choices=["bomf", "matchweb-p", "matchweb-f", "bof-p"])
    dq.add_argument("--no-refine", action="store_true")
    dq.add_argument("--expand", type=int, default=0, help="bomf: re-rank with the K best spans as extra queries")
    dq.add_argument("--json", nargs="?", const="-", metavar="OUT")
    dbb = dbsub.add_parser("build", help="the motion database from captures and authored keyframes")
    dbb.add_argument("--out", required=True)
    dbb.add_argument("--data", default=str(Path(os.environ.get(
        "RMDB_SHARED_DATA", Path(__file__).resolve().parents[1].parent / "shared" / "data"))),
        help="the root the build specification's capture paths are relative to (default: ../shared/data)")
    dbb.add_argument("--config", dest="build_spec", default=str(shipped("database")
                                                                / "build.yaml"),
                     help="build specification: captures, captured gestures, references (default: database/build.yaml)")
    dbb.add_argument("--json", nargs="?", const="-", metavar="OUT")
    dbi = dbsub.add_parser("info", help="gestures, example counts, parameter ranges, sources")
    dbi.add_argument("directory", nargs="?", default="database/motion")
    dbi.add_argument("--json", nargs="?", const="-", metavar="OUT")
    dr = dbsub.add_parser("retarget", help="a capture onto the robot's joints (IK, arm length normalised)")
    dr.add_argument("capture", help="FORMAT:FILE or a .bvh/.csv/.c3d path")
    dr.add_argument("--skeleton", help="skeleton mapping name or file (default: guessed)")
    dr.add_argument("--out", help="joint trajectory as npz (q, error_m, rate_hz, channels)")
    dr.add_argument("--gif", help="the robot model performing it")
    dr.add_argument("--json", nargs="?", const="-", metavar="OUT")
    dc = dbsub.add_parser("codebook", help="fit and save the k-means codebooks (npz)")
    dc.add_argument("--data", required=True, help="FORMAT:DIR")
    dc.add_argument("--method", default="bomf", choices=["bomf", "bof-p"])
    dc.add_argument("--out", required=True)
    dc.add_argument("--json", nargs="?", const="-", metavar="OUT")
    db.set_defaults(func=cmd_db)

    b = sub.add_parser("bench", help="benchmarks (print JSON)")
    bsub = b.add_subparsers(dest="bench_cmd", required=True)
    bd = bsub.add_parser("drivers")
    bd.add_argument("--seconds", type=float, default=3.0, help="per backend")
    bd.add_argument("--json", nargs="?", const="-", metavar="OUT")
    bt = bsub.add_parser("transitions")
    bt.add_argument("--trials", type=int, default=100, help="random interrupts (plus the thesis sequence)")
    bt.add_argument("--seed", type=int, default=0)
    bt.add_argument("--no-ompl", action="store_true", help="skip the OMPL RRTConnect comparison")
    bt.add_argument("--json", nargs="?", const="-", metavar="OUT")
    bsy = bsub.add_parser("synthesis", help="eq. 3.10 synthesis time per gesture from the motion database")
    bsy.add_argument("--database", help="database directory (default: database/motion)")
    bsy.add_argument("--json", nargs="?", const="-", metavar="OUT")
    bp = bsub.add_parser("precision", help="thesis 4.2: synthesis error against the number of examples")
    bp.add_argument("--gesture", default="GAZE", choices=["GAZE", "POINT"])
    bp.add_argument("--n", help="example counts, comma-separated (GAZE: 6,8,14)")
    bp.add_argument("--samples", type=int, default=1000)
    bp.add_argument("--correction", choices=["on", "off"],
                    help="POINT: only with (on) or without (off) the key-pose correction (default: both)")
    bp.add_argument("--seed", type=int, default=0)
    bp.add_argument("--json", nargs="?", const="-", metavar="OUT")
    bk = bsub.add_parser("soak", help="simulated hours of random multi-party talk, every frame checked")
    bk.add_argument("--hours", type=float, default=1.0, help="simulated hours")
    bk.add_argument("--seed", type=int, default=0)
    bk.add_argument("--json", nargs="?", const="-", metavar="OUT")
    brs = bsub.add_parser("realclock-soak", help="a real daemon on serial over socat and Redis, random "
                          "commands and garbage, socat and redis killed and restarted; every frame checked")
    brs.add_argument("--minutes", type=float, default=30.0)
    brs.add_argument("--no-faults", action="store_true", help="the same load without killing socat or redis")
    brs.add_argument("--seed", type=int, default=0)
    brs.add_argument("--keep", metavar="DIR", help="keep the run's files (config, logs, interactions) here")
    brs.add_argument("--json", nargs="?", const="-", metavar="OUT")
    bc = bsub.add_parser("camera", help="speaker detection fps with executor lateness")
    bc.add_argument("--seconds", type=float, default=10.0)
    bc.add_argument("--photo", help="face photo the test video is made from (default: the shared astronaut)")
    bc.add_argument("--json", nargs="?", const="-", metavar="OUT")
    bs = bsub.add_parser("speech", help="word error rate on clips with transcripts")
    bs.add_argument("--data", default=str(Path(os.environ.get(
        "RMDB_SHARED_DATA", Path(__file__).resolve().parents[1].parent / "shared" / "data")) / "speech"),
        help="directory of clips with transcripts (default: ../shared/data/speech)")
    bs.add_argument("--backend", default="pocketsphinx", choices=["vosk", "pocketsphinx"])
    bs.add_argument("--json", nargs="?", const="-", metavar="OUT")
    br = bsub.add_parser("rules")
    br.add_argument("--rules", type=int, default=200, help="synthetic rule count")
    br.add_argument("--events", type=int, default=2000)
    br.add_argument("--json", nargs="?", const="-", metavar="OUT")
    be = bsub.add_parser("executor")
    be.add_argument("--seconds", type=float, default=10.0)
    be.add_argument("--json", nargs="?", const="-", metavar="OUT")
    b.set_defaults(func=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(stream=sys.stderr, level=logging.INFO, format=LOG_FORMAT)
    args = build_parser().parse_args(argv)
    from .daemon.control import NoDaemonError

    try:
        return args.func(args)
    except NoDaemonError as exc:
        print(f"rmdb: {exc}", file=sys.stderr)
        return EXIT_NO_DAEMON
    except RmdbError as exc:
        print(f"rmdb: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
