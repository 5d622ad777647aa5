"""The one build step pyproject.toml cannot declare: the repository's ``configs/`` (the
domains' calibrated settings, populations, experiment configs, default validation sets and
maze sets) goes into the wheel as package data, ``utsd/configs/``, where
``utsd.domains.defaults.shipped_config_root`` reads it with ``importlib.resources``.

``configs/`` stays at the repository's top level, where docs and records cite it. An editable
install (``pip install -e .``) copies nothing: there utsd reads the repository's ``configs/``
itself. The sdist carries ``configs/`` (MANIFEST.in), so a wheel built from it has it too.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

CONFIGS = Path(__file__).resolve().parent / "configs"


class build_py_with_configs(build_py):
    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads the repository's configs/ in place
        if not CONFIGS.is_dir():
            raise RuntimeError(f"{CONFIGS} is missing: the wheel would ship no calibrated configs")
        target = Path(self.build_lib) / "utsd" / "configs"
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(CONFIGS, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        outputs = super().get_outputs(include_bytecode)
        if getattr(self, "editable_mode", False) or not CONFIGS.is_dir():
            return outputs
        target = Path(self.build_lib) / "utsd" / "configs"
        return outputs + [
            str(target / p.relative_to(CONFIGS)) for p in sorted(CONFIGS.rglob("*")) if p.is_file()
        ]


setup(cmdclass={"build_py": build_py_with_configs})
