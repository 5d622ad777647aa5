"""``utsd report`` on an incomplete comparison (a run not made yet, or one still running)
names the runs missing and refuses, unless ``--partial``; a partial report says so at its top
and in results.json, and a complete comparison's report is as it was."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from utsd.cli import main

STUDENTS = "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1;a2c:n_envs=2"
TINY = ["--teachers", "human,dr", "--seeds", "2", "--students", STUDENTS]
TINY += ["--budget", "64", "--horizon", "2", "--eval-episodes", "5", "--workers", "1"]
TINY += ["--no-progress"]
RECORD = Path(__file__).resolve().parents[2] / "results" / "compare-bitflip-headline"


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and not p.name.startswith(".utsd-lock")
    }


@pytest.fixture(scope="module")
def comparison(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cmp") / "cmp"
    result = CliRunner().invoke(main, ["compare", *TINY, "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out


def _one_line_error(result) -> str:
    assert result.exit_code != 0, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


def test_a_comparison_with_runs_missing_is_refused_naming_them(comparison, tmp_path):
    copy = tmp_path / "cmp"
    shutil.copytree(comparison, copy)
    runs = sorted((copy / "runs" / "dr").glob("seed*/*"))
    (runs[0] / "summary.json").unlink()  # one still running: its directory, no summary
    shutil.rmtree(runs[-1])  # one not made yet
    before = _digest(copy)
    line = _one_line_error(CliRunner().invoke(main, ["report", str(copy)]))
    names = [f"{r.parent.name}/{r.name}" for r in (runs[0], runs[-1])]
    assert f"2 of 8 runs missing (dr: {names[0]}, {names[1]})" in line, line
    assert "--partial" in line
    assert _digest(copy) == before


def test_partial_reports_say_so_at_the_top_and_in_results(comparison, tmp_path):
    copy = tmp_path / "cmp"
    shutil.copytree(comparison, copy)
    shutil.rmtree(copy / "runs" / "human" / "seed1")
    result = CliRunner().invoke(main, ["report", str(copy), "--partial", "--reps", "50"])
    assert result.exit_code == 0, result.output
    assert "partial report: 2 of 8 runs missing (human: seed1/0-" in result.output
    report = (copy / "report.md").read_text().splitlines()
    assert report[0].startswith("# utsd comparison")
    assert report[2].startswith("**Partial report: 2 of 8 runs missing (human: seed1/")
    results = json.loads((copy / "results.json").read_text())
    assert results["partial"]["expected_runs"] == 8 and results["partial"]["missing_runs"] == 2
    assert sorted(results["partial"]["missing"]) == ["human"]
    assert results["runs"] == 6


def test_a_complete_comparison_reports_as_before(comparison, tmp_path):
    copy = tmp_path / "cmp"
    shutil.copytree(comparison, copy)
    result = CliRunner().invoke(main, ["report", str(copy), "--partial"])
    assert result.exit_code == 0, result.output
    assert "partial" not in result.output
    for name in ("report.md", "results.json"):
        assert (copy / name).read_bytes() == (comparison / name).read_bytes(), name
    assert "partial" not in json.loads((copy / "results.json").read_text())


def test_the_tracked_headline_record_reports_byte_identically(tmp_path):
    if not (RECORD / "report.md").is_file():
        pytest.skip(f"the record {RECORD.name} is absent")
    copy = tmp_path / RECORD.name
    shutil.copytree(RECORD, copy, ignore=shutil.ignore_patterns(".utsd-lock*"))
    result = CliRunner().invoke(main, ["report", str(copy)])
    assert result.exit_code == 0, result.output
    for name in ("report.md", "results.json"):
        assert (copy / name).read_bytes() == (RECORD / name).read_bytes(), name
