import json

import yaml
from click.testing import CliRunner

from utsd.cli import main

FAST = [
    "--budget",
    "64",
    "--horizon",
    "3",
    "--eval-episodes",
    "5",
    "--no-progress",
    "--student",
    "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1",
]


def invoke(*args):
    return CliRunner().invoke(main, list(args))


def test_every_command_has_help():
    for cmd in [[]] + [[name] for name in main.commands]:
        res = invoke(*cmd, "--help")
        assert res.exit_code == 0 and "Usage" in res.output


def test_run_human_writes_summary_and_config(tmp_path):
    out = tmp_path / "run"
    res = invoke(
        "run", "--domain", "bitflip", "--teacher", "human", "--seed", "3", "--out", str(out), *FAST
    )
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "domain",
        "teacher",
        "student",
        "seed",
        "sequence",
        "sequence_length",
        "validation_scores",
        "test_scores",
        "final_test_score",
        "wall_seconds",
    ):
        assert key in summary
    assert summary["teacher"] == "human" and summary["sequence"] == [1, 2, 3]
    assert summary["sequence_length"] == 3 and len(summary["test_scores"]) == 3
    config = yaml.safe_load((out / "config.yaml").read_text())
    assert config["seed"] == 3 and config["mdp"]["budget"] == 64
    assert "theta" in res.output and "final test score" in res.output


def test_same_seed_same_sequence_and_scores(tmp_path):
    results = []
    for name in ("a", "b"):
        res = invoke("run", "--teacher", "dr", "--seed", "7", "--out", str(tmp_path / name), *FAST)
        assert res.exit_code == 0, res.output
        results.append(json.loads((tmp_path / name / "summary.json").read_text()))
    for key in ("sequence", "validation_scores", "test_scores"):
        assert results[0][key] == results[1][key]


def test_refuses_earlier_run_and_keeps_its_files(tmp_path):
    out = tmp_path / "run"
    assert invoke("run", "--out", str(out), *FAST).exit_code == 0
    before = (out / "summary.json").read_text()
    res = invoke("run", "--teacher", "dr", "--out", str(out), *FAST)
    assert res.exit_code != 0 and "earlier run" in res.output and "Traceback" not in res.output
    assert (out / "summary.json").read_text() == before
    assert invoke("run", "--teacher", "dr", "--out", str(out), "--overwrite", *FAST).exit_code == 0
    assert json.loads((out / "summary.json").read_text())["teacher"] == "dr"


def check_error(args, needle, tmp_path):
    out = tmp_path / "bad"
    res = invoke("run", "--out", str(out), *args)
    assert res.exit_code == 2, res.output
    assert needle in res.output and "Traceback" not in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not (out / "summary.json").exists()


def test_errors_are_one_line(tmp_path):
    check_error(["--domain", "chess"], "unknown domain 'chess'", tmp_path)
    check_error(["--teacher", "oracle"], "unknown teacher 'oracle'", tmp_path)
    check_error(["--student", "qlearn"], "unknown algorithm 'qlearn'", tmp_path)
    check_error(["--student", "ppo:nett=3"], "nett", tmp_path)
    check_error(["--budget", "-5"], "--budget=-5", tmp_path)
    check_error(["--horizon", "-1"], "--horizon=-1", tmp_path)
    check_error(["--sequence", "1,13"], "outside the range", tmp_path)
    check_error(["--sequence", "1,2.5"], "must be integer", tmp_path)


def test_config_file_and_bad_key(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        yaml.safe_dump(
            {
                "domain": "bitflip",
                "teacher": "human",
                "seed": 1,
                "mdp": {"budget": 64, "horizon": 2, "eval_episodes": 5},
            }
        )
    )
    res = invoke(
        "run",
        "--config",
        str(cfg),
        "--out",
        str(tmp_path / "r"),
        "--no-progress",
        "--student",
        "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1",
    )
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["sequence"] == [1, 2]
    cfg.write_text(yaml.safe_dump({"domian": "bitflip"}))
    res = invoke("run", "--config", str(cfg), "--out", str(tmp_path / "r2"))
    assert res.exit_code == 2 and "domian" in res.output
