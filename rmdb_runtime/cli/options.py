"""The parser every command group builds on: options accepted before or after the
subcommand, negative numbers as values, and which config file a command means."""

from __future__ import annotations

import argparse
import math
import os
import re

REQUEST_TIMEOUT_S = 10.0     # a daemon that answers nothing in this long is reported as hung
WAIT_TIMEOUT_S = 120.0       # ... unless the request waits for a gesture or an interaction
CONFIG_ENV = "RMDB_CONFIG"


def require_positive(value: float, option: str, zero: bool = False) -> None:
    """A usage error unless `value` is a finite number above 0 (or 0 too, with `zero`)."""
    if not math.isfinite(value) or value < 0 or (value == 0 and not zero):
        raise UsageError(f"{option} must be a {'non-negative' if zero else 'positive'} number, got {value:g}")


class RmdbArgumentParser(argparse.ArgumentParser):
    """argparse, except that a token starting like a negative number (`-0.5,1.2,1.6`) is a
    value, never an option: positions have negative coordinates and no rmdb option starts
    with a digit. (Python 3.14's argparse does the same; 3.11 takes it for an unknown option.)"""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")


def add_common_options(parser: argparse.ArgumentParser, top: bool = False, config: bool = True) -> None:
    """--config, --socket and --timeout. On a subcommand they default to SUPPRESS, so a value
    given before the subcommand survives when none is given after it. `config=False` for a
    subcommand whose own --config means something else (`db build`'s build specification)."""
    default = None if top else argparse.SUPPRESS
    g = parser.add_argument_group("common options") if not top else parser
    if config:
        g.add_argument("--config", default=default,
                       help=f"config file (default: ${CONFIG_ENV} or the shipped config.yaml)")
    g.add_argument("--socket", default=default, help="control socket path (overrides the config)")
    g.add_argument("--timeout", type=float, metavar="S", default=default,
                   help=f"seconds to wait for the daemon's reply (default {REQUEST_TIMEOUT_S:g}; "
                        f"{WAIT_TIMEOUT_S:g} for requests that wait)")


def config_path(args) -> str | None:
    """The config file a command means: --config, else $RMDB_CONFIG, else None (shipped)."""
    return getattr(args, "config", None) or os.environ.get(CONFIG_ENV) or None


def load_config(args, **overrides):
    """The whole validated config (numerics imported): for commands that run something, never
    for the client commands. --socket overrides control.socket_path."""
    from dataclasses import replace
    from pathlib import Path

    from ..config import load_config as load

    cfg = load(config_path(args), **overrides)
    if getattr(args, "socket", None):
        cfg = replace(cfg, control=replace(cfg.control, socket_path=Path(args.socket).resolve()))
    return cfg


def parse_value(text: str):
    """A --param value: JSON if it parses (numbers, lists, true), else the plain string."""
    import json

    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_params(items: list[str] | None) -> dict:
    """`-p key=value ...` -> {key: value}; a malformed item raises UsageError."""
    params = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UsageError(f"--param expects key=value, got {item!r}")
        params[key] = parse_value(value)
    return params


class UsageError(Exception):
    """Bad usage found after parsing (exit 2)."""
