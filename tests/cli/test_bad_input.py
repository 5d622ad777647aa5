"""Bad input through the command line: a non-zero exit, exactly one error line on stderr, no
traceback, and the output directory's earlier content unchanged."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from click.testing import CliRunner

from utsd.cli import main

TINY = ["--budget", "64", "--horizon", "1", "--eval-episodes", "2", "--no-progress"]


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def user_dir(tmp_path) -> Path:
    """A folder holding a user's own files (a project folder, not a run of utsd)."""
    d = tmp_path / "project"
    (d / "runs" / "mine").mkdir(parents=True)
    (d / "runs" / "mine" / "notes.txt").write_text("my notes")
    (d / "train").write_text("a file named like a utsd folder")
    return d


CASES = {
    "negative budget": (["run", "--budget", "-1"], "budget"),
    "infinite learning rate": (["run", "--student", "ppo:lr=inf"], "lr"),
    "negative gamma": (["run", "--student", "ppo:gamma=-0.5"], "gamma"),
    "unknown student key": (["run", "--student", "ppo:nsteps=3"], "nsteps"),
    "learning teacher without checkpoint": (["run", "--teacher", "meta"], "--untrained"),
    "resume and overwrite": (["run", "--resume", "--overwrite"], "give one"),
    "bad sequence": (["run", "--teacher", "human", "--sequence", "1,a"], "--sequence"),
    "unknown domain": (["run", "--domain", "nope"], "unknown domain"),
    "unknown validation": (["run", "--validation", "nope"], "validation"),
    "absurd budget": (["run", "--budget", "1000000000000"], "sensible"),
    "train negative seed": (["train-teacher", "--seed", "-1"], "seed"),
    "train zero batch students": (["train-teacher", "--batch-students", "0"], "batch_students"),
    "train zero workers": (["train-teacher", "--workers", "0"], "workers"),
    "train infinite step cost": (["train-teacher", "--step-cost", "inf"], "step_cost"),
    "train a teacher that does not learn": (["train-teacher", "--teacher", "dr"], "does not learn"),
    "compare duplicate teachers": (["compare", "--teachers", "human,human"], "more than once"),
    "compare zero workers": (["compare", "--teachers", "human", "--workers", "0"], "workers"),
    "compare resume and overwrite": (
        ["compare", "--teachers", "human", "--resume", "--overwrite"],
        "give one",
    ),
    "transfer negative seed": (["transfer", "--teacher", "human", "--seed", "-1"], "seed"),
    "transfer zero workers": (["transfer", "--teacher", "human", "--workers", "0"], "workers"),
    "transfer learning teacher without checkpoint": (
        ["transfer", "--teacher", "meta"],
        "--teacher-checkpoint",
    ),
}


def _check_one_line_error(result) -> None:
    assert result.exit_code != 0, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_one_line_and_changes_nothing(case, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("an earlier file of the user")
    before = _digest(tmp_path)
    args, needle = CASES[case]
    # the tiny protocol first, so that a case's own value of a flag wins
    result = CliRunner().invoke(main, [args[0], *TINY, *args[1:], "--out", str(out)])
    _check_one_line_error(result)
    assert needle in result.stderr
    assert _digest(tmp_path) == before


def test_overwrite_never_deletes_what_utsd_did_not_write(user_dir):
    """The data-loss report: `--overwrite --out .` in a project folder removed ./runs."""
    before = _digest(user_dir)
    for args in (["compare", "--teachers", "human", "--overwrite"], ["run", "--overwrite", *TINY]):
        result = CliRunner().invoke(main, [*args, "--out", str(user_dir)])
        _check_one_line_error(result)
        assert "utsd did not write" in result.stderr
    assert _digest(user_dir) == before


def test_a_finished_run_is_kept_an_unfinished_one_is_retried(tmp_path):
    out = tmp_path / "run"
    args = ["run", "--teacher", "human", *TINY, "--out", str(out)]
    assert CliRunner().invoke(main, args).exit_code == 0
    summary = (out / "summary.json").read_bytes()
    refused = CliRunner().invoke(main, args)
    _check_one_line_error(refused)
    assert "--overwrite" in refused.stderr
    kept = CliRunner().invoke(main, [*args, "--resume"])
    assert kept.exit_code == 0 and (out / "summary.json").read_bytes() == summary
    # an interrupted run (manifest not complete) is simply started again by the same command
    manifest = out / ".utsd-run.json"
    manifest.write_text(manifest.read_text().replace('"complete": true', '"complete": false'))
    (out / "summary.json").unlink()
    assert CliRunner().invoke(main, args).exit_code == 0
    assert (out / "summary.json").read_bytes() != b""
    # overwrite replaces what utsd wrote and leaves the user's own file alone
    (out / "mine.txt").write_text("mine")
    assert CliRunner().invoke(main, [*args, "--overwrite"]).exit_code == 0
    assert (out / "mine.txt").read_text() == "mine"


def test_unexpected_errors_are_one_line_with_the_traceback_in_a_log(tmp_path, monkeypatch):
    import utsd.experiments.run as run_module

    def broken(*args, **kwargs):
        raise RuntimeError("something deep broke\nsecond line")

    monkeypatch.setattr(run_module, "run_sequence", broken)
    out = tmp_path / "run"
    result = CliRunner().invoke(main, ["run", *TINY, "--out", str(out)])
    _check_one_line_error(result)
    assert result.exit_code == 1 and "RuntimeError: something deep broke" in result.stderr
    log = out / "error.log"
    assert log.is_file() and str(log) in result.stderr
    assert "Traceback" in log.read_text()


def test_corrupt_configs_are_named(tmp_path):
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "config.yaml").write_text("teachers: [human\n")
    (out / ".utsd-run.json").write_text('{"kind": "compare", "complete": false}')
    result = CliRunner().invoke(
        main, ["compare", "--teachers", "human", "--resume", "--out", str(out), *TINY]
    )
    _check_one_line_error(result)
    assert "not valid YAML" in result.stderr
    report = CliRunner().invoke(main, ["report", str(out)])
    _check_one_line_error(report)


def test_files_get_the_users_umask(tmp_path):
    import os
    import stat

    out = tmp_path / "run"
    old = os.umask(0o022)
    try:
        assert CliRunner().invoke(main, ["run", *TINY, "--out", str(out)]).exit_code == 0
    finally:
        os.umask(old)
    for name in ("summary.json", "config.yaml"):
        assert stat.S_IMODE((out / name).stat().st_mode) == 0o644


def test_more_bad_inputs_are_named(tmp_path):
    """An impossible --out, bad report options, and a population that does not exist, found
    before any teacher is trained."""
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    result = CliRunner().invoke(main, ["run", *TINY, "--out", str(blocker / "sub")])
    _check_one_line_error(result)
    assert "cannot create output directory" in result.stderr
    empty = tmp_path / "empty"
    empty.mkdir()
    for args, needle in (
        (["report", str(empty), "--reps", "0"], "--reps"),
        (["report", str(empty)], "no run summaries"),
        (
            [
                "compare",
                "--teachers",
                "human,meta",
                "--population",
                "nope",
                *TINY,
                "--out",
                str(tmp_path / "cmp"),
            ],
            "no population 'nope'",
        ),
    ):
        result = CliRunner().invoke(main, args)
        _check_one_line_error(result)
        assert needle in result.stderr
    assert not (tmp_path / "cmp").exists()
