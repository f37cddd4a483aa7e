"""Ending a child process the way a user at a terminal would: the demo's, the benchmarks' and the tests'."""

from __future__ import annotations

import contextlib
import signal
import subprocess


def stop_process(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout_s: float = 20.0) -> int:
    """Signal ``proc`` (and only it: SIGINT by default, as Ctrl-C would) and wait for it to end;
    SIGKILL if it has not ended after ``timeout_s``. Returns its exit status."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):  # it ended between poll and signal
            proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode
