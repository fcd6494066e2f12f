"""`rmdb rules check [DIR]` (validate rule files, no daemon) and `rmdb rules status` (ask
the daemon; the command lives with the other client commands)."""

from __future__ import annotations

from pathlib import Path

from . import client
from .options import load_config
from .output import EXIT_FAILED, add_json_option, emit_json

RULES_ARE_TRUSTED = ("rules are trusted code: they run inside the daemon with its permissions; "
                     "rules.budget_s bounds how long they run, not what they can do")


def cmd_rules_check(args) -> int:
    from ..interaction.audit import scan_file
    from ..interaction.rules import RuleSet

    cfg = None if args.directory else load_config(args)
    directory = Path(args.directory) if args.directory else cfg.rules.directory
    rs = RuleSet(directory, *([cfg.rules.import_budget_s] if cfg else []))
    rules = rs.rules()
    files = sorted(directory.glob("*.py")) if directory.is_dir() else []
    powers = {p.name: found for p in files if not p.name.startswith(("_", ".")) and (found := scan_file(p))}
    report = {"directory": str(directory), "rules": [f"{r._rmdb_file.name}:{type(r).__name__}" for r in rules],
              "errors": {str(k): v for k, v in rs.errors.items()}, "powers": powers,
              "note": RULES_ARE_TRUSTED}
    if args.json:
        emit_json(report, args.json)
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


def register(sub, common) -> None:
    ru = sub.add_parser("rules", help="episode rules", parents=[common])
    rusub = ru.add_subparsers(dest="rules_cmd", required=True)
    rc = rusub.add_parser("check", help="load and validate every rule file", parents=[common])
    rc.add_argument("directory", nargs="?")
    add_json_option(rc)
    rc.set_defaults(func=cmd_rules_check)
    client.register_rules_status(rusub, common)
