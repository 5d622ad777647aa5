"""Errors that utsd raises for bad input.

Every user-facing mistake (a wrong config key, a θ out of range, an unknown algorithm, a corrupt
checkpoint) raises :class:`UTSDError` with a message that names the problem; the CLI prints it on
one line and exits non-zero without a traceback.
"""

from __future__ import annotations


class UTSDError(ValueError):
    """A user-facing error: bad configuration, bad input or a bad file."""


def unknown_name(kind: str, name: str, known: list[str] | tuple[str, ...]) -> UTSDError:
    """Build the error for an unknown registry name, listing the valid ones."""
    return UTSDError(f"unknown {kind} {name!r}; choose one of: {', '.join(sorted(known))}")
