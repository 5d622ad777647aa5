"""The examples run with tiny settings: examples/cleanrl_ppo_teacher.py (a plain-PyTorch PPO
taught through TeacherVecEnv; on Bit-Flipping with a teacher by name and a trained checkpoint,
and on the own family of tests/domains/test_own_family.py; its utsd lines few and marked) and
examples/sb3_teacher.py (PPO, A2C and DQN through TeacherCallback)."""

from __future__ import annotations

import importlib.util
import runpy
import sys

import pytest
from integration_support import META, ROOT, reach_family

EXAMPLE = ROOT / "examples" / "cleanrl_ppo_teacher.py"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("cleanrl_ppo_teacher_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_utsd_lines_are_marked_and_few():
    marked = [line for line in EXAMPLE.read_text().splitlines() if "# utsd" in line]
    assert 5 <= len(marked) <= 10
    assert "stable_baselines3" not in EXAMPLE.read_text()


def test_tiny_run_on_bitflip_follows_the_teacher_to_h(example):
    summary = example.main(["--tiny", "--teacher", "human", "--seed", "2"])
    assert summary["sequence"] == [1, 2] and summary["done"]
    assert summary["student_steps"] == 2 * 64


def test_tiny_run_on_the_own_family(example):
    args = example.parse_args(["--tiny", "--teacher", "dr"])
    summary = example.train(args, domain=reach_family())
    assert summary["domain"] == "reach" and 1 <= summary["sequence_length"] <= 2
    assert all(len(theta) == 2 for theta in summary["sequence"])


def test_a_trained_teacher_checkpoint(example):
    if not META.is_dir():
        pytest.skip("the meta-teacher checkpoint of results/ is not in this checkout")
    summary = example.main(["--tiny", "--teacher", str(META)])
    assert summary["teacher"] == "meta" and summary["sequence_length"] == 2


def test_the_script_runs_from_the_command_line(monkeypatch, capsys):
    monkeypatch.setenv("UTSD_TINY", "1")
    monkeypatch.setattr(sys, "argv", [str(EXAMPLE), "--teacher", "dr"])
    runpy.run_path(str(EXAMPLE), run_name="__main__")
    out = capsys.readouterr().out
    assert out.startswith("dr on bitflip: sequence [")


SB3_EXAMPLE = ROOT / "examples" / "sb3_teacher.py"


@pytest.mark.parametrize("algo", ["ppo", "a2c", "dqn"])
def test_the_sb3_example_runs_with_tiny_settings(algo, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", [str(SB3_EXAMPLE), "--tiny", "--algo", algo])
    runpy.run_path(str(SB3_EXAMPLE), run_name="__main__")
    out = capsys.readouterr().out
    assert out.startswith(f"dr + {algo} on bitflip: sequence [")
    assert "after 2 environments" in out
