"""A run owns its ``--out`` folder: a second run into it at the same time stops with one line (exit 2), a
rerun leaves no file of the earlier run that it did not write again (and no user file is touched), the
temporary files of a killed write are cleaned, and failed writes are one line naming the file."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from crane_dynamics.io import atomic_write_bytes
from crane_rl.cli import main

CRANE = [sys.executable, "-m", "crane_rl"]


def _dead_pid() -> int:
    """A pid no process has now."""
    pid = 4_000_000
    while True:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return pid
        except PermissionError:
            pass
        pid -= 1


def _wait_for(condition, timeout_s: float = 120.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
def test_a_second_training_into_a_folder_in_use_exits_2_and_sigterm_ends_the_first(tmp_path):
    out = tmp_path / "run"
    first = subprocess.Popen(
        [*CRANE, "train", "--steps", "1000000", "--quiet", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # The folder is taken before training starts (without the lock: give it time to start training).
        started = _wait_for(lambda: str(first.pid) in _read(out / ".crane.lock"), 60)
        if not started:
            time.sleep(5)
        second = subprocess.run(
            [*CRANE, "train", "--steps", "20", "--quiet", "--out", str(out)],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert second.returncode == 2, second.stderr[-2000:]
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1 and str(out) in lines[0] and f"pid {first.pid}" in lines[0], second.stderr
        assert first.poll() is None, "the first run must go on"
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=120)
    finally:
        first.kill()
        first.wait()
    assert first.returncode == 143, err[-2000:]
    lines = err.strip().splitlines()
    assert lines == ["crane train: terminated; finished results are kept"], err[-2000:]
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))


def _read(path: Path) -> str:
    try:
        return path.read_text()
    except OSError:
        return ""


def test_a_walk_rerun_removes_the_files_of_the_earlier_run_it_does_not_write(tmp_path, capsys):
    out = tmp_path / "walk"
    assert main(["walk", "--steps", "2", "--out", str(out)]) == 0
    assert {"replay.html", "footholds.png", "joint_errors.png"} <= {p.name for p in out.iterdir()}
    (out / "notes.txt").write_text("mine")
    # The timed gait draws no foothold plots, and --no-replay writes no replay.
    assert main(["walk", "--steps", "2", "--gait", "timed", "--no-replay", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    assert names == {"metrics.json", "trajectory.npz", "notes.txt"}
    assert (out / "notes.txt").read_text() == "mine"


def test_a_slip_before_the_terrain_names_the_slip_not_more_steps(capsys):
    # The pinned model ends the walk at the slip (the frictional one lets the foot slide).
    code = main(
        [
            "walk",
            "--steps",
            "3",
            "--terrain",
            "stairs",
            "--set",
            "sim.friction_mu=0.05",
            "--contact-model",
            "pinned",
        ]
    )
    text = capsys.readouterr().out
    # The reason in words, its code beside it.
    assert code == 1 and "FAILED (the stance foot would slip" in text and "(slip)" in text, text
    assert "more --steps" not in text, text


def _unwritable_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o500)
    for candidate in (folder, Path("/sys/kernel")):  # root writes into a 0500 folder; not into sysfs
        try:
            (candidate / ".probe").touch()
        except OSError:
            return candidate
        (candidate / ".probe").unlink()
    pytest.skip("no folder here refuses this user's writes")


def test_an_unwritable_out_folder_is_one_line_before_any_work(tmp_path):
    folder = _unwritable_folder(tmp_path)
    proc = subprocess.run(
        [*CRANE, "walk", "--steps", "2", "--out", str(folder)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(folder) in lines[0] and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout == "", "the walk ran before its folder was found unwritable"


def _limit_file_size(limit: int):
    def set_limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write then fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return set_limit


@pytest.mark.skipif(not hasattr(signal, "SIGXFSZ"), reason="POSIX file-size limit")
def test_a_file_size_limit_is_one_line_naming_the_file(tmp_path):
    out = tmp_path / "walk"
    proc = subprocess.run(
        [*CRANE, "walk", "--steps", "2", "--no-replay", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=_limit_file_size(20_000),  # metrics.json fits, trajectory.npz (≈ 250 kB) does not
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "trajectory.npz" in lines[0] and os.strerror(27) in lines[0], lines  # EFBIG: File too large
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")], "a temporary file was left"


def test_a_failed_atomic_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    def refuse(src, dst):
        raise OSError(28, os.strerror(28))  # ENOSPC, as a full disk gives

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(OSError, match="No space left") as err:
        atomic_write_bytes(tmp_path / "checkpoint.pt", b"x" * 1000)
    assert err.value.filename == str(tmp_path / "checkpoint.pt")
    assert list(tmp_path.iterdir()) == []


def test_a_killed_runs_temporary_files_are_removed_at_the_next_start(tmp_path, capsys):
    out = tmp_path / "train"
    out.mkdir()
    (out / "sub").mkdir()
    dead = _dead_pid()
    stale = [out / f".checkpoint.pt.{dead}.k3y_9.tmp", out / "sub" / f".policy.pt.{dead}.abcdef.tmp"]
    for path in stale:
        path.write_bytes(b"\0" * 1000)
    mine = out / f".other.{os.getpid()}.abc.tmp"  # a live process's write in progress
    user = out / "draft.tmp"  # not a name atomic writes use
    mine.write_bytes(b"")
    user.write_bytes(b"")
    assert main(["train", "--steps", "5", "--quiet", "--out", str(out)]) == 0
    assert not any(path.exists() for path in stale)
    assert mine.exists() and user.exists()
    assert (out / "policy.pt").is_file()


def test_stale_temp_files_are_recognised_by_name_only(tmp_path):
    from crane_dynamics.io import remove_stale_temp_files

    dead = _dead_pid()
    (tmp_path / f".a.json.{dead}.x1.tmp").write_text("")
    (tmp_path / f"a.json.{dead}.x1.tmp").write_text("")  # not hidden: not ours
    (tmp_path / ".a.json.tmp").write_text("")  # no pid: not ours
    removed = remove_stale_temp_files(tmp_path)
    assert [p.name for p in removed] == [f".a.json.{dead}.x1.tmp"]
    assert len(list(tmp_path.iterdir())) == 2
