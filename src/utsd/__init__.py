"""utsd — Unsupervised Training Sequence Design (Li & Varakantham, AAAI 2024).

The ask/tell API for a training loop of your own (``load_teacher``, ``load_session``,
:mod:`utsd.experiments.design`) is imported on first use, so ``import utsd`` stays light.
"""

from __future__ import annotations

from typing import Any

__all__ = ["load_teacher", "load_session"]

#: utsd's version, kept here only (pyproject.toml reads it: ``dynamic = ["version"]``).
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    if name in __all__:
        from utsd.experiments import design

        return getattr(design, name)
    raise AttributeError(f"module 'utsd' has no attribute {name!r}")
