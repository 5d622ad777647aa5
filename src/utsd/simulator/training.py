"""What a teacher training needs of its student simulator (``train-teacher --simulator``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from utsd.errors import UTSDError


def check_training_simulator(path: str, family, validation_set: Sequence[Any], mdp) -> int:
    """Refuse a simulator that does not simulate a training's measurements (another domain,
    validation set or budget; no test scores where the training measures them); return the
    real student-environments it was fitted on (its data's transitions)."""
    from utsd.students.simulated import simulator_at

    sim = simulator_at(path, family)
    where = f"simulator {path}"
    if sim.validation_set != list(validation_set):
        raise UTSDError(
            f"{where} knows scores on another validation set (K = {sim.k}) than this "
            f"training's (K = {len(validation_set)}); fit it on records of this one"
        )
    if sim.budget != mdp.budget:
        raise UTSDError(f"{where} was fitted with B = {sim.budget}, not {mdp.budget}")
    test = [family.theta_to_json(t) for t in family.test_set()]
    if mdp.track_test and sim.test_set != test:
        raise UTSDError(
            f"{where} has no scores on this domain's test set; train with --track-test none"
        )
    return int((sim.info.get("provenance") or {}).get("transitions", 0))
