"""crane_rl: walking runs, constrained DDPG (CDDPG) on TorchRL, experiments and the ``crane`` command line.

Importing the package loads nothing heavy; ``crane_rl.__version__`` is the installed ``crane`` version.
"""


def __getattr__(name: str):
    # ``__version__`` on first use: reading the installed metadata is not worth paying on every import.
    if name == "__version__":
        from crane_dynamics.version import package_version

        return package_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
