"""Property-based tests: whatever a user types as a student spec, an MDP config or a θ, utsd
either accepts it or raises one UTSDError naming the problem — never another exception."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from utsd.cli.run import parse_sequence
from utsd.domains import make_family
from utsd.errors import UTSDError
from utsd.students import check_student, parse_spec
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.teachers import make_teacher

FAMILY = make_family("bitflip")
KEYS = [
    "net",
    "lr",
    "pretrain",
    "n_envs",
    "seed",
    "n_steps",
    "batch_size",
    "gamma",
    "nett",
    "explore_steps",
    "learning_starts",
    "",
]
VALUES = st.one_of(
    st.integers(-10, 10**6).map(str),
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=False).map(repr),
    st.sampled_from(["64x64", "0x3", "abc", "", "1e-3", "nan", "inf", "-1", "[1, 2]", "{a: 1}"]),
    st.text(max_size=8),
)
SPECS = st.builds(
    lambda algo, items: algo + (":" + ",".join(f"{k}={v}" for k, v in items) if items else ""),
    st.sampled_from(["ppo", "dqn", "a2c", "qlearn", "PPO", "mod:Cls", ""]),
    st.lists(st.tuples(st.sampled_from(KEYS), VALUES), max_size=4),
)
FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(SPECS)
def test_any_spec_string_is_accepted_or_named(text):
    try:
        spec = parse_spec(text, FAMILY.student_defaults)
        check_student(FAMILY, spec, "sb3")
    except UTSDError:
        return
    assert spec.lr > 0 and math.isfinite(spec.lr) and spec.n_envs >= 1 and spec.pretrain >= 0
    assert type(spec.seed) is int and spec.seed >= 0
    assert parse_spec(spec.to_string()) == spec  # the command-line form round-trips


NUMBERS = st.one_of(
    st.integers(-(10**13), 10**13),
    st.floats(allow_nan=True, allow_subnormal=False),
    st.text(max_size=4),
    st.booleans(),
    st.none(),
)


@FAST
@given(
    st.dictionaries(
        st.sampled_from(
            [
                "budget",
                "horizon",
                "epsilon",
                "eval_episodes",
                "step_cost",
                "eval_seed",
                "track_test",
                "bogus",
            ]
        ),
        NUMBERS,
        max_size=5,
    )
)
def test_any_mdp_settings_are_accepted_or_named(overrides):
    try:
        cfg = TeacherMDPConfig.for_family(FAMILY, overrides)
    except UTSDError:
        return
    assert cfg.budget >= 1 and cfg.horizon >= 1 and 0 <= cfg.epsilon < 1
    assert math.isfinite(cfg.step_cost) and cfg.step_cost >= 0


@FAST
@given(
    st.one_of(
        st.text(max_size=12),
        st.lists(st.floats(allow_nan=True, allow_subnormal=False), max_size=3),
        st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=False),
        st.integers(-100, 100),
    )
)
def test_any_theta_is_accepted_or_named(theta):
    try:
        value = FAMILY.validate(theta)
    except UTSDError:
        return
    assert value.shape == (1,) and 1 <= value[0] <= 12 and float(value[0]).is_integer()


@FAST
@given(st.text(alphabet="0123456789.,;-e ", max_size=16))
def test_any_sequence_flag_is_accepted_or_named(text):
    """``utsd run --teacher human --sequence TEXT``: parsed, then checked by the teacher."""
    try:
        teacher = make_teacher("human", FAMILY, sequence=parse_sequence(text))
    except UTSDError:
        return
    assert teacher.sequence and all(1 <= t[0] <= 12 for t in teacher.sequence)
