"""The foothold walker's compiled form for the simulator's fast backend: the kernels of
:mod:`crane_rl.walking.kernels.foothold` (the same functions the Python walker's maths runs) compiled by
numba, driven in chunks of quiet control periods.

:class:`CompiledFootholdGait` holds a :class:`~crane_rl.walking.walker.FootholdGait`'s records: its
settings and reference state, read again before every chunk from the walker itself
(:meth:`FootholdGait.reference_state <crane_rl.walking.walker.FootholdGait.reference_state>` and
:func:`foothold_settings`: a setting changed between two chunks is honoured), its per-tick state
(hip-velocity low-pass, post-impact offset, the IK's warm start, the residual's held decision), and writes
back what a chunk changed, with the walker's log and the contact filter's call count. A walker has a
compiled form when it is exactly a ``FootholdGait`` (a subclass runs in Python, whole), its reference
correction is none, HFCDDPG's (four corrector networks) or HFCDDPG-CL's residual without a per-tick
callback (its policy's network compiled, or decisions from a TorchRL environment: then each decision tick
runs in Python), its joint controllers are PD or HF, and its IK is ``closed-form`` or ``qp-daqp``. Whatever
the kernels cannot decide (an IK saddle probe, a filter command on a row's tolerance, every guard
of the simulator) runs in the walker's Python.
"""

from __future__ import annotations

import numpy as np

from crane_dynamics.coordinates import RELABEL_INV
from crane_dynamics.fast.compiled_form import TIMED_GAIT_SETTINGS, mirrors, no_compiled_form
from crane_dynamics.fast.timed import ChunkedTicks, joint_ctrl_record, timed_gait_record
from crane_dynamics.kernels.records import HF_KIND, JOINT_CTRL, new_records
from crane_dynamics.kernels.single_support import STOP_GUARD
from crane_ik.compiled import IK_STATUSES, leg_ik_record
from crane_ik.kernels.leg_ik import LEG_IK
from crane_rl.walking.kernels.corrections import RESIDUAL_NET
from crane_rl.walking.kernels.foothold import FOOTHOLD_SETTINGS, FOOTHOLD_STATE, HANDOVER_DECISION
from crane_rl.walking.kernels.reference import REFERENCE_STATE


class _Words:
    """Writes field values into the float words of one all-float record of a dtype (in place: a scalar
    field is one word, an array field a slice)."""

    def __init__(self, dtype: np.dtype) -> None:
        self.scalars: list[tuple[str, int]] = []
        self.arrays: list[tuple[str, slice]] = []
        for name in dtype.names:
            sub, offset = dtype.fields[name][:2]
            if sub.base != np.float64:
                raise TypeError(f"{name} is {sub.base}, not an 8-byte float")
            start = offset // 8
            if sub.shape:
                self.arrays.append((name, slice(start, start + int(np.prod(sub.shape)))))
            else:
                self.scalars.append((name, start))

    def write(self, out: np.ndarray, values: dict) -> None:
        """``values`` (every field, by name) into ``out`` (the record's float words)."""
        for name, i in self.scalars:
            out[i] = values[name]
        for name, where in self.arrays:
            out[where] = np.ravel(values[name])


_SETTINGS_WORDS = _Words(FOOTHOLD_SETTINGS)
_REFERENCE_WORDS = _Words(REFERENCE_STATE)
_STATE_WORDS = _Words(FOOTHOLD_STATE)


def foothold_settings(gait, sim, correction: dict, ik_closed_form: bool) -> dict:
    """The ``FOOTHOLD_SETTINGS`` the kernels read, from the walker's configuration, filter and
    ``correction`` (the correction's part, :func:`_correction_values`); ``ik_closed_form``: which IK the
    walker built at its reset (the Python walker keeps it for the rollout, whatever ``ik.method`` says
    later)."""
    cfg = gait.config
    flt = gait.contact_filter
    values = {
        "startup_steps": cfg.start.steps,
        "transition_time_s": cfg.control.transition_time_s,
        "feedforward_filter_s": cfg.ik.feedforward_filter_s,
        "gravity_compensation": cfg.control.gravity_compensation,
        "ik_closed_form": ik_closed_form,
        "filter_on": flt is not None,
        # From the filter itself (built from contact.*): what the Python filter checks.
        "filter_min_normal_force_n": flt.config.min_normal_force_n if flt is not None else 0.0,
        "filter_mu": flt.config.friction_mu if flt is not None else 0.0,
        "filter_speed_fraction": flt.config.speed_fraction if flt is not None else 0.0,
        "filter_weighted": flt.config.acceleration_weighted if flt is not None else False,
    }
    values.update(correction)
    return values


class CompiledFootholdGait:
    """The kernels' view of one :class:`~crane_rl.walking.walker.FootholdGait` (built by its
    ``compiled``); :meth:`ticks` runs it in a simulator."""

    def __init__(self, gait, sim, leg_ik: np.ndarray, ik_closed_form: bool) -> None:
        self.gait = gait
        self.ik_closed_form = ik_closed_form
        self.ctrls = new_records(JOINT_CTRL, 3)
        self._packed_ctrls: list = [None, None, None]
        self.gait_record = timed_gait_record(gait._startup, sim)
        self._startup_values: tuple = ()
        self.ref = new_records(REFERENCE_STATE)
        self._ref_words = self.ref.view(np.float64)
        self.settings = new_records(FOOTHOLD_SETTINGS)
        self._settings_words = self.settings.view(np.float64)
        self.fstate = new_records(FOOTHOLD_STATE, 2)
        self.fwords = self.fstate.view(np.float64).reshape(2, -1)
        self.leg_ik = leg_ik
        self.networks: tuple = ()
        self._owners: tuple = ()  # the correction and its parts the settings were read from
        self._correction: dict = {}
        self.residual_on = self.external = self.correction_on = False
        self.pack_correction()

    def pack_correction(self) -> bool:
        """The reference correction's settings, read again (the class checks only when a part was
        replaced), and its networks packed again (the Python reads their weights every tick); False when it
        has no compiled form."""
        correction = self.gait.reference_correction
        owners = (correction, getattr(correction, "corrector", None), getattr(correction, "policy", None))
        owners += (getattr(correction, "config", None), getattr(correction, "on_tick", None))
        known = self._owners
        same = len(known) == len(owners) and all(a is b for a, b in zip(owners, known, strict=True))
        if not same:
            values = _correction_values(correction)
            if values is None:
                return False
            self._correction, self._owners = values, owners
            self.residual_on = bool(values["residual_on"])
            #: The residual's decisions come from outside (a TorchRL environment's actions).
            self.external = self.residual_on and bool(values["residual_external"])
            self.correction_on = bool(values["correction_on"]) or self.residual_on
        elif correction is not None:
            self._correction["lower_rad"] = np.asarray(correction.lower_rad, dtype=float)
            self._correction["upper_rad"] = np.asarray(correction.upper_rad, dtype=float)
        if not same or (self.correction_on and not self.external):
            networks = _correction_networks(correction)
            if networks is None:
                return False
            self.networks = networks
        return True

    def ticks(self, sim, chunk: int = 4096) -> FootholdTicks:
        """The chunked runner of this walker in ``sim`` (compiles the kernels on first use).

        Raises:
            FastBackendError: numba is missing or the kernels do not compile.
        """
        return FootholdTicks(sim, self, chunk)

    def pack(self, state, sim, walkers) -> bool:
        """Everything the kernels read, from the walker as it is now; False when a joint controller was
        replaced by one without a compiled form (the chunk then runs in Python)."""
        gait = self.gait
        controllers = (*gait.joint_controllers, gait._startup.joint_controller)
        for i, controller in enumerate(controllers):
            # An HF controller's tables are fixed when it is built; PD gains are attributes the Python reads
            # every tick, so they are read again.
            if controller is self._packed_ctrls[i] and self.ctrls[i]["kind"] == HF_KIND:
                continue
            record = joint_ctrl_record(controller)
            if record is None:
                return False
            self.ctrls[i] = record[0]
            self._packed_ctrls[i] = controller
        if not self.pack_correction():
            return False
        settings = foothold_settings(gait, sim, self._correction, self.ik_closed_form)
        _SETTINGS_WORDS.write(self._settings_words, settings)
        startup = tuple(getattr(gait._startup.config, name) for name in TIMED_GAIT_SETTINGS.values())
        if startup != self._startup_values:
            self.gait_record[...] = timed_gait_record(gait._startup, sim)
            self._startup_values = startup
        if gait._plan is not None:
            _REFERENCE_WORDS.write(self._ref_words, gait.reference_state(sim))
        walkers.f[0, walkers.thigh] = gait._startup._swing_thigh_start
        walkers.f[0, walkers.knee] = gait._startup._swing_knee_start
        lp = gait._hip_velocity_lp
        offset = gait._offset
        solvers = getattr(gait._ik, "_solvers", None)
        residual = gait.reference_correction if self.residual_on else None
        action = residual.policy.action if self.external else None
        _STATE_WORDS.write(
            self.fwords[0],
            {
                "step_index": state.step_index,
                "desired_speed_mps": gait.steps[-1].desired_speed_mps if gait.steps else 0.0,
                "has_lp": lp is not None,
                "lp_x": lp[0] if lp is not None else 0.0,
                "lp_z": lp[1] if lp is not None else 0.0,
                "has_offset": offset is not None,
                "delta": offset[0] if offset is not None else np.zeros(4),
                "eps": offset[1] if offset is not None else np.zeros(4),
                "ik_q": solvers[1 - state.stance].q_rad if solvers is not None else np.zeros(2),
                "last_increment": np.zeros(2),
                "residual_ticks": residual._ticks if residual is not None else 0,
                "residual_stance": -1 if residual is None or residual._stance is None else residual._stance,
                "raw_increment": residual.raw_increment_rad if residual is not None else np.zeros(2),
                "ik_outcomes": np.zeros(3),
                "filter_active": 0,
                "filter_infeasible": 0,
                "action_ready": action is not None,
                "action": action if action is not None else np.zeros(2),
                "handover": 0,
                "observation": np.zeros(7),
                "phase": 0.0,
            },
        )
        return True

    def unpack(self, ticks, n: int, start) -> None:
        """The walker's Python state and log after ``n`` committed ticks from ``start``."""
        gait, f = self.gait, self.fstate[0]
        starts_t = np.concatenate([[start.t_s], ticks.t[: n - 1]])
        starts_qp = np.vstack([start.qp[None, :], ticks.qp[: n - 1]])
        joints = starts_qp @ RELABEL_INV[start.stance].T
        gait.log_t.extend(starts_t.tolist())
        gait.log_q_ref.extend(ticks.q_ref[:n].copy())
        gait.log_q.extend(joints[:, 1:])
        gait.log_phase.extend(ticks.phase[:n].tolist())
        gait.log_stance.extend([start.stance] * n)
        if start.step_index >= gait.config.start.steps:
            gait._hip_velocity_lp = (float(f["lp_x"]), float(f["lp_z"])) if f["has_lp"] else None
            if f["has_offset"]:
                gait._offset = (f["delta"].copy(), f["eps"].copy())
            solvers = getattr(gait._ik, "_solvers", None)
            if solvers is not None:
                solvers[1 - start.stance].q_rad = f["ik_q"].copy()
                for status, count in zip(IK_STATUSES, f["ik_outcomes"].tolist(), strict=True):
                    if count:
                        gait._ik.outcomes[status] = gait._ik.outcomes.get(status, 0) + int(count)
            if self.correction_on:
                gait.reference_correction.last_increment_rad = f["last_increment"].copy()
            if self.residual_on:
                residual = gait.reference_correction
                residual._ticks = int(f["residual_ticks"])
                residual._stance = None if f["residual_stance"] < 0 else int(f["residual_stance"])
                residual.raw_increment_rad = f["raw_increment"].copy()
        if gait.contact_filter is not None:
            gait.contact_filter.calls += n
            gait.contact_filter.active += int(f["filter_active"])
            gait.contact_filter.infeasible += int(f["filter_infeasible"])


class FootholdTicks(ChunkedTicks):
    """Quiet ticks of a compiled foothold walker (:func:`crane_rl.walking.kernels.foothold.foothold_ticks`),
    with the walker's log (``q_ref``, phase) per tick."""

    def __init__(self, sim, compiled: CompiledFootholdGait, chunk: int = 4096):
        from crane_rl.walking.kernels import foothold_kernels

        super().__init__(sim, foothold_kernels(sim.crane.pinned), chunk)
        self.compiled = compiled
        self.q_ref = np.empty((chunk, 4))
        self.phase = np.empty(chunk)
        c = compiled
        self._head = (self.params, self.breaks, self.heights, c.gait_record, c.ctrls, c.ref, c.settings)
        self._head += (c.fstate, c.fwords, c.leg_ik)
        self._records = (self.t, self.qp, self.vp, self.tau, self.force, self.q_ref, self.phase)

    def resumes_at_pause(self) -> bool:
        """Whether the next chunk can start at a decision tick the rollout paused at: the residual's
        decision has been handed in (the kernels take it there)."""
        c = self.compiled
        return c.external and c.gait.reference_correction.policy.action is not None

    @property
    def handover(self) -> int:
        """Why the last declined tick went back to Python (``HANDOVER_*`` of
        :mod:`crane_rl.walking.kernels.foothold`; 0: it was a guard of the simulator, or none)."""
        return int(self.compiled.fstate[0]["handover"])

    def run(self, state, armed: bool, max_ticks: int) -> int:
        """Commit up to ``max_ticks`` quiet ticks from ``state`` (updated in place); returns how many.

        The records of the committed ticks are ``self.t[:n]`` etc.; :attr:`armed` is the arming flag
        after them; the Python walker is synced with what the compiled one changed.
        """
        walkers = self.walkers
        walkers.put(0, state, armed)
        if not self.compiled.pack(state, self.sim, walkers):
            walkers.i[0, walkers.stop] = STOP_GUARD  # the Python walker runs the period
            return 0
        start = state.copy()
        n = self.k.foothold_ticks(
            *self._head, *self.compiled.networks, walkers.records, min(max_ticks, self.chunk), *self._records
        )
        self._commit(state, n)
        if n:
            self.compiled.unpack(self, n, start)
        if self.compiled.external:
            self._sync_decision(state)
        return n

    def _sync_decision(self, state) -> None:
        """The residual's decision from outside: an action the kernels took is used up (as
        :class:`~crane_rl.walking.residual.ExternalDecisions` gives it once), and the observation of a
        decision tick the chunk stopped at is what the environment is handed."""
        f = self.compiled.fstate[0]
        correction = self.compiled.gait.reference_correction
        if f["action_ready"] == 0.0:
            correction.policy.action = None
        correction.compiled_observation = None
        if self.stop == STOP_GUARD and int(f["handover"]) == HANDOVER_DECISION:
            key = (state.t_s, state.step_index, state.stance)
            correction.compiled_observation = (key, f["observation"].copy())


def compile_foothold_gait(gait, sim) -> CompiledFootholdGait | None:
    """The compiled form of ``gait`` in ``sim``, or None when it has none (see the module docstring)."""
    from crane_dynamics.controllers.contact_filter import ContactTorqueFilter
    from crane_dynamics.gait import TimedGait
    from crane_dynamics.simulator import HybridSimulator
    from crane_dynamics.terrain import Terrain
    from crane_rl.walking.leg_ik import ClosedFormLegIK, CraneIKLegIK
    from crane_rl.walking.walker import FootholdGait

    if not mirrors(gait, FootholdGait):  # a subclass's overrides are Python only: all of it runs there
        return None
    if not (
        mirrors(sim, HybridSimulator) and mirrors(sim.terrain, Terrain) and mirrors(gait._startup, TimedGait)
    ):
        return None
    cfg = gait.config
    if cfg.ik.method not in ("closed-form", "qp-daqp"):
        return no_compiled_form(
            f"the walker's ik.method {cfg.ik.method!r} (closed-form and qp-daqp have one)"
        )
    controllers = (*gait.joint_controllers, gait._startup.joint_controller)
    for controller in controllers:
        if joint_ctrl_record(controller) is None:
            return _no_joint_ctrl(controller)
    flt = gait.contact_filter
    if flt is not None and not mirrors(flt, ContactTorqueFilter):
        return no_compiled_form(f"the contact filter {type(flt).__qualname__}")
    leg_ik = new_records(LEG_IK, 2)
    if cfg.ik.method == "closed-form":
        if gait._ik is not None and not mirrors(gait._ik, ClosedFormLegIK):
            return no_compiled_form(f"the swing-leg IK {type(gait._ik).__qualname__}")
    else:
        if gait._ik is None:
            return None  # not reset yet: its IK is built by reset
        if not mirrors(gait._ik, CraneIKLegIK):
            return no_compiled_form(f"the swing-leg IK {type(gait._ik).__qualname__}")
        from crane_ik.methods.qp import DaqpBoxQP
        from crane_ik.solve import IKSolver

        for leg, solver in enumerate(gait._ik._solvers):
            if not (mirrors(solver, IKSolver) and mirrors(solver.method, DaqpBoxQP)):
                return no_compiled_form(f"the IK solver's method {type(solver.method).__qualname__}")
            record = leg_ik_record(solver, sim.thigh_length_m, sim.shank_length_m)
            if record is None:
                return no_compiled_form("a qp-daqp IK without joint limits or with the paper's full steps")
            leg_ik[leg] = record[0]
    if _correction_values(gait.reference_correction) is None:
        correction = gait.reference_correction
        what = type(correction).__qualname__
        policy = getattr(correction, "policy", None)
        if policy is not None:
            what += f" with the policy {type(policy).__qualname__}"
        if getattr(correction, "on_tick", None) is not None:
            what += " with a per-tick callback (on_tick)"
        return no_compiled_form(f"the reference correction {what}")
    compiled = CompiledFootholdGait(gait, sim, leg_ik, ik_closed_form=cfg.ik.method == "closed-form")
    if not compiled.networks:
        return no_compiled_form("the reference correction's networks (their shapes)")
    return compiled


def _no_joint_ctrl(controller) -> None:
    """Say why a joint controller has no compiled form (a PD or HF subclass or patched instance has been
    named by :func:`~crane_dynamics.fast.compiled_form.mirrors` already)."""
    from crane_dynamics.controllers.hf import HFController
    from crane_dynamics.controllers.pd import PDController

    if not isinstance(controller, PDController | HFController):
        no_compiled_form(f"the joint controller {type(controller).__qualname__}")


def _correction_values(correction) -> dict | None:
    """The ``FOOTHOLD_SETTINGS`` of the walker's reference correction: none, HFCDDPG's (four numpy
    correctors) or HFCDDPG-CL's residual (its policy's network, or decisions from outside:
    :class:`~crane_rl.walking.residual.ExternalDecisions`); None for anything else, or a residual with a
    per-tick callback (``on_tick``, Python)."""
    values = {
        "correction_on": False, "residual_on": False, "residual_external": False,
        "residual_period_ticks": 1, "residual_max_phase": 0.0, "residual_dq_max": np.zeros(2),
        "residual_obs_scale": np.ones(7), "lower_rad": np.zeros(4), "upper_rad": np.zeros(4),
    }  # fmt: skip
    if correction is None:  # before the imports: they load torch
        return values
    from crane_rl.walking.hfcddpg import QuadrantCorrector, SwingLegCorrection
    from crane_rl.walking.residual import ExternalDecisions, ResidualCorrection, ResidualPolicy

    if mirrors(correction, SwingLegCorrection):
        if not mirrors(correction.corrector, QuadrantCorrector):
            return None
        values["correction_on"] = True
    elif mirrors(correction, ResidualCorrection) and correction.on_tick is None:
        cfg = correction.config
        if len(cfg.obs_scale) != 7:
            return None
        if mirrors(correction.policy, ExternalDecisions):
            values["residual_external"] = True  # each decision from outside (the env's action)
        elif not mirrors(correction.policy, ResidualPolicy):
            return None
        values["residual_on"] = True
        values["residual_period_ticks"] = cfg.decision_period_ticks
        values["residual_max_phase"] = cfg.max_phase
        values["residual_dq_max"] = np.asarray(cfg.dq_max_rad, dtype=float)
        values["residual_obs_scale"] = np.asarray(cfg.obs_scale, dtype=float)
    else:
        return None
    values["lower_rad"] = np.asarray(correction.lower_rad, dtype=float)
    values["upper_rad"] = np.asarray(correction.upper_rad, dtype=float)
    return values


def _correction_networks(correction) -> tuple | None:
    """The packed networks (:func:`crane_rl.learning.corrector.pack_networks`) of a correction that has a
    compiled form (:func:`_correction_values`): the four quadrant correctors, or the residual policy's
    network last; None when they do not fit the kernel."""
    from crane_rl.learning.corrector import pack_networks

    nets: list = [None] * (RESIDUAL_NET + 1)
    if correction is not None:
        corrector = getattr(correction, "corrector", None)
        if corrector is not None:
            nets[:4] = [corrector.correctors[state] for state in (1, 2, 3, 4)]
        mlp = getattr(getattr(correction, "policy", None), "_mlp", None)
        if mlp is not None:
            nets[RESIDUAL_NET] = mlp
    return pack_networks(nets)


__all__ = ["CompiledFootholdGait", "FootholdTicks", "compile_foothold_gait", "foothold_settings"]
