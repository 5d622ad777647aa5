"""The Ray executor: the same jobs give the same results as the process pool, a task whose
worker is killed is run again, and bad executor flags are refused with one line."""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import tempfile

import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.experiments import compare as compare_module
from utsd.experiments.compare import CompareConfig, run_comparison
from utsd.experiments.compare import run_job as real_run_job
from utsd.runtime.executor import make_executor

TINY = ["--budget", "64", "--horizon", "1", "--eval-episodes", "2", "--no-progress"]

BAD_FLAGS = {
    "compare": ["compare", "--teachers", "human"],
    "train-teacher": ["train-teacher"],
    "transfer": ["transfer", "--teacher", "human"],
}


def _one_line_error(result) -> str:
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


@pytest.mark.parametrize("command", sorted(BAD_FLAGS))
def test_unknown_executor_and_address_without_ray_are_refused(command, tmp_path):
    out = str(tmp_path / "out")
    args = [*BAD_FLAGS[command], *TINY, "--out", out]
    line = _one_line_error(CliRunner().invoke(main, [*args, "--executor", "dask"]))
    assert "unknown executor 'dask'" in line and "process, ray" in line
    line = _one_line_error(CliRunner().invoke(main, [*args, "--address", "auto"]))
    assert "--executor ray" in line
    assert not os.path.exists(out)


def test_demo_refuses_an_address_without_ray(tmp_path):
    result = CliRunner().invoke(main, ["demo", "--address", "auto", "--out", str(tmp_path / "d")])
    assert "--executor ray" in _one_line_error(result)


# ------------------------------------------------------------------ with a local Ray cluster
@pytest.fixture(scope="module")
def local_ray():
    """A local 2-CPU Ray; its temporary directory is short (Ray's socket paths are limited to
    about 100 characters) and removed afterwards."""
    ray = pytest.importorskip("ray")
    from ray import cloudpickle

    temp = tempfile.mkdtemp(prefix="r", dir="/tmp" if os.path.isdir("/tmp") else None)
    # this module's job functions travel by value: Ray's workers do not import tests/
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    ray.init(num_cpus=2, include_dashboard=False, _temp_dir=temp, logging_level="warning")
    try:
        yield ray
    finally:
        ray.shutdown()
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
        shutil.rmtree(temp, ignore_errors=True)


def _threads_and_square(x):
    import torch

    return torch.get_num_threads(), x * x


@pytest.mark.slow
def test_ray_executor_returns_every_result_with_its_index_on_one_thread(local_ray):
    jobs = [3, 1, 4, 1, 5]
    with make_executor(2, "ray") as executor:
        got = dict(executor.map(_threads_and_square, jobs))
    assert got == {i: (1, x * x) for i, x in enumerate(jobs)}


def _config() -> CompareConfig:
    return CompareConfig(
        teachers=["human", "dr"],
        students=[{"algo": "ppo"}],
        seeds=2,
        mdp={"budget": 64, "horizon": 2, "eval_episodes": 5},
    )


def _teacher_blocks(root) -> dict:
    """results.json's teacher blocks without their wall-clock times."""
    teachers = json.loads((root / "results.json").read_text())["teachers"]
    return {
        name: {k: v for k, v in block.items() if k != "wall_seconds"}
        for name, block in teachers.items()
    }


@pytest.mark.slow
def test_ray_gives_the_process_pools_results(local_ray, tmp_path):
    run_comparison(_config(), str(tmp_path / "process"), workers=2, progress=False)
    config = _config()
    config.executor = "ray"
    run_comparison(config, str(tmp_path / "ray"), workers=2, progress=False)
    assert _teacher_blocks(tmp_path / "ray") == _teacher_blocks(tmp_path / "process")


def _dies_once(job):
    """The comparison's job, but the first one to start kills its own worker process."""
    root = job["out"]
    for _ in range(4):  # DIR/runs/<teacher>/seed<k>/<i>-<student>
        root = os.path.dirname(root)
    marker = os.path.join(root, "died")
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return real_run_job(job)
    os.kill(os.getpid(), signal.SIGKILL)


@pytest.mark.slow
def test_a_killed_ray_worker_is_retried_and_the_comparison_finishes(
    local_ray, tmp_path, monkeypatch
):
    monkeypatch.setattr(compare_module, "run_job", _dies_once)
    config = _config()
    config.executor = "ray"
    root = tmp_path / "cmp"
    run_comparison(config, str(root), workers=2, progress=False)
    assert (root / "died").is_file()  # a worker did die
    summaries = sorted(root.glob("runs/*/seed*/*/summary.json"))
    assert len(summaries) == 4
    blocks = _teacher_blocks(root)
    assert sorted(blocks) == ["dr", "human"]


def test_a_missing_ray_is_one_line_naming_the_extra(monkeypatch):
    from utsd.errors import UTSDError

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    with pytest.raises(UTSDError, match=r'pip install -e "\.\[ray\]"'):
        make_executor(2, "ray")
