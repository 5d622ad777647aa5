"""utsd installs anywhere: the calibrated configs are package data, a user's own config folder
is read only when named (``--config-dir``, ``$UTSD_CONFIG_DIR``), the version is kept in one
place, and the wheel carries configs/, LICENSE and the version. (.ci/run also installs the
built wheel into a clean venv and runs each domain from an empty directory.)"""

from __future__ import annotations

import importlib.metadata
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

import utsd
from utsd.cli import main
from utsd.domains import make_family
from utsd.domains.defaults import (
    CONFIG_DIR_ENV,
    config_roots,
    find_config_dir,
    shipped_config_root,
)
from utsd.errors import UTSDError

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _no_user_config_dir(monkeypatch):
    """Each test starts without a user config folder and leaves none behind (the CLI flag
    sets the variable in this process)."""
    monkeypatch.setenv(CONFIG_DIR_ENV, "")


def own_bitflip(root: Path, eval_episodes: int = 3) -> Path:
    folder = root / "bitflip"
    folder.mkdir(parents=True)
    (folder / "family.yaml").write_text(f"mdp: {{eval_episodes: {eval_episodes}}}\n")
    return root


def test_the_shipped_configs_are_found_without_a_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    root = shipped_config_root()
    assert root is not None and (root / "bitflip" / "family.yaml").is_file()
    assert find_config_dir("bitflip") == root / "bitflip"
    assert make_family("bitflip").defaults().mdp["budget"] == 5000


def test_a_configs_folder_in_the_working_directory_is_not_picked_up(tmp_path, monkeypatch):
    (tmp_path / "configs" / "bitflip").mkdir(parents=True)
    (tmp_path / "configs" / "bitflip" / "family.yaml").write_text("not_a_key: 1\n")
    monkeypatch.chdir(tmp_path)
    assert find_config_dir("bitflip") == shipped_config_root() / "bitflip"
    assert make_family("bitflip").defaults().mdp["budget"] == 5000


def test_a_named_user_config_dir_replaces_the_domains_it_holds(tmp_path, monkeypatch):
    monkeypatch.setenv(CONFIG_DIR_ENV, str(own_bitflip(tmp_path / "mine")))
    assert config_roots() == ((tmp_path / "mine").resolve(), shipped_config_root())
    assert find_config_dir("bitflip") == (tmp_path / "mine" / "bitflip").resolve()
    assert make_family("bitflip").defaults().mdp == {"eval_episodes": 3}
    # a domain the user's folder does not hold keeps its calibrated settings
    assert find_config_dir("lunar") == shipped_config_root() / "lunar"


def test_a_user_config_dir_that_does_not_exist_is_an_error(tmp_path, monkeypatch):
    monkeypatch.setenv(CONFIG_DIR_ENV, str(tmp_path / "absent"))
    with pytest.raises(UTSDError, match="absent.*not a directory"):
        find_config_dir("bitflip")


def test_every_command_takes_config_dir():
    for name, command in main.commands.items():
        assert "--config-dir" in [o for p in command.params for o in p.opts], name


def test_the_config_dir_flag_is_read_by_the_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    own_bitflip(tmp_path / "mine", eval_episodes=2)
    args = ["--config-dir", "mine", "--domain", "bitflip", "--budget", "50", "--horizon", "1"]
    result = CliRunner().invoke(main, ["run", *args, "--out", "out"], prog_name="utsd")
    assert result.exit_code == 0, result.output
    config = yaml.safe_load((tmp_path / "out" / "config.yaml").read_text())
    assert config["mdp"]["eval_episodes"] == 2 and config["mdp"]["budget"] == 50


def test_the_version_is_kept_in_one_place():
    text = (REPO / "pyproject.toml").read_text()
    assert 'dynamic = ["version"]' in text and 'attr = "utsd.__version__"' in text
    assert "\nversion =" not in text.split("[project]", 1)[1].split("\n[", 1)[0]
    out = CliRunner().invoke(main, ["--version"], prog_name="utsd").output
    assert out.strip() == f"utsd, version {utsd.__version__}"
    assert importlib.metadata.version("utsd") == utsd.__version__


def test_license_and_citation():
    assert (REPO / "LICENSE").read_text().startswith("MIT License")
    citation = yaml.safe_load((REPO / "CITATION.cff").read_text())
    paper = citation["preferred-citation"]
    assert [a["family-names"] for a in paper["authors"]] == ["Li", "Varakantham"]
    assert paper["year"] == 2024 and "AAAI" in paper["conference"]["name"]
    assert paper["title"].startswith("Unsupervised Training Sequence Design")


def test_the_wheel_ships_the_configs(tmp_path):
    pytest.importorskip("setuptools", minversion="77")
    tree = tmp_path / "tree"
    tree.mkdir()
    for name in ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "LICENSE"):
        shutil.copy(REPO / name, tree / name)
    shutil.copytree(REPO / "src", tree / "src", ignore=shutil.ignore_patterns("*.egg-info"))
    shutil.copytree(REPO / "configs", tree / "configs")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
        + [str(tree), "-w", str(tmp_path / "dist")],
        check=True,
        capture_output=True,
    )
    (wheel,) = (tmp_path / "dist").glob("utsd-*.whl")
    assert wheel.name.startswith(f"utsd-{utsd.__version__}-")
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {f"utsd/configs/{p.relative_to(REPO / 'configs')}" for p in _files(REPO / "configs")}
    assert shipped and shipped <= names, sorted(shipped - names)[:5]
    assert "utsd/configs/minigrid/maze_set.json" in names
    assert "utsd/configs/bitflip/validation/validation_set.json" in names
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)


def _files(root: Path) -> list[Path]:
    return [p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts]
