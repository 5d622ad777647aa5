import numpy as np
import pytest
import torch

from utsd.domains import make_family

torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def _process_seeding_scheme():
    """A test that sets the process's seeding scheme (a training does) leaves it behind."""
    from utsd.runtime.seeding import set_seeding_scheme

    yield
    set_seeding_scheme(None)


@pytest.fixture
def bitflip():
    return make_family("bitflip")


def perfect_policy(n_bits: int = 12):
    """Flip the first bit where current and target differ (obs = current ‖ target ‖ xor)."""

    def act(obs: np.ndarray) -> np.ndarray:
        return np.argmax(obs[:, 2 * n_bits : 3 * n_bits], axis=1)

    return act


def random_policy(n_bits: int = 12, seed: int = 0):
    rng = np.random.default_rng(seed)

    def act(obs: np.ndarray) -> np.ndarray:
        return rng.integers(0, n_bits, size=obs.shape[0])

    return act


def sb3_and_batched_final_scores(
    algo: str, seeds: int = 10, tasks: int = 4, steps: int = 5000
) -> tuple[list[float], list[float]]:
    """Mean final test scores of ``seeds`` students of the family's calibrated ``algo``
    trained on m = 1..``tasks`` (``steps`` each): SB3 students one by one, and one batched
    population of the same seeds."""
    from utsd.students import make_student, parse_spec
    from utsd.students.batched import make_population

    fam = make_family("bitflip")
    spec = parse_spec(algo, fam.student_defaults)
    sb3_scores = []
    for s in range(seeds):
        student = make_student(fam, spec.with_seed(s))
        for v in range(1, tasks + 1):
            student.learn(np.array([float(v)]), steps)
        sb3_scores.append(float(student.evaluate(fam.test_set(), 50, 123).mean()))
    pop = make_population(fam, spec, list(range(seeds)))
    for v in range(1, tasks + 1):
        pop.learn([np.array([float(v)])] * seeds, steps)
    return sb3_scores, pop.evaluate(fam.test_set(), 50, 123).mean(axis=1).tolist()
