"""`rmdb demo`, `rmdb report` and `rmdb experiment`: chapter 6 on the mock robot."""

from __future__ import annotations

import sys
from pathlib import Path

from .options import config_path, require_positive
from .output import EXIT_FAILED, add_json_option, emit_json

SYSTEM_NAMES = ["UI+NP", "I+NP", "UI+P", "I+P"]   # demo.SYSTEMS, without importing the runtime
FROZEN_HELP = ("simulated time stands still while the daemon computes (deterministic); by default "
               "the measured computation is charged to it, as on the robot")


def cmd_demo(args) -> int:
    from ..experiments.demo import run_demo

    require_positive(args.speed, "--speed", zero=True)
    speed = args.speed if args.speed > 0 else None
    summary = run_demo(args.scenario, config_path(args), speed, args.out, args.system, gif=not args.no_gif,
                       charge=not args.frozen)
    if args.json:
        emit_json(summary, args.json)
    bad = summary["colliding_frames"] or summary["missed_ticks"]
    return EXIT_FAILED if bad else 0


def cmd_report(args) -> int:
    from ..experiments.report import format_table, report

    rep = report(args.logs, args.plots)
    print(format_table(rep), file=sys.stderr if args.json in (None, "-") and args.json is not None else sys.stdout)
    if args.json:
        emit_json(rep, args.json)
    return 0


def cmd_experiment(args) -> int:
    """The four systems of chapter 6 on one scenario, then their report."""
    from ..experiments.demo import SYSTEMS, run_demo
    from ..experiments.report import format_table, report

    out = Path(args.out)
    logs = []
    for system in SYSTEMS:
        run_demo(args.scenario, config_path(args), None, out / system.replace("+", "_"), system,
                 echo=None, gif=False, charge=not args.frozen)
        logs.append(str(out / system.replace("+", "_") / "interactions.jsonl"))
    rep = report(logs, str(out))
    print(format_table(rep))
    emit_json(rep, args.json or str(out / "report.json"))
    return 0


def register(sub, common) -> None:
    dm = sub.add_parser("demo", help="a scripted multi-party scenario on the mock robot", parents=[common])
    dm.add_argument("--scenario", help="scenario YAML (default: scenarios/reception.yaml)")
    dm.add_argument("--speed", type=float, default=0.0,
                    help="times real time on the virtual clock (0, the default: as fast as possible)")
    dm.add_argument("--system", default="I+P", choices=SYSTEM_NAMES,
                    help="thesis chapter 6: (un)interruptible x (non-)parametric")
    dm.add_argument("--out", help="report folder (default: demo-report-<scenario>)")
    dm.add_argument("--no-gif", action="store_true", help="skip the animated GIF")
    dm.add_argument("--frozen", action="store_true", help=FROZEN_HELP)
    add_json_option(dm)
    dm.set_defaults(func=cmd_demo)

    rp = sub.add_parser("report", help="chapter-6 measures from interaction logs, per system", parents=[common])
    rp.add_argument("logs", nargs="+", metavar="LOG")
    rp.add_argument("--plots", metavar="DIR", help="write Fig. 6.2/6.4/6.5-style PNGs here")
    add_json_option(rp)
    rp.set_defaults(func=cmd_report)

    xp = sub.add_parser("experiment", help="one scenario under the four systems (UI+NP ... I+P), reported",
                        parents=[common])
    xp.add_argument("--scenario", help="scenario YAML (default: scenarios/reception.yaml)")
    xp.add_argument("--out", default="experiment-report")
    xp.add_argument("--json", metavar="OUT", help="default: OUT/report.json")
    xp.add_argument("--frozen", action="store_true", help=FROZEN_HELP)
    xp.set_defaults(func=cmd_experiment)
