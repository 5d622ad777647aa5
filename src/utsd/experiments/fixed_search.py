"""The ``fixed-best`` baseline: the best fixed sequence for the *training* population, found by
a documented search and then frozen (``utsd fixed-search``).

A fixed curriculum tuned offline is the first thing a practitioner tries, so it is the baseline
a trained teacher has to beat. The search is exhaustive over a small, documented candidate set
(:func:`candidate_sequences`), built from the domain's human sequence (easy to hard, ending at
the target task): on Bit-Flipping every arithmetic progression a, a+d, …, 12 (a ∈ 1..6,
d ∈ 1..4), each also with every θ given twice, the doubling sequences 1, 2, 4, 8, 12 and
2, 4, 8, 12, the human sequence and the target task alone (51 sequences). Each candidate teaches
``seeds`` students of every training member (the same seeds for every candidate), all of one
member at once in lockstep with the batched backend, under the protocol's teacher MDP; the
score of a candidate is the teacher MDP's mean return — what every learning teacher maximizes —
weighted by the members' sampling weights. The held-out and stress students are never seen.

The winner is frozen into the domain's ``family.yaml`` (``fixed_best:``) by hand, next to the
command and the record that found it, so every comparison uses the same sequence.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.runtime.rundir import read_json, write_json_atomic
from utsd.runtime.seeding import LEGACY_SEEDING, derive_seed, seeding_scheme
from utsd.students.batched import make_population
from utsd.students.population import Population
from utsd.teacher_mdp import TeacherMDPConfig
from utsd.vec_teacher_mdp import VecTeacherMDP


def candidate_indices(n: int) -> list[list[int]]:
    """The searched fixed sequences, as indices into a human sequence of ``n`` θ that ends at
    the target task (module docstring): strided runs a, a+d, …, ending at the target (a < 6,
    d ≤ 4), each also with every θ twice, the doubling runs 0, 1, 3, 7, … (θ 1, 2, 4, 8, … on
    Bit-Flipping), the whole human sequence and the target alone."""
    last = n - 1
    out: list[list[int]] = []

    def add(seq: list[int]) -> None:
        if not seq or seq[-1] != last:
            seq = [*seq, last]
        if seq not in out:
            out.append(seq)

    for a in range(min(6, n)):
        for d in range(1, 5):
            seq = list(range(a, n, d))
            add(seq)
            add([i for i in seq for _ in range(2)])
    doubling, m = [], 1
    while m - 1 < last:
        doubling.append(m - 1)
        m *= 2
    add(doubling)
    add(doubling[1:])
    add(list(range(n)))
    add([last])
    return out


def candidate_sequences(family: EnvFamily) -> list[list[Theta]]:
    """:func:`candidate_indices` applied to the family's human sequence."""
    human = family.human_sequence()
    if not human:
        raise UTSDError(f"domain {family.name!r} has no human sequence to search fixed ones from")
    return [[human[i] for i in seq] for seq in candidate_indices(len(human))]


def fitting_candidates(
    candidates: Sequence[Sequence[Theta]], horizon: int
) -> tuple[list[Sequence[Theta]], int]:
    """The candidates a teacher MDP of horizon ``horizon`` can teach whole (at most H θ each),
    and how many were left out."""
    kept = [c for c in candidates if len(c) <= horizon]
    return kept, len(candidates) - len(kept)


@dataclasses.dataclass
class CandidateResult:
    sequence: list[int]
    mean_return: float
    mean_length: float
    competent_fraction: float
    final_test_mean: float | None


def evaluate_candidates(
    family: EnvFamily,
    population: Population,
    candidates: Sequence[Sequence[Any]],
    seeds: int,
    mdp: TeacherMDPConfig,
    validation_set: Sequence[Theta],
    seed: int = 0,
    progress: bool = True,
    partial: str | os.PathLike | None = None,
) -> list[CandidateResult]:
    """Every candidate on ``seeds`` students of each member of ``population`` (see the module
    docstring); one lockstep population per member holds every candidate's students.

    ``partial``: a JSON file that keeps each finished member's results, so that an interrupted
    search given the same file and settings continues with the next member (same results).
    """
    if seeds < 1:
        raise UTSDError(f"seeds={seeds!r} must be at least 1")
    too_long = [i for i, c in enumerate(candidates) if len(c) > mdp.horizon]
    if too_long:  # it would be cut off at H, and not reach its target
        raise UTSDError(
            f"candidate {too_long[0]} has {len(candidates[too_long[0]])} θ, more than the "
            f"horizon H = {mdp.horizon} can teach (fitting_candidates() leaves such out)"
        )
    thetas = [[family.validate(t) for t in c] for c in candidates]
    n = len(thetas)
    weights = np.asarray(population.weights, float) / np.sum(population.weights)
    returns = np.zeros((len(population.members), n, seeds))
    lengths, competent = np.zeros_like(returns), np.zeros_like(returns)
    finals = np.full_like(returns, np.nan)
    scheme = seeding_scheme()
    key = json.dumps(
        [population.name, [m.to_string() for m in population.members], seeds, seed,
         dataclasses.asdict(mdp), [family.theta_to_json(t) for t in validation_set],
         [[family.theta_to_json(t) for t in c] for c in thetas]]
        + ([] if scheme == LEGACY_SEEDING else [{"seeding": scheme}]),
        default=str,
    )  # fmt: skip
    kept = read_json(partial) if partial is not None and os.path.isfile(partial) else {}
    done = kept.get("members", {}) if kept.get("key") == key else {}
    for j, spec in enumerate(tqdm(population.members, desc="members", disable=not progress)):
        if str(j) in done:
            for name, arr in (
                ("returns", returns), ("lengths", lengths),
                ("competent", competent), ("finals", finals),
            ):  # fmt: skip
                arr[j] = np.array(done[str(j)][name], dtype=float)
            continue
        student_seeds = [derive_seed(seed, "fixed-search", j, s) for s in range(seeds)] * n
        vec = VecTeacherMDP(
            family, make_population(family, spec, student_seeds), validation_set, mdp
        )
        vec.reset()
        total = np.zeros(vec.num_envs)
        while not vec.done.all():
            actions = [
                family.encode(thetas[i // seeds][min(int(vec.t[i]), len(thetas[i // seeds]) - 1)])
                for i in range(vec.num_envs)
            ]
            running = ~vec.done
            _, rewards, terminated, _, infos = vec.step(actions)
            total[running] += rewards[running]
            for i in np.flatnonzero(running):
                competent[j].flat[i] = float(terminated[i])
                if infos[i].get("test_score") is not None:
                    finals[j].flat[i] = float(infos[i]["test_score"])
        returns[j] = total.reshape(n, seeds)
        lengths[j] = vec.t.reshape(n, seeds)
        if partial is not None:
            done[str(j)] = {
                name: np.where(np.isnan(arr[j]), None, arr[j]).tolist()
                for name, arr in (
                    ("returns", returns), ("lengths", lengths),
                    ("competent", competent), ("finals", finals),
                )
            }  # fmt: skip
            write_json_atomic(partial, {"key": key, "members": done})

    def weighted(values: np.ndarray) -> np.ndarray:
        return np.tensordot(weights, values.mean(axis=2), axes=1)

    final = weighted(finals) if not np.isnan(finals).any() else [None] * n
    return [
        CandidateResult(
            [family.theta_to_json(t) for t in thetas[c]],
            float(weighted(returns)[c]),
            float(weighted(lengths)[c]),
            float(weighted(competent)[c]),
            None if final[c] is None else float(final[c]),
        )
        for c in range(n)
    ]
