"""`rmdb run`: the daemon in the foreground (systemd runs exactly this)."""

from __future__ import annotations

import logging

from .options import load_config


def cmd_run(args) -> int:
    from ..daemon.app import run_daemon

    cfg = load_config(args, driver=args.driver)
    logging.getLogger().setLevel(cfg.log_level)
    return run_daemon(cfg)


def register(sub, common) -> None:
    r = sub.add_parser("run", help="run the daemon", parents=[common])
    r.add_argument("--driver", choices=["mock", "can", "serial"], help="override driver.name")
    r.set_defaults(func=cmd_run)
