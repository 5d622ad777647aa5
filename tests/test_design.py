"""The ask/tell API (utsd.load_teacher / utsd.load_session) and ``utsd design``."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from click.testing import CliRunner

import utsd
from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.experiments.design import ExternalStudent
from utsd.experiments.train import TrainConfig, train_teacher

TINY = {"budget": 64, "horizon": 3, "eval_episodes": 5}
#: Bit-Flipping's default validation set (configs/bitflip/validation/) and its size K.
DEFAULT_SET = [
    make_family("bitflip").theta_to_json(t) for t in make_family("bitflip").default_validation_set()
]
K = len(DEFAULT_SET)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """Tiny trained checkpoints of every learning teacher, trained once per module."""
    root = tmp_path_factory.mktemp("teachers")
    out = {}

    def get(kind: str) -> str:
        if kind not in out:
            options = {"updates_per_episode": 2} if kind in ("meta", "single-task") else {}
            cfg = TrainConfig(
                teacher=kind, episodes=2, workers=1, mdp=TINY, teacher_options=options
            )
            train_teacher(cfg, str(root / kind), progress=False)
            out[kind] = str(root / kind)
        return out[kind]

    return get


def scores_stream(k: int, seed: int = 0):
    """Scores of a student that slowly improves, different at every step."""
    rng = np.random.default_rng(seed)
    level = 0.0
    while True:
        level = min(1.0, level + 0.1)
        yield list(np.clip(rng.uniform(level - 0.3, level, k), 0.0, 1.0))


def drive(session, stream, steps: int | None = None):
    """Ask and tell until done (or ``steps`` more steps)."""
    done = 0
    while not session.done and (steps is None or done < steps):
        session.ask()
        session.tell(next(stream))
        done += 1
    return session


# --------------------------------------------------------------------------- non-learning
def test_human_session_replays_the_human_sequence_until_competent():
    session = utsd.load_teacher("human", domain="bitflip").start(seed=0)
    k = len(session.validation_set)
    assert session.validation_set == DEFAULT_SET  # Bit-Flipping's default set
    with pytest.raises(UTSDError, match="initial scores"):
        session.ask()
    session.tell([0.0] * k)
    assert session.ask() == 1 and session.ask() == 1  # asking again gives the same θ
    row = session.tell([0.5] * k)
    assert row["step"] == 1 and row["theta"] == 1 and not session.done
    assert row["reward"] == pytest.approx(0.5 - 1 - 0.2)  # eq. 5 / K − 1 − c
    assert session.ask() == 2
    session.tell([1.0] * (k - 1) + [0.96])  # every score ≥ 1 − ε
    assert session.done and session.terminated and session.sequence == [1, 2]
    with pytest.raises(UTSDError, match="done"):
        session.ask()
    with pytest.raises(UTSDError, match="done"):
        session.tell([1.0] * k)


def test_fixed_sequence_option_horizon_and_initial_scores():
    teacher = utsd.load_teacher("human", domain="bitflip", sequence=[3, 5])
    session = teacher.start(seed=0, mdp={"horizon": 3}, initial_scores=[0.0] * K)
    drive(session, iter([[0.1] * K] * 3))
    assert session.sequence == [3, 5, 5] and session.truncated and not session.terminated


def test_dr_is_seeded_and_validation_set_can_be_given():
    def run(seed):
        s = utsd.load_teacher("dr", domain="bitflip").start(seed=seed, validation_set=[2, 6])
        assert s.validation_set == [2, 6]
        s.tell([0.0, 0.0])
        return drive(s, scores_stream(2)).sequence

    assert run(3) == run(3) and run(3) != run(4)


@pytest.mark.parametrize(
    "bad, needle",
    [
        ([0.5] * (K - 1), f"{K - 1} value"),
        ([0.5] * (K - 1) + [1.2], "outside"),
        ([0.5] * (K - 1) + [-0.1], "outside"),
        ([0.5] * (K - 1) + [float("nan")], "finite"),
        ([0.5] * (K - 1) + ["x"], "not a number"),
        ([0.5] * (K - 1) + [True], "not a number"),
        ("0.5", "expected a list"),
        (None, "expected a list"),
    ],
)
def test_bad_scores_are_refused(bad, needle):
    session = utsd.load_teacher("dr", domain="bitflip").start(seed=0)
    with pytest.raises(UTSDError, match=needle):
        session.tell(bad)


def test_names_that_cannot_serve_are_refused(trained):
    with pytest.raises(UTSDError, match="checkpoint"):
        utsd.load_teacher("meta", domain="bitflip")
    with pytest.raises(UTSDError, match="teacher"):
        utsd.load_teacher("no-such-teacher")
    with pytest.raises(UTSDError, match="outside utsd"):
        ExternalStudent(utsd.load_teacher("dr").family, "someone", "x").learn(np.ones(1), 5)


@pytest.mark.parametrize("name", ["plr", "accel"])
def test_plr_and_accel_are_refused_at_start(name):
    teacher = utsd.load_teacher(name, domain="bitflip")
    with pytest.raises(UTSDError, match="value function") as info:
        teacher.start(seed=0)
    assert "\n" not in str(info.value)


# --------------------------------------------------------------------------- save / load
def equivalent_after_save_load(checkpoint, tmp_path, save_at: int, pending: bool):
    """Two copies of a session with the same scores: one saved and loaded on the way."""
    teacher = utsd.load_teacher(checkpoint, domain="bitflip")
    a = teacher.start(seed=5, mdp={"horizon": 6})
    b = teacher.start(seed=5, mdp={"horizon": 6})
    stream_a, stream_b = scores_stream(K, 1), scores_stream(K, 1)
    for s, stream in ((a, stream_a), (b, stream_b)):
        s.tell([0.0] * K)
        drive(s, stream, save_at)
    if pending:
        a.ask(), b.ask()
    a.save(tmp_path / "session")
    a = utsd.load_session(tmp_path / "session")
    assert a.pending == b.pending and a.history == b.history
    drive(a, stream_a), drive(b, stream_b)
    assert a.sequence == b.sequence and a.history == b.history and a.done
    return a


@pytest.mark.parametrize("kind", ["meta", "single-task"])
@pytest.mark.parametrize("save_at, pending", [(0, False), (2, False), (2, True)])
def test_trained_sac_teachers_survive_save_and_load(trained, tmp_path, kind, save_at, pending):
    session = equivalent_after_save_load(trained(kind), tmp_path, save_at, pending)
    assert session.teacher_name == kind and (tmp_path / "session" / "teacher").is_dir()


def test_the_meta_teacher_adapts_from_the_told_context(trained):
    """Its acting state is the context told in the session: a loaded session has it too."""
    teacher = utsd.load_teacher(trained("meta"), domain="bitflip", eval_latent="mean")
    session = teacher.start(seed=0, mdp={"horizon": 6}, initial_scores=[0.0] * K)
    before = session._teacher.posterior()
    drive(session, scores_stream(K), 2)
    after = session._teacher.posterior()
    assert not np.allclose(before[1], after[1])  # the posterior narrowed with the context


def test_a_saved_session_is_json_and_a_checkpoint_copy(trained, tmp_path):
    session = utsd.load_teacher(trained("meta"), domain="bitflip").start(seed=0)
    session.tell([0.0] * K)
    session.ask()
    session.save(tmp_path / "s")
    data = json.loads((tmp_path / "s" / "session.json").read_text())
    assert data["teacher"] == "meta" and data["steps"][0]["scores"] is None
    files = {p.name for p in (tmp_path / "s").rglob("*") if p.is_file()}
    assert {"session.json", "meta.json", "tensors.safetensors"} <= files
    assert not any(name.endswith((".pkl", ".pt", ".pickle")) for name in files)
    data["steps"][0]["action"] = (data["steps"][0]["action"] + 1) % 12
    (tmp_path / "s" / "session.json").write_text(json.dumps(data))
    with pytest.raises(UTSDError, match="does not replay"):
        utsd.load_session(tmp_path / "s")
    with pytest.raises(UTSDError, match="no ask/tell session"):
        utsd.load_session(tmp_path / "nothing")


def test_human_and_dr_survive_save_and_load(tmp_path):
    for name in ("human", "dr"):
        a = utsd.load_teacher(name, domain="bitflip").start(seed=2, initial_scores=[0.0] * K)
        drive(a, scores_stream(K), 3)
        a.save(tmp_path / name)
        b = utsd.load_session(tmp_path / name)
        assert b.ask() == a.ask() and b.history == a.history


# --------------------------------------------------------------------------- adversaries
def adversary_weights(session):
    return {k: v.clone() for k, v in session._teacher.policy.state_dict().items()}


def told(kind: str, step: int) -> dict:
    """Evaluation returns a user would tell: the student improves, the antagonist more."""
    out = {"student": [-1.0 + 0.1 * step, -0.9 + 0.1 * step]}
    if kind == "paired":
        out["antagonist"] = [-0.5 + 0.1 * step, -0.2]
    return out


def drive_told(session, kind, stream, steps=None):
    done = 0
    while not session.done and (steps is None or done < steps):
        session.ask()
        session.tell(next(stream), returns=told(kind, session.t))
        done += 1
    return session


@pytest.mark.parametrize("kind", ["paired", "minimax"])
def test_adversaries_without_returns_act_with_their_trained_policy(trained, kind):
    teacher = utsd.load_teacher(trained(kind), domain="bitflip")
    session = teacher.start(seed=0, mdp={"horizon": 5}, initial_scores=[0.0] * K)
    assert session.told_returns == (("student", "antagonist") if kind == "paired" else ("student",))
    weights = adversary_weights(session)
    drive(session, scores_stream(K), 2)
    after = adversary_weights(session)
    assert all(torch.equal(weights[k], after[k]) for k in weights)
    assert session._teacher.updates == utsd.load_teacher(trained(kind))._make().updates


@pytest.mark.parametrize("kind", ["paired", "minimax"])
def test_adversaries_learn_online_from_told_returns(trained, kind):
    from utsd.teachers.minimax import minimax_reward
    from utsd.teachers.paired import paired_regret

    teacher = utsd.load_teacher(trained(kind), domain="bitflip")
    session = teacher.start(seed=0, mdp={"horizon": 5}, initial_scores=[0.0] * K)
    before, updates = adversary_weights(session), session._teacher.updates
    drive_told(session, kind, scores_stream(K), 2)
    after = adversary_weights(session)
    assert any(not torch.equal(before[k], after[k]) for k in before)
    assert session._teacher.updates == updates + 2
    expected = [
        paired_regret(np.array(r["antagonist"]), np.array(r["student"]))
        if kind == "paired"
        else minimax_reward(np.array(r["student"]))
        for r in (told(kind, 0), told(kind, 1))
    ]
    assert session._teacher.rewards == pytest.approx(expected)


@pytest.mark.parametrize("kind", ["paired", "minimax"])
def test_adversaries_that_learned_replay_exactly_after_save_and_load(trained, tmp_path, kind):
    teacher = utsd.load_teacher(trained(kind), domain="bitflip")
    a = teacher.start(seed=3, mdp={"horizon": 6}, initial_scores=[0.0] * K)
    b = teacher.start(seed=3, mdp={"horizon": 6}, initial_scores=[0.0] * K)
    sa, sb = scores_stream(K, 2), scores_stream(K, 2)
    drive_told(a, kind, sa, 3), drive_told(b, kind, sb, 3)
    a.save(tmp_path / "s")
    a = utsd.load_session(tmp_path / "s")
    assert all(torch.equal(v, adversary_weights(b)[k]) for k, v in adversary_weights(a).items())
    drive_told(a, kind, sa), drive_told(b, kind, sb)
    assert a.history == b.history and a.done


@pytest.mark.parametrize(
    "returns, match",
    [
        ({"antagonist": [1.0]}, "give 'student'"),
        ({"student": []}, "non-empty list of finite"),
        ({"student": [float("nan")]}, "finite"),
        ({"student": "high"}, "list of numbers"),
        ([1.0, 2.0], "must map student"),
    ],
)
def test_bad_told_returns_are_one_line_errors(trained, returns, match):
    session = utsd.load_teacher(trained("minimax"), domain="bitflip").start(
        seed=0, initial_scores=[0.0] * K
    )
    session.ask()
    with pytest.raises(UTSDError, match=match):
        session.tell([0.5] * K, returns=returns)
    assert session.t == 0 and session.pending is not None  # nothing was recorded


def test_teachers_that_learn_from_scores_take_no_returns():
    session = utsd.load_teacher("dr", domain="bitflip").start(seed=0, initial_scores=[0.0] * K)
    session.ask()
    with pytest.raises(UTSDError, match="learns from the scores alone"):
        session.tell([0.5] * K, returns={"student": [1.0]})


# --------------------------------------------------------------------------- the CLI
@pytest.fixture
def cli():
    from utsd.cli import main
    from utsd.cli.design import design

    if "design" not in main.commands:
        main.add_command(design)
    runner = CliRunner()

    def invoke(*args):
        return runner.invoke(main, [str(a) for a in args])

    return invoke


def test_cli_design_start_step_done(cli, tmp_path):
    s = tmp_path / "session"
    res = cli("design", "--teacher", "human", "--session", s, "--horizon", 4)
    assert res.exit_code == 0, res.output
    assert " ".join(map(str, DEFAULT_SET)) in res.output and "--scores" in res.output
    res = cli("design", "--session", s, "--scores", ",".join(["0"] * K))
    assert res.exit_code == 0 and "step 1/4: train the student on θ = 1" in res.output
    res = cli("design", "--session", s, "--scores", ",".join(["0.5"] * K))
    assert "θ = 2" in res.output
    res = cli("design", "--session", s, "--scores", ",".join(["1"] * K))
    assert res.exit_code == 0 and "done after 2 environment(s)" in res.output
    assert "competent" in res.output and "sequence: 1 2" in res.output
    res = cli("design", "--session", s, "--scores", ",".join(["1"] * K))
    assert res.exit_code == 2 and "done" in res.output


@pytest.mark.parametrize(
    "scores, needle",
    [
        ("0.1,0.2", "2 value(s)"),
        (",".join(["0.5"] * (K - 1) + ["1.5"]), "outside [0, 1]"),
        (",".join(["0.5"] * (K - 1) + ["nan"]), "finite"),
        (",".join(["0.5"] * (K - 1) + ["abc"]), "not a number"),
    ],
)
def test_cli_design_bad_scores(cli, tmp_path, scores, needle):
    s = tmp_path / "session"
    assert cli("design", "--teacher", "dr", "--session", s).exit_code == 0
    res = cli("design", "--session", s, "--scores", scores)
    assert res.exit_code == 2 and needle in res.output
    lines = [line for line in res.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ")


def test_cli_design_with_a_checkpoint_matches_the_api(cli, trained, tmp_path):
    s = tmp_path / "session"
    ckpt = trained("meta")
    assert cli("design", "--teacher-checkpoint", ckpt, "--session", s, "--seed", 3).exit_code == 0
    api = utsd.load_teacher(ckpt, domain="bitflip").start(seed=3, initial_scores=[0.0] * K)
    res = cli("design", "--session", s, "--scores", ",".join(["0"] * K))
    assert res.exit_code == 0 and f"θ = {api.ask()}\n" in res.output
    for scores in ([0.2] * K, [0.4] * K):
        api.tell(scores)
        res = cli("design", "--session", s, "--scores", ",".join(map(str, scores)))
        assert f"θ = {api.ask()}\n" in res.output
    assert utsd.load_session(s).history == api.history


def test_cli_design_tells_minimax_its_returns_like_the_api(cli, trained, tmp_path):
    s = tmp_path / "session"
    ckpt = trained("minimax")
    assert cli("design", "--teacher-checkpoint", ckpt, "--session", s, "--seed", 2).exit_code == 0
    api = utsd.load_teacher(ckpt, domain="bitflip").start(seed=2, initial_scores=[0.0] * K)
    res = cli("design", "--session", s, "--scores", ",".join(["0"] * K))
    assert "--returns R1,R2,..." in res.output and "--antagonist-returns" not in res.output
    for step in range(2):
        api.ask()
        api.tell([0.3] * K, returns={"student": [-1.0 + step, -0.5]})
        res = cli(
            "design", "--session", s, "--scores", ",".join(["0.3"] * K),
            "--returns", f"{-1.0 + step},-0.5",
        )  # fmt: skip
        assert res.exit_code == 0, res.output
        assert f"θ = {api.ask()}\n" in res.output
    assert utsd.load_session(s)._teacher.rewards == api._teacher.rewards
    res = cli("design", "--session", s, "--returns", "1,2")
    assert res.exit_code == 2 and "come with the --scores" in res.output
    res = cli("design", "--session", s, "--scores", ",".join(["0.3"] * K), "--returns", "x")
    assert res.exit_code == 2 and "--returns: value 1" in res.output


def test_cli_design_help_shows_defaults(cli):
    res = cli("design", "--help")
    assert res.exit_code == 0
    options = ("\n" + res.output.split("Options:", 1)[1]).split("\n  --")[1:]
    options = [block for block in options if not block.startswith("help")]
    assert len(options) == 13  # --config-dir included
    for block in options:
        assert "[default:" in block or "[required]" in block, block
