"""The executor: results come back with their job's index, and workers do not outlive a
killed parent (they would go on writing into run directories a resumed command reuses)."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from utsd.runtime.executor import ProcessExecutor, SerialExecutor, make_executor


def _square(x):
    return x * x


def test_serial_and_process_executors_return_every_result_with_its_index():
    jobs = [3, 1, 4, 1, 5]
    assert dict(SerialExecutor().map(_square, jobs)) == {i: x * x for i, x in enumerate(jobs)}
    assert dict(ProcessExecutor(2).map(_square, jobs)) == {i: x * x for i, x in enumerate(jobs)}
    assert isinstance(make_executor(1), SerialExecutor)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by init) counts as gone
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_workers_exit_when_their_parent_is_killed(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(
        textwrap.dedent(f"""
        import os, time
        from utsd.runtime.executor import ProcessExecutor

        def job(i):
            open(os.path.join({str(tmp_path)!r}, f"worker{{i}}.pid"), "w").write(str(os.getpid()))
            time.sleep(120)

        if __name__ == "__main__":
            list(ProcessExecutor(2).map(job, [0, 1]))
    """)
    )
    parent = subprocess.Popen([sys.executable, str(script)])
    try:
        pid_files = [tmp_path / f"worker{i}.pid" for i in range(2)]
        deadline = time.time() + 60
        while not all(p.is_file() and p.read_text() for p in pid_files):
            assert time.time() < deadline, "workers did not start"
            assert parent.poll() is None, "parent exited early"
            time.sleep(0.2)
        workers = [int(p.read_text()) for p in pid_files]
        assert all(_alive(w) for w in workers)
        parent.send_signal(signal.SIGKILL)  # no clean-up runs in the parent
        parent.wait()
        deadline = time.time() + 15
        while any(_alive(w) for w in workers):
            assert time.time() < deadline, "workers outlived their killed parent"
            time.sleep(0.2)
    finally:
        if parent.poll() is None:
            parent.kill()
        for p in tmp_path.glob("worker*.pid"):
            try:
                os.kill(int(p.read_text()), signal.SIGKILL)
            except (ProcessLookupError, ValueError):
                pass


def test_workers_ask_the_kernel_to_end_them_with_their_parent(tmp_path):
    """On Linux each worker of a pool started by the main thread has the parent-death signal
    set (SIGKILL), so it goes at once with its parent, not at its next check."""
    if not sys.platform.startswith("linux"):
        pytest.skip("prctl(PR_SET_PDEATHSIG) is Linux's")
    assert dict(ProcessExecutor(2).map(_death_signal, [0, 1])) == {
        0: signal.SIGKILL,
        1: signal.SIGKILL,
    }


def _death_signal(_):
    import ctypes

    sig = ctypes.c_int(0)
    ctypes.CDLL(None).prctl(2, ctypes.byref(sig), 0, 0, 0)  # PR_GET_PDEATHSIG
    return sig.value


def test_more_workers_than_the_machine_holds_are_refused_in_one_line(monkeypatch):
    from utsd.errors import UTSDError
    from utsd.runtime import executor

    monkeypatch.setattr(executor, "available_memory", lambda: 3 * executor.WORKER_MEMORY)
    monkeypatch.setattr(executor, "default_workers", lambda: 2)
    assert executor.worker_limit()[0] == 3
    executor.check_capacity(3)
    with pytest.raises(UTSDError, match=r"workers=4: .* at most 3 worker processes .*memory"):
        executor.check_capacity(4)
    executor.check_capacity(1000, "ray", "auto")  # the cluster places Ray's workers
    assert executor.executor_workers(None) == 2  # one per core, within the memory
    monkeypatch.setattr(executor, "available_memory", lambda: executor.WORKER_MEMORY)
    assert executor.executor_workers(None) == 1
    monkeypatch.setattr(executor, "available_memory", lambda: None)  # not known: CPUs only
    assert executor.worker_limit()[0] == 2 * executor.WORKERS_PER_CPU
    with pytest.raises(UTSDError, match="CPUs"):
        executor.check_capacity(2 * executor.WORKERS_PER_CPU + 1)


@pytest.mark.parametrize(
    "command",
    [
        ["compare", "--teachers", "human", "--workers", "1000"],
        ["train-teacher", "--workers", "1000"],
        ["transfer", "--teacher", "human", "--workers", "1000"],
    ],
)
def test_the_cli_refuses_workers_beyond_the_machine_before_writing(command, tmp_path):
    from click.testing import CliRunner

    from utsd.cli import main

    out = tmp_path / "out"
    tiny = ["--budget", "64", "--horizon", "1", "--eval-episodes", "2", "--no-progress"]
    result = CliRunner().invoke(main, [command[0], *tiny, *command[1:], "--out", str(out)])
    assert result.exit_code != 0
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "this machine can hold at most" in lines[0], result.stderr
    assert not out.exists() or not any(out.iterdir())
