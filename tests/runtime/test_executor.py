"""The executor: results come back with their job's index, and workers do not outlive a
killed parent (they would go on writing into run directories a resumed command reuses)."""

import os
import signal
import subprocess
import sys
import textwrap
import time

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
