import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from click.testing import CliRunner

from utsd.cli import main
from utsd.report.aggregate import adaptation_curve, aggregate, load_runs, rliable_intervals

STUDENTS = "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1;a2c:n_envs=2"
TINY = [
    "--teachers",
    "human,dr",
    "--seeds",
    "1",
    "--students",
    STUDENTS,
    "--budget",
    "64",
    "--horizon",
    "2",
    "--eval-episodes",
    "5",
    "--workers",
    "1",
    "--no-progress",
]


def summaries(root):
    out = {}
    for dirpath, _, files in os.walk(os.path.join(root, "runs")):
        if "summary.json" in files:
            out[dirpath] = os.path.getmtime(os.path.join(dirpath, "summary.json"))
    return out


def test_compare_writes_results_report_and_figures(tmp_path):
    out = tmp_path / "cmp"
    res = CliRunner().invoke(main, ["compare", *TINY, "--out", str(out)])
    assert res.exit_code == 0, res.output
    results = json.loads((out / "results.json").read_text())
    assert set(results["teachers"]) == {"human", "dr"} and results["runs"] == 4
    for name in ("generalization", "sequence_length", "adaptation", "aggregate"):
        png = out / "figures" / f"{name}.png"
        assert png.stat().st_size > 1000 and png.read_bytes()[:4] == b"\x89PNG"
    report = (out / "report.md").read_text()
    assert "| human |" in report and "IQM" in report and "figures/adaptation.png" in report
    # report numbers equal a recomputation from the run directories
    runs = load_runs(str(out))
    human = [r for r in runs if r["teacher"] == "human"]
    assert results["teachers"]["human"]["final_test_mean"] == pytest.approx(
        np.mean([r["final_test_score"] for r in human])
    )
    assert results["teachers"]["human"]["typical_sequence"] == [1, 2]
    again = CliRunner().invoke(main, ["report", str(out)])
    assert again.exit_code == 0, again.output
    assert json.loads((out / "results.json").read_text())["teachers"] == results["teachers"]
    # a finished comparison is not silently overwritten
    res = CliRunner().invoke(main, ["compare", *TINY, "--out", str(out)])
    assert res.exit_code == 2 and "earlier comparison (finished)" in res.output


def test_resume_after_kill_does_not_redo_finished_runs(tmp_path):
    out = tmp_path / "cmp"
    cmd = [sys.executable, "-m", "utsd.cli", "compare", *TINY, "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(summaries(out)) < 1:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = summaries(out)
    assert 1 <= len(done) and not (out / "results.json").exists()
    for path in done:  # every finished file is complete JSON
        json.loads(open(os.path.join(path, "summary.json")).read())
    res = CliRunner().invoke(main, ["compare", *TINY, "--out", str(out), "--resume"])
    assert res.exit_code == 0, res.output
    after = summaries(out)
    assert len(after) == 4
    for path, mtime in done.items():
        assert after[path] == mtime  # finished runs were not redone
    res = CliRunner().invoke(
        main, ["compare", *TINY[:-1], "--budget", "32", "--out", str(out), "--resume"]
    )
    assert res.exit_code == 2 and "different config (changed: mdp.budget)" in res.output
    # a teacher can be added to a finished comparison; the earlier runs stay as they are
    added = list(TINY)
    added[1] = "human,dr,fixed"
    res = CliRunner().invoke(main, ["compare", *added, "--out", str(out), "--resume"])
    assert res.exit_code == 0, res.output
    final = summaries(out)
    assert len(final) == 6 and all(final[p] == m for p, m in after.items())
    assert set(json.loads((out / "results.json").read_text())["teachers"]) == {
        "human",
        "dr",
        "fixed",
    }
    # a held-out student can be appended; a changed or reordered list is refused
    added[5] = STUDENTS + ";ppo:net=8x8,n_envs=2,n_steps=32,batch_size=32,n_epochs=1"
    res = CliRunner().invoke(main, ["compare", *added, "--out", str(out), "--resume"])
    assert res.exit_code == 0, res.output
    more = summaries(out)
    assert len(more) == 9 and all(more[p] == m for p, m in final.items())
    added[5] = "a2c:n_envs=2;" + STUDENTS.split(";")[0]
    res = CliRunner().invoke(main, ["compare", *added, "--out", str(out), "--resume"])
    assert res.exit_code == 2 and "different config" in res.output
    # more seeds: only the new seed's runs are made; fewer seeds are refused
    added[5] = STUDENTS + ";ppo:net=8x8,n_envs=2,n_steps=32,batch_size=32,n_epochs=1"
    added[3] = "2"
    res = CliRunner().invoke(main, ["compare", *added, "--out", str(out), "--resume"])
    assert res.exit_code == 0, res.output
    grown = summaries(out)
    assert len(grown) == 18 and all(grown[p] == m for p, m in more.items())
    assert json.loads((out / "results.json").read_text())["teachers"]["dr"]["seeds"] == [0, 1]
    added[3] = "1"
    res = CliRunner().invoke(main, ["compare", *added, "--out", str(out), "--resume"])
    assert res.exit_code == 2 and "different config" in res.output
    # a teacher already compared keeps its options, even ones it was run without
    added[3] = "2"
    res = CliRunner().invoke(
        main,
        [
            "compare",
            *added,
            "--teacher-option",
            "fixed.sequence=[2, 1]",
            "--out",
            str(out),
            "--resume",
        ],
    )
    assert res.exit_code == 2 and "different config" in res.output


def test_adaptation_curve_holds_last_score_after_termination():
    summary = {"initial_test_score": 0.1, "test_scores": [0.5, 0.97], "run_dir": "x"}
    assert adaptation_curve(summary, 4).tolist() == [0.1, 0.5, 0.97, 0.97, 0.97]


def test_aggregate_means_over_students_then_seeds():
    def run(teacher, seed, idx, length, final):
        return {
            "teacher": teacher,
            "teacher_seed": seed,
            "student_index": idx,
            "student": "s",
            "sequence_length": length,
            "final_test_score": final,
            "terminated": length < 3,
            "initial_test_score": 0.0,
            "test_scores": [final] * length,
            "sequence": [1] * length,
            "run_dir": f"{teacher}{seed}{idx}",
        }

    runs = [
        run("a", 0, 0, 2, 1.0),
        run("a", 0, 1, 3, 0.5),
        run("a", 1, 0, 3, 0.2),
        run("a", 1, 1, 3, 0.4),
    ]
    stats = aggregate(runs, horizon=3)["a"]
    assert stats["final_test_mean"] == pytest.approx(np.mean([0.75, 0.3]))
    assert stats["sequence_length_mean"] == pytest.approx(np.mean([2.5, 3.0]))
    assert stats["sequence_length_sd"] == pytest.approx(np.std([2.5, 3.0], ddof=1))
    assert np.allclose(stats["score_matrix"], [[1.0, 0.5], [0.2, 0.4]])


def test_a_lockstep_batch_s_time_is_counted_once_not_once_per_member():
    def run(seed, idx, wall, members=None):
        return {
            "teacher": "a",
            "teacher_seed": seed,
            "student_index": idx,
            "student": "s",
            "sequence_length": 2,
            "final_test_score": 0.5,
            "terminated": True,
            "initial_test_score": 0.0,
            "test_scores": [0.5, 0.5],
            "sequence": [1, 1],
            "run_dir": f"a{seed}{idx}",
            "wall_seconds": wall,
            **({"lockstep_members": members} if members else {}),
        }

    # student 0: one batch of three seeds (each summary records the batch's 30 s); student 1:
    # three runs made alone, 5 s each
    runs = [run(k, 0, 30.0, members=3) for k in range(3)] + [run(k, 1, 5.0) for k in range(3)]
    assert aggregate(runs, horizon=2)["a"]["wall_seconds"] == pytest.approx(30.0 + 15.0)
    # where a summary kept its process time, that is what counts (a busy machine's wall time
    # is longer than the run's cost)
    for r in runs:
        r["process_seconds"] = r["wall_seconds"] / 2
    assert aggregate(runs, horizon=2)["a"]["wall_seconds"] == pytest.approx(15.0 + 7.5)


def test_bootstrap_intervals_are_reproducible_and_independent_of_other_teachers():
    rng = np.random.default_rng(0)
    stats = {t: {"score_matrix": rng.uniform(size=(5, 4)).tolist()} for t in ("meta", "human")}
    np.random.seed(123)
    before = np.random.random()
    np.random.seed(123)
    first = rliable_intervals(stats, reps=300)
    assert np.random.random() == before  # the caller's global generator is left as it was
    assert rliable_intervals(stats, reps=300) == first
    alone = rliable_intervals({"meta": stats["meta"]}, reps=300)
    assert alone["meta"] == first["meta"]
    for t in stats:
        r = first[t]
        assert r["iqm_low"] <= r["iqm"] <= r["iqm_high"]
        assert r["optimality_gap_low"] <= r["optimality_gap"] <= r["optimality_gap_high"]
    assert first["meta"]["iqm_low"] < first["meta"]["iqm_high"]


def test_compare_trains_learning_teachers_and_uses_their_checkpoints(tmp_path):
    out = tmp_path / "cmp"
    args = [
        "compare",
        "--teachers",
        "human,meta",
        "--seeds",
        "1",
        "--students",
        "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1",
        "--budget",
        "64",
        "--horizon",
        "2",
        "--eval-episodes",
        "5",
        "--train-episodes",
        "2",
        "--workers",
        "1",
        "--no-progress",
        "--out",
        str(out),
    ]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    assert len((out / "train" / "meta" / "seed0" / "metrics.jsonl").read_text().splitlines()) == 2
    meta_runs = [r for r in load_runs(str(out)) if r["teacher"] == "meta"]
    assert len(meta_runs) == 1 and "train/meta/seed0" in meta_runs[0]["checkpoint"]
    # the report sums the training's episodes and wall time from its metrics
    rows = [
        json.loads(line)
        for line in (out / "train" / "meta" / "seed0" / "metrics.jsonl").read_text().splitlines()
    ]
    training = json.loads((out / "results.json").read_text())["training"]
    assert training["meta"]["seeds"] == ["seed0"] and training["meta"]["episodes"] == 2
    assert training["meta"]["wall_seconds"] == pytest.approx(sum(r["wall_seconds"] for r in rows))
    assert training["meta"]["wall_seconds"] > 0
    # and the process time the rows kept beside it (what a busy machine does not inflate)
    assert all(r["process_seconds"] > 0 for r in rows)
    assert training["meta"]["process_seconds"] == pytest.approx(
        sum(r["process_seconds"] for r in rows)
    )
    assert "process-min) summed over trainings" in (out / "report.md").read_text()
    end = training["meta"]["end"]  # the last episodes (both here) on the training students
    assert end["sequence_length"] == pytest.approx(np.mean([r["sequence_length"] for r in rows]))
    assert end["competent"] == pytest.approx(np.mean([r["terminated"] for r in rows]))
    assert end["final_test_score"] == pytest.approx(np.mean([r["final_test_score"] for r in rows]))
    assert "teacher training, meta: 1 seed(s), 2 episodes" in (out / "report.md").read_text()
    # resuming a finished comparison trains nothing more and redoes no run
    before = summaries(out)
    res = CliRunner().invoke(main, args + ["--resume"])
    assert res.exit_code == 0, res.output
    assert summaries(out) == before
    assert len((out / "train" / "meta" / "seed0" / "metrics.jsonl").read_text().splitlines()) == 2
    # a compacted comparison resumes too: a lost meta run is redone, identically, from the
    # policy-only checkpoint, and the training is not repeated
    res = CliRunner().invoke(main, ["compact", str(out)])
    assert res.exit_code == 0 and "MB ->" in res.output, res.output
    meta_dir = [d for d in before if "/runs/meta/" in d]
    assert len(meta_dir) == 1
    original = json.loads(open(os.path.join(meta_dir[0], "summary.json")).read())
    shutil.rmtree(meta_dir[0])
    res = CliRunner().invoke(main, args + ["--resume"])
    assert res.exit_code == 0, res.output
    redone = json.loads(open(os.path.join(meta_dir[0], "summary.json")).read())
    assert "-policy" in redone["checkpoint"]
    for key in ("sequence", "validation_scores", "final_test_score"):
        assert redone[key] == original[key]
    assert len((out / "train" / "meta" / "seed0" / "metrics.jsonl").read_text().splitlines()) == 2


def test_compare_uses_a_given_checkpoint_instead_of_training(tmp_path):
    train = tmp_path / "meta"
    res = CliRunner().invoke(
        main,
        [
            "train-teacher",
            "--teacher",
            "meta",
            "--episodes",
            "1",
            "--workers",
            "1",
            "--budget",
            "64",
            "--horizon",
            "2",
            "--eval-episodes",
            "5",
            "--no-progress",
            "--out",
            str(train),
        ],
    )
    assert res.exit_code == 0, res.output
    out = tmp_path / "cmp"
    args = [
        "compare",
        "--teachers",
        "meta",
        "--seeds",
        "2",
        "--students",
        "ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1",
        "--budget",
        "64",
        "--horizon",
        "2",
        "--eval-episodes",
        "5",
        "--workers",
        "1",
        "--no-progress",
        "--teacher-checkpoint",
        f"meta={train}",
        "--out",
        str(out),
    ]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    assert not (out / "train").exists()
    assert {r["checkpoint"] for r in load_runs(str(out))} == {
        str(train / "checkpoints" / "ep000001")
    }
    # a teacher's reward setting reaches its runs only
    res = CliRunner().invoke(
        main,
        [
            *args[:-1],
            str(tmp_path / "cost"),
            "--teachers",
            "meta,human",
            "--teacher-step-cost",
            "meta=0.5",
        ],
    )
    assert res.exit_code == 0, res.output
    for r in load_runs(str(tmp_path / "cost")):
        shift = 0.5 if r["teacher"] == "meta" else 0.2  # 0.2: the default
        assert np.allclose(r["rewards"], np.array(r["validation_scores"]) - 1.0 - shift)
    res = CliRunner().invoke(
        main, args[:-4] + ["--teacher-checkpoint", "dr=x", "--out", str(tmp_path / "bad")]
    )
    assert res.exit_code == 2 and "not a compared learning teacher" in res.output
    # {seed} in the path: every comparison seed uses its own trained teacher
    import shutil

    for k in (0, 1):
        shutil.copytree(train, tmp_path / f"meta-s{k}")
    per_seed = [*args[:-3], f"meta={tmp_path}/meta-s{{seed}}", "--out", str(tmp_path / "seeds")]
    res = CliRunner().invoke(main, per_seed)
    assert res.exit_code == 0, res.output
    used = {r["teacher_seed"]: r["checkpoint"] for r in load_runs(str(tmp_path / "seeds"))}
    assert {k: v.split("/checkpoints/")[0] for k, v in used.items()} == {
        0: str(tmp_path / "meta-s0"),
        1: str(tmp_path / "meta-s1"),
    }
    res = CliRunner().invoke(main, [*per_seed[:-1], str(tmp_path / "three"), "--seeds", "3"])
    assert res.exit_code == 2 and "meta-s2" in res.output
    assert not (tmp_path / "three" / "runs").exists()


def test_one_process_trainings_run_side_by_side_on_the_workers(tmp_path):
    """With ``train: {workers: 1}`` and two workers, the learning teachers' trainings are jobs of
    the comparison's process pool; each ends finished and its runs use its checkpoint."""
    config = tmp_path / "cmp.yaml"
    config.write_text(
        "teachers: [human, minimax, meta]\nseeds: 1\n"
        "students: ['ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1']\n"
        "mdp: {budget: 64, horizon: 2, eval_episodes: 5}\n"
        "train: {episodes: 2, workers: 1, student_backend: sb3}\n"
    )
    out = tmp_path / "cmp"
    args = [
        "compare",
        "--config",
        str(config),
        "--workers",
        "2",
        "--no-progress",
        "--out",
        str(out),
    ]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    for teacher in ("minimax", "meta"):
        rows = (out / "train" / teacher / "seed0" / "metrics.jsonl").read_text().splitlines()
        assert len(rows) == 2
        runs = [r for r in load_runs(str(out)) if r["teacher"] == teacher]
        assert len(runs) == 1 and f"train/{teacher}/seed0" in runs[0]["checkpoint"]
    before = summaries(out)
    res = CliRunner().invoke(main, args + ["--resume"])
    assert res.exit_code == 0, res.output
    assert summaries(out) == before


def test_auto_backend_runs_ppo_batched_and_a2c_on_sb3_and_a_resume_keeps_it(tmp_path):
    out = tmp_path / "cmp"
    args = [a if a != "human,dr" else "human" for a in TINY]
    res = CliRunner().invoke(
        main, ["compare", *args, "--student-backend", "auto", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    backends = {
        r["student_label"].split("-")[0]: r.get("student_backend", "sb3")
        for r in load_runs(str(out))
    }
    assert backends == {"ppo": "batched", "a2c": "sb3"}
    res = CliRunner().invoke(
        main, ["compare", *args, "--student-backend", "sb3", "--resume", "--out", str(out)]
    )
    assert res.exit_code == 2 and "different config" in res.output


def test_compare_passes_track_test_to_its_trainings_only(tmp_path):
    """``train: {track_test: final}``: the comparison's trainings measure the test set only in
    an episode's last state, its held-out runs in every state (adaptation curves); a bad value
    is refused before anything runs."""
    import yaml

    config = {
        "teachers": ["meta"],
        "seeds": 1,
        "students": ["ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1"],
        "mdp": {"budget": 64, "horizon": 2, "eval_episodes": 5},
        "train": {"episodes": 1, "workers": 1, "track_test": "final"},
        "teacher_options": {"meta": {"hidden": [16], "encoder_hidden": [16]}},
    }
    path = tmp_path / "cmp.yaml"
    path.write_text(yaml.safe_dump(config))
    out = tmp_path / "cmp"
    res = CliRunner().invoke(main, ["compare", "--config", str(path), "--out", str(out)])
    assert res.exit_code == 0, res.output
    trained = yaml.safe_load((out / "train" / "meta" / "seed0" / "config.yaml").read_text())
    assert trained["mdp"]["track_test"] == "final"
    (run,) = load_runs(str(out))
    assert run["initial_test_score"] is not None and None not in run["test_scores"]
    config["train"]["track_test"] = "sometimes"
    path.write_text(yaml.safe_dump(config))
    res = CliRunner().invoke(main, ["compare", "--config", str(path), "--out", str(out) + "2"])
    assert res.exit_code != 0 and "track_test" in res.output and "Traceback" not in res.output
    assert not os.path.exists(str(out) + "2")


def test_report_of_runs_that_measured_the_test_set_only_at_the_end(tmp_path):
    """Held-out runs with ``track_test: final`` have final test scores but no curve: the report
    has every table and leaves out the adaptation figure instead of failing. With one seed it
    prints no intervals."""
    import yaml

    config = {
        "teachers": ["human", "dr"],
        "seeds": 1,
        "students": ["ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1"],
        "mdp": {"budget": 64, "horizon": 2, "eval_episodes": 5, "track_test": "final"},
    }
    path = tmp_path / "cmp.yaml"
    path.write_text(yaml.safe_dump(config))
    out = tmp_path / "cmp"
    args = ["compare", "--config", str(path), "--workers", "1", "--out", str(out)]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    runs = load_runs(str(out))
    assert all(r["initial_test_score"] is None and r["final_test_score"] is not None for r in runs)
    results = json.loads((out / "results.json").read_text())
    assert "adaptation" not in results["figures"] and "generalization" in results["figures"]
    assert all(t["curve_mean"] is None for t in results["teachers"].values())
    assert not (out / "figures" / "adaptation.png").exists()
    # one seed: no sd, no bootstrap or t interval (a zero-width one would read as certainty)
    report = (out / "report.md").read_text()
    assert "(one seed)" in report and "(one seed: no interval)" in report
    assert "± 0.00" not in report and ": no difference detected" not in report


def test_past_competence_pairs_the_test_score_at_competence_with_the_one_after_h():
    from utsd.report.past_competence import past_competence, past_competence_lines

    def run(seed, student, at, test_at, final):
        return {
            "teacher": "human",
            "teacher_seed": seed,
            "student_index": student,
            "stop_at_competence": False,
            "competent_at": at,
            "competent_test_score": test_at,
            "final_test_score": final,
        }

    runs = [
        run(0, 0, 3, 0.9, 0.7),
        run(0, 1, 5, 0.8, 0.8),  # seed 0: mean of −0.2 and 0.0 = −0.1
        run(1, 0, 4, 1.0, 0.7),
        run(1, 1, None, None, 0.2),  # never competent: not paired, counted in "all runs"
    ]
    table = past_competence(runs, ["human", "dr"])
    d = table["human"]
    assert list(table) == ["human"] and (d["runs"], d["competent_runs"]) == (4, 3)
    assert d["competent_at_mean"] == pytest.approx(4.0)
    assert d["test_at_competence_mean"] == pytest.approx(0.9)
    assert d["test_after_h_mean"] == pytest.approx(0.7333333)
    assert d["test_after_h_all_mean"] == pytest.approx(0.6)
    assert d["difference"]["mean"] == pytest.approx(-0.2) and d["difference"]["n"] == 2
    text = "\n".join(past_competence_lines(table, 12))
    assert "| human | 3/4 | 4.00 | 0.900 | 0.733 | -0.200 [" in text
    assert past_competence([{**r, "stop_at_competence": None} for r in runs], ["human"]) is None


def test_report_of_runs_trained_past_competence(tmp_path):
    """``stop_at_competence: false``: every run trains to H and records its first competence;
    the report adds the over-fitting section and its figure."""
    import yaml

    config = {
        "teachers": ["human"],
        "seeds": 2,
        "students": ["ppo:n_envs=2,n_steps=32,batch_size=32,n_epochs=1"],
        "mdp": {"budget": 64, "horizon": 2, "eval_episodes": 5, "stop_at_competence": False},
    }
    path = tmp_path / "cmp.yaml"
    path.write_text(yaml.safe_dump(config))
    out = tmp_path / "cmp"
    res = CliRunner().invoke(
        main, ["compare", "--config", str(path), "--workers", "1", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    runs = load_runs(str(out))
    assert len(runs) == 2 and all(r["sequence_length"] == 2 and "competent_at" in r for r in runs)
    results = json.loads((out / "results.json").read_text())
    assert results["past_competence"]["human"]["runs"] == 2
    assert (out / "figures" / "past_competence.png").is_file()
    assert "## Training past competence (over-fitting)" in (out / "report.md").read_text()
