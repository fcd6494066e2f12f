"""What a command hands back: exit codes and JSON output (stdout or a file, atomically)."""

from __future__ import annotations

import json
import sys

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_NO_DAEMON = 0, 1, 2, 3


def emit_json(obj, dest: str | None) -> None:
    text = json.dumps(obj, indent=2, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
    if dest in (None, "-"):
        print(text)
    else:
        from ..atomic import atomic_write_text

        atomic_write_text(dest, text + "\n")
        print(f"wrote {dest}", file=sys.stderr)


def add_json_option(parser, help: str | None = None) -> None:
    parser.add_argument("--json", nargs="?", const="-", metavar="OUT", help=help)
