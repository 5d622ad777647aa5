"""``--help`` as users expect it: every option's default shown, whole command summaries, and
help, README and registries that agree."""

from __future__ import annotations

from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.teachers import TEACHERS, is_trainable

README = (Path(__file__).parents[2] / "README.md").read_text()
COMMANDS = sorted(main.commands)


def help_records(name: str) -> dict[str, str]:
    command = main.commands[name]
    with click.Context(main, info_name="utsd", max_content_width=100) as parent:
        ctx = click.Context(command, parent=parent, info_name=name)
        return {
            param.opts[0]: (param.get_help_record(ctx) or ("", ""))[1]
            for param in command.params
            if isinstance(param, click.Option)
        }


@pytest.mark.parametrize("name", COMMANDS)
def test_every_option_shows_its_default_or_that_it_is_required(name):
    command = main.commands[name]
    missing, twice = [], []
    for param in command.params:
        if not isinstance(param, click.Option) or param.opts[0] == "--help":
            continue
        if param.is_flag and not param.secondary_opts:
            continue  # a plain switch is off unless given
        text = help_records(name)[param.opts[0]]
        if "[default:" not in text and "[required]" not in text:
            missing.append(param.opts[0])
        if text.count("[default:") > 1:
            twice.append(param.opts[0])
    assert not missing, f"utsd {name}: no default shown for {', '.join(missing)}"
    assert not twice, f"utsd {name}: default shown twice for {', '.join(twice)}"


def test_the_command_list_shows_whole_summaries():
    out = CliRunner().invoke(main, ["--help"], prog_name="utsd", terminal_width=100).output
    listing = out.split("Commands:", 1)[1]
    assert "..." not in listing
    for name in COMMANDS:
        summary = main.commands[name].help.split("\n\n")[0]
        words = " ".join(summary.split())
        assert words in " ".join(listing.split()), name


@pytest.mark.parametrize("name", COMMANDS)
def test_every_command_help_renders(name):
    result = CliRunner().invoke(main, [name, "--help"], prog_name="utsd", terminal_width=100)
    assert result.exit_code == 0 and "Usage: utsd" in result.output


def test_help_readme_and_registries_agree_on_the_teachers():
    for name in TEACHERS.names():
        assert f"`{name}`" in README, f"README does not name the teacher {name}"
    trainable = [n for n in TEACHERS.names() if is_trainable(n)]
    train_help = help_records("train-teacher")["--teacher"]
    for name in trainable:
        assert name in train_help
    assert "fixed" in help_records("run")["--teacher"]
    assert "`fixed`" in README and "--sequence" in README


def test_help_and_readme_say_the_batched_backend_trains_ppo_and_dqn():
    for name in ("run", "train-teacher"):
        assert "DQN" in help_records(name)["--student-backend"], name
    assert "population-batched PPO and DQN" in README
