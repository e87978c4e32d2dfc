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
is this module's own design.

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
Every rule consequent is written as a *scheduled PD*:

.. math::

    c_{ij} = \alpha_{ij} K_p\, x_i e_1 + \beta_{ij} K_d\, y_j \dot e_r ,

so the table reads as "which stiffness factor :math:`\alpha` and damping factor :math:`\beta` apply in
this linguistic situation". The rules (rows: ``e``; columns: ``ė``; C = converging, i.e. ``e`` and ``ė``
of opposite sign so the error is shrinking; D = diverging, same sign, the error is growing):

.. code-block:: text

    e / ė   NB, NS                        ZE                    PS, PB
    NB      PD (α = β = 1)                PD                    PD
    NS      D: α = diverging_gain         α = hold_gain         C: α = converging_gain, β = converging_damping
    ZE      β = zero_damping              τ = 0 (equilibrium)   β = zero_damping
    PS      C: α = converging_gain,       α = hold_gain         D: α = diverging_gain
               β = converging_damping
    PB      PD                            PD                    PD

(β = 1 and α = 1 wherever not stated.) Default consequents [N m] (:meth:`HFController.describe_rules`),
hips (q1, q3) and knees (q2, q4):

.. code-block:: text

    hip     NB       NS       ZE       PS       PB       knee    NB      NS      ZE      PS      PB
    NB   -31.000  -23.000  -15.000   -7.000    1.000     NB   -10.00   -8.00   -6.00   -4.00   -2.00
    NS   -29.125  -21.125  -13.125   -5.125    1.000     NS    -9.25   -7.25   -5.25   -3.25   -2.00
    ZE   -16.000   -8.000    0.000    8.000   16.000     ZE    -4.00   -2.00    0.00    2.00    4.00
    PS    -1.000    5.125   13.125   21.125   29.125     PS     2.00    3.25    5.25    7.25    9.25
    PB    -1.000    7.000   15.000   23.000   31.000     PB     2.00    4.00    6.00    8.00   10.00

What each rule does and why:

* **Edge rows NB/PB = PD.** At :math:`|e| = e_1` every consequent equals :math:`K_p e + K_d\dot e`, and a
  bilinear interpolant is linear in ``ė`` along that edge, so :math:`F(\pm e_1, \dot e)` equals the PD
  law *exactly* for every ``ė``: the switch at :math:`|e| = e_1` is continuous (and Lipschitz). Removing the
  mode-switching chatter of human-simulated intelligent control is HF's stated purpose.
* **ZE/ZE: τ = 0.** The equilibrium stays an equilibrium; the law is odd,
  :math:`F(-e, -\dot e) = -F(e, \dot e)`, so flexion and extension errors are treated alike.
* **NS/PS with ė ZE or diverging (e, ė of the same sign, the error growing): stiffen**
  (``hold_gain`` = ``diverging_gain`` = 1.75, the HSIC "hold" mode). Near the reference the local stiffness
  is :math:`1.75 K_p` instead of :math:`K_p`, so a steady or slowly varying load (gravity-compensation
  error, contact forces) leaves about 1/1.75 of the PD residual error: the stateless counterpart of an
  integral term, with no wind-up across stance/swing swaps and impacts. The outer half of the band is
  correspondingly softer (slope :math:`0.25 K_p`), so the torque at the switch, and so the torque for large
  errors, is the PD's: more accuracy without more peak torque.
* **NS/PS converging (opposite signs, the error shrinking): less stiffening, relaxed damping**
  (``converging_gain`` = 1.5, ``converging_damping`` = auto). The stiff centre would otherwise pull the joint
  through the reference; a lower stiffness while approaching it limits overshoot. A stiffness that changes
  with the sign of ``ė`` adds :math:`(\alpha_h - \alpha_c) K_p e_1 / \dot e_r` to the slope
  :math:`\partial\tau/\partial\dot e`, i.e. extra *damping*, and at 1 kHz with a zero-order hold extra
  damping on the light knee chatters (the walking PD uses kd = 2 there for that reason). So by default the
  damping factor is relaxed by exactly that amount,
  :math:`\beta_c = 1 - (\alpha_h - \alpha_c) K_p e_1 / (K_d \dot e_r)` (0.77 hips, 0.625 knees), which keeps
  :math:`\partial\tau/\partial\dot e = K_d` in the converging cells: the softened gain is what removes the
  chatter a sign-scheduled rule base would create.
* **ZE with ė ≠ 0: PD damping** (``zero_damping`` = 1). Passing through the reference only the rate matters.

Note the defaults keep :math:`\partial\tau/\partial\dot e \le K_d` everywhere and make the law
non-decreasing in ``e`` and in ``ė`` (a restoring law; both tested). A ``diverging_gain`` above ``hold_gain``
re-introduces extra rate slope (more torque chatter for little accuracy in the walking runs).

Outside the ``ė`` universe (:math:`|\dot e| > \dot e_r`) the fuzzy output is extended linearly with slope
:math:`K_d` (the edge columns continue as PD in ``ė``). Together with the PD outside the band, the whole law
is one branch-free expression,

.. math::

    \tau = F(\bar e, \bar{\dot e}) + K_p (e - \bar e) + K_d (\dot e - \bar{\dot e}),

where the bars are the inputs clipped to the fuzzy universes. Outside the band it reduces to PD exactly
(up to rounding), inside it is the fuzzy law, and it is continuous everywhere.

Rule factors are validated to :math:`0 \le \alpha \le 2` (so the stiffness of both halves of the band stays
non-negative) and :math:`\beta \ge 0`.

Defaults and tuning
-------------------

``kp = (150, 60, 150, 60) N m/rad`` and ``kd = (8, 2, 8, 2) N m s/rad`` (q1..q4: the walking PD of
:func:`crane_dynamics.gait.default_walking_pd` that HF replaces; scalars give every joint the same),
``e1 = 0.1 rad`` (5.7°: the band covers the errors of normal tracking, larger errors get plain PD),
``de_range = 2 rad/s``, ``hold_gain = diverging_gain = 1.75``, ``converging_gain = 1.5``,
``converging_damping = None`` (auto, above), ``zero_damping = 1``, ``torque_limits_nm = 50`` (the URDF
effort limit). Every parameter accepts a scalar or a per-joint (4,) array; :meth:`HFController.default_config`
takes any of them as keyword overrides.

The defaults were tuned by a seeded random search on single-joint models built from the URDF and then
checked in the walking simulator; what they give on the walks is in the reproduction's report (the
stairs and stones tables, HF beside HFCDDPG).

Fast evaluation
---------------

No fuzzification happens at run time. The bilinear coefficients of every cell
(:math:`c_0 + c_1 f_e + c_2 f_{\dot e} + c_3 f_e f_{\dot e}`, :func:`bilinear_cell_coefficients`) are
precomputed; a call maps ``e`` and ``ė`` to grid coordinates, clips them, splits them into cell index and
fraction and evaluates one cell per joint. For four joints, numpy's fixed cost per ufunc call on a small
array dominates, so :meth:`HFController.torque` does this on Python floats: a call costs about what the
PD controller's does and much less than scikit-fuzzy's inference
(``tests/benchmarks/test_controller_benchmark.py`` measures both). :meth:`HFController.evaluate` is the
same law written readably on arrays of errors (for analysis and plots); the tests check the fast path
against it and both against scikit-fuzzy memberships with explicit Sugeno inference.

Example::

    hf = HFController.default_config()                      # or HFController(HFConfig(kp=200.0, e1=0.08))
    tau = hf.torque(q, v, q_ref, v_ref)                     # (4,) [N m]
    tau_grid = hf.evaluate(e_grid, de_grid)                 # any (..., 4) error arrays, same law
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from crane_dynamics.controllers.base import JointController
from crane_dynamics.kernels.control import hf_torque

N_JOINTS = 4
#: Peaks of the five triangular sets NB, NS, ZE, PS, PB, in units of the universe half-width.
LEVELS: np.ndarray = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
LEVEL_NAMES: tuple[str, ...] = ("NB", "NS", "ZE", "PS", "PB")
#: :meth:`HFController.kernel_table`'s entries, in the order of
#: :func:`~crane_dynamics.kernels.control.hf_torque`'s arguments.
_KERNEL_TABLE = ("scale_e", "scale_de", "slope_e", "slope_de", "limit_nm", "coef")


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


@dataclass(frozen=True, eq=False)
class HFConfig:
    r"""Parameters of the HF controller; each accepts a scalar or a per-joint (4,) array.

    Fields are stored as read-only (4,) arrays. Derive variants with ``dataclasses.replace(cfg, e1=0.05)``
    or :meth:`HFController.default_config` keywords.

    Attributes:
        kp: PD stiffness :math:`K_p` [N m/rad], used for :math:`|e| \ge e_1` and at the band edge.
        kd: PD damping :math:`K_d` [N m s/rad].
        e1: switching threshold :math:`e_1` [rad], > 0: fuzzy control for :math:`|e| < e_1`.
        de_range: half-width :math:`\dot e_r` [rad/s], > 0, of the error-rate universe; beyond it the fuzzy
            output continues linearly with slope :math:`K_d`.
        hold_gain: stiffness factor α [-] in [0, 2] for e NS/PS with ė ZE (stiffening near the reference).
        diverging_gain: stiffness factor α [-] in [0, 2] for e NS/PS with ė of the same sign (error growing).
        converging_gain: stiffness factor α [-] in [0, 2] for e NS/PS with ė of opposite sign (error
            shrinking).
        converging_damping: damping factor β [-], >= 0, for e NS/PS with ė of opposite sign; ``None``
            (default) sets :math:`\beta_c = \max(0, 1 - (\alpha_h - \alpha_c) K_p e_1 / (K_d \dot e_r))`,
            which keeps :math:`\partial\tau/\partial\dot e = K_d` in the converging cells.
        zero_damping: damping factor β [-], >= 0, for e ZE.
        torque_limits_nm: symmetric saturation :math:`\tau_{max}` [N m], > 0.
    """

    kp: float | np.ndarray = field(default_factory=lambda: np.array([150.0, 60.0, 150.0, 60.0]))
    kd: float | np.ndarray = field(default_factory=lambda: np.array([8.0, 2.0, 8.0, 2.0]))
    e1: float | np.ndarray = 0.1
    de_range: float | np.ndarray = 2.0
    hold_gain: float | np.ndarray = 1.75
    diverging_gain: float | np.ndarray = 1.75
    converging_gain: float | np.ndarray = 1.5
    converging_damping: float | np.ndarray | None = None
    zero_damping: float | np.ndarray = 1.0
    torque_limits_nm: float | np.ndarray = 50.0

    def __post_init__(self) -> None:
        positive = {"e1", "de_range", "torque_limits_nm"}
        for f in fields(self):
            if f.name == "converging_damping" and self.converging_damping is None:
                continue
            arr = _per_joint(getattr(self, f.name), f.name, positive=f.name in positive)
            if f.name.endswith("_gain") and np.any(arr > 2.0):
                raise ValueError(f"{f.name} must be in [0, 2] for each of the 4 joints, got {arr}")
            arr.setflags(write=False)
            object.__setattr__(self, f.name, arr)
        if self.converging_damping is None:
            # Auto: relax the damping exactly as much as the stiffness step hold -> converging adds to the
            # rate slope, so that d tau / d de = K_d in the converging cells (see the module docstring).
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(self.kd > 0, self.kp * self.e1 / (self.de_range * self.kd), 0.0)
            auto = np.maximum(1.0 - (self.hold_gain - self.converging_gain) * ratio, 0.0)
            auto.setflags(write=False)
            object.__setattr__(self, "converging_damping", auto)

    def rule_table(self) -> np.ndarray:
        """Rule consequents :math:`c_{ij}` [N m], shape (4, 5, 5): joint, e level (NB..PB), ė level (NB..PB).

        :math:`c_{ij} = \\alpha_{ij} K_p x_i e_1 + \\beta_{ij} K_d y_j \\dot e_r` (module docstring).
        """
        x = LEVELS[:, None]
        y = LEVELS[None, :]
        table = np.empty((N_JOINTS, LEVELS.size, LEVELS.size))
        inner = np.abs(x) == 0.5  # NS, PS rows
        same = np.sign(x) * np.sign(y) > 0  # diverging: the error is growing
        opposite = np.sign(x) * np.sign(y) < 0  # converging: the error is shrinking
        for j in range(N_JOINTS):
            alpha = np.ones((LEVELS.size, LEVELS.size))
            beta = np.ones((LEVELS.size, LEVELS.size))
            alpha = np.where(inner & (y == 0), self.hold_gain[j], alpha)
            alpha = np.where(inner & same, self.diverging_gain[j], alpha)
            alpha = np.where(inner & opposite, self.converging_gain[j], alpha)
            beta = np.where(inner & opposite, self.converging_damping[j], beta)
            beta = np.where((x == 0) & (y == y), self.zero_damping[j], beta)
            table[j] = alpha * self.kp[j] * x * self.e1[j] + beta * self.kd[j] * y * self.de_range[j]
        return table

    def e_breakpoints(self) -> np.ndarray:
        """Peaks of the e sets [rad], shape (4, 5)."""
        return self.e1[:, None] * LEVELS[None, :]

    def de_breakpoints(self) -> np.ndarray:
        """Peaks of the ė sets [rad/s], shape (4, 5)."""
        return self.de_range[:, None] * LEVELS[None, :]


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


@dataclass(eq=False)
class HFController(JointController):
    """Human-simulated fuzzy joint controller (paper Table 1; design in the module docstring).

    Attributes:
        config: the :class:`HFConfig` (validated, per-joint arrays).
        torque_limits_nm: symmetric saturation [N m], shape (4,), taken from ``config`` (read-only: the
            fast path caches it, so change limits by building a new controller from a new config).
        rule_table: the rule consequents [N m], shape (4, 5, 5), read-only (:meth:`HFConfig.rule_table`).
    """

    config: HFConfig = field(default_factory=HFConfig)
    torque_limits_nm: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.config, HFConfig):
            raise ValueError(f"config must be an HFConfig, got {type(self.config).__name__}")
        cfg = self.config
        self.torque_limits_nm = cfg.torque_limits_nm  # read-only array
        self.rule_table: np.ndarray = cfg.rule_table()
        self.rule_table.setflags(write=False)
        n = LEVELS.size
        half = (n - 1) / 2.0
        # Grid coordinates u = z * scale + offset in [0, n - 1]; z = (e (4), ė (4)).
        self._scale = np.concatenate([half / cfg.e1, half / cfg.de_range])
        # Linear continuation outside the universes, per grid unit: K / scale [N m per grid unit].
        self._slope = np.concatenate([cfg.kp, cfg.kd]) / self._scale
        self._coef = bilinear_cell_coefficients(self.rule_table).reshape(-1, 4).copy()
        self._cell_base = np.arange(N_JOINTS, dtype=np.intp) * (n - 1) * (n - 1)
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
        # The tables of the kernel (crane_dynamics.kernels.control.hf_torque) as lists: plain Python indexes
        # them faster than arrays, the compiled backend packs the same numbers (kernel_table()).
        table = self._tables()
        self._kernel_args = tuple(table[name] for name in _KERNEL_TABLE)

    def kernel_table(self) -> dict[str, list]:
        """The law's tables in the form of :func:`crane_dynamics.kernels.control.hf_torque`'s arguments:
        ``scale_e``, ``scale_de`` [grid units per rad, per rad/s], ``slope_e``, ``slope_de`` [N m per grid
        unit], ``limit_nm`` (4 each) and ``coef`` (4 joints x 16 cells x 4 coefficients) — the very numbers
        :meth:`torque` runs, fixed when the controller is built (so both backends run the same law)."""
        return dict(zip(_KERNEL_TABLE, self._kernel_args, strict=True))

    def _tables(self) -> dict[str, list]:
        n = LEVELS.size
        return {
            "scale_e": self._scale[:N_JOINTS].tolist(),
            "scale_de": self._scale[N_JOINTS:].tolist(),
            "slope_e": self._slope[:N_JOINTS].tolist(),
            "slope_de": self._slope[N_JOINTS:].tolist(),
            "limit_nm": np.asarray(self.torque_limits_nm, dtype=float).tolist(),
            "coef": self._coef.reshape(N_JOINTS, (n - 1) * (n - 1), 4).tolist(),
        }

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

        This is the 1 kHz fast path. For four joints, numpy's fixed cost per ufunc call on small arrays
        dominates, so the bilinear lookup runs on Python floats over precomputed per-cell
        coefficients (on par with the PD controller); the result is identical to :meth:`evaluate` to
        rounding (tested).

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
        try:
            columns = (q_rad.tolist(), v_radps.tolist(), q_ref_rad.tolist(), v_ref_radps.tolist())
        except AttributeError:  # not numpy arrays
            columns = tuple(
                np.asarray(x, dtype=float).tolist() for x in (q_rad, v_radps, q_ref_rad, v_ref_radps)
            )
        if not all(isinstance(c, list) and len(c) == N_JOINTS for c in columns):
            raise ValueError(f"joint arrays must have length 4, got shapes {[np.shape(c) for c in columns]}")
        tau = [0.0] * N_JOINTS
        bad = hf_torque(*self._kernel_args, *columns, tau)
        if bad:
            q, v, qr, vr = (column[bad - 1] for column in columns)
            raise ValueError(f"non-finite joint state or reference: q={q}, v={v}, q_ref={qr}, v_ref={vr}")
        return np.array(tau)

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
        head = "e / de".ljust(8) + "".join(name.rjust(9) for name in LEVEL_NAMES)
        rows = [head]
        for i, name in enumerate(LEVEL_NAMES):
            rows.append(name.ljust(8) + "".join(f"{v:9.3f}" for v in self.rule_table[joint, i]))
        return "\n".join(rows)
