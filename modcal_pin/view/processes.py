"""Child processes that must not outlive us: killing a whole process group, dying with the
parent."""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess


def kill_process_group(proc: subprocess.Popen) -> None:
    """Kill the process group led by ``proc`` (started with ``start_new_session=True``) and reap
    it."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(Exception):
        proc.communicate(timeout=10)


def die_with_parent() -> None:
    """In a child between fork and exec (``preexec_fn``): be killed when the parent dies (Linux
    only)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
