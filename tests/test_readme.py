"""The README names only what exists: relative links, repository paths and utsd objects."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
TOP = ("results/", "configs/", "docs/", "src/", "tests/", "examples/", "benchmarks/")


def test_relative_links_exist():
    links = re.findall(r"\]\(([^)#\s]+)", README)
    local = [link for link in links if "://" not in link]
    assert local, "the README links nothing"
    missing = [link for link in local if not (ROOT / link).exists()]
    assert not missing, missing


def test_named_paths_exist():
    pattern = r"(?<![\w/.-])((?:" + "|".join(TOP) + r")[\w./-]+)"
    names = set(re.findall(pattern, README))
    names = {n.rstrip(".,;:)") for n in names}
    assert len(names) > 10
    missing = sorted(n for n in names if "<" not in n and "*" not in n and not (ROOT / n).exists())
    assert not missing, missing


def test_named_objects_import():
    dotted = set(re.findall(r"`(utsd(?:\.\w+)+)", README))
    assert len(dotted) > 10
    missing = []
    for name in sorted(dotted):
        parts = name.split(".")
        for cut in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:cut]))
            except ImportError:
                continue
            try:
                for attr in parts[cut:]:
                    obj = getattr(obj, attr)
            except AttributeError:
                missing.append(name)
            break
        else:
            missing.append(name)
    assert not missing, missing


def test_one_install_and_one_test_command():
    assert README.count('pip install "torch==2.13.0" -e ".[dev]"') == 1
    assert re.search(r"^python -m pytest$", README, re.M)
