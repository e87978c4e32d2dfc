"""The ``crane`` command line.

Each sub-command lives in its own module under :mod:`crane_rl.commands` and exposes
``add_parser(subparsers)`` (registering its arguments and ``set_defaults(run=...)``). User mistakes
(bad arguments, unknown terrain, unreadable files) and failed writes (a full disk, a file-size limit, a
read-only folder) print one line on stderr and exit with code 2; Ctrl-C exits 130 and SIGTERM 143, each
with one line.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path

from crane_dynamics.exceptions import CraneError
from crane_dynamics.version import package_version

#: ``crane --help``'s description: what crane is, and the commands to start with.
DESCRIPTION = (
    "crane: gait optimisation of the CRANE planar biped. Walk it on flat ground, stairs and stepping "
    "stones with the paper's control chain (foothold planner, constrained IK, HF joint control), train "
    "the constrained DDPG (CDDPG) that corrects its swing leg, benchmark the IK methods and the "
    "simulator, and reproduce the paper's experiments. Start with `crane walk --terrain stairs --out "
    "walk` (one walk: metrics.json, plots and a replay.html) or `crane reproduce --quick --out report` "
    "(every experiment, written to report/REPORT.md); `crane COMMAND --help` lists a command's options "
    "and their defaults."
)

#: Sub-command modules, in the order ``crane --help`` lists them.
COMMAND_MODULES = (
    "walk",
    "walk_table",
    "ik_bench",
    "train",
    "train_grid",
    "train_residual",
    "sim_bench",
    "reproduce",
)


class UsageError(CraneError):
    """A command-line argument is invalid (exit code 2)."""


def check_out_folder(out: str | Path) -> Path:
    """``--out`` as a Path: its parent must be a folder, and it must be a folder if it exists.

    Raises:
        UsageError: naming the problem (exit code 2).
    """
    out = Path(out)
    parent = out.resolve().parent
    if not parent.is_dir():
        raise UsageError(f"--out {out}: parent folder {parent} does not exist")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    return out


def help_text(docstring: str) -> str:
    """A command module's docstring as ``--help`` text: reStructuredText literals shown plain."""
    return docstring.replace("``", "").strip()


class HelpFormatter(argparse.HelpFormatter):
    """Help that states every option's default: ``(default: VALUE)`` is appended to an option's help
    unless the help already says its default, or the default is None or False (an absent option, a
    flag: nothing to state)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        stated = "default" in text.lower()
        # identity, not ==: a default of 0 (a seed) is stated, only None and a flag's False are not
        nothing = action.default is None or action.default is False or action.default == argparse.SUPPRESS
        if stated or nothing or not action.option_strings:
            return text
        return f"{text} (default: %(default)s)" if text else "(default: %(default)s)"


class RawDescriptionHelpFormatter(argparse.RawDescriptionHelpFormatter, HelpFormatter):
    """:class:`HelpFormatter` that keeps the description's line breaks (a command's long docstring)."""


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (exit code 2), without the usage block,
    and whose help states the defaults (:class:`HelpFormatter`, unless another is given)."""

    def __init__(
        self, *args, formatter_class: type[argparse.HelpFormatter] = HelpFormatter, **kwargs
    ) -> None:
        super().__init__(*args, formatter_class=formatter_class, **kwargs)

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``crane`` parser with every sub-command. Imports only light modules (no numpy, Pinocchio, torch
    or matplotlib): each command imports what it needs when it runs."""
    parser = OneLineParser(prog="crane", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"crane {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"crane_rl.commands.{name}").add_parser(sub)
    return parser


def os_error_text(err: OSError) -> str:
    """An OSError as one line: the file it concerns and the system's words (``errno`` text)."""
    text = err.strerror or str(err) or type(err).__name__
    if err.filename is not None:
        return f"{err.filename}: {text}"
    return text


@contextlib.contextmanager
def _one_line_warnings(command: str):
    """While a command runs, its warnings are one line, ``crane CMD: warning: ...`` (not Python's
    two-line form with the source line that raised it); the formatting is restored after it."""
    import warnings

    def one_line(message, category, filename, lineno, line=None) -> str:
        return f"{command}: warning: {message}\n"

    previous, warnings.formatwarning = warnings.formatwarning, one_line
    try:
        yield
    finally:
        warnings.formatwarning = previous


def main(argv: Sequence[str] | None = None) -> int:
    from crane_rl.experiments.interrupts import interrupt_exit, interrupted

    try:
        parser = build_parser()
    except KeyboardInterrupt as err:  # while the command modules import torch and Pinocchio
        return interrupt_exit(err)
    args = parser.parse_args(argv)
    command = f"crane {args.command}"
    try:
        with _one_line_warnings(command):
            return int(args.run(args) or 0)
    except (CraneError, ValueError, FileNotFoundError, NotADirectoryError, PermissionError) as err:
        if interrupted(err):  # an error a Ctrl-C caused inside a library is the interrupt, not bad input
            return interrupt_exit(err, command)
        print(f"{command}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into e.g. `head`: not an error of the command
        sys.stderr.close()
        return 0
    except OSError as err:  # a full disk, a file-size limit (EFBIG), a read-only file system, ...
        if interrupted(err):
            return interrupt_exit(err, command)
        print(f"{command}: error: {os_error_text(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:  # Ctrl-C (130) or SIGTERM (143, raised by the entry point's handler)
        return interrupt_exit(err, command)


if __name__ == "__main__":
    sys.exit(main())
