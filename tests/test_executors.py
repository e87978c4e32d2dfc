"""Executors give identical, ordered results for identical seeds (serial, process pool, local Ray)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from process_tree import still_alive, wait_for_workers

from crane_rl.experiments.executors import LocalProcessExecutor, SerialExecutor, make_executor
from crane_rl.experiments.sweeps import run_walk_grid, walk_grid_specs
from crane_rl.walking.walks import WalkSpec

# A tiny real grid: flat ground x PD x 3 seeds, 2 steps each, with a seeded initial perturbation.
SPECS = walk_grid_specs(WalkSpec(steps=2, init_noise_rad=0.02), [("flat", {})], ["pd"], [0, 1, 2])


def distances(results: list[dict]) -> list[float]:
    return [r["distance_m"] for r in results]


@pytest.fixture(scope="module")
def serial_results() -> list[dict]:
    return run_walk_grid(SPECS, SerialExecutor())


def test_seeds_matter(serial_results):
    assert len(set(distances(serial_results))) == len(SPECS), "different seeds should give different rollouts"


def test_process_pool_matches_serial(serial_results):
    assert distances(run_walk_grid(SPECS, LocalProcessExecutor(2))) == distances(serial_results)


@pytest.mark.slow
def test_ray_matches_serial(serial_results):
    pytest.importorskip("ray")
    # Exact equality: each task is deterministic; only where it runs changes.
    assert distances(run_walk_grid(SPECS, make_executor("ray", workers=2))) == distances(serial_results)


def test_unknown_executor():
    with pytest.raises(ValueError, match="valid executors: serial, local, ray"):
        make_executor("dask")


# A script whose pool workers append to a log each 50 ms for 30 s: a worker left running keeps writing.
POOL_SCRIPT = """
import os, sys, time
from crane_rl.experiments.executors import LocalProcessExecutor

def work(path):
    for _ in range(600):
        with open(path, "a") as handle:
            handle.write(f"{os.getpid()} {time.time()}\\n")
        time.sleep(0.05)
    return path

if __name__ == "__main__":
    LocalProcessExecutor(2).map(work, [os.path.join(sys.argv[1], f"w{i}.log") for i in range(4)])
"""


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads the process tree from /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["sigterm", "sigint"])
def test_a_signalled_pool_leaves_no_worker_behind(sig, tmp_path):
    """SIGTERM or Ctrl-C to a script mapping over a local pool: every worker (and the pool's resource
    tracker) is gone once the script has ended, and nothing is written into its folder afterwards."""
    script = tmp_path / "pool.py"
    script.write_text(POOL_SCRIPT)
    logs = tmp_path / "logs"
    logs.mkdir()
    with open(tmp_path / "stderr.txt", "w") as err:
        proc = subprocess.Popen(
            [sys.executable, str(script), str(logs)],
            stdout=subprocess.DEVNULL,
            stderr=err,
            # a background job inherits SIGINT ignored; a terminal's foreground command has the default
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
    tree: list[int] = []
    try:
        tree = wait_for_workers(proc.pid, 2)
        deadline = time.monotonic() + 60
        while len(list(logs.glob("*.log"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        proc.kill()
        proc.wait()
        left = still_alive(tree)  # and kills them: the test leaves no process behind either way
    assert left == [], (tree, (tmp_path / "stderr.txt").read_text()[-2000:])
    sizes = {log: log.stat().st_size for log in logs.glob("*.log")}
    time.sleep(0.5)
    assert {log: log.stat().st_size for log in logs.glob("*.log")} == sizes, "a worker still writes"
