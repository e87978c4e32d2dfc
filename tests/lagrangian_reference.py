"""Hand-written Lagrangian of CRANE as a planar chain: the independent oracle for the model tests.

Nothing here uses Pinocchio. Every point of the robot (link COMs, joints, feet) is written by hand as

    p(q) = B q + sum_k w_k u(theta_k),    u(theta) = (sin theta, cos theta),    theta = A q,

in the sagittal (x, z) plane: ``theta_k`` are the absolute link angles (rotations about +y, so that
``R_y(theta) (0, 0, 1) = (sin theta, 0, cos theta)``), ``w_k`` signed distances along link k (positive
when the point lies "up" the link axis from the previous point, negative for the hanging legs) and
``B`` a constant linear part (the floating base translation). From that closed form, with exact
derivatives of ``u`` (no finite differences):

* ``J = dp/dq = B + sum_k w_k u'(theta_k) A_k``, ``H_r = dJ/dq_r = -sum_k w_k u(theta_k) A_k A_kr``;
* ``M(q) = sum_bodies m J^T J + I A_k^T A_k`` (the angular velocity of link k is ``A_k q_dot``);
* ``dM/dq_r = sum_bodies m (H_r^T J + J^T H_r)`` (the rotational term is constant);
* ``V(q) = sum m g z``, ``G = dV/dq = sum m g J_z``;
* Christoffel symbols of the first kind ``Gamma_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2``,
  Coriolis matrix ``C_ij = sum_k Gamma_ijk v_k``.

Two coordinate sets (see docs/simulator.md, "Conventions", and crane_dynamics.model):

* pinned, ``qp = (a, b, c, d, e)``: stance shank absolute angle ``a`` pointing up from the foot (at the
  origin), stance thigh ``a+b`` up, torso ``a+b+c`` up, swing thigh ``a+b+c+d`` down from the hip,
  swing shank ``a+b+c+d+e`` down;
* floating, ``q = (x, z, pitch, q1, q2, q3, q4)``: hip at ``(x, z)``, torso up at ``pitch``, left
  thigh ``pitch+q1`` down, left shank ``pitch+q1+q2`` down, right thigh ``pitch+q3``, right shank
  ``pitch+q3+q4``.

Parameters default to Table 2 of the paper with the COM at mid-length (the URDF's stated assumption),
typed in here directly rather than read from the URDF.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GRAVITY_MPS2 = 9.81


@dataclass(frozen=True)
class Link:
    """Planar parameters of one link.

    Attributes:
        mass: mass [kg].
        length: joint-to-joint (or joint-to-foot) length [m].
        com: distance of the COM from the proximal joint of the floating model (hip for the thigh,
            knee for the shank, hip for the torso) [m].
        inertia: in-plane inertia about the COM [kg m^2].
    """

    mass: float
    length: float
    com: float
    inertia: float


@dataclass(frozen=True)
class Params:
    """Planar parameters of CRANE (Table 2; COM at mid-length)."""

    torso: Link = field(default_factory=lambda: Link(5.580, 0.257, 0.257 / 2.0, 0.043320))
    thigh: Link = field(default_factory=lambda: Link(0.548, 0.401, 0.401 / 2.0, 0.000680))
    shank: Link = field(default_factory=lambda: Link(0.813, 0.300, 0.300 / 2.0, 0.000034))
    gravity: float = GRAVITY_MPS2

    @property
    def total_mass(self) -> float:
        """Total mass [kg]."""
        return self.torso.mass + 2.0 * (self.thigh.mass + self.shank.mass)


TABLE2 = Params()


@dataclass(frozen=True)
class Point:
    """A point ``p(q) = linear @ q + sum_k weights[k] u(theta_k)`` of the chain.

    Attributes:
        linear: (2, n) constant linear part (x row, z row).
        weights: (K,) signed distances along each absolute link direction u(theta_k) [m].
    """

    linear: np.ndarray
    weights: np.ndarray


@dataclass(frozen=True)
class Body:
    """A rigid link: its COM point, mass, inertia about the COM and which absolute angle it turns with."""

    name: str
    com: Point
    mass: float
    inertia: float
    angle: int


def _u(theta: np.ndarray) -> np.ndarray:
    """(2, K) unit directions (sin, cos) of the absolute angles."""
    return np.array([np.sin(theta), np.cos(theta)])


def _du(theta: np.ndarray) -> np.ndarray:
    """(2, K) derivatives d u / d theta = (cos, -sin)."""
    return np.array([np.cos(theta), -np.sin(theta)])


class PlanarChain:
    """A planar open chain with closed-form kinematics and Lagrangian dynamics.

    Args:
        angle_map: (K, n) matrix A with absolute link angles theta = A q.
        bodies: the rigid links.
        points: extra named points (joints, feet) for forward kinematics.
        gravity: gravitational acceleration along -z [m/s^2].
    """

    def __init__(
        self,
        angle_map: np.ndarray,
        bodies: list[Body],
        points: dict[str, Point],
        gravity: float = GRAVITY_MPS2,
    ) -> None:
        self.A = np.asarray(angle_map, dtype=float)
        self.bodies = bodies
        self.points = points
        self.gravity = gravity
        self.n = self.A.shape[1]

    # --- kinematics -------------------------------------------------------------------------------
    def position(self, point: Point, q: np.ndarray) -> np.ndarray:
        """(2,) position (x, z) of a point [m]."""
        return point.linear @ q + _u(self.A @ q) @ point.weights

    def jacobian(self, point: Point, q: np.ndarray) -> np.ndarray:
        """(2, n) Jacobian d p / d q."""
        return point.linear + (_du(self.A @ q) * point.weights) @ self.A

    def jacobian_derivative(self, point: Point, q: np.ndarray) -> np.ndarray:
        """(n, 2, n) array H with H[r] = d J / d q_r (u'' = -u)."""
        minus_u_w = -_u(self.A @ q) * point.weights  # (2, K)
        return np.einsum("xk,kj,kr->rxj", minus_u_w, self.A, self.A)

    def frame(self, name: str, q: np.ndarray) -> np.ndarray:
        """(2,) position of a named point [m]."""
        return self.position(self.points[name], q)

    def body_com(self, name: str, q: np.ndarray) -> np.ndarray:
        """(2,) COM of a named body [m]."""
        return self.position(next(b for b in self.bodies if b.name == name).com, q)

    def center_of_mass(self, q: np.ndarray) -> np.ndarray:
        """(2,) whole-body COM (x, z) [m]."""
        total = sum(b.mass for b in self.bodies)
        return sum(b.mass * self.position(b.com, q) for b in self.bodies) / total

    @property
    def total_mass(self) -> float:
        """Total mass [kg]."""
        return float(sum(b.mass for b in self.bodies))

    # --- dynamics ---------------------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """(n, n) M(q) = sum m J^T J + I A_k^T A_k."""
        M = np.zeros((self.n, self.n))
        for b in self.bodies:
            J = self.jacobian(b.com, q)
            a = self.A[b.angle]
            M += b.mass * J.T @ J + b.inertia * np.outer(a, a)
        return M

    def mass_matrix_derivative(self, q: np.ndarray) -> np.ndarray:
        """(n, n, n) array dM with dM[i, j, r] = d M_ij / d q_r (closed form)."""
        dM = np.zeros((self.n, self.n, self.n))
        for b in self.bodies:
            J = self.jacobian(b.com, q)
            H = self.jacobian_derivative(b.com, q)
            JtH = np.einsum("xi,rxj->ijr", J, H)
            dM += b.mass * (JtH + JtH.transpose(1, 0, 2))
        return dM

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """T = v^T M v / 2 [J]."""
        return 0.5 * float(v @ self.mass_matrix(q) @ v)

    def potential_energy(self, q: np.ndarray) -> float:
        """V = sum m g z [J] (zero at z = 0)."""
        return float(sum(b.mass * self.gravity * self.position(b.com, q)[1] for b in self.bodies))

    def gravity_vector(self, q: np.ndarray) -> np.ndarray:
        """(n,) G = dV/dq = sum m g J_z^T."""
        return sum(b.mass * self.gravity * self.jacobian(b.com, q)[1] for b in self.bodies)

    def christoffel(self, q: np.ndarray) -> np.ndarray:
        """(n, n, n) Christoffel symbols of the first kind Gamma[i, j, k]."""
        dM = self.mass_matrix_derivative(q)  # dM[i, j, k] = dM_ij / dq_k
        return 0.5 * (dM + np.einsum("ikj->ijk", dM) - np.einsum("jki->ijk", dM))

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(n, n) C with C_ij = sum_k Gamma_ijk v_k (so that M_dot - 2 C is skew)."""
        return self.christoffel(q) @ v

    def coriolis_vector(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(n,) C(q, v) v."""
        return self.coriolis_matrix(q, v) @ v

    def coriolis_vector_direct(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(n,) the same C v from Newton-Euler form sum m J^T (J_dot v), a second route to it."""
        out = np.zeros(self.n)
        for b in self.bodies:
            J = self.jacobian(b.com, q)
            Jdot = np.einsum("rxj,r->xj", self.jacobian_derivative(b.com, q), v)
            out += b.mass * J.T @ (Jdot @ v)
        return out


def _pt(n: int, weights: list[float], linear: np.ndarray | None = None) -> Point:
    lin = np.zeros((2, n)) if linear is None else linear
    return Point(linear=lin, weights=np.asarray(weights, dtype=float))


def pinned_chain(p: Params = TABLE2) -> PlanarChain:
    """The 5-DoF stance-rooted chain, stance foot at the origin, ``qp = (a, b, c, d, e)``.

    Absolute angles (index k): 0 stance shank ``a`` (up), 1 stance thigh ``a+b`` (up), 2 torso ``a+b+c``
    (up), 3 swing thigh ``a+b+c+d`` (down), 4 swing shank ``a+b+c+d+e`` (down).
    """
    n = 5
    A = np.tril(np.ones((5, 5)))
    sh, th, to = p.shank, p.thigh, p.torso
    knee = [sh.length, 0, 0, 0, 0]
    hip = [sh.length, th.length, 0, 0, 0]
    swing_knee = [sh.length, th.length, 0, -th.length, 0]
    bodies = [
        # The stance shank's COM sits sh.com below the knee, i.e. (length - com) above the foot.
        Body("stance_shank", _pt(n, [sh.length - sh.com, 0, 0, 0, 0]), sh.mass, sh.inertia, 0),
        Body("stance_thigh", _pt(n, [sh.length, th.length - th.com, 0, 0, 0]), th.mass, th.inertia, 1),
        Body("torso", _pt(n, [sh.length, th.length, to.com, 0, 0]), to.mass, to.inertia, 2),
        Body("swing_thigh", _pt(n, [sh.length, th.length, 0, -th.com, 0]), th.mass, th.inertia, 3),
        Body("swing_shank", _pt(n, [sh.length, th.length, 0, -th.length, -sh.com]), sh.mass, sh.inertia, 4),
    ]
    points = {
        "stance_foot": _pt(n, [0, 0, 0, 0, 0]),
        "stance_knee": _pt(n, knee),
        "hip": _pt(n, hip),
        "torso_top": _pt(n, [sh.length, th.length, to.length, 0, 0]),
        "swing_knee": _pt(n, swing_knee),
        "swing_foot": _pt(n, [sh.length, th.length, 0, -th.length, -sh.length]),
    }
    return PlanarChain(A, bodies, points, p.gravity)


def floating_chain(p: Params = TABLE2) -> PlanarChain:
    """The 7-DoF floating chain, ``q = (x, z, pitch, q1, q2, q3, q4)``, hip at ``(x, z)``.

    Absolute angles (index k): 0 torso ``pitch`` (up), 1 left thigh ``pitch+q1`` (down), 2 left shank
    ``pitch+q1+q2`` (down), 3 right thigh ``pitch+q3`` (down), 4 right shank ``pitch+q3+q4`` (down).
    """
    n = 7
    A = np.array(
        [
            [0, 0, 1, 0, 0, 0, 0],
            [0, 0, 1, 1, 0, 0, 0],
            [0, 0, 1, 1, 1, 0, 0],
            [0, 0, 1, 0, 0, 1, 0],
            [0, 0, 1, 0, 0, 1, 1],
        ],
        dtype=float,
    )
    base = np.zeros((2, n))
    base[0, 0] = base[1, 1] = 1.0
    sh, th, to = p.shank, p.thigh, p.torso

    def pt(weights: list[float]) -> Point:
        return _pt(n, weights, base)

    bodies = [
        Body("torso", pt([to.com, 0, 0, 0, 0]), to.mass, to.inertia, 0),
        Body("left_thigh", pt([0, -th.com, 0, 0, 0]), th.mass, th.inertia, 1),
        Body("left_shank", pt([0, -th.length, -sh.com, 0, 0]), sh.mass, sh.inertia, 2),
        Body("right_thigh", pt([0, 0, 0, -th.com, 0]), th.mass, th.inertia, 3),
        Body("right_shank", pt([0, 0, 0, -th.length, -sh.com]), sh.mass, sh.inertia, 4),
    ]
    points = {
        "hip": pt([0, 0, 0, 0, 0]),
        "left_knee": pt([0, -th.length, 0, 0, 0]),
        "left_foot": pt([0, -th.length, -sh.length, 0, 0]),
        "right_knee": pt([0, 0, 0, -th.length, 0]),
        "right_foot": pt([0, 0, 0, -th.length, -sh.length]),
    }
    return PlanarChain(A, bodies, points, p.gravity)


def pinned_to_floating(
    qp: np.ndarray,
    vp: np.ndarray,
    stance: str = "left",
    foot: tuple[float, float] = (0.0, 0.0),
    p: Params = TABLE2,
) -> tuple[np.ndarray, np.ndarray]:
    """Map a pinned state to floating coordinates by hand.

    The stance thigh pointing up at ``a+b`` is the same line as a thigh hanging down from the hip at
    absolute angle ``a+b``; so ``pitch = a+b+c``, stance hip ``= (a+b) - pitch = -c``, stance knee
    ``= a - (a+b) = -b``, swing hip ``d``, swing knee ``e``; the hip is at
    ``foot + l_sh u(a) + l_th u(a+b)``.

    Args:
        qp: (5,) pinned configuration (a, b, c, d, e).
        vp: (5,) pinned velocity.
        stance: which leg stands, "left" or "right".
        foot: (x, z) of the stance foot [m].
        p: parameters (lengths).

    Returns:
        (q, v), each (7,): floating configuration and velocity.
    """
    a, b, c, d, e = qp
    da, db, dc, dd, de = vp
    l_sh, l_th = p.shank.length, p.thigh.length
    x = foot[0] + l_sh * np.sin(a) + l_th * np.sin(a + b)
    z = foot[1] + l_sh * np.cos(a) + l_th * np.cos(a + b)
    dx = l_sh * np.cos(a) * da + l_th * np.cos(a + b) * (da + db)
    dz = -l_sh * np.sin(a) * da - l_th * np.sin(a + b) * (da + db)
    stance_joints, stance_rates = (-c, -b), (-dc, -db)
    swing_joints, swing_rates = (d, e), (dd, de)
    if stance == "left":
        joints, rates = stance_joints + swing_joints, stance_rates + swing_rates
    elif stance == "right":
        joints, rates = swing_joints + stance_joints, swing_rates + stance_rates
    else:
        raise ValueError(f"stance must be 'left' or 'right', got {stance!r}")
    q = np.array([x, z, a + b + c, *joints])
    v = np.array([dx, dz, da + db + dc, *rates])
    return q, v
