"""Every comparison config shipped under ``configs/`` loads and passes the checks that
``utsd compare`` makes before any run starts, so a typo in one fails here, not hours into a
protocol. A config may name teacher checkpoints that a documented step still has to train
(configs/minigrid/compare_meta_long.yaml), so their presence is not required here."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from utsd.experiments.compare import CompareConfig

REPO = Path(__file__).resolve().parents[2]
COMPARISONS = sorted(
    p for p in REPO.glob("configs/*/*.yaml") if "teachers" in (yaml.safe_load(p.read_text()) or {})
)


def test_the_configs_folder_has_comparisons():
    assert len(COMPARISONS) >= 10


@pytest.mark.parametrize("path", COMPARISONS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_a_shipped_comparison_config_validates(path, monkeypatch):
    monkeypatch.chdir(REPO)  # configs name populations and validation sets by repo paths
    config = CompareConfig.from_yaml(str(path))
    config.validate(now=[])  # every check but the named checkpoints' presence
    assert config.teachers
