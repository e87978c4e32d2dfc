"""Atomic result files: write to a temporary file in the target folder, then rename over the target.

The temporary file is ``.NAME.<pid>.<random>.tmp`` beside the target, removed when the write fails or is
interrupted; one left by a killed process (SIGKILL, a worker stopped mid-write) is recognised by its
name and removed by :func:`remove_stale_temp_files` once that process is gone.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (a reader sees the old file or the new one, never half).

    Raises:
        NotADirectoryError: the target's folder does not exist.
        OSError: the write failed (a full disk, a file-size limit, a read-only folder); it names ``path``.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise NotADirectoryError(f"cannot write {path}: folder {path.parent} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise _naming(err, path) from err
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results are ordinary files
        os.replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise _naming(err, path) from err
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _naming(err: OSError, path: Path) -> OSError:
    """``err`` naming the target ``path`` (a failed write on a file descriptor names no file)."""
    if err.filename is not None and Path(err.filename).name == path.name:
        return err
    return OSError(err.errno, err.strerror or str(err), str(path))


#: A temporary file of :func:`atomic_write_bytes`: ``.NAME.<pid>.<random>.tmp``.
TEMP_FILE = re.compile(r"^\..+\.(\d+)\.[A-Za-z0-9_]+\.tmp$")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    return True


def remove_stale_temp_files(folder: str | Path, recursive: bool = True) -> list[Path]:
    """Remove the temporary files of atomic writes under ``folder`` whose writing process is gone (killed
    mid-write); returns the removed paths. Other files are never touched."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = []
    for candidate in folder.rglob(".*.tmp") if recursive else folder.glob(".*.tmp"):
        match = TEMP_FILE.match(candidate.name)
        if match is None or not candidate.is_file() or _alive(int(match.group(1))):
            continue
        try:
            candidate.unlink()
        except OSError:
            continue
        removed.append(candidate)
    return removed


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None  # JSON has no NaN/inf
    return value


def write_json(path: str | Path, payload: Any) -> Path:
    """Atomically write ``payload`` (dicts, lists, numbers, strings, numpy values) as indented JSON
    (NaN/inf as null)."""
    text = json.dumps(_jsonable(payload), indent=2, sort_keys=False) + "\n"
    return atomic_write_bytes(path, text.encode())


def write_npz(path: str | Path, **arrays: np.ndarray) -> Path:
    """Atomically write arrays to a compressed ``.npz`` file."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return atomic_write_bytes(path, buffer.getvalue())


def write_csv(path: str | Path, header: list[str] | tuple[str, ...], rows: list) -> Path:
    """Atomically write a CSV file: ``header`` then ``rows`` (sequences, or dicts keyed by the header)."""
    buffer = io.StringIO()
    if rows and isinstance(rows[0], dict):
        writer = csv.DictWriter(buffer, fieldnames=list(header), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    else:
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(rows)
    return atomic_write_bytes(path, buffer.getvalue().encode())
