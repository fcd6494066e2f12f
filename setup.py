"""Packs the shipped files (paths.SHIPPED: config.yaml, database/, rules/, scenarios/) into the
wheel under rmdb_runtime/shipped/, so an installed copy runs without the checkout; the
repository keeps them at its top level (metadata lives in pyproject.toml)."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
SHIPPED = ("config.yaml", "database", "rules", "scenarios")   # = rmdb_runtime/paths.py SHIPPED
SKIP = shutil.ignore_patterns("__pycache__", "*.pyc")


class BuildWithShippedFiles(build_py):
    def run(self):
        super().run()
        if self.editable_mode:           # an editable install reads the checkout itself
            return
        out = Path(self.build_lib) / "rmdb_runtime" / "shipped"
        for name in SHIPPED:
            src, dst = ROOT / name, out / name
            if src.is_dir():
                shutil.copytree(src, dst, ignore=SKIP, dirs_exist_ok=True)
            else:
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dst)


setup(cmdclass={"build_py": BuildWithShippedFiles})
