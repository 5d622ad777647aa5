"""Shared helpers of the integration tests: a tiny Bit-Flipping protocol and PPO student, and
the own family of tests/domains/test_own_family.py (written against the public API only). A
plain module: the name conftest is tests/conftest.py's, which other tests import by name."""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

from utsd.students import parse_spec

ROOT = Path(__file__).resolve().parents[2]
#: A student small enough for seconds, big enough that training moves the scores.
STUDENT = "ppo:net=16,n_envs=2,n_steps=32,batch_size=32,n_epochs=1"
MDP = {"budget": 128, "horizon": 3, "eval_episodes": 10}
META = ROOT / "results/compare-bitflip-headline/train/meta/seed0/checkpoints/ep000320-policy"


def sb3_model(env, family, student: str = STUDENT):
    """The SB3 model utsd's own SB3 student builds for ``student``, on ``env``."""
    from stable_baselines3 import PPO

    spec = parse_spec(student, family.student_defaults).with_seed(env.student_seed)
    return PPO(
        "MlpPolicy",
        env,
        learning_rate=spec.lr,
        seed=spec.seed,
        device="cpu",
        policy_kwargs={"net_arch": list(spec.net)},
        verbose=0,
        **spec.hyper,
    )


@functools.cache
def own_family_module():
    """tests/domains/test_own_family.py as a module (it registers the family "reach")."""
    path = ROOT / "tests" / "domains" / "test_own_family.py"
    spec = importlib.util.spec_from_file_location("own_family_for_integrations", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def reach_family():
    """The own family of tests/domains/test_own_family.py ("reach", 2-D continuous θ)."""
    return own_family_module().ReachFamily()
