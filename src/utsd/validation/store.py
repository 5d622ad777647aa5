"""Validation sets on disk and in runs: ``validation_set.json``, the cache, and a run's
``validation`` setting.

:func:`resolve_validation` turns a run's ``validation`` setting (``default``, a method, the path
of a ``validation_set.json``, or a list of θ) into θ; ``qd`` sets are built once and cached,
keyed by the family's settings, the builder config and the seed.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

from utsd.domains.base import EnvFamily, Theta
from utsd.errors import UTSDError
from utsd.runtime.rundir import read_json, write_json_atomic
from utsd.runtime.seeding import LEGACY_SEEDING, seeding_scheme
from utsd.validation.qd import QDConfig
from utsd.validation.sets import (
    FILENAME,
    FORMAT,
    ValidationSet,
    all_thetas,
    build_validation_set,
    explicit_thetas,
    family_signature,
    uniform_thetas,
)


def save_validation_set(vset: ValidationSet, path: str | os.PathLike, family: EnvFamily) -> None:
    write_json_atomic(path, vset.to_json(family))


def load_validation_set(path: str | os.PathLike, family: EnvFamily) -> ValidationSet:
    """Load ``validation_set.json`` (or a directory holding one), checked against ``family``."""
    path = Path(path)
    if path.is_dir():
        path = path / FILENAME
    return ValidationSet.from_json(read_json(path), family, str(path))


def load_default_set(path: str | os.PathLike, family: EnvFamily) -> list[Theta] | None:
    """θ of a domain's default set file (``validation:`` in its ``family.yaml``), or None when
    the file was built for other family settings (e.g. ``n_bits=6``): a domain's stored set is
    calibrated for its default family, and other settings fall back to the family's own rule.
    A missing or corrupt file is one :class:`UTSDError` naming it."""
    data = read_json(Path(path))
    if isinstance(data, dict) and data.get("family") not in (None, family_signature(family)):
        return None
    return ValidationSet.from_json(data, family, str(path)).thetas


def cache_key(family: EnvFamily, method: str, config: QDConfig, seed: int) -> str:
    """A hash of everything the set depends on: family settings, method, config and seed."""
    blob = json.dumps(
        {
            "family": family_signature(family),
            "method": method,
            "config": config.to_dict(),
            "seed": int(seed),
            "format": FORMAT,
            # a set of another seeding scheme is another set (the legacy scheme's key is kept)
            **({} if seeding_scheme() == LEGACY_SEEDING else {"seeding": seeding_scheme()}),
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def default_cache_dir() -> Path:
    """``$UTSD_CACHE_DIR``, else ``~/.cache/utsd``; validation sets go to its
    ``validation_sets`` folder."""
    root = os.environ.get("UTSD_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "utsd"
    )
    return Path(root) / "validation_sets"


def cached_validation_set(
    family: EnvFamily,
    method: str = "qd",
    config: QDConfig | None = None,
    seed: int = 0,
    cache_dir: str | os.PathLike | None = None,
    progress: bool = False,
) -> ValidationSet:
    """Load the set for (family, method, config, seed) from the cache, or build and store it.

    A cache file that does not load (corrupt, or written by an older format) is rebuilt: the
    cache holds derived data only.
    """
    config = (config or QDConfig()).for_family(family)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = folder / f"{family.name}-{method}-{cache_key(family, method, config, seed)}.json"
    if path.exists():
        try:
            return load_validation_set(path, family)
        except UTSDError:
            pass
    vset = build_validation_set(family, method, config, seed, progress=progress)
    save_validation_set(vset, path, family)
    return vset


def check_validation(family: EnvFamily, value: Any) -> None:
    """Reject a bad ``validation`` setting before anything is trained or written.

    Names are checked against the family (``all`` needs integer θ); a path is loaded and
    checked, so a corrupt or mismatched file fails here. ``qd`` is only built when used.
    """
    if isinstance(value, (list, tuple)):
        explicit_thetas(family, value)
        return
    if not isinstance(value, str):
        raise UTSDError(
            f"validation={value!r} must be default, qd, uniform, all, a path or a list of θ"
        )
    if value == "all":
        all_thetas(family)
    elif value not in ("default", "qd", "uniform"):
        resolve_validation(family, value)


def resolve_validation(
    family: EnvFamily,
    value: Any,
    cache_dir: str | os.PathLike | None = None,
    progress: bool = False,
) -> list[Theta]:
    """θ of a run's ``validation`` setting: ``default``, ``qd``, ``uniform``, ``all``, a path
    or a list of θ.

    ``qd`` uses the default builder config and seed 0, so every run of a family shares one
    cached set; ``uniform`` has the default size K; a path loads ``validation_set.json``.
    """
    if isinstance(value, (list, tuple)):
        return explicit_thetas(family, value)
    value = str(value)
    if value == "default":
        return family.default_validation_set()
    if value == "qd":
        return cached_validation_set(family, "qd", cache_dir=cache_dir, progress=progress).thetas
    if value == "uniform":
        return uniform_thetas(family, QDConfig().size)
    if value == "all":
        return all_thetas(family)
    if os.path.exists(value):
        return load_validation_set(value, family).thetas
    raise UTSDError(
        f"validation {value!r}: choose default, qd, uniform, all, or the path of a {FILENAME}"
    )
