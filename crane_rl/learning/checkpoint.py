"""Weights-only, atomic checkpoint files for training state and exported policies.

Every file is a ``torch.save`` of a plain dict with a ``format`` key (``crane-rl-checkpoint`` or
``crane-rl-policy``) and a ``version`` int, containing only tensors, numbers, strings, lists and dicts.
Loading always uses ``torch.load(weights_only=True)``: nothing is unpickled beyond those types. A file
that is corrupt, truncated, of another format or of a newer version raises :class:`CheckpointError`
naming the file and the problem.

Writes are atomic: the payload goes to a temporary file in the same folder, is flushed to disk, and
replaces the target with ``os.replace`` — an interrupt leaves either the old file or the new one.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import torch

from crane_dynamics.exceptions import CraneError
from crane_dynamics.io import atomic_write_bytes

CHECKPOINT_FORMAT = "crane-rl-checkpoint"
POLICY_FORMAT = "crane-rl-policy"
#: Version written into training checkpoints (2: the episodes' statistics are TorchRL's transforms').
CHECKPOINT_VERSION = 2
#: Version written into policy files.
POLICY_VERSION = 1
#: The newest version this code reads, per format.
FORMAT_VERSIONS = {CHECKPOINT_FORMAT: CHECKPOINT_VERSION, POLICY_FORMAT: POLICY_VERSION}
#: Oldest checkpoint version a trainer can resume.
RESUMABLE_VERSION = 2


class CheckpointError(CraneError, ValueError):
    """A checkpoint or policy file is unreadable, corrupt, foreign or incompatible."""


def save_atomic(payload: dict[str, Any], path: str | os.PathLike) -> Path:
    """Write ``payload`` to ``path`` atomically (temp file + fsync + ``os.replace``).

    Args:
        payload: dict of tensors / numbers / strings / lists / dicts.
        path: target file.

    Returns:
        The target path.
    """
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    return atomic_write_bytes(path, buffer.getvalue())


def load_checked(
    path: str | os.PathLike, expected_format: str, required: tuple[str, ...] = (), min_version: int = 1
) -> dict[str, Any]:
    """Load a file written by :func:`save_atomic` and check its format, version, keys and numbers.

    Args:
        path: the file.
        expected_format: :data:`CHECKPOINT_FORMAT` or :data:`POLICY_FORMAT`.
        required: keys the caller needs (a file without one is refused before any work starts).
        min_version: oldest version the caller can use (a resumed trainer: :data:`RESUMABLE_VERSION`).

    Returns:
        The payload dict.

    Raises:
        CheckpointError: missing, unreadable, corrupt, foreign, too new or too old, without a required key, or
            holding a NaN or infinite floating-point tensor (e.g. diverged weights).
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - any failure to parse means "not a readable file"
        # (seen: UnpicklingError, RuntimeError, EOFError, BadZipFile, struct.error, OSError)
        # torch's own text for a refused object suggests an unsafe load; name the failure, not that advice.
        text = str(err).strip()
        first = text.splitlines()[0] if text else type(err).__name__
        if "weights_only" in text or "Weights only load failed" in text:
            first = "it holds Python objects beyond tensors, numbers, strings, lists and dicts"
        raise CheckpointError(
            f"{path}: not a readable {expected_format} file (corrupt, truncated, or it holds objects a "
            f"weights-only load refuses): {first[:200]}"
        ) from err
    if not isinstance(payload, dict) or "format" not in payload:
        raise CheckpointError(f"{path}: not a {expected_format} file (no 'format' key)")
    if payload["format"] != expected_format:
        raise CheckpointError(f"{path}: is a {payload['format']!r} file, expected {expected_format!r}")
    version, newest = payload.get("version"), FORMAT_VERSIONS[expected_format]
    if not isinstance(version, int) or version > newest:
        raise CheckpointError(
            f"{path}: format version {version!r} is not supported (this code reads <= {newest})"
        )
    if version < min_version:
        raise CheckpointError(
            f"{path}: written by an older crane (format version {version}; this use needs >= {min_version}): "
            "a training run cannot continue from it; use another --out (its policy.pt still loads)"
        )
    missing = [key for key in required if key not in payload]
    if missing:
        raise CheckpointError(f"{path}: incomplete {expected_format} file, missing {', '.join(missing)}")
    # The replay buffer's storage is allocated ahead of its data; only weights and optimiser state count.
    bad = _non_finite_tensor({k: v for k, v in payload.items() if k != "replay"})
    if bad is not None:
        raise CheckpointError(f"{path}: {bad} holds NaN or infinite values (a diverged run?); not loaded")
    return payload


def _non_finite_tensor(value: Any, name: str = "") -> str | None:
    """The key path of the first floating-point tensor with a NaN or inf in ``value``, else None."""
    if isinstance(value, torch.Tensor):
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            return name or "a tensor"
        return None
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, list | tuple):
        items = enumerate(value)
    else:
        return None
    for key, item in items:
        found = _non_finite_tensor(item, f"{name}.{key}" if name else str(key))
        if found is not None:
            return found
    return None
