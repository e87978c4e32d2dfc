"""Executors for experiment grids: serial, a local process pool (default), or Ray.

An experiment is a list of independent, fully seeded task specs mapped by a top-level function; the
executor only decides where each runs. Results come back in task order, so identical seeds give
identical numbers whatever the executor.

With ``desc`` set, :meth:`Executor.map` reports each finished run (:class:`RunProgress`): a tqdm bar
naming the last finished run on a terminal, one line per run with its time otherwise (a log file).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Protocol

EXECUTORS = ("serial", "local", "ray")


class Executor(Protocol):
    """Maps a picklable top-level function over task specs, preserving order; ``desc`` (the
    experiment's name) and ``label`` (an item's name) turn on the per-run progress report."""

    def map(
        self,
        fn: Callable[[Any], Any],
        items: Sequence[Any],
        desc: str | None = None,
        label: Callable[[Any], str] | None = None,
    ) -> list[Any]: ...


class RunProgress:
    """Reports finished runs of one experiment: a tqdm bar with the last run's name on a terminal,
    otherwise (a log file) one line per run, ``desc: k/n label (12.3 s)``, on stderr."""

    def __init__(
        self, desc: str | None, items: Sequence[Any], label: Callable[[Any], str] | None = None
    ) -> None:
        self.desc, self.items, self.label = desc, items, label
        self.total, self.done = len(items), 0
        total = self.total
        self.bar = None
        if desc is not None and sys.stderr.isatty():
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="run", leave=False)

    def finished(self, index: int, seconds: float) -> None:
        """Item ``index`` finished after ``seconds`` of work."""
        self.done += 1
        if self.desc is None:
            return
        item = self.items[index]
        label = self.label(item) if self.label is not None else f"run {index + 1}"
        if self.bar is not None:
            self.bar.set_postfix_str(f"{label} ({seconds:.1f} s)", refresh=False)
            self.bar.update(1)
        else:
            print(
                f"{self.desc}: {self.done}/{self.total} {label} ({seconds:.1f} s)",
                file=sys.stderr,
                flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _timed(fn: Callable[[Any], Any], item: Any) -> tuple[Any, float]:
    start = time.perf_counter()
    result = fn(item)
    return result, time.perf_counter() - start


class SerialExecutor:
    """Runs tasks one after the other in this process."""

    def map(
        self,
        fn: Callable[[Any], Any],
        items: Sequence[Any],
        desc: str | None = None,
        label: Callable[[Any], str] | None = None,
    ) -> list[Any]:
        progress = RunProgress(desc, items, label)
        results = []
        try:
            for i, item in enumerate(items):
                result, seconds = _timed(fn, item)
                results.append(result)
                progress.finished(i, seconds)
        finally:
            progress.close()
        return results


class LocalProcessExecutor:
    """A local process pool (``max_workers`` processes; default: the machine's cores).

    Uses the ``spawn`` start method (no inherited torch or Pinocchio state); as with any spawn pool, a
    script that calls it must guard its entry point with ``if __name__ == "__main__":``.
    """

    def __init__(self, max_workers: int | None = None) -> None:
        if max_workers is not None and max_workers < 1:
            raise ValueError(f"max_workers must be >= 1, got {max_workers}")
        self.max_workers = max_workers or os.cpu_count() or 1

    def map(
        self,
        fn: Callable[[Any], Any],
        items: Sequence[Any],
        desc: str | None = None,
        label: Callable[[Any], str] | None = None,
    ) -> list[Any]:
        if self.max_workers == 1 or len(items) <= 1:
            return SerialExecutor().map(fn, items, desc, label)
        ctx = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(
            max_workers=self.max_workers, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),)
        )
        progress = RunProgress(desc, items, label)
        restore_sigterm = _raise_on_sigterm()
        try:
            pending = {pool.submit(_timed, fn, item): i for i, item in enumerate(items)}
            results: list[Any] = [None] * len(items)
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    i = pending.pop(future)
                    results[i], seconds = future.result()
                    progress.finished(i, seconds)
        except BaseException:
            # Ctrl-C, SIGTERM or a failed task: drop the queued tasks and stop the workers now; a plain
            # shutdown would wait for every queued run of the grid before the interrupt got through.
            stop_pool(pool)
            raise
        finally:
            progress.close()
            restore_sigterm()
        pool.shutdown(wait=True)
        return results


def _raise_on_sigterm() -> Callable[[], None]:
    """While a pool runs, a SIGTERM with the default action (which would end this process at once and
    leave its workers running) raises :class:`crane_rl.__main__.Terminated` instead, so the pool is
    stopped first; returns the function that puts the previous action back. The ``crane`` entry point
    installs that handler for the whole command; elsewhere (a script, a notebook) it holds here."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        return lambda: None
    from crane_rl.experiments.interrupts import _on_sigterm

    signal.signal(signal.SIGTERM, _on_sigterm)
    return lambda: signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _worker_init(parent_pid: int) -> None:
    """A pool worker leaves Ctrl-C to its parent (a terminal sends it to the whole process group): the
    parent stops the workers itself, without a traceback from each of them. On Linux a worker also ends
    with its parent, should the parent be killed outright (SIGKILL) and have no chance to stop it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_terminated)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            pr_set_pdeathsig = 1
            ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM))
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent was gone before the line above took effect
        os._exit(1)


def _worker_terminated(signum, frame) -> None:
    """A worker's SIGTERM (the parent's terminate()): release what the worker registered with the
    multiprocessing resource tracker (the semaphores of its locks, e.g. tqdm's) and leave now; dying
    without it makes the tracker warn of leaked semaphores when the command ends."""
    try:
        from multiprocessing import util

        util._run_finalizers(0)
    finally:
        os._exit(128 + signum)


def stop_pool(pool: ProcessPoolExecutor, grace_s: float = 5.0) -> None:
    """Stop ``pool`` now: cancel its queued tasks, terminate its worker processes (killed if still alive
    after ``grace_s``), wait for them and for its manager thread, so that no worker outlives the call,
    keeps writing results or holds the caller's stdout, and the pool's semaphores are released."""
    # shutdown() forgets the pool's processes and manager thread: take them first.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    for process in processes:
        if process.is_alive():
            process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(grace_s)
        if process.is_alive():
            process.kill()
            process.join(grace_s)
    if manager is not None and manager.is_alive():
        manager.join(grace_s)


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

    def map(
        self,
        fn: Callable[[Any], Any],
        items: Sequence[Any],
        desc: str | None = None,
        label: Callable[[Any], str] | None = None,
    ) -> list[Any]:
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
            remote_fn = ray.remote(_timed)
            refs = [remote_fn.remote(fn, item) for item in items]
            index = {ref: i for i, ref in enumerate(refs)}
            results: list[Any] = [None] * len(items)
            progress = RunProgress(desc, items, label)
            waiting = list(refs)
            try:
                while waiting:
                    finished, waiting = ray.wait(waiting, num_returns=1)
                    i = index[finished[0]]
                    results[i], seconds = ray.get(finished[0])
                    progress.finished(i, seconds)
            except BaseException:
                # Interrupted or a task failed: stop the runs still going (their worker processes) rather
                # than leave them training and writing into the result folder.
                for ref in waiting:
                    try:
                        ray.cancel(ref, force=True)
                    except Exception:  # noqa: BLE001 - a task that finished meanwhile
                        pass
                raise
            finally:
                progress.close()
            return results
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
