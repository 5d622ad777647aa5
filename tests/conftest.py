import numpy as np
import pytest
import torch

from utsd.domains import make_family

torch.set_num_threads(1)


@pytest.fixture
def bitflip():
    return make_family("bitflip")


def perfect_policy(n_bits: int = 12):
    """Flip the first bit where current and target differ (obs = current ‖ target ‖ xor)."""
    def act(obs: np.ndarray) -> np.ndarray:
        return np.argmax(obs[:, 2 * n_bits:3 * n_bits], axis=1)
    return act


def random_policy(n_bits: int = 12, seed: int = 0):
    rng = np.random.default_rng(seed)

    def act(obs: np.ndarray) -> np.ndarray:
        return rng.integers(0, n_bits, size=obs.shape[0])
    return act
