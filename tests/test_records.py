"""The tracked records under results/ stay small and stay as they were made.

- Budget: the files tracked under results/ total at most :data:`BUDGET_MIB` and none is larger
  than :data:`MAX_FILE_MIB`. A record keeps what rebuilding its report and rerunning its
  held-out runs need, with policy-only teacher checkpoints (``utsd compact``); full
  checkpoints go elsewhere (docs/results.md, "Publishing full checkpoints").
- Integrity: every record directory has a ``MANIFEST.sha256`` that matches it byte for byte
  (``utsd status --verify results``), except records still being written (:data:`IN_PROGRESS`,
  and any whose ``.utsd-run.json`` says it has not finished). A record changed on purpose gets
  its manifest rewritten: ``utsd status --write-manifest results/NAME``.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.runtime.checksums import CHECKSUM_FILE, verify_checksums, write_checksums
from utsd.runtime.rundir import MANIFEST, read_manifest, write_manifest
from utsd.runtime.rundir import finish_run_dir as finish

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "results"
MIB = 1024 * 1024
#: The budget of results/ in the tree. It held 101.4 MiB, and 57.7 MiB once
#: compare-minigrid-full's five full meta checkpoints were compacted: what is left is
#: policy-only checkpoints (28 MiB, which rerunning the held-out runs needs), run steps,
#: training metrics and figures, which `utsd compact` does not shrink. So the budget is what
#: the tree needs now plus room for a small record or two, not the 40 MB once aimed at; a large
#: new record has to move what its report and runs do not need out of the tree first. The
#: student simulator's two records (simulator-bitflip, compare-bitflip-simulator: ten policy-only
#: teachers, their trainings' metrics, the collection's transitions) added 10 MiB.
BUDGET_MIB = 72
MAX_FILE_MIB = 2
#: Records an experiment is writing now; each gets its manifest when it is done.
IN_PROGRESS: set[str] = set()


def tracked_files() -> list[Path]:
    """The files under results/ that git tracks (all of them, outside a git checkout)."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z", "results"],
            cwd=REPO,
            capture_output=True,
            check=True,
        ).stdout.decode()
        paths = [REPO / p for p in out.split("\0") if p]
    except (OSError, subprocess.CalledProcessError):
        paths = [p for p in RESULTS.rglob("*")]
    return [p for p in paths if p.is_file()]


def record_dirs() -> list[Path]:
    tracked = {p.relative_to(RESULTS).parts[0] for p in tracked_files() if p.parent != RESULTS}
    return [RESULTS / name for name in sorted(tracked)]


def test_results_stay_within_the_budget():
    files = tracked_files()
    if not files:
        pytest.skip("no results/ in this tree")
    sizes = {p: p.stat().st_size for p in files}
    total = sum(sizes.values())
    print(f"results/: {len(files)} tracked files, {total / MIB:.1f} MiB")
    assert total <= BUDGET_MIB * MIB, (
        f"results/ holds {total / MIB:.1f} MiB, over its budget of {BUDGET_MIB} MiB"
    )
    large = sorted(str(p.relative_to(REPO)) for p, s in sizes.items() if s > MAX_FILE_MIB * MIB)
    assert large == [], f"files over {MAX_FILE_MIB} MiB (full checkpoints? utsd compact): {large}"


def test_every_record_matches_its_manifest():
    records = record_dirs()
    if not records:
        pytest.skip("no results/ in this tree")
    unlisted, wrong = [], {}
    for record in records:
        run = read_manifest(record)
        if record.name in IN_PROGRESS or (run is not None and not run.get("complete")):
            continue
        if not (record / CHECKSUM_FILE).is_file():
            unlisted.append(record.name)
            continue
        problems = verify_checksums(record)
        if problems:
            wrong[record.name] = problems[:5]
    assert unlisted == [], f"records without {CHECKSUM_FILE} (utsd status --write-manifest)"
    assert wrong == {}, f"records that differ from their {CHECKSUM_FILE}: {wrong}"


# ------------------------------------------------------------------- the manifest itself
def a_record(root: Path) -> Path:
    (root / "runs" / "a").mkdir(parents=True)
    (root / "runs" / "a" / "summary.json").write_text('{"x": 1}\n')
    (root / "report.md").write_text("# report\n")
    (root / ".utsd-lock.teacher.meta").write_text("held")  # lock files are not listed
    write_manifest(root, "compare", complete=True)
    return root


def test_a_manifest_lists_every_file_sorted_in_sha256sum_format(tmp_path):
    root = a_record(tmp_path / "rec")
    write_checksums(root)
    lines = (root / CHECKSUM_FILE).read_text().splitlines()
    assert [line.split("  ", 1)[1] for line in lines] == [
        MANIFEST,
        "report.md",
        "runs/a/summary.json",
    ]
    assert all(len(line.split("  ", 1)[0]) == 64 for line in lines)
    if subprocess.run(["which", "sha256sum"], capture_output=True).returncode == 0:
        check = subprocess.run(["sha256sum", "-c", "--quiet", CHECKSUM_FILE], cwd=root)
        assert check.returncode == 0
    assert verify_checksums(root) == []


def test_verify_names_each_file_that_changed_went_or_came(tmp_path):
    root = a_record(tmp_path / "rec")
    write_checksums(root)
    (root / "report.md").write_text("# edited\n")
    (root / "runs" / "a" / "summary.json").unlink()
    (root / "runs" / "new.json").write_text("{}")
    assert verify_checksums(root) == [
        "report.md: changed",
        "runs/a/summary.json: missing",
        f"runs/new.json: not in {CHECKSUM_FILE}",
    ]
    result = CliRunner().invoke(main, ["status", "--verify", str(root)])
    assert result.exit_code == 1
    lines = result.stdout.splitlines()
    assert lines == [os.path.join(str(root), p) for p in verify_checksums(root)]


def test_verify_and_write_from_the_command_line(tmp_path):
    root = a_record(tmp_path / "results" / "rec")
    other = a_record(tmp_path / "results" / "other")
    runner = CliRunner()
    for record in (root, other):
        result = runner.invoke(main, ["status", "--write-manifest", str(record)])
        assert result.exit_code == 0 and "3 files" in result.output
    result = runner.invoke(main, ["status", "--verify", str(tmp_path / "results")])
    assert result.exit_code == 0, result.output
    assert f"{root}: 3 files match {CHECKSUM_FILE}" in result.output
    assert f"{other}: 3 files match" in result.output
    (other / "report.md").write_text("changed")
    result = runner.invoke(main, ["status", "--verify", str(tmp_path / "results")])
    assert result.exit_code == 1 and f"{other}/report.md: changed" in result.stdout


def test_a_directory_without_a_manifest_is_one_clear_error(tmp_path):
    (tmp_path / "empty").mkdir()
    result = CliRunner().invoke(main, ["status", "--verify", str(tmp_path / "empty")])
    assert result.exit_code == 2 and CHECKSUM_FILE in result.output


def test_an_unfinished_run_gets_no_manifest(tmp_path):
    root = a_record(tmp_path / "rec")
    write_manifest(root, "compare", complete=False)
    result = CliRunner().invoke(main, ["status", "--write-manifest", str(root)])
    assert result.exit_code == 2 and "not finished" in result.output
    assert not (root / CHECKSUM_FILE).exists()


def test_a_malformed_manifest_line_is_reported(tmp_path):
    root = a_record(tmp_path / "rec")
    write_checksums(root)
    with open(root / CHECKSUM_FILE, "a") as fh:
        fh.write("not a checksum line\n")
    problems = verify_checksums(root)
    assert len(problems) == 1 and "line 4" in problems[0]


def test_finishing_a_finished_record_leaves_its_manifest_as_written(tmp_path):
    """A resume with nothing left to do must not invalidate MANIFEST.sha256."""
    root = a_record(tmp_path / "rec")
    (root / MANIFEST).write_text(json.dumps({"kind": "compare", "complete": True}))
    before = (root / MANIFEST).read_bytes()
    finish(root, "compare")
    assert (root / MANIFEST).read_bytes() == before
    write_manifest(root, "compare", complete=False)
    finish(root, "compare")
    assert read_manifest(root)["complete"] is True
