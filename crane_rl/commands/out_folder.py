"""A command's ``--out`` folder belongs to one run at a time.

:func:`own_folder` creates the folder, takes a non-blocking ``fcntl.flock`` on ``.crane.lock`` in it (the
file holds the owner's pid and command) and removes the temporary files that a killed earlier run left
there (``.NAME.<pid>.<random>.tmp``, see :mod:`crane_dynamics.io`). A second run into a folder that is in
use stops at once with one line naming the folder and the owner's pid (exit code 2) instead of mixing its
files with the first run's. The lock goes with the process: a killed run leaves no stale lock.

Which files a command writes, and which of them a rerun removes when it does not write them again, is
each command's own business (e.g. :func:`crane_rl.walking.walks.write_walk`); files a command does not
know are never touched.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from crane_dynamics.exceptions import CraneError

#: The lock file in an output folder (kept between runs: removing it would let two runs lock two files).
LOCK_FILE = ".crane.lock"


class FolderInUse(CraneError):
    """Another crane run holds the output folder (exit code 2)."""


def _holder(fd: int) -> str:
    try:
        text = os.pread(fd, 200, 0).decode(errors="replace").strip()
    except OSError:
        text = ""
    pid, _, command = text.partition(" ")
    if not pid.isdigit():
        return "another crane run"
    return f"{command or 'crane'} (pid {pid})"


@contextmanager
def own_folder(out: str | Path, command: str) -> Iterator[Path]:
    """Hold ``out`` (created; its parent must exist) for the ``crane command`` run inside the block.

    Raises:
        FolderInUse: another run holds it; the message names the folder and that run's pid.
        OSError: the folder cannot be written (read-only, full); it names the folder.
    """
    from crane_dynamics.io import remove_stale_temp_files  # numpy: not on the path of `crane --help`

    out = Path(out)
    try:
        out.mkdir(exist_ok=True)
        fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    except OSError as err:
        raise OSError(err.errno, f"cannot write into the output folder: {err.strerror}", str(out)) from err
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FolderInUse(
                f"--out {out} is in use by {_holder(fd)}; wait for it to end or use another --out"
            ) from None
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()} crane {command}\n".encode(), 0)
        except OSError as err:
            raise OSError(
                err.errno, f"cannot write into the output folder: {err.strerror}", str(out)
            ) from None
        remove_stale_temp_files(out)
        try:
            yield out
        finally:
            # Worker processes stopped mid-write (an interrupt) are gone by now: their temporary files too.
            remove_stale_temp_files(out)
    finally:
        os.close(fd)  # releases the lock


__all__ = ["LOCK_FILE", "FolderInUse", "own_folder"]
