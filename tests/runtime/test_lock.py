"""Directory locks: one writer per directory, the holder named, stale locks taken over."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap
import time

import pytest

from utsd.errors import UTSDError
from utsd.runtime.lock import (
    LOCK_FILE,
    DirectoryBusy,
    directory_lock,
    holds_lock,
    lock_directory,
    process_alive,
    releasing_locks,
    unlock_directory,
)


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _write_lock(folder, **fields) -> None:
    record = {"utsd": "directory lock", "host": socket.gethostname(), "token": "x", **fields}
    (folder / LOCK_FILE).write_text(json.dumps(record))


def test_a_second_process_is_refused_with_the_holder_named(tmp_path):
    script = textwrap.dedent(f"""
        import sys, time
        from utsd.runtime.lock import lock_directory
        lock_directory({str(tmp_path)!r})
        print("locked", flush=True)
        sys.stdin.read()
    """)
    holder = subprocess.Popen(
        [sys.executable, "-c", script],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(
            DirectoryBusy, match=rf"in use by another utsd command: pid {holder.pid}"
        ):
            lock_directory(tmp_path)
        assert not holds_lock(tmp_path)
    finally:
        holder.stdin.close()
        holder.wait(timeout=60)
    # the holder exited normally: its lock went with it
    assert not (tmp_path / LOCK_FILE).exists()
    lock_directory(tmp_path)
    unlock_directory(tmp_path)


def test_a_lock_whose_process_is_gone_is_taken_over_with_a_note(tmp_path, capsys):
    _write_lock(tmp_path, pid=_dead_pid(), command="utsd run", since="then")
    with directory_lock(tmp_path):
        record = json.loads((tmp_path / LOCK_FILE).read_text())
        assert record["pid"] == os.getpid() and record["host"] == socket.gethostname()
    assert "took over the lock of pid" in capsys.readouterr().err
    assert not (tmp_path / LOCK_FILE).exists()


def test_a_pid_reused_by_a_later_process_is_stale(tmp_path):
    # our own parent is alive, but it did not start at this (made-up) time
    _write_lock(tmp_path, pid=os.getppid(), started="1")
    if process_alive(os.getppid(), "1"):
        pytest.skip("process start times are not readable here")
    with directory_lock(tmp_path):
        pass


def test_a_lock_of_another_host_is_never_taken_over(tmp_path):
    _write_lock(tmp_path, pid=_dead_pid(), host="elsewhere.example")
    with pytest.raises(DirectoryBusy, match="on elsewhere.example"):
        lock_directory(tmp_path)
    assert json.loads((tmp_path / LOCK_FILE).read_text())["host"] == "elsewhere.example"


def test_a_lock_being_written_is_busy_and_an_old_empty_one_stale(tmp_path):
    lock = tmp_path / LOCK_FILE
    lock.write_text("")
    with pytest.raises(DirectoryBusy, match="taking it now"):
        lock_directory(tmp_path)
    old = time.time() - 3600
    os.utime(lock, (old, old))
    with directory_lock(tmp_path):
        assert json.loads(lock.read_text())["pid"] == os.getpid()


def test_a_lock_is_reentrant_and_released_by_the_call_that_took_it(tmp_path):
    with directory_lock(tmp_path):
        with directory_lock(tmp_path):  # held already: kept by the outer block
            pass
        assert holds_lock(tmp_path) and (tmp_path / LOCK_FILE).exists()
    assert not holds_lock(tmp_path)

    @releasing_locks
    def fails_half_way():
        lock_directory(tmp_path)
        raise RuntimeError("broke")

    with pytest.raises(RuntimeError):
        fails_half_way()
    assert not holds_lock(tmp_path) and not (tmp_path / LOCK_FILE).exists()


def test_named_locks_are_independent_and_missing_directories_named(tmp_path):
    with directory_lock(tmp_path, name=f"{LOCK_FILE}.teacher.a"):
        with directory_lock(tmp_path, name=f"{LOCK_FILE}.teacher.b"):
            assert len(list(tmp_path.iterdir())) == 2
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(UTSDError, match="does not exist"):
        lock_directory(tmp_path / "nope")


def test_waiting_for_a_short_hold(tmp_path):
    script = textwrap.dedent(f"""
        import time
        from utsd.runtime.lock import lock_directory, unlock_directory
        lock_directory({str(tmp_path)!r})
        print("locked", flush=True)
        time.sleep(1.5)
        unlock_directory({str(tmp_path)!r})
        time.sleep(60)
    """)
    holder = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with directory_lock(tmp_path, wait=30):
            assert holds_lock(tmp_path)
    finally:
        holder.kill()
        holder.wait()
