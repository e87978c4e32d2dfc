"""Interrupts of a ``crane`` command: Ctrl-C (KeyboardInterrupt, exit code 130) and SIGTERM
(:class:`Terminated`, exit code 143), each ending with one line on stderr.

Its own module, beside the executors that stop their pools on SIGTERM, not in the entry point:
``python -m crane_rl`` runs ``crane_rl/__main__.py`` as the module ``__main__``, and a class defined there
would be another class than the one ``crane_rl.__main__`` names when imported.
"""

from __future__ import annotations

import signal
import sys


class Terminated(KeyboardInterrupt):
    """Raised by the SIGTERM handler of the ``crane`` entry point (exit code 143)."""


def interrupted(err: BaseException | None) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt (or :class:`Terminated`) that is ``err`` or caused it (its ``__cause__`` /
    ``__context__``), else None."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return err
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return None


def interrupt_exit(err: BaseException, command: str = "crane") -> int:
    """Print the one line of an interrupted ``command`` and return its exit code (143 for SIGTERM, else
    130); ``err`` is the interrupt or an error it caused."""
    terminated = isinstance(interrupted(err), Terminated)
    word = "terminated" if terminated else "interrupted"
    print(f"{command}: {word}; finished results are kept", file=sys.stderr, flush=True)
    return 143 if terminated else 130


def _on_sigterm(signum, frame) -> None:
    # Once: a second SIGTERM while the first one's clean-up runs (stopping workers) must not cut it short.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise Terminated()


def install_signal_handlers() -> None:
    """SIGTERM raises :class:`Terminated`; SIGXFSZ (``ulimit -f`` exceeded) is ignored, so the write that
    passes the limit fails with EFBIG and the command names the file instead of dying silently."""
    if signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None):
        signal.signal(signal.SIGTERM, _on_sigterm)
    if hasattr(signal, "SIGXFSZ"):
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
