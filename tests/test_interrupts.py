"""Ctrl-C anywhere in a ``crane`` command ends with exit code 130 and one "interrupted" line on stderr —
while torch and Pinocchio are still importing, and in the middle of a walk — never a traceback, never
reported as bad input, never swallowed. SIGTERM ends the same way with exit code 143 and one "terminated"
line; neither leaves a worker process running or a multiprocessing warning behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from process_tree import descendants, still_alive, wait_for_workers

CRANE = [sys.executable, "-m", "crane_rl"]


def _interpreter_start_s() -> float:
    """Wall time of a bare interpreter start here (site packages, .pth files): a Ctrl-C before its end lands
    in Python's own start-up, before any line of crane runs, and is out of our hands."""
    times = []
    for _ in range(3):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        times.append(time.perf_counter() - start)
    return max(times)


@pytest.mark.slow
@pytest.mark.skipif(os.name != "posix", reason="process-group signals")
@pytest.mark.parametrize(
    "after_start_s, walk_args",
    [
        (0.05, ["--steps", "200"]),
        (0.4, ["--steps", "200"]),
        # The reference loop is mid-walk after 8 s; the fast backend's 1000 steps run from ≈ 1.5 s to
        # ≈ 4 s (a Ctrl-C during a compiled chunk is raised when the chunk returns, within ≈ 10 ms).
        (8.0, ["--steps", "200", "--backend", "reference"]),
        (2.5, ["--steps", "1000", "--no-replay"]),
    ],
    ids=["early", "importing", "walking", "walking-compiled"],
)
def test_ctrl_c_exits_130_with_one_line(after_start_s: float, walk_args: list[str], tmp_path) -> None:
    delay_s = _interpreter_start_s() + after_start_s
    proc = subprocess.Popen(
        [sys.executable, "-m", "crane_rl", "walk", *walk_args, "--out", str(tmp_path / "walk")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        # A shell's background job (CI) inherits SIGINT ignored, and then Python installs no Ctrl-C
        # handler at all; a terminal's foreground command has the default disposition: give it that.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    time.sleep(delay_s)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends: the whole process group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    lines = err.strip().splitlines()
    # Ours is one line, the last; a library may have printed before it (e.g. matplotlib building its font
    # cache on a fresh machine), but never a traceback.
    assert lines and "interrupted" in lines[-1] and "Traceback" not in err, err[-2000:]
    assert sum("interrupted" in line for line in lines) == 1, err[-2000:]


@pytest.mark.slow
@pytest.mark.skipif(os.name != "posix", reason="signals")
@pytest.mark.parametrize("after_start_s", [0.4, 8.0], ids=["importing", "walking"])
def test_sigterm_exits_143_with_one_line(after_start_s: float, tmp_path) -> None:
    proc = subprocess.Popen(
        [*CRANE, "walk", "--steps", "200", "--backend", "reference", "--out", str(tmp_path / "walk")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(_interpreter_start_s() + after_start_s)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err[-2000:]
    lines = err.strip().splitlines()
    assert lines and "Traceback" not in err, err[-2000:]
    assert lines[-1] in (
        "crane walk: terminated; finished results are kept",
        "crane: terminated; finished results are kept",
    ), err[-2000:]
    assert sum("terminated" in line for line in lines) == 1, err[-2000:]


@pytest.mark.slow
@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads the process tree from /proc")
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_signalled_pool_command_stops_its_workers_and_says_one_line(sig: str, tmp_path) -> None:
    """Ctrl-C (to the terminal's whole process group) or SIGTERM (to the command alone) on a command with
    worker processes: exit 130 / 143 with one line, no multiprocessing warning (leaked semaphores), no
    worker left running and no temporary file left in the folder."""
    out = tmp_path / "grid"
    with open(tmp_path / "stderr.txt", "w") as err_file:
        proc = subprocess.Popen(
            [
                *CRANE,
                "train-grid",
                "--steps",
                "1000000",
                "--seeds",
                "1",
                "--states",
                "1",
                "--workers",
                "2",
                "--out",
                str(out),
            ],
            stdout=subprocess.DEVNULL,
            stderr=err_file,
            start_new_session=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
    tree: list[int] = []
    try:
        tree = wait_for_workers(proc.pid, 2)
        # The workers are training (they have written a policy): they hold locks (tqdm's, torch's) whose
        # semaphores a worker killed outright would leak.
        deadline = time.monotonic() + 120
        while not list(out.glob("*/policy.pt")) and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(1.0)
        tree = sorted(set(tree) | set(descendants(proc.pid)))
        if sig == "SIGINT":
            os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends
        else:
            proc.send_signal(signal.SIGTERM)  # what kill sends: to the command only
        proc.wait(timeout=120)
    finally:
        proc.kill()
        proc.wait()
        left = still_alive(tree)  # and kills them: the test leaves no process behind either way
    err = (tmp_path / "stderr.txt").read_text()
    assert left == [], err[-2000:]
    word, code = ("interrupted", 130) if sig == "SIGINT" else ("terminated", 143)
    assert proc.returncode == code, err[-2000:]
    assert err.strip().splitlines() == [f"crane train-grid: {word}; finished results are kept"], err[-2000:]
    assert not list(out.rglob("*.tmp")), list(out.rglob("*.tmp"))


def test_osqp_interrupt_is_a_keyboard_interrupt_not_a_solver_failure(monkeypatch) -> None:
    import numpy as np
    import osqp

    from crane_dynamics.limits import JointLimits
    from crane_ik.methods.qp import OsqpBoxQP

    method = OsqpBoxQP(limits=JointLimits(np.array([-1.0, -1.0]), np.array([1.0, 1.0])))
    original = osqp.OSQP.solve

    class Interrupted:
        def __init__(self, result):
            self.x = result.x
            self.info = type(
                "Info", (), {"status_val": osqp.SolverStatus.OSQP_SIGINT, "status": "interrupted"}
            )

    monkeypatch.setattr(osqp.OSQP, "solve", lambda self, **kw: Interrupted(original(self, **kw)))
    with pytest.raises(KeyboardInterrupt):
        method.solve_box_qp(np.eye(2), np.ones(2), -np.ones(2), np.ones(2))
