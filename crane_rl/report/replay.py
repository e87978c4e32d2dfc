"""A meshcat replay of a walking run as ONE self-contained HTML file, made without a server or a browser.

meshcat 0.3.2's ``Visualizer.static_html()`` asks a zmq server for the scene. Here the visualizer talks to
:class:`RecordingWindow` instead, an in-process "window" that applies each command to a scene tree exactly
as meshcat's zmq server does (``set_object`` / ``set_transform`` / ``set_property`` / ``set_animation`` /
``delete``) and renders the same static page: the viewer's ``main.min.js`` inlined, then every scene command
as a base64 ``data:`` URL. No process is started, no socket opened, and the page needs no external URL to
play (the only ``http://`` strings in it are XML namespace names inside three.js).

The camera looks at the robot from the side (−y); the whole scene (node ``scene``) is shifted by −x_hip so
the robot stays in view while the terrain moves past. The robot is drawn as boxes: torso, thighs and
shanks (left legs darker), each a link frame at its proximal joint rotated about +y by its absolute angle
(torso ``pitch``, thigh ``pitch + q_hip``, shank
``pitch + q_hip + q_knee``), and the terrain's support segments as slabs. The animation samples the
trajectory at ``fps`` frames per second of simulated time.
"""

from __future__ import annotations

import math

import numpy as np

from crane_dynamics.model import CraneParameters
from crane_dynamics.terrain import Terrain

#: Colours (0xRRGGBB) of the drawn parts.
COLOURS = {"torso": 0x4060A0, "left": 0x2E7D32, "right": 0x81C784, "terrain": 0x9E9E9E, "target": 0x1565C0}


class RecordingWindow:
    """A server-free stand-in for meshcat's ``ViewerWindow``: records the scene in memory."""

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.commands = 0

    def send(self, command) -> None:
        """Apply one meshcat command to the scene tree (as ``ZMQWebSocketBridge.handle_zmq`` does)."""
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        kind = data["type"]
        path = [p for p in data["path"].split("/") if p]
        packed = umsgpack.packb(data)
        node = find_node(self.tree, path)
        if kind == "set_transform":
            node.transform = packed
        elif kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                if path[-1] in parent:
                    del parent[path[-1]]
            else:
                self.tree = SceneTree()
        else:
            raise ValueError(f"unsupported meshcat command {kind!r}")
        self.commands += 1

    def get_scene(self) -> str:
        """The static HTML page of the recorded scene (the same page meshcat's server builds)."""
        import base64
        import os

        from meshcat.servers.tree import walk

        root = os.path.join(os.path.dirname(__import__("meshcat").__file__), "viewer", "dist")
        with open(os.path.join(root, "main.min.js"), encoding="utf-8") as handle:
            script = handle.read()

        def command(blob: bytes) -> str:
            return (
                'fetch("data:application/octet-binary;base64,'
                + base64.b64encode(blob).decode("ascii")
                + '")\n'
                "    .then(res => res.arrayBuffer())\n"
                "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
            )

        parts = []
        for node in walk(self.tree):
            if node.object is not None:
                parts.append(command(node.object))
            for prop in node.properties:
                parts.append(command(prop))
            if node.transform is not None:
                parts.append(command(node.transform))
            if node.animation is not None:
                parts.append(command(node.animation))
        return (
            "<!DOCTYPE html>\n<html>\n<head><meta charset=utf-8>\n<title>CRANE walking replay</title>\n"
            "<style>body {margin: 0;}\n"
            "#meshcat-pane {width: 100vw; height: 100vh; overflow: hidden;}</style>\n"
            '</head>\n<body>\n<div id="meshcat-pane"></div>\n<script>\n' + script + "\n</script>\n<script>\n"
            'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));\n'
            + "".join(parts)
            + "</script>\n</body>\n</html>\n"
        )

    def close(self) -> None:
        """Nothing to close (no server)."""


def _pose(x: float, z: float, angle: float) -> np.ndarray:
    """Homogeneous transform: translation (x, 0, z), rotation ``angle`` about +y."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s, x], [0.0, 1.0, 0.0, 0.0], [-s, 0.0, c, z], [0.0, 0.0, 0.0, 1.0]])


def link_poses(q: np.ndarray, params: CraneParameters) -> dict[str, tuple[float, float, float]]:
    """Planar poses ``(x, z, absolute angle)`` of each link's proximal joint for one floating-base
    configuration ``q = (x, z, pitch, q1, q2, q3, q4)``; also the feet (angle of the shank)."""
    x, z, pitch = float(q[0]), float(q[1]), float(q[2])
    lt, ls = params.thigh.length_m, params.shank.length_m
    poses = {"torso": (x, z, pitch)}
    for side, (hip, knee) in (("left", (3, 4)), ("right", (5, 6))):
        thigh = pitch + float(q[hip])
        shank = thigh + float(q[knee])
        kx, kz = x - lt * math.sin(thigh), z - lt * math.cos(thigh)
        poses[f"{side}_thigh"] = (x, z, thigh)
        poses[f"{side}_shank"] = (kx, kz, shank)
        poses[f"{side}_foot"] = (kx - ls * math.sin(shank), kz - ls * math.cos(shank), shank)
    return poses


def build_replay(
    t_s: np.ndarray,
    q: np.ndarray,
    params: CraneParameters,
    terrain: Terrain,
    footholds_xz: np.ndarray | None = None,
    fps: int = 30,
):
    """A meshcat ``Visualizer`` on a :class:`RecordingWindow` holding the robot, terrain and animation.

    Args:
        t_s: sample times [s] (N,).
        q: floating-base configurations (N, 7).
        params: CRANE parameters (link lengths).
        terrain: the ground.
        footholds_xz: planned footholds (K, 2) [m] drawn as small markers (None: none).
        fps: animation frames per simulated second.
    """
    import meshcat
    import meshcat.geometry as g
    from meshcat.animation import Animation

    t = np.asarray(t_s, dtype=float)
    q = np.asarray(q, dtype=float)
    if t.ndim != 1 or q.shape != (t.size, 7) or t.size == 0:
        raise ValueError(f"need t (N,) and q (N, 7) with N >= 1, got {t.shape} and {q.shape}")
    if not (isinstance(fps, int) and fps > 0):
        raise ValueError(f"fps must be a positive integer, got {fps!r}")
    vis = meshcat.Visualizer(window=RecordingWindow())
    width = 0.04
    lengths = {"torso": params.torso.length_m, "thigh": params.thigh.length_m, "shank": params.shank.length_m}
    scene = vis["scene"]
    torso = scene["crane/torso"]
    torso["geom"].set_object(
        g.Box([0.08, 0.12, lengths["torso"]]), g.MeshLambertMaterial(color=COLOURS["torso"])
    )
    torso["geom"].set_transform(_pose(0.0, 0.5 * lengths["torso"], 0.0))
    for side, y in (("left", 0.06), ("right", -0.06)):
        for link in ("thigh", "shank"):
            node = scene[f"crane/{side}_{link}"]
            node["geom"].set_object(
                g.Box([width, width, lengths[link]]), g.MeshLambertMaterial(color=COLOURS[side])
            )
            offset = _pose(0.0, -0.5 * lengths[link], 0.0)
            offset[1, 3] = y
            node["geom"].set_transform(offset)
    # Terrain slabs over the walked range.
    x_lo, x_hi = float(np.min(q[:, 0])) - 1.0, float(np.max(q[:, 0])) + 1.0
    edges = [x_lo] + [b for b in terrain.breaks_m if x_lo < b < x_hi] + [x_hi]
    depth = 0.1
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        h = terrain.height(0.5 * (a + b))
        if not math.isfinite(h):
            continue
        slab = scene[f"terrain/segment_{i:03d}"]
        slab.set_object(g.Box([b - a, 0.4, depth]), g.MeshLambertMaterial(color=COLOURS["terrain"]))
        slab.set_transform(_pose(0.5 * (a + b), h - 0.5 * depth, 0.0))
    # A ground grid that moves with the scene: a tick across the terrain every 0.1 m, a longer one every
    # 0.5 m (meshcat's own grid stays fixed while the scene shift follows the hip, so it is hidden below).
    for k in range(int(math.ceil(x_lo * 10.0)), int(math.floor(x_hi * 10.0)) + 1):
        x = 0.1 * k
        h = terrain.height(x)
        if not math.isfinite(h):
            continue
        major = k % 5 == 0
        tick = scene[f"terrain/grid_{k - int(math.ceil(x_lo * 10.0)):04d}"]
        tick.set_object(
            g.Box([0.006 if major else 0.003, 0.44 if major else 0.3, 0.002]),
            g.MeshLambertMaterial(color=0x303030 if major else 0x707070),
        )
        tick.set_transform(_pose(x, h + 0.001, 0.0))
    if footholds_xz is not None:
        for k, (fx, fz) in enumerate(np.asarray(footholds_xz, dtype=float).reshape(-1, 2)):
            marker = scene[f"footholds/target_{k:03d}"]
            marker.set_object(g.Sphere(0.012), g.MeshLambertMaterial(color=COLOURS["target"]))
            marker.set_transform(_pose(float(fx), float(fz), 0.0))
    # Side view from −y (meshcat's camera frame is three.js's, y up: world −y is its +z), looking at the
    # origin, where the scene shift keeps the hip; the grid would not move with the scene: hidden.
    vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.35, 2.4])
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    anim = Animation(default_framerate=fps)
    n_frames = int(math.floor((t[-1] - t[0]) * fps)) + 1
    for frame in range(n_frames):
        idx = min(int(np.searchsorted(t, t[0] + frame / fps, side="right")) - 1, t.size - 1)
        poses = link_poses(q[max(idx, 0)], params)
        with anim.at_frame(vis, frame) as f:
            for name in ("torso", "left_thigh", "left_shank", "right_thigh", "right_shank"):
                x, z, angle = poses[name]
                f[f"scene/crane/{name}"].set_transform(_pose(x, z, angle))
            f["scene"].set_transform(_pose(-float(q[max(idx, 0), 0]), -0.4, 0.0))
    vis.set_animation(anim, play=True, repetitions=1)
    return vis


def replay_html(
    t_s: np.ndarray,
    q: np.ndarray,
    params: CraneParameters,
    terrain: Terrain,
    footholds_xz: np.ndarray | None = None,
    fps: int = 30,
) -> str:
    """The self-contained replay page (see :func:`build_replay` for the arguments)."""
    return build_replay(t_s, q, params, terrain, footholds_xz, fps).static_html()


def write_replay(path, t_s, q, params: CraneParameters, terrain: Terrain, footholds_xz=None, fps: int = 30):
    """Write the replay page atomically to ``path``; returns the path."""
    from crane_dynamics.io import atomic_write_bytes

    return atomic_write_bytes(path, replay_html(t_s, q, params, terrain, footholds_xz, fps).encode("utf-8"))


__all__ = ["RecordingWindow", "build_replay", "link_poses", "replay_html", "write_replay"]
