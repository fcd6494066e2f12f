"""The public harness for experiments, soaks and tests that run a daemon of their own: a
copy of the shipped config that works from any directory."""

from __future__ import annotations

from pathlib import Path

import yaml

from ..paths import shipped

# keys of the shipped config.yaml that name shipped files, relative to it
SHIPPED_PATH_KEYS = {("robot", "description"): "database/robot.yaml",
                     ("gestures", "directory"): "database/gestures",
                     ("gestures", "database"): "database/motion",
                     ("rules", "directory"): "rules"}


def config_copy(dest_dir: Path, overrides: dict | None = None) -> Path:
    """dest_dir/config.yaml: the shipped config with its shipped paths made absolute, a
    private socket and interaction log under `dest_dir`, and `overrides` as dotted keys
    ({"driver.name": "serial", "rules.idle_s": 3.0})."""
    dest_dir = Path(dest_dir)
    doc = yaml.safe_load(shipped("config.yaml").read_text())
    for (section, key), name in SHIPPED_PATH_KEYS.items():
        doc[section][key] = str(shipped(name))
    doc["control"]["socket_path"] = str(dest_dir / "control.sock")
    doc["logging"]["interactions_path"] = str(dest_dir / "interactions.jsonl")
    for dotted, value in (overrides or {}).items():
        node = doc
        *parents, last = dotted.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    path = dest_dir / "config.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path
