"""The replay HTML plays in a real browser: headless Chromium draws the robot and the frames change.

Chromium comes from Debian (`.ci/run` installs it when missing); without it the test is skipped locally.
Two screenshots are taken at different virtual-time budgets of the page's clock; the robot's torso colour
must be on screen in both and the robot region must differ between them.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from crane_dynamics.gait import TimedGait, timed_gait_start
from crane_dynamics.model import default_crane
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import flat
from crane_rl.report.replay import COLOURS, write_replay

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (apt-get install chromium)")


def screenshot(page: Path, out: Path, budget_ms: int, profile: Path) -> np.ndarray:
    """Render ``page`` headless after ``budget_ms`` of virtual time; returns the RGB image in [0, 1]."""
    import matplotlib.image as mpimg

    # No network, no first-run work: the closed network here refuses Chromium's background connections.
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        "--window-size=800,600",
        f"--virtual-time-budget={budget_ms}",
        f"--screenshot={out}",
        page.as_uri(),
    ]
    subprocess.run(cmd, capture_output=True, timeout=120, check=False)
    assert out.is_file(), "chromium wrote no screenshot"
    return mpimg.imread(out)[..., :3]


def colour_mask(image: np.ndarray, rgb_hex: int, tol: float = 0.08) -> np.ndarray:
    rgb = np.array([(rgb_hex >> 16) & 255, (rgb_hex >> 8) & 255, rgb_hex & 255]) / 255.0
    return np.all(np.abs(image - rgb) < tol, axis=-1)


@pytest.fixture(scope="module")
def replay_page(tmp_path_factory) -> Path:
    sim = HybridSimulator(default_crane(), flat(), SimConfig(max_time_s=3.0))
    result = sim.run(TimedGait(), timed_gait_start(sim), n_steps=3)
    q, _ = result.floating()
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    write_replay(path, result.t, q, default_crane().params, flat())
    return path


def test_replay_draws_robot_and_animates(replay_page: Path, tmp_path: Path) -> None:
    early = screenshot(replay_page, tmp_path / "early.png", 600, tmp_path / "p1")
    late = screenshot(replay_page, tmp_path / "late.png", 2500, tmp_path / "p2")
    for name, image in (("early", early), ("late", late)):
        assert image.std() > 0.02, f"{name} frame is blank"
        torso = colour_mask(image, COLOURS["torso"]).sum()
        legs = colour_mask(image, COLOURS["right"]).sum() + colour_mask(image, COLOURS["left"]).sum()
        assert torso > 100 and legs > 100, f"{name} frame: robot not drawn (torso {torso}, legs {legs} px)"
    robot = colour_mask(early, COLOURS["right"]) | colour_mask(late, COLOURS["right"])
    changed = np.abs(early - late).max(axis=-1) > 0.1
    assert (changed & robot).sum() > 50, "the robot did not move between the two frames"
