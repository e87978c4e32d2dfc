"""The foothold walker's compiled form for the simulator's fast backend (``crane_dynamics/fast/foothold.c``).

:class:`CompiledFootholdGait` packs a :class:`~crane_rl.walking.walker.FootholdGait`'s configuration into
``foothold.c``'s parameters once, its per-step plan and per-tick state (hip-velocity low-pass, post-impact
offset, the IK's warm start) before each compiled chunk, and writes back what the chunk changed, with the
walker's log (``q_ref``, phase, joints per control call) and the contact filter's call count. A walker
has a compiled form when its reference correction is none, HFCDDPG's (four corrector networks) or
HFCDDPG-CL's residual without a per-tick callback (its policy's MLP in C, or decisions from a TorchRL
environment: then each decision tick runs in Python; any other callable stays Python), its joint
controllers are PD or HF, and its IK is ``closed-form`` or ``qp-daqp`` (an exact box QP, which
``foothold.c`` solves exactly too). Whatever the compiled code cannot decide (an IK saddle probe, a
contact filter that would change the torque, every guard of the simulator) runs in the walker's Python.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np

from crane_dynamics.coordinates import RELABEL_INV
from crane_dynamics.fast.kernel import (
    MLP_MAX_INPUTS,
    MLP_MAX_LAYERS,
    MLP_MAX_WIDTH,
    Correction,
    FootholdParams,
    FootholdState,
    Mlp,
    Residual,
    joint_ctrl,
    mirrors,
    timed_gait_params,
)
from crane_ik.compiled import IK_STATUSES, leg_ik_params

#: Every walker setting ``foothold.c`` reads from the configuration: ``FootholdParams`` field -> dotted path
#: in :class:`~crane_rl.walking.walker_config.WalkerConfig` (:func:`compile_foothold_gait` packs from this
#: table; ``ik_closed_form`` is ``ik.method == "closed-form"``).
PACKED_SETTINGS: dict[str, str] = {
    "startup_steps": "start.steps",
    "xfrac": "swing.xfrac",
    "apex_phase": "swing.apex_phase",
    "descent_m_per_phase": "swing.descent_m_per_phase",
    "smooth_swing": "swing.smooth",
    "lift_phase": "swing.lift_phase",
    "lift_time_s": "swing.lift_time_s",
    "max_reach_fraction": "swing.max_reach_fraction",
    "jacobian_damping": "ik.jacobian_damping",
    "stance_knee_rad": "stance.knee_rad",
    "step_down_knee_end_phase": "stance.step_down_knee_end_phase",
    "step_down_knee_release": "stance.step_down_knee_release",
    "transition_time_s": "control.transition_time_s",
    "feedforward_filter_s": "ik.feedforward_filter_s",
    "gravity_compensation": "control.gravity_compensation",
}
#: The contact filter's settings (``filter_on`` is whether the walker has a filter, ``contact.filter``),
#: packed from the walker's filter, which is built from these paths.
PACKED_FILTER_SETTINGS: dict[str, str] = {
    "filter_min_normal_force_n": "contact.min_normal_force_n",
    "filter_mu": "contact.friction_mu",
    "filter_speed_fraction": "contact.speed_fraction",
}
#: The gains, packed through the joint controllers built from them (:func:`~crane_dynamics.fast.kernel.
#: joint_ctrl`: PD's kp, kd; HF's scales and slopes): ``FootholdParams`` field -> the paths.
PACKED_GAINS: dict[str, tuple[str, ...]] = {
    "stance_ctrl": ("control.stance_kp", "control.stance_kd", "control.swing_kp", "control.swing_kd"),
    "startup.ctrl": ("start.kp", "start.kd"),
}
#: HFCDDPG-CL's residual: ``Residual`` field -> :class:`~crane_rl.walking.residual.ResidualConfig` field
#: (its joint limits come from the correction, its network from the policy file).
PACKED_RESIDUAL_SETTINGS: dict[str, str] = {
    "decision_period_ticks": "decision_period_ticks",
    "dq_max": "dq_max_rad",
    "obs_scale": "obs_scale",
    "max_phase": "max_phase",
}


class CompiledFootholdGait:
    """``foothold.c``'s view of one :class:`~crane_rl.walking.walker.FootholdGait` (built by its
    ``compiled``)."""

    kernel = "crane_foothold_ticks"
    logs = True

    def __init__(self, gait, params: FootholdParams, keep_alive: list | None = None) -> None:
        self.gait = gait
        self.params = params
        self.cstate = FootholdState()
        self._arrays = keep_alive or []  # the corrector weights params.correction points to

    def pack(self, state, walker) -> None:
        gait, w = self.gait, self.cstate
        walker.swing_thigh_start_rad = gait._startup._swing_thigh_start
        walker.swing_knee_start_rad = gait._startup._swing_knee_start
        w.step_index = state.step_index
        plan = gait._plan
        if plan is not None:
            w.start_x, w.start_z = float(plan.start_xz[0]), float(plan.start_xz[1])
            w.target_x, w.target_z = float(plan.target_xz[0]), float(plan.target_xz[1])
            w.apex_z, w.hip_x0, w.hip_travel = plan.apex_z_m, plan.hip_x0_m, plan.hip_travel_m
        w.lean_rad, w.knee_extra = gait.lean_rad, gait._knee_extra
        lp = gait._hip_velocity_lp
        w.has_lp = int(lp is not None)
        if lp is not None:
            w.lp_x, w.lp_z = lp
        offset = gait._offset
        w.has_offset = int(offset is not None)
        if offset is not None:
            w.delta[:] = offset[0].tolist()
            w.eps[:] = offset[1].tolist()
        solvers = getattr(gait._ik, "_solvers", None)
        if solvers is not None:
            w.ik_q[:] = solvers[1 - state.stance].q_rad.tolist()
        w.desired_speed_mps = gait.steps[-1].desired_speed_mps if gait.steps else 0.0
        w.ik_outcomes[:] = [0, 0, 0]
        if self.params.residual.on:
            residual = gait.reference_correction
            w.residual_ticks = residual._ticks
            w.residual_stance = -1 if residual._stance is None else residual._stance
            w.raw_increment[:] = np.asarray(residual.raw_increment_rad, dtype=float).tolist()

    def unpack(self, ticks, n: int, start) -> None:
        gait, w = self.gait, self.cstate
        starts_t = np.concatenate([[start.t_s], ticks.t[: n - 1]])
        starts_qp = np.vstack([start.qp[None, :], ticks.qp[: n - 1]])
        joints = starts_qp @ RELABEL_INV[start.stance].T
        gait.log_t.extend(starts_t.tolist())
        gait.log_q_ref.extend(ticks.q_ref[:n].copy())
        gait.log_q.extend(joints[:, 1:])
        gait.log_phase.extend(ticks.phase[:n].tolist())
        gait.log_stance.extend([start.stance] * n)
        if state_is_foothold(gait, start):
            gait._hip_velocity_lp = (w.lp_x, w.lp_z) if w.has_lp else None
            if w.has_offset:
                gait._offset = (np.array(w.delta[:]), np.array(w.eps[:]))
            solvers = getattr(gait._ik, "_solvers", None)
            if solvers is not None:
                solvers[1 - start.stance].q_rad = np.array(w.ik_q[:])
                for status, count in zip(IK_STATUSES, w.ik_outcomes, strict=True):
                    if count:
                        gait._ik.outcomes[status] = gait._ik.outcomes.get(status, 0) + count
            if self.params.correction.on or self.params.residual.on:
                gait.reference_correction.last_increment_rad = np.array(w.last_increment[:])
            if self.params.residual.on:
                residual = gait.reference_correction
                residual._ticks = w.residual_ticks
                residual._stance = None if w.residual_stance < 0 else w.residual_stance
                residual.raw_increment_rad = np.array(w.raw_increment[:])
        if gait.contact_filter is not None:
            gait.contact_filter.calls += n


def _setting(config, path: str):
    """The value at dotted ``path`` in ``config``."""
    for name in path.split("."):
        config = getattr(config, name)
    return config


def state_is_foothold(gait, state) -> bool:
    """Whether ``state`` is in a foothold step (past the timed start-up)."""
    return state.step_index >= gait.config.start.steps


def compile_foothold_gait(gait, sim) -> CompiledFootholdGait | None:
    """The compiled form of ``gait`` in ``sim``, or None when it has none (see the module docstring)."""
    from crane_dynamics.controllers.contact_filter import ContactTorqueFilter
    from crane_rl.walking.leg_ik import ClosedFormLegIK, CraneIKLegIK
    from crane_rl.walking.walker import FootholdGait

    if not mirrors(gait, FootholdGait):  # a subclass's overrides are Python only: all of it runs there
        return None
    cfg = gait.config
    if cfg.ik.method not in ("closed-form", "qp-daqp"):
        return None
    correction, keep_alive = _correction(gait.reference_correction)
    residual = Residual()
    if correction is None:  # not HFCDDPG's correction: the residual's, or none
        correction, residual, keep_alive = Correction(), *_residual(gait.reference_correction)
        if residual is None:
            return None
    ctrls = [joint_ctrl(c) for c in gait.joint_controllers]
    startup = timed_gait_params(gait._startup, sim)
    if startup is None or any(c is None for c in ctrls):
        return None
    p = FootholdParams()
    p.startup = startup
    p.stance_ctrl[0], p.stance_ctrl[1] = ctrls
    for c_name, path in PACKED_SETTINGS.items():
        value = _setting(cfg, path)
        kind = dict(FootholdParams._fields_)[c_name]
        setattr(p, c_name, int(value) if kind is ctypes.c_int else float(value))
    p.thigh_m, p.shank_m = sim.thigh_length_m, sim.shank_length_m
    p.ik_closed_form = int(cfg.ik.method == "closed-form")
    if p.ik_closed_form:
        if gait._ik is not None and not mirrors(gait._ik, ClosedFormLegIK):
            return None
    else:
        if gait._ik is None or not mirrors(gait._ik, CraneIKLegIK):
            return None
        from crane_ik.methods.qp import DaqpBoxQP
        from crane_ik.solve import IKSolver

        for leg, solver in enumerate(gait._ik._solvers):
            if not (mirrors(solver, IKSolver) and mirrors(solver.method, DaqpBoxQP)):
                return None
            if leg_ik_params(solver, p.ik[leg], sim.thigh_length_m, sim.shank_length_m) is None:
                return None
    flt = gait.contact_filter
    p.filter_on = int(flt is not None)
    if flt is not None:
        if not mirrors(flt, ContactTorqueFilter):
            return None
        for c_name, path in PACKED_FILTER_SETTINGS.items():  # from the filter itself, built from them
            setattr(p, c_name, float(getattr(flt.config, path.rsplit(".", 1)[1])))
    if not all(math.isfinite(x) for x in (p.thigh_m, p.shank_m)):
        return None
    p.correction = correction
    p.residual = residual
    return CompiledFootholdGait(gait, p, keep_alive)


def _fill_mlp(mlp: Mlp, net, n_inputs: int, keep: list) -> bool:
    """``foothold.c``'s view of a numpy :class:`~crane_rl.learning.corrector.Corrector` with ``n_inputs``
    inputs and
    two outputs (its arrays appended to ``keep``); False when it does not fit."""
    from crane_rl.learning.corrector import Corrector

    if not mirrors(net, Corrector) or len(net.weights) > MLP_MAX_LAYERS or n_inputs > MLP_MAX_INPUTS:
        return False
    mlp.n_inputs, mlp.n_layers = n_inputs, len(net.weights)
    width = n_inputs
    for k, (weight, bias) in enumerate(net.weights):
        weight = np.ascontiguousarray(weight, dtype=float)
        bias = np.ascontiguousarray(bias, dtype=float)
        if weight.ndim != 2 or weight.shape[1] != width or weight.shape[0] > MLP_MAX_WIDTH:
            return False
        width = weight.shape[0]
        mlp.rows[k], mlp.cols[k] = weight.shape
        mlp.weight[k] = weight.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        mlp.bias[k] = bias.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        keep += [weight, bias]
    scale = np.broadcast_to(np.asarray(net.obs_scale, dtype=float), (n_inputs,))
    mlp.obs_scale[:n_inputs] = scale.tolist()
    mlp.dq_max[:] = np.asarray(net.dq_max, dtype=float).tolist()
    return width == 2


def _residual(reference_correction) -> tuple[Residual | None, list]:
    """``foothold.c``'s form of HFCDDPG-CL's residual (its policy's MLP, or decisions from outside:
    :class:`~crane_rl.walking.residual.ExternalDecisions`); None for anything else, or a residual with a
    per-tick callback (``on_tick``, Python)."""
    from crane_rl.walking.residual import ExternalDecisions, ResidualCorrection, ResidualPolicy

    keep: list = []
    r = Residual()
    correction = reference_correction
    if not mirrors(correction, ResidualCorrection) or correction.on_tick is not None:
        return None, keep
    cfg = correction.config
    if len(cfg.obs_scale) != 7:
        return None, keep
    if mirrors(correction.policy, ExternalDecisions):
        r.external = 1  # each decision tick runs in Python (the env's action), the held ones here
    elif not mirrors(correction.policy, ResidualPolicy):
        return None, keep
    elif not _fill_mlp(r.net, correction.policy._mlp, 7, keep):
        return None, keep
    r.on = 1
    r.lower_rad[:] = correction.lower_rad.tolist()
    r.upper_rad[:] = correction.upper_rad.tolist()
    for c_name, setting in PACKED_RESIDUAL_SETTINGS.items():
        value = getattr(cfg, setting)
        if isinstance(value, tuple):
            getattr(r, c_name)[:] = np.asarray(value, dtype=float).tolist()
        else:
            setattr(r, c_name, value)
    return r, keep


def _correction(reference_correction) -> tuple[Correction | None, list]:
    """``foothold.c``'s form of HFCDDPG's correction (off for None); None when it has none (a residual,
    any other callable, a corrector that is not four numpy
    :class:`~crane_rl.learning.corrector.Corrector` s)."""
    c, keep = Correction(), []
    if reference_correction is None:  # before the imports: they load torch
        c.on = 0
        return c, keep
    from crane_rl.walking.hfcddpg import QuadrantCorrector, SwingLegCorrection

    if not mirrors(reference_correction, SwingLegCorrection):
        return None, keep
    quadrant = reference_correction.corrector
    if not mirrors(quadrant, QuadrantCorrector):
        return None, keep
    c.on = 1
    c.lower_rad[:] = reference_correction.lower_rad.tolist()
    c.upper_rad[:] = reference_correction.upper_rad.tolist()
    for state in (1, 2, 3, 4):
        if not _fill_mlp(c.net[state - 1], quadrant.correctors[state], 2, keep):
            return None, keep
    return c, keep


__all__ = [
    "PACKED_FILTER_SETTINGS",
    "PACKED_GAINS",
    "PACKED_RESIDUAL_SETTINGS",
    "PACKED_SETTINGS",
    "CompiledFootholdGait",
    "compile_foothold_gait",
]
