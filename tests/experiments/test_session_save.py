"""Saving an ask/tell session replaces only that session: never another session without
``overwrite=True``, never a user's own files (item 4 of the second reliability sweep)."""

from __future__ import annotations

import json

import pytest

from utsd.errors import UTSDError
from utsd.experiments.design import load_teacher
from utsd.experiments.design_session import _copy_checkpoint, load_session


def _session(seed: int = 0):
    return load_teacher("human", domain="bitflip").start(seed=seed)


def test_a_session_saves_over_itself_and_not_over_another(tmp_path):
    a, b = _session(), _session()
    a.save(tmp_path / "a")
    a.save(tmp_path / "a")  # its own directory: updated
    before = (tmp_path / "a" / "session.json").read_text()
    with pytest.raises(UTSDError, match="holds another ask/tell session"):
        b.save(tmp_path / "a")
    assert (tmp_path / "a" / "session.json").read_text() == before
    b.save(tmp_path / "a", overwrite=True)
    assert json.loads((tmp_path / "a" / "session.json").read_text())["id"] == b.id


def test_a_loaded_session_saves_back_even_without_an_id(tmp_path):
    _session().save(tmp_path / "s")
    data = json.loads((tmp_path / "s" / "session.json").read_text())
    del data["id"]  # a session saved before ids were recorded
    (tmp_path / "s" / "session.json").write_text(json.dumps(data))
    load_session(tmp_path / "s").save(tmp_path / "s")
    with pytest.raises(UTSDError, match="another ask/tell session"):
        _session().save(tmp_path / "s")


def test_a_users_files_are_never_replaced(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "session.json").write_text('{"my": "own"}')
    for overwrite in (False, True):
        with pytest.raises(UTSDError, match="utsd did not write"):
            _session().save(mine, overwrite=overwrite)
    assert (mine / "session.json").read_text() == '{"my": "own"}'
    (tmp_path / "file").write_text("x")
    with pytest.raises(UTSDError, match="is a file"):
        _session().save(tmp_path / "file")


def test_a_teacher_folder_with_a_users_files_is_not_replaced(tmp_path):
    src = tmp_path / "ckpt"
    src.mkdir()
    (src / "meta.json").write_text('{"format": 1}')
    (src / "tensors.safetensors").write_bytes(b"t")
    dest = tmp_path / "s" / "teacher"
    dest.mkdir(parents=True)
    (dest / "meta.json").write_text('{"format": 0}')
    (dest / "my-notes.txt").write_text("mine")
    with pytest.raises(UTSDError, match="my-notes.txt"):
        _copy_checkpoint(src, dest)
    assert (dest / "my-notes.txt").read_text() == "mine"
    (dest / "my-notes.txt").unlink()
    _copy_checkpoint(src, dest)  # a checkpoint's files only: replaced by the new checkpoint
    assert (dest / "meta.json").read_text() == '{"format": 1}'
