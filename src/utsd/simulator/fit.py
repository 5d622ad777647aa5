"""``utsd simulator fit``: a student simulator from recorded transitions.

Only training-population data is used: a transition of a held-out or stress student (a spec of
any population's ``heldout`` or ``stress`` list that no ``train`` list has) is refused unless
``allow_heldout``, since a simulator fitted on them would leak the evaluation into training.
"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from utsd.errors import UTSDError
from utsd.simulator import model as M
from utsd.simulator.features import parse_any_spec
from utsd.simulator.records import (
    TransitionData,
    files_digest,
    load_transitions,
    theta_digest,
)
from utsd.simulator.simulator import Simulator, build_dataset

#: The least data a fit accepts: sequences (each gives an initial state) and transitions.
MIN_SEQUENCES = 8
MIN_TRANSITIONS = 48


def _label(student: str, family) -> str:
    spec = parse_any_spec(student, family)
    return spec.label if spec is not None else student


def population_specs(family) -> tuple[set[str], set[str]]:
    """(training labels, held-out or stress labels) over every population of the domain."""
    from utsd.students.population import load_population

    defaults = family.defaults()
    names = sorted(set(defaults.populations) | set(defaults.population_names_on_disk()))
    train, other = set(), set()
    for name in names:
        for split, into in (("train", train), ("heldout", other), ("stress", other)):
            try:
                pop = load_population(family, split, name)
            except UTSDError:
                continue
            into.update(spec.label for spec in pop.members)
    return train, other - train


def heldout_transitions(family, data: TransitionData) -> Counter:
    """Held-out or stress students among the data's: {spec: transitions}."""
    train, heldout = population_specs(family)
    leaks: Counter = Counter()
    for tr in data.transitions:
        spec = parse_any_spec(tr.student, family)
        if spec is not None and spec.label in heldout:
            leaks[spec.label] += 1
    return leaks


def select(family, data: TransitionData, budget: int) -> tuple[TransitionData, str, str | None]:
    """The transitions of one validation set and budget (the test scores kept only where they
    are of the family's test set): (data, validation digest, test digest or None)."""
    kept = [tr for tr in data.transitions if tr.budget == budget]
    if len(kept) < len(data.transitions):
        data.skip(f"budget other than B = {budget}", len(data.transitions) - len(kept))
    shas = Counter(tr.validation_sha for tr in kept)
    if len(shas) > 1:
        listed = ", ".join(f"{sha} ({n} transitions)" for sha, n in shas.most_common())
        raise UTSDError(
            f"the records measure {len(shas)} different validation sets ({listed}); fit a "
            "simulator on records of one validation set (name their directories in --from)"
        )
    val_sha = next(iter(shas)) if shas else ""
    test_sha = theta_digest(family, family.test_set())
    has_test = False
    for tr in kept:
        if tr.test_sha != test_sha:
            tr.test_before = tr.test_after = None
        has_test = has_test or tr.test_after is not None
    out = TransitionData(kept, data.validation_sets, data.sources, dict(data.skipped))
    return out, val_sha, (test_sha if has_test else None)


def support_of(family, data: TransitionData) -> dict[str, Any]:
    """The θ the data trained on: for a discrete space the actions seen, else the box of θ."""
    from gymnasium import spaces

    space = family.teacher_action_space
    actions = [family.encode(family.validate(tr.theta, bounds="any")) for tr in data.transitions]
    if isinstance(space, spaces.Discrete):
        return {"actions": sorted({int(np.asarray(a).item()) for a in actions})}
    arr = np.asarray(actions, dtype=np.float64).reshape(len(actions), -1)
    return {"low": arr.min(axis=0).tolist(), "high": arr.max(axis=0).tolist()}


def fit_simulator(
    family,
    sources: list[str],
    *,
    config: M.ModelConfig | None = None,
    budget: int | None = None,
    horizon: int | None = None,
    seed: int = 0,
    allow_heldout: bool = False,
    domain_options: dict[str, Any] | None = None,
) -> Simulator:
    """Fit a simulator on the transitions recorded under ``sources``."""
    config = config or M.ModelConfig()
    mdp = family.defaults().mdp
    budget = int(budget if budget is not None else mdp["budget"])
    horizon = int(horizon if horizon is not None else mdp["horizon"])
    data = load_transitions(sources)
    leaks = heldout_transitions(family, data)
    if leaks and not allow_heldout:
        named = ", ".join(f"{s} ({n})" for s, n in leaks.most_common(4))
        raise UTSDError(
            f"the records hold transitions of held-out or stress students: {named}; a "
            "simulator fitted on them leaks the evaluation into teacher training "
            "(--allow-heldout fits on them anyway)"
        )
    data, val_sha, test_sha = select(family, data, budget)
    sequences = data.sequences()
    if len(sequences) < MIN_SEQUENCES or len(data.transitions) < MIN_TRANSITIONS:
        skipped = "; ".join(f"{why}: {n}" for why, n in data.skipped.items()) or "none"
        raise UTSDError(
            f"{len(data.transitions)} transitions from {len(sequences)} sequences of B = "
            f"{budget} under {', '.join(sources)}: a simulator needs at least "
            f"{MIN_TRANSITIONS} transitions from {MIN_SEQUENCES} sequences (skipped rows: "
            f"{skipped}); utsd simulator collect records some"
        )
    test_set = [family.theta_to_json(t) for t in family.test_set()] if test_sha else []
    algos = sorted(
        {s.algo.lower() for tr in data.transitions if (s := parse_any_spec(tr.student, family))}
    )
    sim = Simulator(
        family,
        validation_set=data.validation_sets[val_sha],
        test_set=test_set,
        budget=budget,
        horizon=horizon,
        algos=algos,
        config=config,
    )
    start = time.process_time()
    dataset = build_dataset(sim, sequences)
    sim.net, sim.norm, result = M.fit_ensemble(
        dataset.x, dataset.y, dataset.mask, dataset.groups, config, seed, sim.k
    )
    sim.info = {
        "domain_options": dict(domain_options or {}),
        "seed": int(seed),
        "support": support_of(family, data),
        "fit": {
            "epochs": result.epochs,
            "train_nll": result.train_nll,
            "holdout_nll": result.holdout_nll,
            "process_seconds": time.process_time() - start,
        },
        "provenance": {
            "sources": [str(Path(s)) for s in sources],
            "sha256": files_digest(sources),
            "transitions": dataset.transitions,
            "sequences": dataset.sequences,
            "validation_set_sha256": val_sha,
            "test_set_sha256": test_sha,
            "teachers": dict(Counter(tr.teacher for tr in data.transitions)),
            "students": dict(Counter(_label(tr.student, family) for tr in data.transitions)),
            "skipped": data.skipped,
            "heldout_allowed": bool(allow_heldout and leaks),
        },
    }
    return sim
