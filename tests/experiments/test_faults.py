"""Faults: `utsd train-teacher` and `utsd compare` killed with SIGKILL at seeded moments, then
resumed, end exactly where an uninterrupted run ends, with no process left behind and no
half-written file visible."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

#: Per-run timing keys: the only ones that differ between a killed-and-resumed run and a whole one.
TIMES = ("wall_seconds", "process_seconds")
TINY = ["--budget", "128", "--horizon", "2", "--eval-episodes", "5", "--no-progress"]
TRAIN = [
    "train-teacher",
    "--teacher",
    "meta",
    "--episodes",
    "6",
    "--checkpoint-every",
    "2",
    "--workers",
    "1",
    "--student-backend",
    "batched",
    "--batch-students",
    "2",
    "--seed",
    "3",
    "--teacher-option",
    "updates_per_episode=5",
    *TINY,
]
COMPARE = [
    "compare",
    "--teachers",
    "human,dr",
    "--students",
    "ppo:net=16x16",
    "--seeds",
    "3",
    "--workers",
    "2",
    *TINY,
]


def _utsd(args: list[str], out: Path) -> subprocess.Popen:
    code = "import sys; from utsd.cli import main; sys.exit(main())"
    return subprocess.Popen(
        [sys.executable, "-c", code, *args, "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )


def _finish(args: list[str], out: Path, resume: bool) -> None:
    proc = _utsd([*args, *(["--resume"] if resume else [])], out)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err.decode()


def _children(pid: int) -> list[int]:
    found = subprocess.run(
        ["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True
    ).stdout
    return [int(p) for p in found.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _kill_after(args: list[str], out: Path, seconds: float) -> list[int]:
    """SIGKILL the command alone (it runs no clean-up) after ``seconds``; its workers' pids."""
    proc = _utsd(args, out)
    time.sleep(seconds)
    workers = _children(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    return workers


def _no_orphans(workers: list[int]) -> None:
    deadline = time.time() + 5.0  # a worker checks its parent every second
    while time.time() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.2)
    assert not any(_alive(p) for p in workers), "a worker outlived its killed command"


def _no_temporary_files(root: Path) -> None:
    leftovers = [p for p in root.rglob("*.tmp")]
    # a temporary sibling may be left by a kill, but never under a final name
    for p in root.rglob("*"):
        if p.is_file() and p.suffix == ".json" and not p.name.startswith("."):
            json.loads(p.read_text())  # every visible JSON file is whole
    assert all(p.name.startswith(".") for p in leftovers)


def _metrics(out: Path) -> list[dict]:
    return [
        {k: v for k, v in json.loads(line).items() if k not in TIMES}
        for line in (out / "metrics.jsonl").read_text().splitlines()
    ]


@pytest.mark.slow
def test_train_teacher_killed_and_resumed_ends_like_an_uninterrupted_run(tmp_path):
    from utsd.runtime.checkpoint import load_checkpoint, resolve_checkpoint

    whole = tmp_path / "whole"
    _finish(TRAIN, whole, resume=False)
    rng = np.random.default_rng(0)
    for k, moment in enumerate(rng.uniform(4.0, 14.0, size=3)):
        out = tmp_path / f"killed{k}"
        _no_orphans(_kill_after(TRAIN, out, float(moment)))
        _no_temporary_files(out)
        if (out / "config.yaml").is_file():  # resume continues the run as configured
            _finish(["train-teacher", "--no-progress"], out, resume=True)
        else:
            _finish(TRAIN, out, resume=False)
        assert _metrics(out) == _metrics(whole)
        a, _ = load_checkpoint(resolve_checkpoint(whole))
        b, _ = load_checkpoint(resolve_checkpoint(out))
        assert all(np.array_equal(a[n], b[n]) for n in a) and sorted(a) == sorted(b)


@pytest.mark.slow
def test_compare_killed_and_resumed_ends_like_an_uninterrupted_run(tmp_path):
    whole = tmp_path / "whole"
    _finish(COMPARE, whole, resume=False)
    rng = np.random.default_rng(1)
    for k, moment in enumerate(rng.uniform(4.0, 12.0, size=2)):
        out = tmp_path / f"killed{k}"
        workers = _kill_after(COMPARE, out, float(moment))
        assert workers, "the comparison had started its worker processes"
        _no_orphans(workers)
        _no_temporary_files(out)
        _finish(COMPARE, out, resume=(out / "config.yaml").is_file())
        for teacher in ("human", "dr"):
            for run in sorted((whole / "runs" / teacher).glob("*/*/summary.json")):
                mine = out / run.relative_to(whole)
                a, b = json.loads(run.read_text()), json.loads(mine.read_text())
                for s in (a, b):
                    for key in TIMES:
                        s.pop(key)
                assert a == b, mine


@pytest.mark.slow
def test_demo_killed_and_resumed_ends_like_an_uninterrupted_run(tmp_path):
    demo = ["demo", "--train-episodes", "2", "--seeds", "1", "--workers", "2"]
    whole = tmp_path / "whole"
    _finish(demo, whole, resume=False)
    for k, moment in enumerate(np.random.default_rng(2).uniform(10.0, 60.0, size=2)):
        out = tmp_path / f"killed{k}"
        _no_orphans(_kill_after(demo, out, float(moment)))
        _no_temporary_files(out)
        _finish(demo, out, resume=(out / "config.yaml").is_file())
        a = json.loads((whole / "results.json").read_text())["teachers"]
        b = json.loads((out / "results.json").read_text())["teachers"]
        for stats in (*a.values(), *b.values()):
            stats.pop("wall_seconds")
        assert a == b
