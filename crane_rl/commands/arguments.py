"""Argument types shared by the ``crane`` commands: numbers inside stated physical ranges.

An out-of-range value is an argparse error, so the message names the option (``argument --steps:
expected an integer in [1, 1000], got 0``) and the command exits with code 2 before any work starts.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

#: Largest seed the generators accept (numpy's SeedSequence takes any int >= 0; torch's manual_seed < 2**64).
MAX_SEED = 2**32 - 1


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse ``type`` for an integer in ``[lo, hi]``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer in [{lo}, {hi}], got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"expected an integer in [{lo}, {hi}], got {text}")
        return value

    return parse


def float_in(lo: float, hi: float, lo_open: bool = False) -> Callable[[str], float]:
    """An argparse ``type`` for a finite number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number in {interval}, got {text!r}") from None
        inside = math.isfinite(value) and (lo < value if lo_open else lo <= value) and value <= hi
        if not inside:
            raise argparse.ArgumentTypeError(f"expected a number in {interval}, got {text}")
        return value

    return parse


#: ``--seed``: an integer in [0, 2**32 - 1].
seed = int_in(0, MAX_SEED)


def writable_file(text: str) -> Path:
    """An argparse ``type`` for an output file whose folder exists (checked before any work starts)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder, expected a file name")
    if not path.resolve().parent.is_dir():
        folder = path.resolve().parent
        raise argparse.ArgumentTypeError(f"cannot write {text}: folder {folder} does not exist")
    return path


__all__ = ["MAX_SEED", "float_in", "int_in", "seed", "writable_file"]
