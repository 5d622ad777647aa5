"""``utsd report`` rebuilds a tracked record byte for byte: report.md, results.json and the
figures, with the bootstrap seeded by the record's own seeding scheme (a record made before
scheme 2 keeps scheme 1, whatever the process's default is)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from utsd.report.build import build_report
from utsd.runtime.seeding import seeding_scheme

RECORD = Path(__file__).resolve().parents[2] / "results" / "compare-bitflip-meta-kl0.01-stress"


def test_a_tracked_record_rebuilds_byte_identically(tmp_path):
    if not (RECORD / "results.json").is_file():
        pytest.skip(f"the record {RECORD.name} is absent")
    assert seeding_scheme() != 1  # the process's default differs from the record's scheme
    copy = tmp_path / RECORD.name
    shutil.copytree(RECORD, copy)
    build_report(str(copy))
    names = ["report.md", "results.json"]
    names += [f"figures/{p.name}" for p in sorted((RECORD / "figures").glob("*.png"))]
    changed = [n for n in names if (copy / n).read_bytes() != (RECORD / n).read_bytes()]
    assert changed == [], f"utsd report changed {changed}"
