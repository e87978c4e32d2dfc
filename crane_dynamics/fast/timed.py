"""The timed gait on the fast backend: its records packed once, its quiet ticks run by the compiled kernels.

:class:`CompiledTimedGait` is what :meth:`TimedGait.compiled <crane_dynamics.gait.TimedGait.compiled>`
returns for a gait whose joint controller is a PD or HF controller (exactly those classes:
:func:`~crane_dynamics.fast.compiled_form.mirrors`); :class:`TimedTicks` runs its quiet control periods in
chunks (:func:`crane_dynamics.kernels.single_support.timed_ticks`) for a
:class:`~crane_dynamics.rollout.Rollout`, and :class:`BatchedTicks` steps many walkers side by side. The maths
is that of the reference classes, the same functions compiled (:mod:`crane_dynamics.kernels`); what is here
only packs settings into records and syncs the Python objects.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from crane_dynamics.coordinates import JOINT_FROM_PINNED_TORQUE, RELABEL_INV, TORQUE_MAP
from crane_dynamics.fast.build import FastBackendError
from crane_dynamics.fast.compiled_form import (
    ANGLE_MARGIN_RAD,
    FORCE_MARGIN_N,
    LENGTH_MARGIN_M,
    SPEED_MARGIN_RADPS,
    TIMED_GAIT_SETTINGS,
    mirrors,
    no_compiled_form,
)
from crane_dynamics.kernels.records import (
    HF_KIND,
    JOINT_CTRL,
    PD_KIND,
    SIM_PARAMS,
    TIMED_GAIT,
    WALKER,
    new_records,
)
from crane_dynamics.kernels.single_support import SCRATCH_ROWS, STOP_MAX_TICKS

if TYPE_CHECKING:
    from crane_dynamics.simulator import HybridSimulator, HybridState


def sim_record(sim: HybridSimulator, frame_names: tuple[str, ...]) -> np.ndarray:
    """The ``SIM_PARAMS`` record of ``sim`` (the guards and coordinate maps of a quiet period), in a
    one-element array as the kernels take it."""
    cfg, out = sim.config, new_records(SIM_PARAMS)
    p = out[0]
    p["control_dt_s"] = cfg.control_dt_s
    p["substeps"] = cfg.substeps
    p["substep_s"] = cfg.control_dt_s / cfg.substeps
    p["integrator"] = 0 if cfg.integrator == "rk4" else 1
    p["max_time_s"] = cfg.max_time_s
    p["arm_height_m"] = cfg.arm_height_m
    p["min_hip_height_m"] = cfg.min_hip_height_m
    p["max_pitch_rad"] = cfg.max_pitch_rad
    p["miss_depth_m"] = cfg.miss_depth_m
    # The frictional model takes a swing foot below the ground (before it has lifted) as a contact: the
    # compiled ticks hand such a period to the Python loop at once, as they do a scuff.
    p["scuff_depth_m"] = 0.0 if cfg.contact_model == "frictional" else cfg.scuff_depth_m
    p["friction_mu"] = cfg.friction_mu
    p["min_normal_force_n"] = cfg.min_normal_force_n
    p["enforce_torque_limits"] = int(cfg.enforce_torque_limits)
    # The frictional model changes modes where the pinned one would stop: the same forces are watched.
    p["stop_on_physics"] = int(cfg.physics_checks == "stop" or cfg.contact_model == "frictional")
    p["torque_limit_nm"] = np.asarray(sim.torque_limits_nm, dtype=float)
    p["speed_limit_radps"] = np.asarray(sim.params.velocity_limits_radps, dtype=float)
    p["lowest_support_m"] = sim.terrain.lowest_support_m
    p["force_margin_n"], p["length_margin_m"] = FORCE_MARGIN_N, LENGTH_MARGIN_M
    p["angle_margin_rad"], p["speed_margin_radps"] = ANGLE_MARGIN_RAD, SPEED_MARGIN_RADPS
    p["relabel_inv"] = np.stack(RELABEL_INV)
    p["torque_map"] = np.stack(TORQUE_MAP)
    p["joint_from_pinned"] = np.stack(JOINT_FROM_PINNED_TORQUE)
    index = {name: i for i, name in enumerate(frame_names)}
    for field in ("swing_foot", "stance_knee", "hip", "swing_knee"):
        p[f"{field}_frame"] = index[field]
    return out


def joint_ctrl_record(controller) -> np.ndarray | None:
    """The ``JOINT_CTRL`` record (in a one-element array) of a
    :class:`~crane_dynamics.controllers.pd.PDController` or
    :class:`~crane_dynamics.controllers.hf.HFController` (exact types, see :func:`mirrors`); None for any
    other."""
    from crane_dynamics.controllers.hf import HFController
    from crane_dynamics.controllers.pd import PDController

    out = new_records(JOINT_CTRL)
    c = out[0]
    if mirrors(controller, PDController):
        c["kind"] = PD_KIND
        for name, value in (
            ("kp", controller.kp),
            ("kd", controller.kd),
            ("limit_nm", controller.torque_limits_nm),
        ):
            c[name] = np.broadcast_to(np.asarray(value, dtype=float), (4,))
        return out
    if mirrors(controller, HFController):
        c["kind"] = HF_KIND
        table = controller.kernel_table()
        for name in ("scale_e", "scale_de", "slope_e", "slope_de", "limit_nm", "coef"):
            c[name] = np.asarray(table[name], dtype=float)
        return out
    return None


def timed_gait_record(gait, sim: HybridSimulator) -> np.ndarray:
    """The ``TIMED_GAIT`` record (in a one-element array) of ``gait``'s settings and ``sim``'s leg
    lengths."""
    out = new_records(TIMED_GAIT)
    g = out[0]
    for name, setting in TIMED_GAIT_SETTINGS.items():
        g[name] = getattr(gait.config, setting)
    g["shank_m"], g["thigh_m"] = sim.params.shank.length_m, sim.params.thigh.length_m
    return out


def compile_timed_gait(gait, sim: HybridSimulator) -> CompiledTimedGait | None:
    """The compiled form of a :class:`~crane_dynamics.gait.TimedGait`, or None when there is none: its
    joint controller is not exactly a PD or HF controller, or the gait, the simulator or the terrain is a
    subclass (or has a method replaced): the kernels mirror those classes' code only."""
    from crane_dynamics.gait import TimedGait
    from crane_dynamics.simulator import HybridSimulator
    from crane_dynamics.terrain import Terrain

    if not (mirrors(gait, TimedGait) and mirrors(sim, HybridSimulator) and mirrors(sim.terrain, Terrain)):
        return None
    ctrl = joint_ctrl_record(gait.joint_controller)
    if ctrl is None:
        from crane_dynamics.controllers.hf import HFController
        from crane_dynamics.controllers.pd import PDController

        if not isinstance(gait.joint_controller, PDController | HFController):  # else mirrors said it
            no_compiled_form(f"the joint controller {type(gait.joint_controller).__qualname__}")
        return None
    return CompiledTimedGait(gait, timed_gait_record(gait, sim), ctrl)


class CompiledTimedGait:
    """A timed gait's records for the kernels; :meth:`ticks` runs it in a simulator."""

    def __init__(self, gait, gait_record: np.ndarray, ctrl_record: np.ndarray) -> None:
        self.gait = gait
        self.gait_record = gait_record
        self.ctrl_record = ctrl_record
        # The joint controller ctrl_record holds (an HF controller's tables are fixed when it is built).
        self._packed = gait.joint_controller
        self._gait_values = tuple(getattr(gait.config, setting) for setting in TIMED_GAIT_SETTINGS.values())

    def ticks(self, sim: HybridSimulator, chunk: int = 4096) -> TimedTicks:
        """The chunked runner of this gait in ``sim`` (compiles the kernels on first use).

        Raises:
            FastBackendError: numba is missing or the kernels do not compile.
        """
        return TimedTicks(sim, self, chunk)

    def pack(self, walkers: _Walkers, i: int = 0) -> None:
        """The gait's settings (read again: one changed between two ``advance`` calls is honoured, as the
        Python reads them every tick) and its per-step state into walker ``i``'s record."""
        config = self.gait.config
        values = tuple(getattr(config, setting) for setting in TIMED_GAIT_SETTINGS.values())
        if values != self._gait_values:  # a record field costs about a microsecond to set
            g = self.gait_record[0]
            for name, value in zip(TIMED_GAIT_SETTINGS, values, strict=True):
                g[name] = value
            self._gait_values = values
        controller = self.gait.joint_controller
        if controller is not self._packed:  # replaced between two advance calls
            ctrl = joint_ctrl_record(controller)
            if ctrl is None:
                raise FastBackendError(
                    "the timed gait's joint controller was replaced during the rollout by one without a "
                    "compiled form; start a new rollout (or use backend='reference')"
                )
            self.ctrl_record[...] = ctrl
            self._packed = controller
        elif self.ctrl_record[0]["kind"] == PD_KIND:  # PD gains are attributes the Python reads each tick
            c = self.ctrl_record[0]
            c["kp"], c["kd"] = controller.kp, controller.kd
            c["limit_nm"] = controller.torque_limits_nm
        self._pack_state(walkers, i)

    def _pack_state(self, walkers: _Walkers, i: int) -> None:
        walkers.f[i, walkers.thigh] = self.gait._swing_thigh_start
        walkers.f[i, walkers.knee] = self.gait._swing_knee_start


class _Walkers:
    """``WALKER`` records with float and int views of their words (every field is 8 bytes), so that a
    state is packed by a few slice assignments rather than field by field (each field of a numpy record
    costs a microsecond or more to set)."""

    def __init__(self, n: int) -> None:
        self.records = new_records(WALKER, n)
        words = WALKER.itemsize // 8
        self.f = self.records.view(np.float64).reshape(n, words)
        self.i = self.records.view(np.int64).reshape(n, words)
        at = {name: WALKER.fields[name][1] // 8 for name in WALKER.names}
        self.qp = slice(at["qp"], at["qp"] + 5)
        self.vp = slice(at["vp"], at["vp"] + 5)
        self.times = slice(at["t_s"], at["t_s"] + 2)  # t_s, step_start_s
        self.foot = slice(at["stance_foot_xz"], at["stance_foot_xz"] + 2)
        self.thigh, self.knee = at["swing_thigh_start_rad"], at["swing_knee_start_rad"]
        self.flags = slice(at["stance"], at["stance"] + 2)  # stance, armed
        self.t_s, self.armed, self.stop = at["t_s"], at["armed"], at["stop"]
        assert at["step_start_s"] == self.t_s + 1 and at["armed"] == at["stance"] + 1

    def put(self, i: int, state: HybridState, armed: bool) -> None:
        f = self.f[i]
        f[self.qp] = state.qp
        f[self.vp] = state.vp
        f[self.times] = (state.t_s, state.step_start_s)
        f[self.foot] = state.stance_foot_xz
        self.i[i, self.flags] = (state.stance, int(armed))


def _terrain_table(sim: HybridSimulator) -> tuple[np.ndarray, np.ndarray]:
    """The terrain's breaks and heights as fresh writeable arrays (numba compiles read-only ones apart)."""
    return (np.array(sim.terrain.breaks_m, dtype=float), np.array(sim.terrain.heights_m, dtype=float))


class ChunkedTicks:
    """Quiet ticks of a compiled controller, run in chunks into reusable record buffers (the interface a
    :class:`~crane_dynamics.rollout.Rollout` drives); a subclass's :meth:`run` calls its kernel.

    After :meth:`run`, :attr:`stop` is ``STOP_MAX_TICKS`` (the chunk was full), ``STOP_GUARD`` (the next
    period is for the reference code) or ``STOP_TIME`` (the time limit is near).

    Args:
        sim: the simulator (model, terrain, config).
        k: the kernel namespace (:func:`crane_dynamics.fast.jit.kernels`) it runs.
        chunk: ticks per call at most.
    """

    def __init__(self, sim: HybridSimulator, k, chunk: int = 4096):
        self.sim = sim
        self.k = k
        self.params = sim_record(sim, self.k.FRAME_NAMES)
        self.breaks, self.heights = _terrain_table(sim)
        self.chunk = chunk
        nv = self.params["relabel_inv"].shape[-1]
        self.t = np.empty(chunk)
        self.qp = np.empty((chunk, nv))
        self.vp = np.empty((chunk, nv))
        self.tau = np.empty((chunk, 4))
        self.force = np.empty((chunk, 2))
        self.walkers = _Walkers(1)
        self.state = self.walkers.records
        self._w = np.zeros((SCRATCH_ROWS, nv))
        self._xz = np.zeros(2 * self.k.NFRAMES)

    def set_time_limit(self, t_s: float) -> None:
        """The compiled loop stops before a period that would start at or past ``t_s`` [s]."""
        self.params["max_time_s"] = t_s

    @property
    def armed(self) -> bool:
        """The touchdown arming flag after the last :meth:`run`."""
        return bool(self.walkers.i[0, self.walkers.armed])

    @property
    def stop(self) -> int:
        return int(self.walkers.i[0, self.walkers.stop])

    @property
    def chunk_was_full(self) -> bool:
        """The last :meth:`run` stopped at its tick budget, not at a period for the reference code."""
        return self.stop == STOP_MAX_TICKS

    def run(self, state: HybridState, armed: bool, max_ticks: int) -> int:
        """Commit up to ``max_ticks`` quiet ticks from ``state`` (updated in place); returns how many."""
        raise NotImplementedError

    def resumes_at_pause(self) -> bool:
        """Whether a chunk can start at a state the rollout paused at (a learner's decision point) and
        make progress there; False: the rollout runs that period in Python."""
        return False

    def _commit(self, state: HybridState, n: int) -> None:
        """``state`` at the end of the ``n`` ticks committed."""
        if n:
            state.qp = self.qp[n - 1].copy()
            state.vp = self.vp[n - 1].copy()
            state.t_s = float(self.walkers.f[0, self.walkers.t_s])

    def locate_touchdown(
        self, state: HybridState, tau_p: np.ndarray, ap_start: np.ndarray
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """:meth:`HybridSimulator._locate_touchdown <crane_dynamics.simulator.HybridSimulator>` on the
        kernels: the step ``h`` [s] to the touchdown and the state there."""
        q0, v0, tau_p, ap_start = (np.array(x, dtype=float) for x in (state.qp, state.vp, tau_p, ap_start))
        q, v = np.empty_like(q0), np.empty_like(v0)
        fx, fz = (float(x) for x in state.stance_foot_xz)
        h = self.k.locate_touchdown(
            self.params, self.breaks, self.heights, q0, v0, tau_p, ap_start, fx, fz, q, v, self._w, self._xz
        )
        return float(h), q, v


class TimedTicks(ChunkedTicks):
    """Quiet ticks of a compiled timed gait (:func:`crane_dynamics.kernels.single_support.timed_ticks`)."""

    def __init__(self, sim: HybridSimulator, compiled: CompiledTimedGait, chunk: int = 4096):
        from crane_dynamics.fast.jit import kernels_for

        super().__init__(sim, kernels_for(sim.crane.pinned), chunk)
        self.compiled = compiled
        self._head = (self.params, self.breaks, self.heights, compiled.gait_record, compiled.ctrl_record)
        self._records = (self.t, self.qp, self.vp, self.tau, self.force)

    def run(self, state: HybridState, armed: bool, max_ticks: int) -> int:
        """Commit up to ``max_ticks`` quiet ticks from ``state`` (updated in place); returns how many.

        The records of the committed ticks are ``self.t[:n]`` etc.; :attr:`armed` is the arming flag after
        them. Nothing in the timed gait changes within a step, so nothing is synced back.
        """
        walkers = self.walkers
        walkers.put(0, state, armed)
        self.compiled.pack(walkers)
        n = self.k.timed_ticks(*self._head, walkers.records, min(max_ticks, self.chunk), *self._records)
        self._commit(state, n)
        return n


class BatchedTicks:
    """``n`` walkers of one compiled timed gait stepped together, one call per control period.

    Each call commits at most ``ticks`` quiet periods per walker; a walker whose next period needs the
    reference code (a touchdown, a guard) commits none and says so in ``states[i]["stop"]``.

    Args:
        sim: the simulator (model, terrain, config).
        compiled: the timed gait's compiled form (``TimedGait.compiled(sim)``).
        initial: the start state of every walker.
        n: number of walkers.
    """

    def __init__(self, sim, compiled: CompiledTimedGait, initial, n: int, ticks: int = 1):
        from crane_dynamics.fast.jit import kernels_for

        self.k = kernels_for(sim.crane.pinned)
        self.params = sim_record(sim, self.k.FRAME_NAMES)
        self.breaks, self.heights = _terrain_table(sim)
        self.n, self.ticks = n, ticks
        walkers = _Walkers(n)
        for i in range(n):
            walkers.put(i, initial, False)
            compiled.pack(walkers, i)
        self.states = walkers.records
        nv = len(initial.qp)
        self.t = np.empty((n, ticks))
        self.qp = np.empty((n, ticks, nv))
        self.vp = np.empty((n, ticks, nv))
        self.tau = np.empty((n, ticks, 4))
        self.force = np.empty((n, ticks, 2))
        self._args = (
            self.params,
            self.breaks,
            self.heights,
            compiled.gait_record,
            compiled.ctrl_record,
            self.states,
            ticks,
            self.t,
            self.qp,
            self.vp,
            self.tau,
            self.force,
        )

    def step(self) -> int:
        """One call: every walker advances up to ``ticks`` periods; returns the periods committed."""
        return self.k.timed_ticks_batch(*self._args)


__all__ = [
    "BatchedTicks",
    "ChunkedTicks",
    "CompiledTimedGait",
    "TimedTicks",
    "compile_timed_gait",
    "joint_ctrl_record",
    "sim_record",
    "timed_gait_record",
]
