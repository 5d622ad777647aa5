"""Student specs: which RL algorithm, network, hyper-parameters, pre-training and seed.

A spec is written on the command line as ``ALGO[:key=value,...]``, e.g.
``ppo:net=128x128,lr=3e-4,pretrain=5000`` (ALGO may be ``package.module:Class`` of your own
algorithm, the class name capitalized), or as a YAML mapping
(``{algo: ppo, net: [128, 128], lr: 3.0e-4, pretrain: 5000}``), or as the path of a YAML file
holding such a mapping. Our own keys are:

==============  ==========================================================================
``net``         hidden layer sizes, ``64x64`` or a list
``lr``          learning rate
``pretrain``    student steps on Domain-Randomized tasks before the sequence starts
``n_envs``      parallel envs the student collects experience from
``explore_steps``  DQN-style algorithms: ε decays linearly from ``exploration_initial_eps``
                to ``exploration_final_eps`` over this many steps of the whole sequence
``seed``        the student's seed
==============  ==========================================================================

Every other key is a hyper-parameter of the algorithm (``n_steps``, ``batch_size``, ``n_epochs``,
``gamma``, ``train_freq``, ...; aliases ``batch`` and ``epochs``). A spec knows no backend: the
student backend that will train it checks the algorithm and its keys
(:func:`utsd.students.check_student`; the SB3 backend against the algorithm's constructor), so a
typo is rejected, by name, before anything is trained.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
from collections.abc import Callable, Mapping
from typing import Any

import yaml

from utsd.errors import UTSDError
from utsd.runtime.config import load_yaml

OWN_KEYS = ("net", "lr", "pretrain", "n_envs", "explore_steps", "seed")
ALIASES = {"batch": "batch_size", "epochs": "n_epochs", "learning_rate": "lr"}


@dataclasses.dataclass(frozen=True)
class StudentSpec:
    """Everything that defines a student before it sees its first task."""

    algo: str = "ppo"
    net: tuple[int, ...] = (64, 64)
    lr: float = 3e-4
    pretrain: int = 0
    n_envs: int = 8
    explore_steps: int | None = None
    seed: int = 0
    hyper: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.algo, str) or not self.algo.strip():
            raise UTSDError(f"student algo={self.algo!r} must be a name such as ppo, dqn, a2c")
        if not self.net or any((not isinstance(h, int)) or h < 1 for h in self.net):
            raise UTSDError(f"student net={self.net!r}: hidden sizes must be positive integers")
        if not (
            isinstance(self.lr, (int, float))
            and not isinstance(self.lr, bool)
            and math.isfinite(self.lr)
            and self.lr > 0
        ):
            raise UTSDError(f"student lr={self.lr!r} must be a positive number")
        for key in ("pretrain", "n_envs"):
            val = getattr(self, key)
            if not isinstance(val, int) or val < (1 if key == "n_envs" else 0):
                raise UTSDError(
                    f"student {key}={val!r} must be an integer ≥ {1 if key == 'n_envs' else 0}"
                )
        if self.explore_steps is not None and (
            not isinstance(self.explore_steps, int) or self.explore_steps < 1
        ):
            raise UTSDError(f"student explore_steps={self.explore_steps!r} must be an integer ≥ 1")
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, numbers.Integral)
            or self.seed < 0
        ):
            raise UTSDError(f"student seed={self.seed!r} must be an integer ≥ 0")
        object.__setattr__(self, "seed", int(self.seed))  # a numpy integer becomes an int

    def with_seed(self, seed: int) -> StudentSpec:
        return dataclasses.replace(self, seed=int(seed))

    def replace(self, **changes: Any) -> StudentSpec:
        """A copy with some keys changed (own keys or algorithm hyper-parameters)."""
        return spec_from_mapping({**self.to_dict(), **changes})

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "algo": self.algo,
            "net": list(self.net),
            "lr": self.lr,
            "pretrain": self.pretrain,
            "n_envs": self.n_envs,
            "seed": self.seed,
        }
        if self.explore_steps is not None:
            out["explore_steps"] = self.explore_steps
        out.update(dict(self.hyper))
        return out

    def to_string(self) -> str:
        """The spec in command-line form (round-trips through :func:`parse_spec`)."""
        d = self.to_dict()
        algo = d.pop("algo")
        d["net"] = "x".join(map(str, d["net"]))
        return algo + ":" + ",".join(f"{k}={v}" for k, v in d.items())

    @property
    def label(self) -> str:
        """A short human label, e.g. ``ppo-64x64-lr0.001``."""
        lab = f"{self.algo}-{'x'.join(map(str, self.net))}-lr{self.lr:g}"
        return lab + (f"-pre{self.pretrain}" if self.pretrain else "")


def _parse_value(key: str, raw: str) -> Any:
    if key == "net":
        try:
            return tuple(int(h) for h in raw.lower().replace(" ", "").split("x"))
        except ValueError:
            raise UTSDError(f"student net={raw!r}: write hidden sizes like 64x64") from None
    try:
        val = yaml.safe_load(raw)
    except yaml.YAMLError:
        raise UTSDError(f"student key {key}={raw!r}: cannot parse the value") from None
    if isinstance(val, str):  # yaml reads "3e-4" as a string
        try:
            val = float(val)
        except ValueError:
            pass
    return val


Defaults = Callable[[str], Mapping[str, Any]]


def spec_from_mapping(data: Mapping[str, Any], defaults: Defaults | None = None) -> StudentSpec:
    """Build a spec from a mapping (a YAML document); unknown keys raise :class:`UTSDError`.

    ``defaults(algo)`` gives per-algorithm defaults (a family's calibrated settings) that the
    mapping's keys override.
    """
    data = dict(data)
    if "algo" not in data:
        raise UTSDError("student spec needs an 'algo' key (e.g. ppo, dqn, a2c)")
    algo = str(data.pop("algo"))
    if defaults is not None:
        data = {
            **{ALIASES.get(k, k): v for k, v in defaults(algo).items()},
            **{ALIASES.get(k, k): v for k, v in data.items()},
        }
    own: dict[str, Any] = {}
    hyper: dict[str, Any] = {}
    for key, val in data.items():
        key = ALIASES.get(key, key)
        if key in OWN_KEYS:
            if key == "net":
                val = (
                    tuple(val) if isinstance(val, (list, tuple)) else _parse_value("net", str(val))
                )
            elif key == "lr" and isinstance(val, str):
                val = _parse_value("lr", val)
            own[key] = val
        elif key == "hyper" and isinstance(val, Mapping):
            hyper.update(val)
        else:
            hyper[key] = val
    return StudentSpec(algo=algo, hyper=hyper, **own)


def parse_spec(
    text: str | Mapping[str, Any] | StudentSpec, defaults: Defaults | None = None
) -> StudentSpec:
    """Parse ``ALGO[:k=v,...]``, a YAML file path, or a mapping into a :class:`StudentSpec`.

    ``defaults`` (e.g. ``family.student_defaults``) fills in keys the text does not set.
    """
    if isinstance(text, StudentSpec):
        return text
    if isinstance(text, Mapping):
        return spec_from_mapping(text, defaults)
    text = text.strip()
    if text.endswith((".yaml", ".yml")):
        if not os.path.isfile(text):
            raise UTSDError(f"student spec file {text!r} does not exist")
        with open(text) as fh:
            try:
                data = load_yaml(fh)
            except yaml.YAMLError as exc:
                raise UTSDError(f"student spec file {text!r} is not valid YAML: {exc}") from None
        if not isinstance(data, Mapping):
            raise UTSDError(f"student spec file {text!r} must hold a mapping")
        return spec_from_mapping(data, defaults)
    algo, _, rest = text.partition(":")
    head = rest.split(":")[0].split(",")[0]
    if head and "=" not in head and head[0].isupper():  # "module:Class[:k=v]"
        cls, _, rest = rest.partition(":")
        algo = f"{algo}:{cls}"
    fields: dict[str, Any] = {"algo": algo}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        if "=" not in item:
            raise UTSDError(f"student spec item {item!r} must look like key=value")
        key, _, raw = item.partition("=")
        key = key.strip()
        name = ALIASES.get(key, key)
        given = next((k for k in fields if ALIASES.get(k, k) == name), None)
        if given is not None:  # the last one would silently win
            twice = key if given == key else f"{given} (as {key})"
            raise UTSDError(f"student spec {text!r} gives {twice} more than once")
        fields[key] = _parse_value(name, raw.strip())
    return spec_from_mapping(fields, defaults)
