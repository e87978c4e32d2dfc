"""Entry point of the ``crane`` command (and ``python -m crane_rl``).

It imports nothing heavy itself, so a Ctrl-C at any moment — while torch and Pinocchio are still being
imported, too — ends with the one-line "interrupted" message and exit code 130, never a traceback. A
SIGTERM (``kill``, a job scheduler) ends the same way with a "terminated" line and exit code 143: the
handler installed here raises :class:`crane_rl.experiments.interrupts.Terminated`, a KeyboardInterrupt,
so every clean-up an interrupt runs (stopping worker processes, removing temporary files) runs for it too.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

from crane_rl.experiments.interrupts import install_signal_handlers, interrupt_exit, interrupted


def main(argv: Sequence[str] | None = None) -> int:
    try:
        install_signal_handlers()
        from crane_rl.cli import main as cli_main

        code = cli_main(argv)
    except BaseException as err:
        # A Ctrl-C that lands inside a C extension's import can come out as another error (e.g. numpy's
        # "PyCapsule_Import could not import module 'datetime'") whose cause is the KeyboardInterrupt.
        if not interrupted(err):
            raise
        code = interrupt_exit(err)
    if code in (130, 143):
        # CPython remembers a Ctrl-C that landed inside a C extension's PyRun_String (Pinocchio's
        # boost.python import does one) and then ends by re-raising SIGINT (exit status -2) although
        # the interrupt was handled; leave with the documented code instead (files are written
        # atomically, so nothing pending is lost). Run the exit handlers first: multiprocessing's
        # releases the semaphores of locks and queues (tqdm's write lock, a process pool's queues), and
        # one skipped is a "leaked semaphore" warning from its resource tracker.
        import atexit
        import gc

        gc.collect()
        try:
            atexit._run_exitfuncs()
        except BaseException:  # noqa: BLE001 - leaving anyway; a second Ctrl-C must not print a traceback
            pass
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
