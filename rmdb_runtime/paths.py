"""Where the shipped files are (config.yaml, database/, rules/, scenarios/): the checkout's own
copies when running from a source tree, else the copies a wheel carries under
rmdb_runtime/shipped/ (setup.py puts them there); RMDB_DATA_DIR overrides both."""

from __future__ import annotations

import os
from pathlib import Path

SHIPPED = ("config.yaml", "database", "rules", "scenarios")   # what setup.py packs into a wheel
PACKAGE_DIR = Path(__file__).resolve().parent
CHECKOUT = PACKAGE_DIR.parent


def data_directory() -> Path:
    """The directory holding the shipped files: $RMDB_DATA_DIR, the checkout, or the packaged copy."""
    override = os.environ.get("RMDB_DATA_DIR")
    if override:
        return Path(override).expanduser().resolve()
    if (CHECKOUT / "pyproject.toml").is_file() and (CHECKOUT / "config.yaml").is_file():
        return CHECKOUT
    return PACKAGE_DIR / "shipped"


def shipped(name: str) -> Path:
    """A shipped file or directory by its path in the repository, e.g. "database/robot.yaml"."""
    return data_directory() / name
