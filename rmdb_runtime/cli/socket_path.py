"""Which control socket a client command talks to, reading only `control.socket_path`.

A client command (`rmdb stop` above all) must work when the config is broken or half
edited: it reads the one key it needs with the strict YAML reader and validates nothing
else, and imports none of the config schema (which pulls in the executor and numpy)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ..client import DEFAULT_SOCKET_PATH
from ..errors import ConfigError
from ..paths import shipped
from .options import config_path

# config.DEFAULT_CONFIG, named here without importing config.py (a test keeps them equal)
SHIPPED_CONFIG = shipped("config.yaml")


def expand_path(base: Path, text: str) -> Path:
    """~ and $VARS expanded; a relative path is relative to the config file's directory."""
    p = Path(os.path.expandvars(os.path.expanduser(text)))
    return p if p.is_absolute() else (base / p).resolve()


def socket_path_from_config(path: Path) -> Path:
    """control.socket_path of the config file at `path` (the default when the key is absent).
    Raises ConfigError when the file or the key cannot be read."""
    from ..yamlio import MAX_YAML_BYTES, load_strict_yaml

    doc = load_strict_yaml(path, "config", ConfigError, max_bytes=MAX_YAML_BYTES).data or {}
    control = doc.get("control", {}) if isinstance(doc, dict) else None
    if not isinstance(control, dict):
        raise ConfigError(f"{path}: 'control' is not a mapping")
    value = control.get("socket_path", DEFAULT_SOCKET_PATH)
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{path}: control.socket_path must be a path, got {value!r}")
    return expand_path(path.resolve().parent, value)


def resolve_socket_path(args) -> Path:
    """--socket, else control.socket_path of the config (--config, $RMDB_CONFIG, shipped);
    an unreadable config or key falls back to the default socket with a one-line warning."""
    if getattr(args, "socket", None):
        return Path(args.socket).resolve()
    path = Path(config_path(args) or SHIPPED_CONFIG)
    try:
        return socket_path_from_config(path)
    except ConfigError as exc:
        fallback = expand_path(Path.cwd(), DEFAULT_SOCKET_PATH)
        print(f"rmdb: warning: {exc}; using the default socket {fallback}", file=sys.stderr)
        return fallback
