"""docs/tutorial.md runs: its ```python blocks are executed in order in a temporary directory."""

from __future__ import annotations

import re
from pathlib import Path

TUTORIAL = Path(__file__).resolve().parents[1] / "docs" / "tutorial.md"


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_tutorial_code_blocks_run_in_order(tmp_path, monkeypatch):
    blocks = python_blocks(TUTORIAL.read_text())
    assert len(blocks) >= 4
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "tutorial"}
    for i, block in enumerate(blocks, start=1):
        exec(compile(block, f"{TUTORIAL.name} block {i}", "exec"), namespace)
    assert (tmp_path / "runs" / "line-human" / "summary.json").is_file()
    assert (tmp_path / "runs" / "line-session" / "session.json").is_file()
