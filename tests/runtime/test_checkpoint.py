"""Checkpoints: safetensors + JSON, a checksum of the tensor file, no non-finite weights."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

from utsd.errors import UTSDError
from utsd.runtime.checkpoint import META, TENSORS, load_checkpoint, save_checkpoint


def _save(path, **tensors):
    arrays = tensors or {"w": np.arange(4096, dtype=np.float32), "n": np.array(3)}
    save_checkpoint(path, arrays, {"kind": "test"})
    return arrays


def test_round_trip_with_checksum_and_umask(tmp_path):
    arrays = _save(tmp_path / "c")
    tensors, meta = load_checkpoint(tmp_path / "c", kind="test")
    assert np.array_equal(tensors["w"], arrays["w"]) and len(meta["sha256"]) == 64
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE((tmp_path / "c" / TENSORS).stat().st_mode) == 0o666 & ~mask


def test_flipped_bytes_in_the_middle_are_detected(tmp_path):
    _save(tmp_path / "c")
    path = tmp_path / "c" / TENSORS
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # inside the weights: safetensors alone would load it
    path.write_bytes(bytes(data))
    with pytest.raises(UTSDError, match="damaged"):
        load_checkpoint(tmp_path / "c")


def test_non_finite_weights_are_refused(tmp_path):
    _save(tmp_path / "c", w=np.full(8, np.nan, dtype=np.float32))
    with pytest.raises(UTSDError, match="non-finite values in w"):
        load_checkpoint(tmp_path / "c")


def test_a_checkpoint_without_checksum_still_loads(tmp_path):
    """Checkpoints written before checksums existed (the tracked record's) have none."""
    _save(tmp_path / "c")
    meta_path = tmp_path / "c" / META
    meta = json.loads(meta_path.read_text())
    del meta["sha256"]
    meta_path.write_text(json.dumps(meta))
    tensors, _ = load_checkpoint(tmp_path / "c")
    assert tensors["w"].shape == (4096,)
