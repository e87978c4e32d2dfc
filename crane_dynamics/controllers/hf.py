r"""The human-simulated fuzzy (HF) joint controller of the paper's Table 1, with a fast exact evaluation.

Control law (per joint, paper Table 1)
======================================

With the tracking error :math:`e = q_{ref} - q` [rad] and its rate :math:`\dot e = \dot q_{ref} - \dot q`
[rad/s]:

.. math::

    \tau = \begin{cases}
        K_p e + K_d \dot e & |e| \ge e_1 \quad(\phi_1, \phi_3:\ \text{PD}) \\
        F(e, \dot e)       & |e| <  e_1 \quad(\phi_2:\ \text{fuzzy})
    \end{cases}
    \qquad \tau \leftarrow \operatorname{clip}(\tau, -\tau_{max}, \tau_{max}) \ [\mathrm{N\,m}].

The paper that defined HF (Liu et al., ICAE 30(2), 2023) is not available, so the fuzzy law ``F`` below
is this module's own design (DESIGN.md §8).

Fuzzy system
------------

A zero-order Sugeno system with two inputs:

* ``e`` on the universe :math:`[-e_1, e_1]`, five triangular sets NB, NS, ZE, PS, PB peaking at
  :math:`x e_1` with :math:`x \in \{-1, -\tfrac12, 0, \tfrac12, 1\}`;
* ``ė`` on :math:`[-\dot e_r, \dot e_r]` (``de_range``), five sets peaking at :math:`y \dot e_r`,
  :math:`y \in \{-1, -\tfrac12, 0, \tfrac12, 1\}`.

Neighbouring triangles cross at 0.5 and the end sets are shoulders, so the memberships of each input sum to
one (a partition of unity). With product AND and weighted-average defuzzification the output is

.. math::

    F(e, \dot e) = \sum_{i,j} \mu_i(e)\,\nu_j(\dot e)\, c_{ij},

which is exactly the piecewise-**bilinear** interpolation of the 5 x 5 rule table :math:`c_{ij}` [N m]
(DESIGN.md §8). Every rule consequent is written as a *scheduled PD*:

.. math::

    c_{ij} = \alpha_{ij} K_p\, x_i e_1 + \beta_{ij} K_d\, y_j \dot e_r ,

so the table reads as "which stiffness factor :math:`\alpha` and damping factor :math:`\beta` apply in
this linguistic situation". The rules (rows: ``e``; columns: ``ė``; C = converging, i.e. ``e`` and ``ė``
of opposite sign so the error is shrinking; D = diverging, same sign, the error is growing):

==========  ==============================  ==============================  ======================
e \\ ė        NB, NS                          ZE                              PS, PB
==========  ==============================  ==============================  ======================
NB          PD (α = β = 1)                  PD                              PD
NS          D: α = ``diverging_gain``       α = ``hold_gain``               C: α = ``converging_gain``,
                                                                              β = ``converging_damping``
ZE          β = ``zero_damping``            τ = 0 (equilibrium)             β = ``zero_damping``
PS          C: α = ``converging_gain``,     α = ``hold_gain``               D: α = ``diverging_gain``
            β = ``converging_damping``
PB          PD                              PD                              PD
==========  ==============================  ==============================  ======================

(β = 1 and α = 1 wherever not stated.) What each rule does and why:

* **Edge rows NB/PB = PD.** At :math:`|e| = e_1` every consequent equals :math:`K_p e + K_d\dot e`, and a
  bilinear interpolant is linear in ``ė`` along that edge, so :math:`F(\pm e_1, \dot e)` equals the PD
  law *exactly* for every ``ė``: the switch at :math:`|e| = e_1` is continuous (and Lipschitz). Removing the
  mode-switching chatter of human-simulated intelligent control is HF's stated purpose.
* **ZE/ZE: τ = 0.** The equilibrium stays an equilibrium; the law is odd,
  :math:`F(-e, -\dot e) = -F(e, \dot e)`, so left/right and flexion/extension behave alike.
* **NS/PS with ė ZE: stiffen** (``hold_gain`` > 1, the HSIC "hold" mode). Near the reference the local
  stiffness is :math:`\alpha_h K_p` instead of :math:`K_p`, so a steady load (gravity on a stance joint)
  leaves a smaller residual error, the stateless counterpart of an integral term; the outer half of the band
  is correspondingly softer (slope :math:`(2-\alpha_h)K_p`) so the torque at the switch is unchanged.
* **NS/PS diverging: stiffen more** (``diverging_gain``). The error is growing (an impact or a reference
  jump pushing the joint away): push back harder before it reaches the PD band.
* **NS/PS converging: plain stiffness, extra damping** (``converging_gain``, ``converging_damping``). The
  error is already shrinking; extra damping brakes the approach so the stiffened centre does not cause
  overshoot and ringing.
* **ZE with ė ≠ 0: damping only** (``zero_damping``). Passing through the reference, only the rate matters.

Outside the ``ė`` universe (:math:`|\dot e| > \dot e_r`) the fuzzy output is extended linearly with slope
:math:`K_d` (the edge columns continue as PD in ``ė``). Together with the PD outside the band, the whole law
is one branch-free expression,

.. math::

    \tau = F(\bar e, \bar{\dot e}) + K_p (e - \bar e) + K_d (\dot e - \bar{\dot e}),

where the bars are the inputs clipped to the fuzzy universes. Outside the band it reduces to PD exactly
(up to rounding), inside it is the fuzzy law, and it is continuous everywhere.

Rule factors are validated to :math:`0 \le \alpha \le 2` (so the stiffness of both halves of the band stays
non-negative and the torque is non-decreasing in ``e`` at ``ė = 0``) and :math:`\beta \ge 0`; keeping
``converging_gain <= hold_gain <= diverging_gain`` also keeps it non-decreasing in ``ė``.

Defaults and tuning
-------------------

``kp = 150 N m/rad`` and ``kd = 8 N m s/rad`` (the PD it replaces), ``e1 = 0.1 rad`` (5.7°: the band
covers the errors of normal tracking, larger errors get plain PD), ``de_range = 2 rad/s``,
``hold_gain = 1.6``, ``diverging_gain = 1.8``, ``converging_gain = 1.0``, ``converging_damping = 1.5``,
``zero_damping = 1.0``, ``torque_limits_nm = 50`` (the URDF effort limit). The factors were picked by a
seeded search over single-joint models of CRANE's swing knee, swing hip, stance hip (torso as an inverted
pendulum) and a loaded stance knee, tracking walking-like references with reference jumps and impact
velocity jumps at 1 kHz, minimising mean |e| without raising peak torque or torque variation over the PD
baseline. Every parameter accepts a scalar or a per-joint (4,) array.

Fast evaluation
---------------

:meth:`HFController.torque` evaluates all four joints at once with preallocated numpy buffers: the inputs
are mapped to grid coordinates, clipped, split into cell index and fraction, and the precomputed bilinear
coefficients of each cell (:math:`c_0 + c_1 f_e + c_2 f_{\dot e} + c_3 f_e f_{\dot e}`) are gathered with
one ``np.take``. No fuzzification is done at run time; the tests check the result against
scikit-fuzzy memberships with explicit Sugeno inference.

Example::

    hf = HFController.default_config()                      # or HFController(HFConfig(kp=200.0, e1=0.08))
    tau = hf.torque(q, v, q_ref, v_ref)                     # (4,) [N m]
    tau_grid = hf.evaluate(e_grid, de_grid)                 # any (..., 4) error arrays, same law
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from crane_dynamics.controllers.base import JointController

N_JOINTS = 4
#: Peaks of the five triangular sets NB, NS, ZE, PS, PB, in units of the universe half-width.
LEVELS: np.ndarray = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
LEVEL_NAMES: tuple[str, ...] = ("NB", "NS", "ZE", "PS", "PB")


def _per_joint(value: float | np.ndarray, name: str, *, positive: bool = False) -> np.ndarray:
    """Broadcast ``value`` to shape (4,) and validate it (finite, >= 0, or > 0 with ``positive``)."""
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (N_JOINTS,)).copy()
    except ValueError as err:
        raise ValueError(f"{name} must be a scalar or have shape (4,), got {np.shape(value)}") from err
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite for each of the 4 joints, got {arr}")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0 for each of the 4 joints, got {arr}")
    if np.any(arr < 0):
        raise ValueError(f"{name} must be >= 0 for each of the 4 joints, got {arr}")
    return arr


@dataclass(frozen=True)
class HFConfig:
    """Parameters of the HF controller; each accepts a scalar or a per-joint (4,) array.

    Attributes:
        kp: PD stiffness :math:`K_p` [N m/rad], used for :math:`|e| \\ge e_1` and at the band edge.
        kd: PD damping :math:`K_d` [N m s/rad].
        e1: switching threshold :math:`e_1` [rad], > 0: fuzzy control for :math:`|e| < e_1`.
        de_range: half-width :math:`\\dot e_r` [rad/s], > 0, of the error-rate universe; beyond it the fuzzy
            output continues linearly with slope :math:`K_d`.
        hold_gain: stiffness factor α [-] in [0, 2] for e NS/PS with ė ZE (stiffening near the reference).
        diverging_gain: stiffness factor α [-] in [0, 2] for e NS/PS with ė of the same sign (error growing).
        converging_gain: stiffness factor α [-] in [0, 2] for e NS/PS with ė of opposite sign (error
            shrinking).
        converging_damping: damping factor β [-], >= 0, for e NS/PS with ė of opposite sign.
        zero_damping: damping factor β [-], >= 0, for e ZE.
        torque_limits_nm: symmetric saturation :math:`\\tau_{max}` [N m], > 0.
    """

    kp: float | np.ndarray = 150.0
    kd: float | np.ndarray = 8.0
    e1: float | np.ndarray = 0.1
    de_range: float | np.ndarray = 2.0
    hold_gain: float | np.ndarray = 1.6
    diverging_gain: float | np.ndarray = 1.8
    converging_gain: float | np.ndarray = 1.0
    converging_damping: float | np.ndarray = 1.5
    zero_damping: float | np.ndarray = 1.0
    torque_limits_nm: float | np.ndarray = 50.0

    def __post_init__(self) -> None:
        positive = {"e1", "de_range", "torque_limits_nm"}
        for f in fields(self):
            arr = _per_joint(getattr(self, f.name), f.name, positive=f.name in positive)
            if f.name.endswith("_gain") and np.any(arr > 2.0):
                raise ValueError(f"{f.name} must be in [0, 2] for each of the 4 joints, got {arr}")
            object.__setattr__(self, f.name, arr)

    def rule_table(self) -> np.ndarray:
        """Rule consequents :math:`c_{ij}` [N m], shape (4, 5, 5): joint, e level (NB..PB), ė level (NB..PB).

        :math:`c_{ij} = \\alpha_{ij} K_p x_i e_1 + \\beta_{ij} K_d y_j \\dot e_r` (module docstring).
        """
        x = LEVELS[:, None]
        y = LEVELS[None, :]
        table = np.empty((N_JOINTS, LEVELS.size, LEVELS.size))
        for j in range(N_JOINTS):
            alpha = np.ones((LEVELS.size, LEVELS.size))
            beta = np.ones((LEVELS.size, LEVELS.size))
            inner = np.abs(x) == 0.5
            same = np.sign(x) * np.sign(y) > 0
            opposite = np.sign(x) * np.sign(y) < 0
            alpha = np.where(inner & (y == 0), self.hold_gain[j], alpha)
            alpha = np.where(inner & same, self.diverging_gain[j], alpha)
            alpha = np.where(inner & opposite, self.converging_gain[j], alpha)
            beta = np.where(inner & opposite, self.converging_damping[j], beta)
            beta = np.where((x == 0) & np.ones_like(y, dtype=bool), self.zero_damping[j], beta)
            table[j] = (
                alpha * self.kp[j] * x * self.e1[j] + beta * self.kd[j] * y * self.de_range[j]
            )
        return table

    def e_breakpoints(self) -> np.ndarray:
        """Peaks of the e sets [rad], shape (4, 5)."""
        return self.e1[:, None] * LEVELS[None, :]

    def de_breakpoints(self) -> np.ndarray:
        """Peaks of the ė sets [rad/s], shape (4, 5)."""
        return self.de_range[:, None] * LEVELS[None, :]


def _floats(x: object) -> list[float]:
    """A (4,) array-like as a list of Python floats (fast for numpy arrays)."""
    if type(x) is np.ndarray and x.dtype == np.float64:
        return x.tolist()
    return np.asarray(x, dtype=float).tolist()


def bilinear_cell_coefficients(table: np.ndarray) -> np.ndarray:
    """Per-cell coefficients of the bilinear interpolant of a rule table.

    Args:
        table: node values, shape (..., n, m).

    Returns:
        Shape (..., n - 1, m - 1, 4): ``(c0, c1, c2, c3)`` such that inside cell ``(a, b)`` with fractions
        ``fu, fv`` in [0, 1] the value is ``c0 + c1 fu + c2 fv + c3 fu fv``.
    """
    t00 = table[..., :-1, :-1]
    t10 = table[..., 1:, :-1]
    t01 = table[..., :-1, 1:]
    t11 = table[..., 1:, 1:]
    return np.stack([t00, t10 - t00, t01 - t00, t11 - t10 - t01 + t00], axis=-1)


@dataclass
class HFController(JointController):
    """Human-simulated fuzzy joint controller (paper Table 1; design in the module docstring).

    Attributes:
        config: the :class:`HFConfig` (validated, per-joint arrays).
        torque_limits_nm: symmetric saturation [N m], shape (4,), taken from ``config``.
    """

    config: HFConfig = field(default_factory=HFConfig)
    torque_limits_nm: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.config, HFConfig):
            raise ValueError(f"config must be an HFConfig, got {type(self.config).__name__}")
        cfg = self.config
        self.torque_limits_nm = cfg.torque_limits_nm.copy()
        self.rule_table: np.ndarray = cfg.rule_table()
        n = LEVELS.size
        half = (n - 1) / 2.0
        # Grid coordinates u = z * scale + offset in [0, n - 1]; z = (e (4), ė (4)).
        self._scale = np.concatenate([half / cfg.e1, half / cfg.de_range])
        self._offset = np.full(2 * N_JOINTS, half)
        self._top = float(n - 1)
        self._last_cell = np.full(2 * N_JOINTS, n - 2, dtype=np.intp)
        # Linear continuation outside the universes, per grid unit: K / scale [N m per grid unit].
        self._slope = np.concatenate([cfg.kp, cfg.kd]) / self._scale
        self._coef = bilinear_cell_coefficients(self.rule_table).reshape(-1, 4).copy()
        self._cell_base = np.arange(N_JOINTS, dtype=np.intp) * (n - 1) * (n - 1)
        self._cells_per_row = n - 1
        self._neg_limits = -self.torque_limits_nm
        # Preallocated work buffers for the 1 kHz fast path.
        self._z = np.empty(2 * N_JOINTS)
        self._u = np.empty(2 * N_JOINTS)
        self._uc = np.empty(2 * N_JOINTS)
        self._r = np.empty(2 * N_JOINTS)
        self._idx = np.empty(2 * N_JOINTS, dtype=np.intp)
        self._flat = np.empty(N_JOINTS, dtype=np.intp)
        self._c = np.empty((N_JOINTS, 4))
        self._tau = np.empty(N_JOINTS)
        self._tmp = np.empty(N_JOINTS)
        self._zeros = np.zeros(2 * N_JOINTS)
        # Python-float copies for the scalar fast path (the grid is 5 x 5, so the offset is 2 and the
        # last cell index 3, hard-coded there).
        self._coef_rows = [tuple(row) for row in self._coef.tolist()]
        self._joint_params = [
            (
                float(self._scale[j]),
                float(self._scale[N_JOINTS + j]),
                float(self._slope[j]),
                float(self._slope[N_JOINTS + j]),
                float(self.torque_limits_nm[j]),
                int(self._cell_base[j]),
            )
            for j in range(N_JOINTS)
        ]

    @classmethod
    def default_config(cls, **overrides: float | np.ndarray) -> HFController:
        """HF controller with the documented defaults, any :class:`HFConfig` field overridden by keyword."""
        return cls(HFConfig(**overrides))

    @property
    def kp(self) -> np.ndarray:
        """PD stiffness [N m/rad], shape (4,)."""
        return self.config.kp

    @property
    def kd(self) -> np.ndarray:
        """PD damping [N m s/rad], shape (4,)."""
        return self.config.kd

    @property
    def e1(self) -> np.ndarray:
        """Switching thresholds [rad], shape (4,)."""
        return self.config.e1

    def torque(self, q_rad, v_radps, q_ref_rad, v_ref_radps):  # type: ignore[override]
        """Joint torques [N m], shape (4,): the HF law on ``e = q_ref - q`` [rad], ``ė = v_ref - v`` [rad/s].

        This is the 1 kHz fast path. For four joints, per-call numpy overhead (about 1 µs per ufunc on
        small arrays) dominates, so the bilinear lookup runs on Python floats over precomputed per-cell
        coefficients (measured faster than both :meth:`torque_numpy` and the PD controller's
        ``np.clip``); the result is identical to :meth:`evaluate` to rounding.

        Args:
            q_rad: joint positions [rad], shape (4,).
            v_radps: joint velocities [rad/s], shape (4,).
            q_ref_rad: reference positions [rad], shape (4,).
            v_ref_radps: reference velocities [rad/s], shape (4,).

        Returns:
            A new (4,) array of saturated torques [N m].

        Raises:
            ValueError: if any input is NaN or infinite, or not of length 4.
        """
        coef = self._coef_rows
        out = []
        try:
            rows = zip(
                self._joint_params,
                _floats(q_rad),
                _floats(v_radps),
                _floats(q_ref_rad),
                _floats(v_ref_radps),
                strict=True,
            )
            for (se, sd, ke, kd, tmax, base), q, v, qr, vr in rows:
                u = (qr - q) * se + 2.0  # grid coordinate of e in [0, 4] inside the universe
                w = (vr - v) * sd + 2.0  # grid coordinate of de
                if u - u != 0.0 or w - w != 0.0:  # NaN or inf (x - x is 0 only for finite x)
                    raise ValueError(
                        f"non-finite joint state or reference: q={q}, v={v}, q_ref={qr}, v_ref={vr}"
                    )
                uc = 0.0 if u < 0.0 else (4.0 if u > 4.0 else u)
                wc = 0.0 if w < 0.0 else (4.0 if w > 4.0 else w)
                i = int(uc)
                k = int(wc)
                if i > 3:
                    i = 3
                if k > 3:
                    k = 3
                fu = uc - i
                fw = wc - k
                c0, c1, c2, c3 = coef[base + 4 * i + k]
                t = c0 + c1 * fu + fw * (c2 + c3 * fu) + ke * (u - uc) + kd * (w - wc)
                out.append(tmax if t > tmax else (-tmax if t < -tmax else t))
        except ValueError as err:
            if "zip()" in str(err):
                raise ValueError(f"joint arrays must have length 4: {err}") from err
            raise
        return np.array(out)

    def torque_numpy(self, q_rad, v_radps, q_ref_rad, v_ref_radps) -> np.ndarray:
        """The same law as :meth:`torque`, as ~30 numpy ufunc calls on preallocated (8,) buffers.

        Kept as the vectorised reference implementation and for the benchmark; slower than
        :meth:`torque` for four joints.
        """
        z = self._z
        np.subtract(q_ref_rad, q_rad, out=z[:N_JOINTS])
        np.subtract(v_ref_radps, v_radps, out=z[N_JOINTS:])
        # 0 * x is 0 for finite x and NaN for NaN/inf: one cheap finiteness test for all eight inputs.
        if not np.dot(z, self._zeros) == 0.0:
            raise ValueError(f"non-finite joint state or reference: e = {z[:N_JOINTS]}, de = {z[N_JOINTS:]}")
        u, uc, r, idx = self._u, self._uc, self._r, self._idx
        np.multiply(z, self._scale, out=u)
        np.add(u, self._offset, out=u)
        np.minimum(u, self._top, out=uc)
        np.maximum(uc, 0.0, out=uc)
        # Linear continuation beyond the universes (PD outside |e| >= e1, K_d beyond de_range).
        np.subtract(u, uc, out=r)
        np.multiply(r, self._slope, out=r)
        np.copyto(idx, uc, casting="unsafe")  # uc >= 0, so truncation is floor
        np.minimum(idx, self._last_cell, out=idx)
        np.subtract(uc, idx, out=uc)  # uc now holds the in-cell fractions
        flat = self._flat
        np.multiply(idx[:N_JOINTS], self._cells_per_row, out=flat)
        np.add(flat, idx[N_JOINTS:], out=flat)
        np.add(flat, self._cell_base, out=flat)
        c = self._c
        np.take(self._coef, flat, axis=0, out=c, mode="clip")
        fe, fd = uc[:N_JOINTS], uc[N_JOINTS:]
        tau, tmp = self._tau, self._tmp
        np.multiply(fe, c[:, 3], out=tau)
        np.add(tau, c[:, 2], out=tau)
        np.multiply(tau, fd, out=tau)
        np.multiply(fe, c[:, 1], out=tmp)
        np.add(tau, tmp, out=tau)
        np.add(tau, c[:, 0], out=tau)
        np.add(tau, r[:N_JOINTS], out=tau)
        np.add(tau, r[N_JOINTS:], out=tau)
        np.minimum(tau, self.torque_limits_nm, out=tau)
        np.maximum(tau, self._neg_limits, out=tau)
        return tau.copy()

    def evaluate(self, e_rad: np.ndarray, de_radps: np.ndarray, *, saturate: bool = True) -> np.ndarray:
        """The same law on arrays of errors (vectorised, allocating; for analysis, plots and tests).

        Args:
            e_rad: position errors ``q_ref - q`` [rad], shape (..., 4).
            de_radps: rate errors ``v_ref - v`` [rad/s], broadcastable to ``e_rad``.
            saturate: clip to ``torque_limits_nm`` (default) or return the unsaturated law.

        Returns:
            Torques [N m], shape of the broadcast inputs.

        Raises:
            ValueError: if any input is NaN or infinite, or the last axis is not 4.
        """
        e, de = np.broadcast_arrays(np.asarray(e_rad, dtype=float), np.asarray(de_radps, dtype=float))
        if e.ndim == 0 or e.shape[-1] != N_JOINTS:
            raise ValueError(f"errors must have a last axis of length 4, got shape {e.shape}")
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(de))):
            raise ValueError("non-finite joint error")
        n = LEVELS.size
        z = np.stack([e, de], axis=-2)  # (..., 2, 4)
        scale = self._scale.reshape(2, N_JOINTS)
        u = z * scale + (n - 1) / 2.0
        uc = np.clip(u, 0.0, n - 1.0)
        rest = ((u - uc) * self._slope.reshape(2, N_JOINTS)).sum(axis=-2)
        idx = np.minimum(uc.astype(np.intp), n - 2)
        f = uc - idx
        flat = self._cell_base + idx[..., 0, :] * (n - 1) + idx[..., 1, :]
        c = self._coef[flat]  # (..., 4, 4)
        fe, fd = f[..., 0, :], f[..., 1, :]
        tau = c[..., 0] + c[..., 1] * fe + c[..., 2] * fd + c[..., 3] * fe * fd + rest
        if saturate:
            tau = np.clip(tau, -self.torque_limits_nm, self.torque_limits_nm)
        return tau

    def describe_rules(self, joint: int = 0) -> str:
        """The rule table of one joint as text: consequent torque [N m] per (e set, ė set)."""
        if not 0 <= joint < N_JOINTS:
            raise ValueError(f"joint must be in 0..3, got {joint}")
        head = "e \\ de".ljust(8) + "".join(name.rjust(9) for name in LEVEL_NAMES)
        rows = [head]
        for i, name in enumerate(LEVEL_NAMES):
            rows.append(name.ljust(8) + "".join(f"{v:9.3f}" for v in self.rule_table[joint, i]))
        return "\n".join(rows)
