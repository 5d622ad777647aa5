"""Inputs that ended in "error: unexpected ..." (an internal exception's name) are one-line
UTSDErrors naming the file, key or limit, and change nothing."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from utsd.cli import main

TINY = ["--budget", "64", "--horizon", "1", "--eval-episodes", "2", "--no-progress"]


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and not p.name.startswith(".utsd-lock")
    }


def _one_line_error(result) -> str:
    assert result.exit_code != 0, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "unexpected" not in lines[0] and "Traceback" not in result.output
    return lines[0]


@pytest.mark.parametrize("domain", [":", "utsd.domains:", ":BitFlip"])
def test_a_domain_of_an_empty_module_or_name(domain, tmp_path):
    result = CliRunner().invoke(main, ["run", *TINY, "--domain", domain, "--out", str(tmp_path)])
    line = _one_line_error(result)
    assert repr(domain) in line and "package.module:Name" in line
    assert not any(tmp_path.iterdir())


def test_a_population_weight_that_is_not_a_number(tmp_path):
    population = tmp_path / "pop.yaml"
    population.write_text("train:\n  - {algo: ppo, weight: .nan}\nheldout:\n  - {algo: ppo}\n")
    out = tmp_path / "out"
    args = ["train-teacher", *TINY, "--population", str(population), "--episodes", "1"]
    line = _one_line_error(CliRunner().invoke(main, [*args, "--workers", "1", "--out", str(out)]))
    assert "weight=nan must be a positive finite number" in line and "train[0]" in line
    assert not out.exists() or not any(out.iterdir())


def test_a_session_with_steps_but_no_initial_scores(tmp_path):
    from utsd.domains import make_family
    from utsd.teachers import make_teacher

    family = make_family("bitflip")
    teacher = make_teacher("meta", family, hidden=[16], encoder_hidden=[16])
    teacher.build(len(family.default_validation_set()))
    teacher.save(str(tmp_path / "ck"))
    session = tmp_path / "s"
    start = ["design", "--session", str(session), "--teacher-checkpoint", str(tmp_path / "ck")]
    assert CliRunner().invoke(main, start).exit_code == 0
    scores = ",".join(["0.1"] * len(family.default_validation_set()))
    told = CliRunner().invoke(main, ["design", "--session", str(session), "--scores", scores])
    assert told.exit_code == 0, told.output
    data = json.loads((session / "session.json").read_text())
    assert data["steps"]  # the next θ is asked
    data["initial_scores"] = None  # PEARL's replay raised AttributeError _eval_rng
    (session / "session.json").write_text(json.dumps(data))
    before = _digest(session)
    line = _one_line_error(CliRunner().invoke(main, ["design", "--session", str(session)]))
    assert "session.json is damaged" in line and "no initial_scores" in line
    assert _digest(session) == before

    from utsd.errors import UTSDError
    from utsd.experiments.design_session import load_session

    with pytest.raises(UTSDError, match="no initial_scores"):
        load_session(session)
