"""examples/ runs: the own-loop example drives its hand-written learner through ask/tell."""

from __future__ import annotations

import importlib.util
import runpy
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "own_loop.py"


@pytest.fixture(scope="module")
def own_loop():
    spec = importlib.util.spec_from_file_location("own_loop_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_human_teacher_gives_goals_in_order_until_the_learner_is_competent(own_loop):
    summary = own_loop.teach("human", 0, verbose=False)
    assert summary["done"] and summary["terminated"]
    assert summary["sequence"] == list(range(1, summary["sequence_length"] + 1))
    assert summary["validation_scores"][-1] >= 0.9


def test_dr_sessions_are_reproducible_and_stay_in_the_family(own_loop):
    a = own_loop.teach("dr", 3, verbose=False)
    b = own_loop.teach("dr", 3, verbose=False)
    assert a == b and a["done"]
    assert all(1 <= g <= own_loop.MAX_GOAL for g in a["sequence"])


def test_the_script_runs_from_the_command_line(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", [str(EXAMPLE), "--teacher", "human", "--seed", "1"])
    runpy.run_path(str(EXAMPLE), run_name="__main__")
    out = capsys.readouterr().out
    assert "step 1: θ = 1" in out and "human: [1," in out
