"""Runtime: seeding, run directories with atomic writes, and process setup."""

from utsd.runtime.rundir import (
    prepare_run_dir,
    read_json,
    write_json_atomic,
    write_text_atomic,
    write_yaml_atomic,
)
from utsd.runtime.seeding import derive_seed, setup_process

__all__ = [
    "prepare_run_dir",
    "read_json",
    "write_json_atomic",
    "write_text_atomic",
    "write_yaml_atomic",
    "derive_seed",
    "setup_process",
]
