"""Process helpers for the interrupt tests, from /proc (psutil is not a dependency)."""

from __future__ import annotations

import os
import time
from pathlib import Path


def _stat(pid: int) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()  # [state, ppid, ...] after "pid (comm)"


def children(pid: int) -> list[int]:
    """The live child processes of ``pid``."""
    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            fields = _stat(int(entry))
            if fields is not None and int(fields[1]) == pid and fields[0] != "Z":
                kids.append(int(entry))
    return kids


def descendants(pid: int) -> list[int]:
    """Every live process below ``pid``."""
    found, todo = [], [pid]
    while todo:
        for kid in children(todo.pop()):
            found.append(kid)
            todo.append(kid)
    return found


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie waiting for its parent's wait() does not)."""
    fields = _stat(pid)
    return fields is not None and fields[0] != "Z"


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def wait_for_workers(pid: int, n: int, timeout_s: float = 120.0) -> list[int]:
    """Wait until ``pid`` has ``n`` multiprocessing spawn workers; returns all its descendants then."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not alive(pid):
            break
        tree = descendants(pid)
        if sum("spawn_main" in cmdline(p) for p in tree) >= n:
            return tree
        time.sleep(0.2)
    raise AssertionError(f"{n} workers of {pid} did not start within {timeout_s} s")


def still_alive(pids: list[int], grace_s: float = 3.0) -> list[int]:
    """Those of ``pids`` still running ``grace_s`` seconds from now (killed, so the test leaves none)."""
    deadline = time.monotonic() + grace_s
    while time.monotonic() < deadline and any(alive(p) for p in pids):
        time.sleep(0.1)
    left = [p for p in pids if alive(p)]
    for p in left:
        try:
            os.kill(p, 9)
        except OSError:
            pass
    return left
