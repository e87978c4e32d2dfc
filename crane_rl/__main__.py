"""Entry point of the ``crane`` command (and ``python -m crane_rl``).

It imports nothing heavy itself, so a Ctrl-C at any moment — while torch and Pinocchio are still being
imported, too — ends with the one-line "interrupted" message and exit code 130, never a traceback.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence


def interrupted(err: BaseException) -> bool:
    """Whether ``err`` is a KeyboardInterrupt or was caused by one (its ``__cause__`` / ``__context__``)."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


def main(argv: Sequence[str] | None = None) -> int:
    try:
        from crane_rl.cli import main as cli_main

        code = cli_main(argv)
    except BaseException as err:
        # A Ctrl-C that lands inside a C extension's import can come out as another error (e.g. numpy's
        # "PyCapsule_Import could not import module 'datetime'") whose cause is the KeyboardInterrupt.
        if not interrupted(err):
            raise
        print("crane: interrupted; finished results are kept", file=sys.stderr)
        code = 130
    if code == 130:
        # CPython remembers a Ctrl-C that landed inside a C extension's PyRun_String (Pinocchio's
        # boost.python import does one) and then ends by re-raising SIGINT (exit status -2) although
        # the interrupt was handled; leave with the documented 130 instead (files are written
        # atomically, so nothing pending is lost).
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    return code


if __name__ == "__main__":
    sys.exit(main())
