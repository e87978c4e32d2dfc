"""Entry point of the ``crane`` command (and ``python -m crane_rl``).

It imports nothing heavy itself, so a Ctrl-C at any moment — while torch and Pinocchio are still being
imported, too — ends with the one-line "interrupted" message and exit code 130, never a traceback.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    try:
        from crane_rl.cli import main as cli_main

        return cli_main(argv)
    except KeyboardInterrupt:
        print("crane: interrupted; finished results are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
