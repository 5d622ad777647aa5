"""Seeding schemes: scheme 2 hashes every key of ``derive_seed`` whole, so no two purposes
share a seed; scheme 1 (a string key's first 8 bytes) stays exactly as it was for the records
made with it, and each run's config says which scheme it used."""

from __future__ import annotations

import ast
import itertools
from pathlib import Path

import numpy as np
import pytest

from utsd.errors import UTSDError
from utsd.runtime.executor import ProcessExecutor
from utsd.runtime.seeding import (
    LEGACY_SEEDING,
    SEEDING,
    derive_seed,
    recorded_seeding,
    seeding_scheme,
    set_seeding_scheme,
    using_seeding,
)

SRC = Path(__file__).resolve().parents[2] / "src" / "utsd"


def _call_purposes() -> set[tuple[str, int]]:
    """(purpose, keys after it) of every ``derive_seed(seed, ...)`` call in src/: the purpose is
    the first string key ("" where every key is an int, e.g. a θ's 32-bit words)."""
    found = set()
    for path in SRC.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if not (
                isinstance(node, ast.Call)
                and getattr(node.func, "id", getattr(node.func, "attr", None)) == "derive_seed"
            ):
                continue
            keys = node.args[1:]
            at = next(
                (
                    i
                    for i, a in enumerate(keys)
                    if isinstance(a, ast.Constant) and isinstance(a.value, str)
                ),
                None,
            )
            if at is None:
                found.add(("", -1))
            else:
                found.add((keys[at].value, len(keys) - at - 1))
    return found


#: Purposes that src/ has used since seeding schemes were versioned (the parse finds them).
KNOWN = {
    ("actions", 0), ("archive", 0), ("bootstrap", 1), ("dr-tasks", 0), ("emitter", 0),
    ("episode", 1), ("fixed-search", 2), ("heldout-student", 1), ("population", 1),
    ("reference", 1), ("run", 1), ("student", 0), ("student", 1), ("teacher", 0),
    ("torch", 1), ("transfer", 2), ("transfer-run", 2), ("", -1),
}  # fmt: skip


def _keys(seed_range=range(5)) -> list[tuple]:
    """Key tuples of every purpose src/ uses, for a few seeds and indices (the keys after a
    purpose as ints, and as strings where it takes one: a teacher name, a student spec)."""
    names = ["human", "dr", "meta", "single-task", "ppo", "dqn:lr=0.0005@8000"]
    thetas = [np.array([float(v)]).view(np.uint32).tolist() for v in range(13)]
    thetas += [np.array([13.0, 0.6]).view(np.uint32).tolist()]
    out = []
    for seed in seed_range:
        for purpose, extra in sorted(_call_purposes()):
            if extra < 0:
                out += [(seed, *words) for words in thetas]
                continue
            n = {0: 1, 1: 40, 2: 12}.get(extra, 4)
            out += [(seed, purpose, *ix) for ix in itertools.product(range(n), repeat=extra)]
            if extra == 1:
                out += [(seed, purpose, name) for name in names]
    return out


def test_the_purposes_of_src_are_found():
    assert KNOWN <= _call_purposes()


def test_no_two_purposes_collide_under_the_current_scheme():
    keys = _keys()
    assert len(set(keys)) == len(keys)
    with using_seeding(SEEDING):
        seeds = [derive_seed(*k) for k in keys]
    assert len(set(seeds)) == len(seeds)
    assert all(0 <= s < 2**31 for s in seeds)


def test_the_legacy_scheme_truncated_string_keys():
    """Why scheme 2 exists: "transfer" and "transfer-run" gave one seed under scheme 1, so
    every transfer student's seed was its run seed."""
    with using_seeding(LEGACY_SEEDING):
        assert derive_seed(0, "transfer", 1, 4) == derive_seed(0, "transfer-run", 1, 4)
    with using_seeding(SEEDING):
        assert derive_seed(0, "transfer", 1, 4) != derive_seed(0, "transfer-run", 1, 4)
        # ints and strings, and the split of a key tuple, are told apart
        assert derive_seed(0, 1, 2) != derive_seed(0, 12)
        assert derive_seed(0, "1") != derive_seed(0, 1)
        assert derive_seed(0, "ab", "c") != derive_seed(0, "a", "bc")


def test_the_legacy_scheme_is_unchanged():
    """Scheme 1's values as they were before schemes were versioned (the tracked records)."""
    with using_seeding(LEGACY_SEEDING):
        assert derive_seed(0, "student") == 1392415018
        assert derive_seed(3, "heldout-student", 2) == 1925293412
        assert derive_seed(7, "transfer", 1, 4) == 478720337
        assert derive_seed(12345, 1, 2, 3) == 282980862
        assert derive_seed(5, "torch", 160) == 724304948
    with using_seeding(SEEDING):
        assert derive_seed(0, "student") == 1956118269  # the current scheme, fixed too


def test_scheme_setting_and_context():
    assert seeding_scheme() == SEEDING
    with using_seeding(LEGACY_SEEDING) as scheme:
        assert scheme == seeding_scheme() == LEGACY_SEEDING
        with using_seeding(None):
            assert seeding_scheme() == LEGACY_SEEDING
    assert seeding_scheme() == SEEDING
    set_seeding_scheme(LEGACY_SEEDING)
    try:
        assert seeding_scheme() == LEGACY_SEEDING
    finally:
        set_seeding_scheme(None)
    for bad in (0, 3, "two", True, 1.5):
        with pytest.raises(UTSDError, match="seeding scheme"):
            set_seeding_scheme(bad)
    with pytest.raises(UTSDError, match="seed=-1"):
        derive_seed(-1, "student")


def test_environment_sets_the_default(monkeypatch):
    monkeypatch.setenv("UTSD_SEEDING", "1")
    assert seeding_scheme() == LEGACY_SEEDING
    monkeypatch.setenv("UTSD_SEEDING", "7")
    with pytest.raises(UTSDError, match="UTSD_SEEDING"):
        seeding_scheme()


def test_configs_record_their_scheme_and_old_ones_keep_the_legacy_one():
    from utsd.experiments.compare_config import CompareConfig
    from utsd.experiments.run import RunConfig
    from utsd.experiments.train_config import TrainConfig

    for cls in (RunConfig, CompareConfig, TrainConfig):
        assert cls().seeding == SEEDING
        assert cls().to_dict()["seeding"] == SEEDING
        assert cls.from_mapping({}).seeding == LEGACY_SEEDING  # a record made before schemes
        assert cls.from_mapping({"seeding": 2}).seeding == 2
    assert recorded_seeding({}) == recorded_seeding(None) == LEGACY_SEEDING
    assert recorded_seeding({"seeding": 2}) == 2
    config = RunConfig.from_mapping({"seeding": 5})
    with pytest.raises(UTSDError, match="seeding"):
        config.check(config.make_family())


def test_the_record_config_has_the_legacy_scheme():
    from utsd.experiments.compare_config import CompareConfig

    record = SRC.parents[1] / "results" / "compare-bitflip-full" / "config.yaml"
    if not record.is_file():
        pytest.skip("the record is absent")
    assert "seeding" not in record.read_text()
    assert CompareConfig.from_yaml(str(record)).seeding == LEGACY_SEEDING


def _scheme_in_worker(_job):
    return seeding_scheme()


def test_workers_use_the_scheme_of_the_caller():
    with ProcessExecutor(2) as pool:
        for scheme in (LEGACY_SEEDING, SEEDING, LEGACY_SEEDING):
            with using_seeding(scheme):
                assert {r for _, r in pool.map(_scheme_in_worker, [0, 1, 2])} == {scheme}


def test_a_legacy_comparison_resumes_without_a_seeding_conflict():
    from utsd.experiments.compare_resume import resume_conflicts

    earlier = {"teachers": ["human"], "seeds": 2}  # stored before the key existed
    legacy = {**_compare_defaults(), "teachers": ["human"], "seeds": 2, "seeding": 1}
    assert resume_conflicts(earlier, legacy) == []
    assert resume_conflicts(earlier, {**legacy, "seeding": 2}) == ["seeding"]


def _compare_defaults() -> dict:
    import json

    from utsd.experiments.compare_config import CompareConfig

    return json.loads(json.dumps(CompareConfig().to_dict()))
