"""The meshcat replay is one self-contained HTML file made without a server or a browser.

Checks: no external resource is referenced (no ``src``/``href`` to http(s), every ``fetch`` is a ``data:``
URL), the viewer script is inlined, the scene holds the robot, the terrain and an animation whose tracks
cover the run, and the drawn feet coincide with the model's feet (1e-12 m).
"""

from __future__ import annotations

import base64
import re

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from crane_dynamics.terrain import uniform_stones
from crane_rl.report.replay import RecordingWindow, link_poses, replay_html


def _trajectory(n: int = 60):
    t = np.linspace(0.0, 2.0, n)
    q = np.zeros((n, 7))
    q[:, 0] = 0.4 * t
    q[:, 1] = 0.65
    q[:, 2] = 0.2
    q[:, 3] = -0.3 + 0.2 * np.sin(3 * t)
    q[:, 4] = 0.3
    q[:, 5] = 0.1 - 0.2 * np.sin(3 * t)
    q[:, 6] = 0.2
    return t, q


def _commands(html: str) -> list[dict]:
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_replay_html_is_self_contained(crane) -> None:
    t, q = _trajectory()
    terrain = uniform_stones(0.3, count=4, width_m=0.1, first_x_m=0.6)
    html = replay_html(t, q, crane.params, terrain, footholds_xz=np.array([[0.6, 0.0], [0.9, 0.0]]))
    assert html.lstrip().startswith("<!DOCTYPE html>")
    # No external resources: no src/href to the network, no <link>, inline scripts, data-URL fetches.
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", html, flags=re.I)
    assert not re.search(r"<link\b", html, flags=re.I)
    assert not re.search(r"<script[^>]*\bsrc=", html, flags=re.I)
    assert not re.search(r"""import\s*\(\s*["']https?:""", html)
    fetches = re.findall(r'fetch\("([^"]*)"', html)
    assert fetches and all(f.startswith("data:") for f in fetches)
    assert "MeshCat.Viewer" in html and len(html) > 500_000  # the viewer's main.min.js is inlined
    commands = _commands(html)
    kinds = [c["type"] for c in commands]
    assert "set_animation" in kinds
    paths = {c["path"] for c in commands if c["type"] == "set_object"}
    for link in ("torso", "left_thigh", "left_shank", "right_thigh", "right_shank"):
        assert f"/meshcat/scene/crane/{link}/geom" in paths
    slabs = [p for p in paths if p.startswith("/meshcat/scene/terrain/segment_")]
    assert len(slabs) == 1 + 4  # start platform + 4 stones
    # The ground grid: a tick every 0.1 m where there is ground (none over the gaps between the stones).
    ticks = [p for p in paths if p.startswith("/meshcat/scene/terrain/grid_")]
    assert ticks and len(ticks) < len(slabs) + 10 * (float(q[:, 0].max()) - float(q[:, 0].min()) + 2.0) + 1
    anim = next(c for c in commands if c["type"] == "set_animation")
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    assert "/meshcat/scene/crane/torso" in clips
    tracks = {tr["name"]: tr for tr in clips["/meshcat/scene/crane/torso"]["tracks"]}
    keys = tracks[".position"]["keys"]
    assert len(keys) == int(2.0 * 30) + 1  # 30 frames per simulated second over 2 s
    np.testing.assert_allclose(keys[-1]["value"], [q[-1, 0], 0.0, q[-1, 1]], atol=1e-12)


def test_recording_window_starts_nothing_and_handles_delete() -> None:
    import meshcat
    import meshcat.geometry as g

    window = RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    vis["a/b"].set_object(g.Box([1, 1, 1]))
    vis["a/c"].set_object(g.Sphere(0.1))
    vis["a/b"].delete()
    html = vis.static_html()
    paths = {c["path"] for c in _commands(html) if c["type"] == "set_object"}
    assert paths == {"/meshcat/a/c"}
    assert window.commands == 3


def test_drawn_feet_match_the_model(crane) -> None:
    model, data = crane.floating, crane.floating.createData()
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = np.concatenate(
            [
                [rng.uniform(-1, 1), rng.uniform(0.5, 0.8), rng.uniform(-0.5, 0.5)],
                rng.uniform(-1.0, 1.0, size=4),
            ]
        )
        pin.framesForwardKinematics(model, data, q)
        poses = link_poses(q, crane.params)
        for side in ("left", "right"):
            foot = data.oMf[model.getFrameId(f"{side}_foot")].translation
            np.testing.assert_allclose(poses[f"{side}_foot"][:2], foot[[0, 2]], atol=1e-12)


def test_replay_rejects_bad_input(crane) -> None:
    terrain = uniform_stones(0.3, count=2)
    with pytest.raises(ValueError):
        replay_html(np.zeros(3), np.zeros((2, 7)), crane.params, terrain)
    with pytest.raises(ValueError):
        replay_html(np.zeros(2), np.zeros((2, 7)), crane.params, terrain, fps=0)
