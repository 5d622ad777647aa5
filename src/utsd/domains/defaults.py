"""A domain's calibrated settings, kept with the domain and read by every generic layer.

Everything that is calibrated for one domain — the teacher MDP's budget B, horizon H and ε, the
student settings per algorithm, the reference students of the QD validation set, the training and
held-out populations, the paper's numbers for the report — lives in the domain's config folder
``configs/<domain>/`` (``family.yaml``, ``populations/*.yaml``, experiment configs) or in a
:class:`FamilyDefaults` that the family builds in code. No generic layer has a default of its
own for any of these: they ask ``family.defaults()``.

``configs/`` ships inside the package (package data, :func:`shipped_config_root`); a user's own
folder replaces a domain's only when it is named (``--config-dir`` or ``$UTSD_CONFIG_DIR``,
:func:`user_config_root`).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from utsd.errors import UTSDError

#: The environment variable naming a user's own config folder (what ``--config-dir`` sets).
CONFIG_DIR_ENV = "UTSD_CONFIG_DIR"
#: The package-data folder of the calibrated configs inside an installed ``utsd``.
PACKAGED_CONFIGS = "configs"
FAMILY_FILE = "family.yaml"
KEYS = (
    "mdp",
    "students",
    "references",
    "paper",
    "populations",
    "fixed_best",
    "validation",
    "qd",
    "heap",
)
#: Keys of ``qd`` in ``family.yaml``: settings of the QD validation-set builder.
QD_KEYS = ("difficulty",)


def user_config_root() -> Path | None:
    """The user's own config folder, ``$UTSD_CONFIG_DIR`` (``--config-dir`` sets it), if one
    is given; it holds ``<domain>/`` folders laid out like the shipped ``configs/``. A folder
    that is given but does not exist is an error, never silently passed over."""
    value = os.environ.get(CONFIG_DIR_ENV, "").strip()
    if not value:
        return None
    root = Path(value).expanduser().resolve()
    if not root.is_dir():
        raise UTSDError(
            f"the config folder {value} ({CONFIG_DIR_ENV} or --config-dir) is not a directory"
        )
    return root


def shipped_config_root() -> Path | None:
    """The calibrated configs that come with utsd: the package data ``utsd/configs/`` of an
    installed wheel (read with :mod:`importlib.resources`), else — a source checkout or an
    editable install, where the package data is the repository's ``configs/`` itself — the
    ``configs/`` folder beside ``src/``. None if neither exists (or utsd is imported from a
    zip file, which has no folder to hand out)."""
    packaged = resources.files("utsd") / PACKAGED_CONFIGS
    if isinstance(packaged, Path) and packaged.is_dir():
        return packaged
    source = Path(__file__).resolve().parents[3] / "configs"
    if (source.parent / "src" / "utsd").is_dir() and source.is_dir():
        return source
    return None


def config_roots() -> tuple[Path, ...]:
    """Where a domain's config folder ``<root>/<domain>/`` is looked up, in order: the user's
    config folder (:func:`user_config_root`), if given, then the shipped one
    (:func:`shipped_config_root`). The working directory is never searched: a ``configs/``
    folder there is the user's business unless they name it."""
    return tuple(r for r in (user_config_root(), shipped_config_root()) if r is not None)


def find_config_dir(domain: str) -> Path | None:
    """The first ``<root>/<domain>/`` folder of :func:`config_roots` that exists: the user's
    for a domain their config folder holds, else the calibrated one shipped with utsd."""
    for root in config_roots():
        if (root / domain).is_dir():
            return root / domain
    return None


@dataclasses.dataclass(frozen=True)
class FamilyDefaults:
    """The calibrated settings of one domain.

    - ``mdp``: teacher-MDP settings (``budget``, ``horizon``, ``epsilon``, ``eval_episodes``...);
    - ``students``: per algorithm, the spec keys a student spec does not set;
    - ``references``: ``SPEC@STEPS`` reference students of the QD validation set;
    - ``paper``: per teacher, the paper's sequence length, printed beside ours;
    - ``populations``: named populations (``{train: [...], heldout: [...]}``) given in code;
      ``config_dir/populations/NAME.yaml`` holds the others;
    - ``config_dir``: the domain's config folder, if it has one;
    - ``fixed_best``: the ``fixed-best`` teacher's frozen sequence (``utsd fixed-search``);
    - ``validation``: the domain's default validation set, a ``validation_set.json`` built by
      ``utsd validation-set`` (a path relative to ``config_dir``; none: the family's own rule);
    - ``qd``: the QD builder's settings for this domain (``difficulty``: add the best
      reference score as a behaviour measure);
    - ``heap``: the C heap of a process that trains this domain's students (``mmap_threshold``:
      bytes from which glibc mmaps a block, fixed; none: glibc's own dynamic threshold;
      :func:`~utsd.runtime.memory.configure_heap`, applied by ``make_family``).
    """

    mdp: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    students: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)
    references: tuple[str, ...] = ()
    paper: Mapping[str, str] = dataclasses.field(default_factory=dict)
    populations: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)
    config_dir: Path | None = None
    #: The ``fixed-best`` teacher's sequence: the best fixed sequence for the training population
    #: (``utsd fixed-search``), frozen here.
    fixed_best: tuple[Any, ...] = ()
    validation: str | None = None
    qd: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    heap: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def validation_path(self) -> Path | None:
        """Where the ``validation`` file is (relative paths: inside ``config_dir``)."""
        if not self.validation:
            return None
        path = Path(self.validation)
        if not path.is_absolute() and self.config_dir is not None:
            path = self.config_dir / path
        return path

    @classmethod
    def from_mapping(
        cls, data: Mapping[str, Any], source: str, config_dir: Path | None = None
    ) -> FamilyDefaults:
        """The settings of a ``family.yaml`` mapping (keys: :data:`KEYS`), each checked;
        ``source`` names it in errors."""
        unknown = sorted(set(data) - set(KEYS))
        if unknown:
            raise UTSDError(
                f"{source}: unknown key(s) {', '.join(unknown)}; valid keys: {', '.join(KEYS)}"
            )
        for key in ("mdp", "students", "paper", "populations", "qd", "heap"):
            if not isinstance(data.get(key) or {}, Mapping):
                raise UTSDError(f"{source}: {key} must be a mapping")
        students = data.get("students") or {}
        for algo, keys in students.items():
            if not isinstance(keys, Mapping):
                raise UTSDError(f"{source}: students.{algo} must be a mapping of spec keys")
        refs = data.get("references") or ()
        if isinstance(refs, str) or not all(isinstance(r, str) for r in refs):
            raise UTSDError(f"{source}: references must be a list of SPEC@STEPS strings")
        fixed_best = data.get("fixed_best") or ()
        if isinstance(fixed_best, (str, Mapping)):
            raise UTSDError(f"{source}: fixed_best must be a list of θ")
        qd = dict(data.get("qd") or {})
        unknown = sorted(set(qd) - set(QD_KEYS))
        if unknown or not isinstance(qd.get("difficulty", False), bool):
            raise UTSDError(
                f"{source}: qd takes {', '.join(QD_KEYS)} (true or false), got "
                f"{', '.join(f'{k}={v!r}' for k, v in qd.items())}"
            )
        heap = dict(data.get("heap") or {})
        threshold = heap.get("mmap_threshold", 0)
        if set(heap) - {"mmap_threshold"} or not (
            isinstance(threshold, int) and not isinstance(threshold, bool) and threshold >= 0
        ):
            raise UTSDError(
                f"{source}: heap takes mmap_threshold (a whole number of bytes, 0 or more), "
                f"got {', '.join(f'{k}={v!r}' for k, v in heap.items())}"
            )
        validation = data.get("validation")
        if validation is not None and not isinstance(validation, str):
            raise UTSDError(f"{source}: validation must be the path of a validation_set.json")
        return cls(
            qd=qd,
            heap=heap,
            validation=validation,
            fixed_best=tuple(fixed_best),
            mdp=dict(data.get("mdp") or {}),
            students={str(k).lower(): dict(v) for k, v in students.items()},
            references=tuple(refs),
            paper=dict(data.get("paper") or {}),
            populations=dict(data.get("populations") or {}),
            config_dir=config_dir,
        )

    @classmethod
    def from_folder(cls, config_dir: Path | None) -> FamilyDefaults:
        """The settings in ``config_dir/family.yaml`` (none if the folder or file is absent)."""
        if config_dir is None or not (config_dir / FAMILY_FILE).is_file():
            return cls(config_dir=config_dir)
        from utsd.runtime.config import load_yaml_mapping

        path = config_dir / FAMILY_FILE
        return cls.from_mapping(load_yaml_mapping(path, "domain settings"), str(path), config_dir)

    def student_defaults(self, algo: str) -> dict[str, Any]:
        """The spec keys a student spec of algorithm ``algo`` does not set (``students``)."""
        return dict(self.students.get(algo.lower(), {}))

    def population(self, name: str) -> tuple[Mapping[str, Any], str]:
        """(the population mapping, where it came from) of a population name or YAML path."""
        if name.endswith((".yaml", ".yml")):
            return _load_population_file(Path(name)), name
        if name in self.populations:
            return self.populations[name], f"population {name!r}"
        looked = []
        if self.config_dir is not None:
            path = self.config_dir / "populations" / f"{name}.yaml"
            if path.is_file():
                return _load_population_file(path), str(path)
            looked.append(str(path))
        known = sorted(set(self.populations) | set(self.population_names_on_disk()))
        raise UTSDError(
            f"no population {name!r}"
            + (f" (looked for {looked[0]})" if looked else "")
            + (f"; known: {', '.join(known)}" if known else "")
            + "; pass a YAML path"
        )

    def population_names_on_disk(self) -> list[str]:
        """The names of the population files in ``config_dir/populations/``."""
        folder = self.config_dir / "populations" if self.config_dir else None
        if folder is None or not folder.is_dir():
            return []
        return sorted(p.stem for p in folder.glob("*.yaml"))

    def config_file(self, name: str) -> Path:
        """``config_dir/name`` (an experiment config kept with the domain), which must exist."""
        path = self.config_dir / name if self.config_dir else None
        if path is None or not path.is_file():
            raise UTSDError(
                f"this domain has no {name} in its config folder ({self.config_dir or 'none'})"
            )
        return path


def _load_population_file(path: Path) -> Mapping[str, Any]:
    from utsd.runtime.config import load_yaml_mapping

    if not os.path.isfile(path):
        raise UTSDError(f"population file {path} does not exist")
    return load_yaml_mapping(path, "population file")
