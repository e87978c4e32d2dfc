r"""Generate the dynamics of CRANE's pinned chain from its Pinocchio model, as straight-line Python.

The pinned (stance-rooted) chain is a serial chain of revolute joints about the world's y axis, so every
body moves in the sagittal plane and Pinocchio's 6-D spatial algebra reduces exactly to 3-D planar
vectors ``(w, x, z)``: the angular rate about y [rad/s] and the velocity of the frame origin [m/s]
(forces: the moment about y [N m] and the force [N]). :func:`planar_chain` reads the chain from the
``pin.Model`` — parents, joint placements, masses, centres of mass and the inertia ``I_yy`` about the
COM — and refuses a model that is not such a chain. The algorithms below are Featherstone's, written
over plain scalars; run over :class:`~crane_dynamics.fast.tracer.Symbol` values they become straight-line
code with the model's numbers folded in (:func:`generate_python_source`):

* ``aba(q, v, tau, a, f)``: the articulated-body algorithm, ``a = M^{-1}(tau - h)`` [rad/s²], and the
  force of the world on the root body, ``f = (f_x, f_z)`` [N] (the stance foot's ground force: the
  body forces ``I a + v x* I v`` summed to the root, gravity entering as the base acceleration ``-g``);
* ``rnea(q, v, a, tau)``: inverse dynamics [N m]; ``gravity(q, g)`` the gravity torques;
* ``frames(q, xz)``: the ``(x, z)`` [m] of the model's frames relative to the root.

numba compiles them for the fast backend (:mod:`crane_dynamics.fast.jit`); they run as plain Python too.

The tests hold them to ``pin.aba`` / ``pin.rnea`` / ``pin.computeGeneralizedGravity`` / the frame
placements to 1e-12 at random states, and check that the committed file is what this generator writes
(``python -m crane_dynamics.fast.codegen`` rewrites it).
"""

from __future__ import annotations

import argparse
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from crane_dynamics.exceptions import ModelError
from crane_dynamics.fast.tracer import Scalar, Trace, cos, sin

#: The generated dynamics of the default model (:func:`generate_python_source`), committed beside this module.
GENERATED_PY_FILE = Path(__file__).with_name("pinned_dynamics.py")

Vec3 = list  # (w, x, z)
Mat3 = list  # 3 rows of 3


@dataclass(frozen=True)
class PlanarBody:
    """One body of the chain, in its joint's frame.

    Attributes:
        parent: index of the parent body (-1: the world).
        placement_xz_m: joint origin in the parent's frame [m].
        placement_angle_rad: rotation of the joint frame about y relative to the parent [rad].
        mass_kg: mass [kg]; com_xz_m: centre of mass [m]; inertia_yy_kgm2: I_yy about the COM [kg m²].
    """

    parent: int
    placement_xz_m: tuple[float, float]
    placement_angle_rad: float
    mass_kg: float
    com_xz_m: tuple[float, float]
    inertia_yy_kgm2: float


@dataclass(frozen=True)
class PlanarChain:
    """A chain of revolute-y joints: bodies, frames ``(name, body, offset_xz_m)`` and gravity (x, z)."""

    bodies: tuple[PlanarBody, ...]
    frames: tuple[tuple[str, int, tuple[float, float]], ...]
    gravity_xz_mps2: tuple[float, float]


def _y_rotation_angle(rotation: np.ndarray, what: str) -> float:
    angle = math.atan2(rotation[0, 2], rotation[0, 0])
    expected = np.array(
        [[math.cos(angle), 0, math.sin(angle)], [0, 1, 0], [-math.sin(angle), 0, math.cos(angle)]]
    )
    if not np.allclose(rotation, expected, atol=1e-12):
        raise ModelError(f"{what}: rotation is not about the y axis; the fast backend needs a planar chain")
    return angle


def planar_chain(model: pin.Model) -> PlanarChain:
    """Read a serial chain of revolute-y joints from a Pinocchio model.

    Raises:
        ModelError: a joint is not revolute about y, a placement or frame leaves the sagittal plane, or
            gravity has a y component.
    """
    bodies = []
    for i in range(1, model.njoints):
        name = model.names[i]
        if model.joints[i].shortname() != "JointModelRY":
            raise ModelError(
                f"joint {name!r} is {model.joints[i].shortname()}; the fast backend needs RY joints"
            )
        placement = model.jointPlacements[i]
        inertia = model.inertias[i]
        lever = inertia.lever
        bodies.append(
            PlanarBody(
                parent=int(model.parents[i]) - 1,
                placement_xz_m=(float(placement.translation[0]), float(placement.translation[2])),
                placement_angle_rad=_y_rotation_angle(placement.rotation, f"joint {name!r} placement"),
                mass_kg=float(inertia.mass),
                com_xz_m=(float(lever[0]), float(lever[2])),
                inertia_yy_kgm2=float(inertia.inertia[1, 1]),
            )
        )
    frames = []
    for frame in model.frames:
        if frame.parentJoint == 0:
            continue
        if abs(_y_rotation_angle(frame.placement.rotation, f"frame {frame.name!r}")) > 1e-12:
            raise ModelError(f"frame {frame.name!r} is rotated; the fast backend reads frame positions only")
        t = frame.placement.translation
        frames.append((frame.name, int(frame.parentJoint) - 1, (float(t[0]), float(t[2]))))
    g = model.gravity.linear
    if abs(g[1]) > 0:
        raise ModelError("gravity has a y component; the fast backend needs sagittal gravity")
    return PlanarChain(tuple(bodies), tuple(frames), (float(g[0]), float(g[2])))


# -- planar spatial algebra over scalars -------------------------------------------------------------
def _transform(body: PlanarBody, q: Scalar) -> Mat3:
    """Motion transform parent -> body at joint angle ``q``; forces go back with its transpose."""
    angle = q + body.placement_angle_rad if body.placement_angle_rad else q
    c, s = cos(angle), sin(angle)
    px, pz = body.placement_xz_m
    return [[1.0, 0.0, 0.0], [c * pz + s * px, c, -s], [s * pz - c * px, s, c]]


def _apply(X: Mat3, m: Vec3) -> Vec3:
    return [X[r][0] * m[0] + X[r][1] * m[1] + X[r][2] * m[2] for r in range(3)]


def _apply_transpose(X: Mat3, f: Vec3) -> Vec3:
    return [X[0][c] * f[0] + X[1][c] * f[1] + X[2][c] * f[2] for c in range(3)]


def _congruence(X: Mat3, A: Mat3) -> Mat3:
    """``X^T A X``."""
    AX = [[A[r][0] * X[0][c] + A[r][1] * X[1][c] + A[r][2] * X[2][c] for c in range(3)] for r in range(3)]
    return [
        [X[0][r] * AX[0][c] + X[1][r] * AX[1][c] + X[2][r] * AX[2][c] for c in range(3)] for r in range(3)
    ]


def _cross_motion(V: Vec3, m: Vec3) -> Vec3:
    w, vx, vz = V
    return [0.0, w * m[2] - vz * m[0], vx * m[0] - w * m[1]]


def _cross_force(V: Vec3, f: Vec3) -> Vec3:
    w, vx, vz = V
    return [vz * f[1] - vx * f[2], w * f[2], -(w * f[1])]


def _inertia(body: PlanarBody) -> Mat3:
    m, (cx, cz), ic = body.mass_kg, body.com_xz_m, body.inertia_yy_kgm2
    return [[ic + m * (cx * cx + cz * cz), m * cz, -m * cx], [m * cz, m, 0.0], [-m * cx, 0.0, m]]


def _add3(a: Vec3, b: Vec3) -> Vec3:
    return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]


def _base_acceleration(chain: PlanarChain) -> Vec3:
    gx, gz = chain.gravity_xz_mps2
    return [0.0, -gx, -gz]


def _velocities(chain: PlanarChain, Xs: list[Mat3], v: list[Scalar]) -> list[Vec3]:
    out: list[Vec3] = []
    for i, body in enumerate(chain.bodies):
        parent = out[body.parent] if body.parent >= 0 else [0.0, 0.0, 0.0]
        vi = _apply(Xs[i], parent)
        out.append([vi[0] + v[i], vi[1], vi[2]])
    return out


def _root_force(chain: PlanarChain, Xs: list[Mat3], forces: list[Vec3]) -> tuple[list[Vec3], Vec3]:
    """Sum body forces from the leaves to the root; return joint forces and the world's force on the root."""
    total = [list(f) for f in forces]
    root: Vec3 = [0.0, 0.0, 0.0]
    for i in reversed(range(len(chain.bodies))):
        up = _apply_transpose(Xs[i], total[i])
        parent = chain.bodies[i].parent
        if parent >= 0:
            total[parent] = _add3(total[parent], up)
        else:
            root = _add3(root, up)
    return total, root


def aba(chain: PlanarChain, q, v, tau) -> tuple[list[Scalar], list[Scalar]]:
    """Joint accelerations ``M^{-1}(tau - h)`` [rad/s²] and the world's force on the root (x, z) [N]."""
    n = len(chain.bodies)
    Xs = [_transform(b, q[i]) for i, b in enumerate(chain.bodies)]
    vel = _velocities(chain, Xs, v)
    bias_acc = [_cross_motion(vel[i], [v[i], 0.0, 0.0]) for i in range(n)]
    IA = [_inertia(b) for b in chain.bodies]
    pA = [_cross_force(vel[i], _apply(IA[i], vel[i])) for i in range(n)]
    U, D, u = [None] * n, [None] * n, [None] * n
    for i in reversed(range(n)):
        U[i] = [IA[i][0][0], IA[i][1][0], IA[i][2][0]]
        D[i] = U[i][0]
        u[i] = tau[i] - pA[i][0]
        parent = chain.bodies[i].parent
        if parent < 0:
            continue
        Ia = [[IA[i][r][c] - U[i][r] * U[i][c] / D[i] for c in range(3)] for r in range(3)]
        pa = _add3(_add3(pA[i], _apply(Ia, bias_acc[i])), [U[i][r] * u[i] / D[i] for r in range(3)])
        IA[parent] = [
            [IA[parent][r][c] + x for c, x in enumerate(row)] for r, row in enumerate(_congruence(Xs[i], Ia))
        ]
        pA[parent] = _add3(pA[parent], _apply_transpose(Xs[i], pa))
    acc: list[Vec3] = [None] * n  # type: ignore[list-item]
    qdd: list[Scalar] = [None] * n  # type: ignore[list-item]
    for i, body in enumerate(chain.bodies):
        parent = acc[body.parent] if body.parent >= 0 else _base_acceleration(chain)
        a_prime = _add3(_apply(Xs[i], parent), bias_acc[i])
        qdd[i] = (u[i] - (U[i][0] * a_prime[0] + U[i][1] * a_prime[1] + U[i][2] * a_prime[2])) / D[i]
        acc[i] = [a_prime[0] + qdd[i], a_prime[1], a_prime[2]]
    forces = [
        _add3(_apply(_inertia(b), acc[i]), _cross_force(vel[i], _apply(_inertia(b), vel[i])))
        for i, b in enumerate(chain.bodies)
    ]
    _, root = _root_force(chain, Xs, forces)
    return qdd, [root[1], root[2]]


def rnea(chain: PlanarChain, q, v, a) -> list[Scalar]:
    """Inverse dynamics ``M a + h`` [N m]."""
    n = len(chain.bodies)
    Xs = [_transform(b, q[i]) for i, b in enumerate(chain.bodies)]
    vel = _velocities(chain, Xs, v)
    acc: list[Vec3] = []
    for i, body in enumerate(chain.bodies):
        parent = acc[body.parent] if body.parent >= 0 else _base_acceleration(chain)
        ai = _add3(_apply(Xs[i], parent), _cross_motion(vel[i], [v[i], 0.0, 0.0]))
        acc.append([ai[0] + a[i], ai[1], ai[2]])
    forces = [
        _add3(_apply(_inertia(b), acc[i]), _cross_force(vel[i], _apply(_inertia(b), vel[i])))
        for i, b in enumerate(chain.bodies)
    ]
    total, _ = _root_force(chain, Xs, forces)
    return [total[i][0] for i in range(n)]


def frame_positions(chain: PlanarChain, q) -> list[Scalar]:
    """``(x, z)`` [m] of each frame relative to the root, flattened in the chain's frame order."""
    # Body poses in the world: rotation angle and origin.
    angles: list[Scalar] = []
    origins: list[tuple[Scalar, Scalar]] = []
    for i, body in enumerate(chain.bodies):
        if body.parent >= 0:
            angle0, (ox, oz) = angles[body.parent], origins[body.parent]
        else:
            angle0, (ox, oz) = 0.0, (0.0, 0.0)
        c0, s0 = cos(angle0), sin(angle0)
        px, pz = body.placement_xz_m
        origins.append((ox + c0 * px + s0 * pz, oz - s0 * px + c0 * pz))
        angles.append(angle0 + body.placement_angle_rad + q[i])
    out: list[Scalar] = []
    for _, index, (fx, fz) in chain.frames:
        c, s = cos(angles[index]), sin(angles[index])
        ox, oz = origins[index]
        out += [ox + c * fx + s * fz, oz - s * fx + c * fz]
    return out


# -- emission: Python from the trace -------------------------------------------------------------
def _trace(inputs: dict[str, int], body) -> tuple[Trace, list[tuple[str, int, str]]]:
    """Run ``body`` over traced inputs; the trace and its outputs ``(array, index, value text)``."""
    trace = Trace()
    symbols = {key: [trace.input(f"{key}[{i}]") for i in range(size)] for key, size in inputs.items()}
    outputs = []
    for out_name, values in body(**symbols).items():
        for i, value in enumerate(values):
            text = value.name if not isinstance(value, float) else repr(float(value))
            outputs.append((out_name, i, text))
    return trace, outputs


def _python_function(name: str, arguments: str, doc: str, inputs: dict[str, int], body) -> str:
    trace, outputs = _trace(inputs, body)
    lines = [f"def {name}({arguments}):", f'    """{doc}"""']
    lines += ["    " + line for line in trace.python_lines([text for _, _, text in outputs])]
    lines += [f"    {out}[{i}] = {text}" for out, i, text in outputs]
    return "\n".join(lines)


def _kernels(chain: PlanarChain):
    """The generated functions: ``(name, doc, inputs, body)``."""
    n = len(chain.bodies)
    zeros = [0.0] * n
    return [
        (
            "aba",
            "Accelerations ``a`` (nv) [rad/s²] and the world's force on the root ``f = (f_x, f_z)`` [N].",
            {"q": n, "v": n, "tau": n},
            lambda q, v, tau: dict(zip(("a", "f"), aba(chain, q, v, tau), strict=True)),
        ),
        (
            "rnea",
            "Inverse dynamics ``tau = M a + h`` (nv) [N m].",
            {"q": n, "v": n, "a": n},
            lambda q, v, a: {"tau": rnea(chain, q, v, a)},
        ),
        (
            "gravity",
            "Gravity torques ``g`` (nv) [N m].",
            {"q": n},
            lambda q: {"g": rnea(chain, q, zeros, zeros)},
        ),
        (
            "frames",
            "``(x, z)`` [m] of each frame of FRAME_NAMES relative to the root, flattened into ``xz``.",
            {"q": n},
            lambda q: {"xz": frame_positions(chain, q)},
        ),
    ]


def generate_python_source(model: pin.Model) -> str:
    """The model's dynamics as straight-line Python (``aba``, ``rnea``, ``gravity``, ``frames``), for numba
    (:mod:`crane_dynamics.fast.jit`) or plain Python."""
    return _generate_python(planar_chain(model))


def _tuple_text(names: list[str]) -> str:
    """A tuple of strings as ruff formats it: double quotes, a trailing comma only for one element."""
    quoted = ", ".join('"' + name + '"' for name in names)
    return f"({quoted},)" if len(names) == 1 else f"({quoted})"


@functools.lru_cache(maxsize=8)
def _generate_python(chain: PlanarChain) -> str:
    arguments = {"aba": "q, v, tau, a, f", "rnea": "q, v, a, tau", "gravity": "q, g", "frames": "q, xz"}
    header = [
        "# Generated by `python -m crane_dynamics.fast.codegen` from the Pinocchio model of CRANE's",
        "# pinned chain: do not edit (tests/test_fast_dynamics.py fails when it is stale).",
        '"""CRANE\'s pinned-chain dynamics as straight-line Python: the planar articulated-body algorithm,',
        "RNEA, gravity and frame positions with the model's numbers folded in (numba compiles them for the",
        "fast backend, plain Python runs them as they are). Each function writes its outputs into the arrays",
        "it is given. Held to pin.aba / pin.rnea to 1e-12 by tests/test_fast_dynamics.py.",
        '"""',
        "",
        "from math import {imports}",
        "",
        f"NV = {len(chain.bodies)}",
        f"NFRAMES = {len(chain.frames)}",
        f"FRAME_NAMES = {_tuple_text([name for name, _, _ in chain.frames])}",
        "",
        "",
        "",
    ]
    parts = "\n\n\n".join(
        _python_function(py_name, arguments[py_name], doc, inputs, body)
        for py_name, doc, inputs, body in _kernels(chain)
    )
    imports = ", ".join(fn for fn in ("cos", "sin", "sqrt") if f"{fn}(" in parts)
    return "\n".join(header).replace("{imports}", imports) + parts + "\n"


def frame_names(model: pin.Model) -> list[str]:
    """Names of the frames ``frames`` writes, in order."""
    return [name for name, _, _ in planar_chain(model).frames]


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check``, compare) the generated dynamics of the default model
    (``pinned_dynamics.py``)."""
    from crane_dynamics.model import default_crane

    parser = argparse.ArgumentParser(prog="python -m crane_dynamics.fast.codegen", description=main.__doc__)
    parser.add_argument("--check", action="store_true", help="exit 1 if a committed file is out of date")
    args = parser.parse_args(argv)
    model = default_crane().pinned
    files = ((GENERATED_PY_FILE, generate_python_source(model)),)
    if args.check:
        stale = [path for path, source in files if (path.read_text() if path.exists() else "") != source]
        for path in stale:
            print(f"{path} is out of date: run python -m crane_dynamics.fast.codegen")
        if not stale:
            print(f"{GENERATED_PY_FILE.name} is current")
        return 1 if stale else 0
    from crane_dynamics.io import atomic_write_bytes

    for path, source in files:
        atomic_write_bytes(path, source.encode())
        print(f"wrote {path} ({len(source.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
