"""The student simulator: records, fit, fidelity, the simulator backend and simulated training."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from synthetic import SPECS, VALIDATION, true_next, write_runs

from utsd.cli import main
from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.simulator.fit import fit_simulator
from utsd.simulator.model import ModelConfig
from utsd.simulator.records import load_transitions
from utsd.simulator.simulator import load_simulator

FAST = ModelConfig(members=3, hidden=(64, 64), epochs=150, patience=20)


@pytest.fixture(scope="module")
def synthetic_sim(tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic")
    write_runs(root / "data", 120, seed=1)
    sim = fit_simulator(make_family("bitflip"), [str(root / "data")], config=FAST, seed=0)
    sim.save(root / "sim")
    return root


def test_fit_recovers_known_dynamics(synthetic_sim):
    """On synthetic students whose mean next score is known, the fitted mean is within 0.03
    of it (mean absolute error over the states of fresh sequences), far better than "no
    change", and it tells the fast learner (PPO here) from the slow one."""
    from synthetic import NOISE, START

    sim = load_simulator(synthetic_sim / "sim")
    rng = np.random.default_rng(7)
    errors, baseline = [], []
    for algo in ("ppo", "dqn"):
        spec = sim.spec_vec(family_spec(sim.family, algo))
        for i in range(80):
            if i % 8 == 0:
                s = np.full(len(VALIDATION), START[algo])
            theta, t = int(rng.integers(1, 13)), i % 8 + 1
            pred = sim.mean_step(s[None], [theta], [t], [spec])[0][: sim.k]
            truth = true_next(s, theta, algo)
            errors.append(np.abs(pred - truth).mean())
            baseline.append(np.abs(s - truth).mean())
            s = np.clip(truth + NOISE * rng.standard_normal(len(s)), 0, 1)
    assert np.mean(errors) < 0.03, np.mean(errors)
    assert np.mean(errors) < 0.25 * np.mean(baseline)
    fast, slow = (
        sim.mean_step(np.full((1, 6), 0.2), [12], [1], [sim.spec_vec(family_spec(sim.family, a))])
        for a in ("ppo", "dqn")
    )
    assert fast[0, : sim.k].mean() - slow[0, : sim.k].mean() > 0.15  # rates 0.5 against 0.2


def family_spec(family, algo):
    from utsd.students import parse_spec

    return parse_spec(SPECS[algo].format(seed=0), family.student_defaults)


def test_simulated_population_follows_the_model_and_is_seeded(synthetic_sim):
    from utsd.students import make_student, parse_spec

    family = make_family("bitflip")
    backend = f"simulator:{synthetic_sim / 'sim'}"
    spec = parse_spec(SPECS["ppo"].format(seed=3), family.student_defaults)
    a, b = make_student(family, spec, backend), make_student(family, spec, backend)
    for theta in (12, 12, 12, 12, 12, 12):
        a.learn(family.validate(theta), 5000)
        b.learn(family.validate(theta), 5000)
    va, vb = (s.evaluate([family.validate(v) for v in VALIDATION], 1, 0) for s in (a, b))
    np.testing.assert_array_equal(va, vb)
    assert va.mean() > 0.8  # rate 0.5 for six steps on the hardest θ
    assert a.steps_trained == 6 * 5000
    with pytest.raises(UTSDError, match="B = 5000"):
        a.learn(family.validate(3), 64)
    with pytest.raises(UTSDError, match="not a policy|scores, not a policy"):
        a.act(np.zeros((1, 36), dtype=np.float32))


def test_held_out_students_are_refused(tmp_path):
    heldout = "a2c:net=64x64,lr=0.001,pretrain=0,n_envs=8,seed={seed}"
    write_runs(tmp_path / "d", 12, seed=2, algos=("ppo",), spec_text=heldout)
    family = make_family("bitflip")
    with pytest.raises(UTSDError, match="held-out or stress"):
        fit_simulator(family, [str(tmp_path / "d")], config=FAST)
    sim = fit_simulator(family, [str(tmp_path / "d")], config=FAST, allow_heldout=True)
    assert sim.info["provenance"]["heldout_allowed"] is True


def test_too_few_transitions_say_how_many_are_needed(tmp_path):
    write_runs(tmp_path / "d", 3, horizon=2)
    res = CliRunner().invoke(
        main, ["simulator", "fit", "--from", str(tmp_path / "d"), "--out", str(tmp_path / "s")]
    )
    assert res.exit_code == 2
    assert "6 transitions from 3 sequences" in res.output and "at least 48" in res.output
    assert not (tmp_path / "s").exists()


def test_another_validation_set_is_refused(tmp_path, synthetic_sim):
    write_runs(tmp_path / "other", 10, validation=[1, 3, 6, 9, 11, 12])
    res = CliRunner().invoke(
        main,
        ["simulator", "check", str(synthetic_sim / "sim"), "--against", str(tmp_path / "other")],
    )
    assert res.exit_code == 2 and "another validation set" in res.output


def test_a_simulator_of_another_domain_or_damaged_is_refused(tmp_path, synthetic_sim):
    with pytest.raises(UTSDError, match="domain 'bitflip', not 'lunar'"):
        load_simulator(synthetic_sim / "sim", make_family("lunar"))
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(synthetic_sim / "sim", broken)
    data = (broken / "tensors.safetensors").read_bytes()
    (broken / "tensors.safetensors").write_bytes(data[: len(data) // 2])
    res = CliRunner().invoke(
        main,
        [
            "run",
            "--student-backend",
            f"simulator:{broken}",
            "--budget",
            "5000",
            "--out",
            str(tmp_path / "r"),
        ],
    )
    assert res.exit_code == 2 and "damaged" in res.output, res.output


def test_check_reports_fidelity_on_unseen_sequences(tmp_path, synthetic_sim):
    write_runs(tmp_path / "unseen", 10, seed=9)
    res = CliRunner().invoke(
        main,
        [
            "simulator",
            "check",
            str(synthetic_sim / "sim"),
            "--against",
            str(tmp_path / "unseen"),
            "--out",
            str(tmp_path / "c"),
            "--rollouts",
            "4",
        ],
    )
    assert res.exit_code == 0, res.output
    report = json.loads((tmp_path / "c" / "fidelity.json").read_text())
    one = report["one_step"]
    assert np.mean(one["validation_mae"]) < np.mean(one["no_change_mae"])
    assert report["many_steps"]["mae"] < 0.06
    assert report["outside_support"] == [] and not report["fitted_on_these_records"]
    assert (tmp_path / "c" / "fidelity.png").is_file()


def test_old_steps_rows_are_read_and_skipped(tmp_path):
    """Records made before transitions were kept (mean scores only) stay readable."""
    run = tmp_path / "old"
    run.mkdir()
    (run / "summary.json").write_text(json.dumps({"teacher": "human", "validation_set": [1]}))
    (run / "steps.jsonl").write_text(json.dumps({"step": 1, "theta": 1, "validation_score": 0.5}))
    data = load_transitions([str(tmp_path)])
    assert data.transitions == []
    assert data.skipped == {"steps written before transitions were recorded": 1}
