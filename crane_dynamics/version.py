"""The installed version of the ``crane`` distribution (one version for its three packages).

Light on purpose (only :mod:`importlib.metadata`): ``crane --version`` and the packages' ``__version__``
read it without importing the dynamics.
"""

from __future__ import annotations

#: The distribution whose packages are ``crane_dynamics``, ``crane_ik`` and ``crane_rl``.
DISTRIBUTION = "crane"
#: What :func:`package_version` answers when the distribution is not installed (a source tree on
#: ``sys.path``, no ``pip install``).
UNKNOWN_VERSION = "0+unknown"


def package_version() -> str:
    """The installed ``crane`` version (``"0.1.0"``), or :data:`UNKNOWN_VERSION` if it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(DISTRIBUTION)
    except PackageNotFoundError:
        return UNKNOWN_VERSION


__all__ = ["DISTRIBUTION", "UNKNOWN_VERSION", "package_version"]
