"""Executors for experiment grids: serial, a local process pool (default), or Ray.

An experiment is a list of independent, fully seeded task specs mapped by a top-level function; the
executor only decides where each runs. Results come back in task order, so identical seeds give
identical numbers whatever the executor.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Protocol

EXECUTORS = ("serial", "local", "ray")


class Executor(Protocol):
    """Maps a picklable top-level function over task specs, preserving order."""

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]: ...


class SerialExecutor:
    """Runs tasks one after the other in this process."""

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        return [fn(item) for item in items]


class LocalProcessExecutor:
    """A local process pool (``max_workers`` processes; default: the machine's cores).

    Uses the ``spawn`` start method (no inherited torch or Pinocchio state); as with any spawn pool, a
    script that calls it must guard its entry point with ``if __name__ == "__main__":``.
    """

    def __init__(self, max_workers: int | None = None) -> None:
        if max_workers is not None and max_workers < 1:
            raise ValueError(f"max_workers must be >= 1, got {max_workers}")
        self.max_workers = max_workers or os.cpu_count() or 1

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        if self.max_workers == 1 or len(items) <= 1:
            return [fn(item) for item in items]
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=self.max_workers, mp_context=ctx) as pool:
            return list(pool.map(fn, items))


class RayExecutor:
    """Ray tasks: a local Ray instance by default, or a running cluster at ``address``.

    Args:
        address: Ray cluster address (``"auto"``, ``"ray://host:10001"``); None starts a local instance
            bound to loopback.
        num_cpus: CPUs for a local instance (ignored with ``address``).
    """

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        try:
            import ray  # noqa: F401
        except ImportError as err:
            raise ValueError('the ray executor needs Ray: pip install "crane[ray]"') from err
        self.address = address
        self.num_cpus = num_cpus

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        import ray

        started_here = not ray.is_initialized()
        if started_here:
            if self.address is None:
                ray.init(
                    num_cpus=self.num_cpus or os.cpu_count(),
                    include_dashboard=False,
                    log_to_driver=False,
                    _node_ip_address="127.0.0.1",
                )
            else:
                ray.init(address=self.address, log_to_driver=False)
        try:
            remote_fn = ray.remote(fn)
            return ray.get([remote_fn.remote(item) for item in items])
        finally:
            if started_here:
                ray.shutdown()


def make_executor(name: str = "local", workers: int | None = None, address: str | None = None) -> Executor:
    """An executor by name: ``serial``, ``local`` (process pool) or ``ray``."""
    if name == "serial":
        return SerialExecutor()
    if name == "local":
        return LocalProcessExecutor(workers)
    if name == "ray":
        return RayExecutor(address=address, num_cpus=workers)
    raise ValueError(f"unknown executor {name!r}; valid executors: {', '.join(EXECUTORS)}")
