"""What a command may do to a directory: utsd never deletes or replaces what it did not write,
nor output of another kind without --overwrite, and one process at a time writes a directory
(the others get one line naming it)."""

from __future__ import annotations

import hashlib
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.runtime.lock import LOCK_FILE
from utsd.runtime.rundir import MANIFEST, directory_contents

TINY = ["--budget", "64", "--horizon", "1", "--eval-episodes", "2", "--no-progress"]
TRAIN = [
    "--teacher",
    "single-task",
    "--teacher-option",
    "updates_per_episode=1",
    "--workers",
    "1",
    "--budget",
    "128",
    "--horizon",
    "2",
    "--eval-episodes",
    "5",
    "--checkpoint-every",
    "1",
    "--no-progress",
]


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _one_line_error(result) -> str:
    assert result.exit_code != 0, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output
    return lines[0]


def _fake(folder: Path, kind: str, complete: bool, entries: dict[str, str]) -> Path:
    """A directory as an interrupted (or finished) command of ``kind`` leaves it."""
    for name, text in entries.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(text)
    (folder / MANIFEST).write_text(json.dumps({"kind": kind, "complete": complete}))
    return folder


TRAINING = {"config.yaml": "teacher: meta\n", "metrics.jsonl": '{"episode": 0}\n'}
TRAINING["checkpoints/latest.json"] = '{"checkpoint": "ep000001"}'
COMPARISON = {"config.yaml": "teachers: [human]\n", "runs/human/seed0/0-ppo/steps.jsonl": "{}\n"}


@pytest.mark.parametrize(
    "kind, entries, label",
    [("train", TRAINING, "a training (not finished)"), ("compare", COMPARISON, "a comparison")],
)
def test_run_refuses_output_of_another_kind(tmp_path, kind, entries, label):
    """Item 1: `utsd run --out D` on an interrupted train-teacher or compare deleted its
    checkpoints, metrics or runs (the retry rule ignored the kind)."""
    out = _fake(tmp_path / "d", kind, False, entries)
    before = _digest(out)
    line = _one_line_error(CliRunner().invoke(main, ["run", *TINY, "--out", str(out)]))
    assert label in line and "not a run" in line and "--overwrite" in line
    assert _digest(out) == before
    # --overwrite replaces it: only that kind's own entries go, a user's file stays
    (out / "notes.txt").write_text("mine")
    assert CliRunner().invoke(main, ["run", *TINY, "--overwrite", "--out", str(out)]).exit_code == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert directory_contents(out) == ("run", True)
    assert not any((out / name.split("/")[0]).exists() for name in entries if name != "config.yaml")


def test_overwrite_of_a_run_keeps_what_a_run_does_not_write(tmp_path):
    out = tmp_path / "r"
    args = ["run", *TINY, "--out", str(out)]
    assert CliRunner().invoke(main, args).exit_code == 0
    (out / "runs").mkdir()  # a user's folder named like a comparison's
    (out / "runs" / "x.txt").write_text("mine")
    assert CliRunner().invoke(main, [*args, "--overwrite"]).exit_code == 0
    assert (out / "runs" / "x.txt").read_text() == "mine"


def test_compare_resume_refuses_a_run_and_user_files(tmp_path):
    run = tmp_path / "r"
    assert CliRunner().invoke(main, ["run", *TINY, "--out", str(run)]).exit_code == 0
    before = _digest(run)
    compare = ["compare", "--teachers", "human", "--seeds", "1", "--resume", *TINY]
    line = _one_line_error(CliRunner().invoke(main, [*compare, "--out", str(run)]))
    assert "a run (finished), not a comparison" in line
    assert _digest(run) == before
    user = tmp_path / "u"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    line = _one_line_error(CliRunner().invoke(main, [*compare, "--out", str(user)]))
    assert "utsd did not write" in line
    assert _digest(user) == {"notes.txt": hashlib.sha256(b"mine").hexdigest()}


def test_validation_set_never_replaces_a_users_files(tmp_path):
    """Item 5: `validation-set --out U` replaced a user's archive.png."""
    user = tmp_path / "u"
    user.mkdir()
    (user / "archive.png").write_bytes(b"my picture")
    args = ["validation-set", "--method", "all", "--no-progress", "--out", str(user)]
    for extra in ([], ["--overwrite"]):
        line = _one_line_error(CliRunner().invoke(main, [*args, *extra]))
        assert "utsd did not write" in line
        assert (user / "archive.png").read_bytes() == b"my picture"
    # a validation set utsd wrote is refused without --overwrite
    shipped = tmp_path / "v"
    shipped.mkdir()
    (shipped / "validation_set.json").write_text(
        json.dumps({"format": 1, "method": "all", "thetas": [[1]]})
    )
    before = _digest(shipped)
    line = _one_line_error(
        CliRunner().invoke(main, ["validation-set", "--no-progress", "--out", str(shipped)])
    )
    assert "an earlier validation set;" in line and "--overwrite" in line
    assert _digest(shipped) == before


def test_an_unexpected_error_never_writes_into_a_users_folder(tmp_path, monkeypatch):
    """Item 6: an unexpected error with `--out U` wrote U/error.log over a user's file."""
    import utsd.experiments.run as run_module

    def broken(self):
        raise RuntimeError("something deep broke")

    monkeypatch.setattr(run_module.RunConfig, "resolve", broken)
    user = tmp_path / "u"
    user.mkdir()
    (user / "error.log").write_text("my own log")
    line = _one_line_error(CliRunner().invoke(main, ["run", *TINY, "--out", str(user)]))
    assert "RuntimeError" in line and str(user) not in line
    assert (user / "error.log").read_text() == "my own log"


def test_report_refuses_what_is_not_a_comparison(tmp_path):
    run = tmp_path / "r"
    assert CliRunner().invoke(main, ["run", *TINY, "--out", str(run)]).exit_code == 0
    line = _one_line_error(CliRunner().invoke(main, ["report", str(run)]))
    assert "not a comparison" in line


def _start(args: list[str]) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "utsd.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _wait_for_lock(folder: Path, proc: subprocess.Popen) -> None:
    deadline = time.time() + 120
    while not (folder / LOCK_FILE).is_file() or str(proc.pid) not in (
        (folder / LOCK_FILE).read_text()
    ):
        assert proc.poll() is None, proc.communicate()
        assert time.time() < deadline, "the first command never took the lock"
        time.sleep(0.05)


def test_two_runs_into_one_directory_one_is_refused(tmp_path):
    """Item 2: two `utsd run --out X` at once both exited 0, one summary replacing the other."""
    out = tmp_path / "x"
    args = ["run", "--budget", "3000", "--horizon", "2", "--eval-episodes", "20", "--no-progress"]
    first = _start([*args, "--out", str(out)])
    try:
        _wait_for_lock(out, first)
        line = _one_line_error(CliRunner().invoke(main, [*args, "--out", str(out)]))
        assert f"in use by another utsd command: pid {first.pid}" in line
        _, err = first.communicate(timeout=600)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sequence_length"] >= 1
    assert directory_contents(out) == ("run", True) and not (out / LOCK_FILE).exists()


def test_two_resumed_trainings_of_one_directory_one_is_refused(tmp_path):
    """Item 3: two `train-teacher --out D --resume` at once both exited 0 and metrics.jsonl
    got episodes twice."""
    out = tmp_path / "d"
    start = CliRunner().invoke(
        main, ["train-teacher", *TRAIN, "--episodes", "2", "--out", str(out)]
    )
    assert start.exit_code == 0, start.output
    kept = (out / "metrics.jsonl").read_text()
    resume = ["train-teacher", "--resume", "--episodes", "12", "--no-progress", "--out", str(out)]
    first = _start(resume)
    try:
        _wait_for_lock(out, first)
        line = _one_line_error(CliRunner().invoke(main, resume))
        assert f"pid {first.pid}" in line
        _, err = first.communicate(timeout=600)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, err
    text = (out / "metrics.jsonl").read_text()
    assert text.startswith(kept)  # nothing written before is lost
    episodes = [json.loads(line)["episode"] for line in text.splitlines()]
    assert episodes == list(range(12))


def test_a_stale_lock_is_taken_over_and_a_foreign_one_named(tmp_path):
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    out = tmp_path / "x"
    out.mkdir()
    record = {"pid": gone.pid, "host": socket.gethostname(), "command": "utsd run"}
    (out / LOCK_FILE).write_text(json.dumps(record))
    result = CliRunner().invoke(main, ["run", *TINY, "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert f"took over the lock of pid {gone.pid}" in result.stderr
    other = tmp_path / "y"
    other.mkdir()
    (other / LOCK_FILE).write_text(json.dumps({**record, "host": "elsewhere.example"}))
    line = _one_line_error(CliRunner().invoke(main, ["run", *TINY, "--out", str(other)]))
    assert "elsewhere.example" in line
