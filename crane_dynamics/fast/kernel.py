"""ctypes view of the compiled C of the fast backend: the dynamics, the integrator and the foothold
walker's compiled ticks.

:class:`FastDynamics` wraps the generated ``crane_aba`` / ``crane_rnea`` / ``crane_gravity`` /
``crane_frames`` and ``crane_integrate`` for one model. :class:`CompiledTicks` runs the quiet ticks of a
C controller (the foothold walker, :class:`crane_rl.walking.walker_compiled.CompiledFootholdGait`, whose
start-up steps are the timed gait: :func:`timed_gait_params`) for a
:class:`~crane_dynamics.simulator.HybridSimulator`; the structures mirror those of ``tick.c``. The timed
gait's own fast path is not here: it runs the numba-compiled kernels (:mod:`crane_dynamics.fast.timed`).
:func:`mirrors` decides for both which objects have a compiled form.
"""

from __future__ import annotations

import ctypes
import inspect
import warnings
from typing import TYPE_CHECKING

import numpy as np

from crane_dynamics.coordinates import JOINT_FROM_PINNED_TORQUE, RELABEL_INV, TORQUE_MAP
from crane_dynamics.fast.build import load_library
from crane_dynamics.fast.codegen import frame_names, generate_source

if TYPE_CHECKING:
    from crane_dynamics.model import CraneModel
    from crane_dynamics.simulator import HybridSimulator, HybridState

_c_double_p = ctypes.POINTER(ctypes.c_double)
_D4 = ctypes.c_double * 4
_D5 = ctypes.c_double * 5

#: Stop codes of ``WalkerState.stop``.
STOP_NONE, STOP_MAX_TICKS, STOP_GUARD, STOP_TIME = 0, 1, 2, 3

#: Within these margins of a bound the compiled loop hands the tick to the reference code, which
#: decides (so both backends take the same decisions unless their states differ by more).
FORCE_MARGIN_N = 1e-6
LENGTH_MARGIN_M = 1e-9
ANGLE_MARGIN_RAD = 1e-9
SPEED_MARGIN_RADPS = 1e-9


class SimParams(ctypes.Structure):
    _fields_ = [
        ("control_dt_s", ctypes.c_double),
        ("substep_s", ctypes.c_double),
        ("substeps", ctypes.c_int),
        ("integrator", ctypes.c_int),
        ("max_time_s", ctypes.c_double),
        ("arm_height_m", ctypes.c_double),
        ("min_hip_height_m", ctypes.c_double),
        ("max_pitch_rad", ctypes.c_double),
        ("miss_depth_m", ctypes.c_double),
        ("scuff_depth_m", ctypes.c_double),
        ("friction_mu", ctypes.c_double),
        ("min_normal_force_n", ctypes.c_double),
        ("enforce_torque_limits", ctypes.c_int),
        ("stop_on_physics", ctypes.c_int),
        ("torque_limit_nm", _D4),
        ("speed_limit_radps", _D4),
        ("lowest_support_m", ctypes.c_double),
        ("force_margin_n", ctypes.c_double),
        ("length_margin_m", ctypes.c_double),
        ("angle_margin_rad", ctypes.c_double),
        ("speed_margin_radps", ctypes.c_double),
        ("relabel_inv", (ctypes.c_double * 25) * 2),
        ("torque_map", (ctypes.c_double * 20) * 2),
        ("joint_from_pinned", (ctypes.c_double * 20) * 2),
        ("swing_foot_frame", ctypes.c_int),
        ("stance_knee_frame", ctypes.c_int),
        ("hip_frame", ctypes.c_int),
        ("swing_knee_frame", ctypes.c_int),
    ]


class TerrainTable(ctypes.Structure):
    _fields_ = [("breaks_m", _c_double_p), ("heights_m", _c_double_p), ("n_breaks", ctypes.c_int)]


class JointCtrl(ctypes.Structure):
    """``tick.c``'s joint controller: PD (kind 0) or HF's bilinear fast path (kind 1)."""

    _fields_ = [
        ("kind", ctypes.c_int),
        ("kp", _D4),
        ("kd", _D4),
        ("limit_nm", _D4),
        ("scale_e", _D4),
        ("scale_de", _D4),
        ("slope_e", _D4),
        ("slope_de", _D4),
        ("coef", ((ctypes.c_double * 4) * 16) * 4),
    ]


class TimedGaitParams(ctypes.Structure):
    _fields_ = [
        ("step_time_s", ctypes.c_double),
        ("torso_lean_rad", ctypes.c_double),
        ("stance_knee_rad", ctypes.c_double),
        ("step_angle_rad", ctypes.c_double),
        ("swing_knee_peak_rad", ctypes.c_double),
        ("swing_knee_end_rad", ctypes.c_double),
        ("target_speed_mps", ctypes.c_double),
        ("speed_gain_rad_per_mps", ctypes.c_double),
        ("gravity_compensation", ctypes.c_int),
        ("ctrl", JointCtrl),
        ("shank_m", ctypes.c_double),
        ("thigh_m", ctypes.c_double),
    ]


class LegIk(ctypes.Structure):
    """``foothold.c``'s planar two-link leg IK (lengths, iteration settings, joint box)."""

    _fields_ = [
        ("thigh_m", ctypes.c_double),
        ("shank_m", ctypes.c_double),
        ("max_iterations", ctypes.c_int),
        ("damping", ctypes.c_double),
        ("lm_damping", ctypes.c_double),
        ("tolerance_m", ctypes.c_double),
        ("stall_rad", ctypes.c_double),
        ("reach_tolerance_m", ctypes.c_double),
        ("lower", ctypes.c_double * 2),
        ("upper", ctypes.c_double * 2),
    ]


class IkOutcome(ctypes.Structure):
    _fields_ = [
        ("status", ctypes.c_int),
        ("iterations", ctypes.c_int),
        ("error_m", ctypes.c_double),
        ("foot", ctypes.c_double * 2),
    ]


MLP_MAX_LAYERS, MLP_MAX_WIDTH, MLP_MAX_INPUTS = 4, 512, 8


class Mlp(ctypes.Structure):
    """``foothold.c``'s corrector network (the arrays it points to must outlive it)."""

    _fields_ = [
        ("n_inputs", ctypes.c_int),
        ("n_layers", ctypes.c_int),
        ("rows", ctypes.c_int * MLP_MAX_LAYERS),
        ("cols", ctypes.c_int * MLP_MAX_LAYERS),
        ("weight", _c_double_p * MLP_MAX_LAYERS),
        ("bias", _c_double_p * MLP_MAX_LAYERS),
        ("obs_scale", ctypes.c_double * MLP_MAX_INPUTS),
        ("dq_max", ctypes.c_double * 2),
    ]


class Correction(ctypes.Structure):
    _fields_ = [
        ("on", ctypes.c_int),
        ("net", Mlp * 4),
        ("lower_rad", _D4),
        ("upper_rad", _D4),
    ]


class Residual(ctypes.Structure):
    _fields_ = [
        ("on", ctypes.c_int),
        ("decision_period_ticks", ctypes.c_int),
        ("external", ctypes.c_int),
        ("net", Mlp),
        ("lower_rad", _D4),
        ("upper_rad", _D4),
        ("dq_max", ctypes.c_double * 2),
        ("obs_scale", ctypes.c_double * 7),
        ("max_phase", ctypes.c_double),
    ]


class FootholdParams(ctypes.Structure):
    """``foothold.c``'s constant walker parameters (filled by :mod:`crane_rl.walking.walker_compiled`)."""

    _fields_ = [
        ("startup", TimedGaitParams),
        ("stance_ctrl", JointCtrl * 2),
        ("startup_steps", ctypes.c_int),
        ("xfrac", ctypes.c_double),
        ("apex_phase", ctypes.c_double),
        ("descent_m_per_phase", ctypes.c_double),
        ("smooth_swing", ctypes.c_int),
        ("lift_phase", ctypes.c_double),
        ("lift_time_s", ctypes.c_double),
        ("max_reach_fraction", ctypes.c_double),
        ("jacobian_damping", ctypes.c_double),
        ("stance_knee_rad", ctypes.c_double),
        ("step_down_knee_end_phase", ctypes.c_double),
        ("step_down_knee_release", ctypes.c_double),
        ("transition_time_s", ctypes.c_double),
        ("feedforward_filter_s", ctypes.c_double),
        ("gravity_compensation", ctypes.c_int),
        ("thigh_m", ctypes.c_double),
        ("shank_m", ctypes.c_double),
        ("ik_closed_form", ctypes.c_int),
        ("ik", LegIk * 2),
        ("filter_on", ctypes.c_int),
        ("filter_min_normal_force_n", ctypes.c_double),
        ("filter_mu", ctypes.c_double),
        ("filter_speed_fraction", ctypes.c_double),
        ("correction", Correction),
        ("residual", Residual),
    ]


class FootholdState(ctypes.Structure):
    """``foothold.c``'s per-call walker state: the step's plan and what changes tick by tick."""

    _fields_ = [
        ("step_index", ctypes.c_int),
        ("start_x", ctypes.c_double),
        ("start_z", ctypes.c_double),
        ("target_x", ctypes.c_double),
        ("target_z", ctypes.c_double),
        ("apex_z", ctypes.c_double),
        ("hip_x0", ctypes.c_double),
        ("hip_travel", ctypes.c_double),
        ("lean_rad", ctypes.c_double),
        ("knee_extra", ctypes.c_double),
        ("has_lp", ctypes.c_int),
        ("lp_x", ctypes.c_double),
        ("lp_z", ctypes.c_double),
        ("has_offset", ctypes.c_int),
        ("delta", _D4),
        ("eps", _D4),
        ("ik_q", ctypes.c_double * 2),
        ("last_increment", ctypes.c_double * 2),
        ("residual_ticks", ctypes.c_int),
        ("residual_stance", ctypes.c_int),
        ("raw_increment", ctypes.c_double * 2),
        ("desired_speed_mps", ctypes.c_double),
        ("ik_outcomes", ctypes.c_int * 3),
        ("handover", ctypes.c_int),
    ]


class WalkerState(ctypes.Structure):
    _fields_ = [
        ("qp", _D5),
        ("vp", _D5),
        ("t_s", ctypes.c_double),
        ("step_start_s", ctypes.c_double),
        ("stance_foot_xz", ctypes.c_double * 2),
        ("swing_thigh_start_rad", ctypes.c_double),
        ("swing_knee_start_rad", ctypes.c_double),
        ("stance", ctypes.c_int),
        ("armed", ctypes.c_int),
        ("stop", ctypes.c_int),
    ]


def check_layouts(lib: ctypes.CDLL) -> None:
    """The C structures have the sizes of their ctypes mirrors (a mismatch would corrupt memory).

    Raises:
        FastBackendError: a structure differs (the C and the Python of the backend are out of step).
    """
    from crane_dynamics.fast.build import FastBackendError

    mirrors = (
        SimParams,
        TerrainTable,
        JointCtrl,
        TimedGaitParams,
        WalkerState,
        FootholdParams,
        FootholdState,
        LegIk,
        IkOutcome,
        Residual,
    )
    sizes = (ctypes.c_long * len(mirrors))()
    count = lib.crane_struct_sizes(sizes, len(mirrors))
    if count != len(mirrors):
        raise FastBackendError(
            f"the compiled library shares {count} structures and crane_dynamics/fast/kernel.py "
            f"{len(mirrors)}: they are out of step"
        )
    for mirror, size in zip(mirrors, sizes, strict=True):
        if ctypes.sizeof(mirror) != size:
            raise FastBackendError(
                f"{mirror.__name__} is {size} bytes in C and {ctypes.sizeof(mirror)} in Python: the compiled "
                "library and crane_dynamics/fast/kernel.py are out of step"
            )
    check_field_layout(lib)


def c_field_layout(lib: ctypes.CDLL) -> dict[tuple[str, str], tuple[int, int]]:
    """``(structure, field) -> (offset, size)`` [bytes] of every field the C shares with Python, from the
    library's own ``offsetof`` / ``sizeof`` table (``crane_struct_layout`` in ``foothold.c``)."""
    fn = lib.crane_struct_layout
    fn.restype = ctypes.c_int
    names_p, long_p = ctypes.POINTER(ctypes.c_char_p), ctypes.POINTER(ctypes.c_long)
    fn.argtypes = [names_p, names_p, long_p, long_p, ctypes.c_int]
    count = fn(None, None, None, None, 0)
    structures, fields = (ctypes.c_char_p * count)(), (ctypes.c_char_p * count)()
    offsets, sizes = (ctypes.c_long * count)(), (ctypes.c_long * count)()
    fn(structures, fields, offsets, sizes, count)
    return {(structures[i].decode(), fields[i].decode()): (offsets[i], sizes[i]) for i in range(count)}


def check_field_layout(lib: ctypes.CDLL, mirrors: tuple[type, ...] | None = None) -> None:
    """Every field of the ctypes mirrors lies where the C has it (offset and size), and the C shares no
    field the mirrors lack.

    Args:
        lib: the compiled library.
        mirrors: the ctypes structures to check (by default all those shared with ``tick.c`` and
            ``foothold.c``); each is compared with the C structure of its class name.

    Raises:
        FastBackendError: naming the first field (in the mirror's order) that differs.
    """
    from crane_dynamics.fast.build import FastBackendError

    mirrors = LAYOUT_MIRRORS if mirrors is None else mirrors
    layout = c_field_layout(lib)
    where = "the compiled library and crane_dynamics/fast/kernel.py are out of step"
    for mirror in mirrors:
        name = mirror.__name__
        in_c = {f for s, f in layout if s == name}
        if not in_c:
            raise FastBackendError(f"the compiled library has no layout of {name}: {where}")
        for field, _ in mirror._fields_:
            desc = getattr(mirror, field)
            got = layout.get((name, field))
            if got is None:
                raise FastBackendError(f"{name}.{field} is in Python and not in C: {where}")
            if got != (desc.offset, desc.size):
                raise FastBackendError(
                    f"{name}.{field} is at byte {got[0]} ({got[1]} bytes) in C and at byte {desc.offset} "
                    f"({desc.size} bytes) in Python: {where}"
                )
        extra = sorted(in_c - {f for f, _ in mirror._fields_})
        if extra:
            raise FastBackendError(f"{name}.{extra[0]} is in C and not in Python: {where}")


#: The structures whose every field is checked against the C's own offsets (:func:`check_field_layout`).
LAYOUT_MIRRORS = (
    SimParams,
    TerrainTable,
    JointCtrl,
    TimedGaitParams,
    WalkerState,
    Mlp,
    Correction,
    Residual,
    LegIk,
    IkOutcome,
    FootholdParams,
    FootholdState,
)


def _ptr(array: np.ndarray):
    return array.ctypes.data_as(_c_double_p)


class ReferenceLoopWarning(RuntimeWarning):
    """An object the fast backend would compile is a subclass of, or a patched, class the C mirrors: the
    rollout runs on the reference loop instead (said once per class and process)."""


_said_reference_loop: set[type] = set()


def _replaced_methods(obj, cls: type) -> list[str]:
    """The methods of ``cls`` that ``obj`` replaces in its own ``__dict__`` (monkeypatched on the
    instance)."""
    own = getattr(obj, "__dict__", None)
    if not own:
        return []
    names = set()
    for klass in cls.__mro__[:-1]:  # not object
        for name, value in vars(klass).items():
            if name.startswith("__"):
                continue
            if inspect.isfunction(value) or isinstance(value, (staticmethod, classmethod, property)):
                names.add(name)
    return sorted(name for name in names if name in own)


def mirrors(obj, cls: type) -> bool:
    """Whether the compiled code mirrors ``obj``: it is exactly a ``cls`` (the C copies that class's
    code, not a subclass's) and replaces none of its methods on the instance.

    A subclass of ``cls`` or an instance with a replaced method gets False and one
    :class:`ReferenceLoopWarning` per class and process saying it runs on the reference loop; an object of
    an unrelated type gets False silently (it simply has no compiled form).
    """
    kind = type(obj)
    if kind is cls:
        replaced = _replaced_methods(obj, cls)
        if not replaced:
            return True
        why = f"a {cls.__name__} with {', '.join(replaced)} replaced on the instance"
    elif isinstance(obj, cls):
        why = f"{kind.__qualname__} (a subclass of {cls.__name__})"
    else:
        return False
    if kind not in _said_reference_loop:
        _said_reference_loop.add(kind)
        warnings.warn(
            f"{why} runs on the reference loop: the fast backend compiles only the exact classes its "
            "compiled code mirrors",
            ReferenceLoopWarning,
            stacklevel=2,
        )
    return False


class FastDynamics:
    """The compiled dynamics of one model's pinned chain.

    Args:
        crane: the model; its pinned chain must be planar (revolute-y joints), else
            :class:`~crane_dynamics.exceptions.ModelError`.

    Raises:
        FastBackendError: no C compiler or a failed compile.
    """

    def __init__(self, crane: CraneModel):
        source = generate_source(crane.pinned)
        self.lib = load_library(source, validate=check_layouts)
        self.frame_names = frame_names(crane.pinned)
        lib = self.lib
        lib.crane_integrate.argtypes = [
            _c_double_p,
            _c_double_p,
            _c_double_p,
            ctypes.c_double,
            ctypes.c_int,
            ctypes.c_int,
            _c_double_p,
        ]

    def aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations (5,) [rad/s²] and the stance foot's ground force ``(f_x, f_z)`` [N]."""
        q, v, tau = (np.ascontiguousarray(x, dtype=float) for x in (q, v, tau))
        a, f = np.empty(5), np.empty(2)
        self.lib.crane_aba_force(_ptr(q), _ptr(v), _ptr(tau), _ptr(a), _ptr(f))
        return a, f

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Inverse dynamics ``M a + h`` (5,) [N m]."""
        q, v, a = (np.ascontiguousarray(x, dtype=float) for x in (q, v, a))
        tau = np.empty(5)
        self.lib.crane_rnea_torque(_ptr(q), _ptr(v), _ptr(a), _ptr(tau))
        return tau

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques (5,) [N m]."""
        q = np.ascontiguousarray(q, dtype=float)
        g = np.empty(5)
        self.lib.crane_gravity_torque(_ptr(q), _ptr(g))
        return g

    def frames(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """``(x, z)`` [m] of each frame relative to the stance foot."""
        q = np.ascontiguousarray(q, dtype=float)
        xz = np.empty(2 * len(self.frame_names))
        self.lib.crane_frame_positions(_ptr(q), _ptr(xz))
        return {name: xz[2 * i : 2 * i + 2] for i, name in enumerate(self.frame_names)}

    def integrate(
        self,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        step_s: float,
        n_steps: int,
        integrator: int,
        a_start: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``n_steps`` steps of ``step_s`` [s] under constant pinned torques.

        ``integrator``: 0 RK4, 1 semi-implicit Euler; ``a_start``: the accelerations at the start if known.
        """
        q = np.array(q, dtype=float)
        v = np.array(v, dtype=float)
        tau = np.ascontiguousarray(tau, dtype=float)
        a = None if a_start is None else _ptr(np.ascontiguousarray(a_start, dtype=float))
        self.lib.crane_integrate(_ptr(q), _ptr(v), _ptr(tau), step_s, n_steps, integrator, a)
        return q, v


def sim_params(sim: HybridSimulator, names: list[str]) -> SimParams:
    """``tick.c``'s simulator parameters for ``sim``."""
    cfg, p = sim.config, SimParams()
    p.control_dt_s = cfg.control_dt_s
    p.substeps = cfg.substeps
    p.substep_s = cfg.control_dt_s / cfg.substeps
    p.integrator = 0 if cfg.integrator == "rk4" else 1
    p.max_time_s = cfg.max_time_s
    p.arm_height_m = cfg.arm_height_m
    p.min_hip_height_m = cfg.min_hip_height_m
    p.max_pitch_rad = cfg.max_pitch_rad
    p.miss_depth_m = cfg.miss_depth_m
    # The frictional model takes a swing foot below the ground (before it has lifted) as a contact: the
    # compiled ticks hand such a period to the Python loop at once, as they do a scuff.
    p.scuff_depth_m = 0.0 if cfg.contact_model == "frictional" else cfg.scuff_depth_m
    p.friction_mu = cfg.friction_mu
    p.min_normal_force_n = cfg.min_normal_force_n
    p.enforce_torque_limits = int(cfg.enforce_torque_limits)
    # The frictional model changes modes where the pinned one would stop: the same forces are watched.
    p.stop_on_physics = int(cfg.physics_checks == "stop" or cfg.contact_model == "frictional")
    p.torque_limit_nm[:] = [float(x) for x in sim.torque_limits_nm]
    p.speed_limit_radps[:] = [float(x) for x in sim.params.velocity_limits_radps]
    p.lowest_support_m = sim.terrain.lowest_support_m
    p.force_margin_n, p.length_margin_m = FORCE_MARGIN_N, LENGTH_MARGIN_M
    p.angle_margin_rad, p.speed_margin_radps = ANGLE_MARGIN_RAD, SPEED_MARGIN_RADPS
    for s in (0, 1):
        p.relabel_inv[s][:] = [float(x) for x in RELABEL_INV[s].ravel()]
        p.torque_map[s][:] = [float(x) for x in TORQUE_MAP[s].ravel()]
        p.joint_from_pinned[s][:] = [float(x) for x in JOINT_FROM_PINNED_TORQUE[s].ravel()]
    index = {name: i for i, name in enumerate(names)}
    p.swing_foot_frame = index["swing_foot"]
    p.stance_knee_frame = index["stance_knee"]
    p.hip_frame = index["hip"]
    p.swing_knee_frame = index["swing_knee"]
    return p


def simulator_tables(sim: HybridSimulator, frame_names: list[str]):
    """``tick.c``'s simulator parameters and terrain table for ``sim``, and the arrays the table points
    to (keep them alive as long as the table)."""
    breaks = np.ascontiguousarray(sim.terrain.breaks_m, dtype=float)
    heights = np.ascontiguousarray(sim.terrain.heights_m, dtype=float)
    return (
        sim_params(sim, frame_names),
        TerrainTable(_ptr(breaks), _ptr(heights), len(breaks)),
        (breaks, heights),
    )


def joint_ctrl(controller) -> JointCtrl | None:
    """``tick.c``'s form of a :class:`~crane_dynamics.controllers.pd.PDController` or
    :class:`~crane_dynamics.controllers.hf.HFController` (exact types, see :func:`mirrors`); None for any
    other."""
    from crane_dynamics.controllers.hf import HFController
    from crane_dynamics.controllers.pd import PDController

    c = JointCtrl()
    if mirrors(controller, PDController):
        c.kind = 0
        c.kp[:] = [float(x) for x in controller.kp]
        c.kd[:] = [float(x) for x in controller.kd]
        c.limit_nm[:] = [float(x) for x in controller.torque_limits_nm]
        return c
    if mirrors(controller, HFController):
        c.kind = 1
        for j, (se, sd, ke, kd, tmax, base) in enumerate(controller._joint_params):
            c.scale_e[j], c.scale_de[j], c.slope_e[j], c.slope_de[j], c.limit_nm[j] = se, sd, ke, kd, tmax
            for cell in range(16):
                c.coef[j][cell][:] = list(controller._coef_rows[base + cell])
        return c
    return None


#: The timed gait's settings the compiled code reads: ``TimedGaitParams`` (``tick.c``) and ``TIMED_GAIT``
#: (:mod:`crane_dynamics.kernels.records`) field -> field of :class:`~crane_dynamics.gait.GaitConfig`
#: (:func:`timed_gait_params` and :func:`crane_dynamics.fast.timed.timed_gait_record` pack from it; the joint
#: controller is packed by :func:`joint_ctrl`, the leg lengths from the model).
TIMED_GAIT_SETTINGS: dict[str, str] = {
    "step_time_s": "step_time_s",
    "torso_lean_rad": "torso_lean_rad",
    "stance_knee_rad": "stance_knee_rad",
    "step_angle_rad": "step_angle_rad",
    "swing_knee_peak_rad": "swing_knee_peak_rad",
    "swing_knee_end_rad": "swing_knee_end_rad",
    "target_speed_mps": "target_speed_mps",
    "speed_gain_rad_per_mps": "speed_gain_rad_per_mps",
    "gravity_compensation": "gravity_compensation",
}


def timed_gait_params(gait, sim: HybridSimulator) -> TimedGaitParams | None:
    """``tick.c``'s parameters of a :class:`~crane_dynamics.gait.TimedGait` whose joint controller has a
    compiled form (PD, HF); None otherwise (a subclass of the gait, the simulator or the terrain too:
    :func:`mirrors`)."""
    from crane_dynamics.gait import TimedGait
    from crane_dynamics.simulator import HybridSimulator
    from crane_dynamics.terrain import Terrain

    # tick.c mirrors the simulator's guards and the terrain's table too: a subclass of either runs in Python.
    if not (mirrors(gait, TimedGait) and mirrors(sim, HybridSimulator) and mirrors(sim.terrain, Terrain)):
        return None
    ctrl = joint_ctrl(gait.joint_controller)
    if ctrl is None:
        return None
    cfg, g = gait.config, TimedGaitParams()
    for c_name, setting in TIMED_GAIT_SETTINGS.items():
        setattr(g, c_name, getattr(cfg, setting))
    g.ctrl = ctrl
    g.shank_m, g.thigh_m = sim.params.shank.length_m, sim.params.thigh.length_m
    return g


class CompiledTicks:
    """Quiet ticks of a C controller, run in chunks into reusable record buffers.

    ``state.stop`` after :meth:`run`: ``STOP_MAX_TICKS`` (the chunk was full), ``STOP_GUARD`` (the next
    period is for the reference code) or ``STOP_TIME`` (the time limit is near).

    Args:
        sim: the simulator (its model, terrain and config are read once).
        compiled: the controller's compiled form
            (:class:`crane_rl.walking.walker_compiled.CompiledFootholdGait`): its kernel name, ``tick.c``
            parameters, per-call state and how it syncs the Python controller after a chunk.
        chunk: ticks per call at most.
    """

    def __init__(self, sim: HybridSimulator, compiled, chunk: int = 4096):
        self.sim = sim
        self.fast = sim.fast_dynamics
        self.params, self.terrain, self._tables = simulator_tables(sim, self.fast.frame_names)
        self.compiled = compiled
        self.chunk = chunk
        self.t = np.empty(chunk)
        self.qp = np.empty((chunk, 5))
        self.vp = np.empty((chunk, 5))
        self.tau = np.empty((chunk, 4))
        self.force = np.empty((chunk, 2))
        self.q_ref = np.empty((chunk, 4))
        self.phase = np.empty(chunk)
        self.state = WalkerState()
        self._fn = getattr(self.fast.lib, compiled.kernel)
        self._fn.restype = ctypes.c_int
        head = [ctypes.byref(self.params), ctypes.byref(self.terrain), ctypes.byref(compiled.params)]
        if compiled.cstate is not None:
            head.append(ctypes.byref(compiled.cstate))
        self._head = tuple(head) + (ctypes.byref(self.state),)
        records = [_ptr(self.t), _ptr(self.qp), _ptr(self.vp), _ptr(self.tau), _ptr(self.force)]
        if compiled.logs:
            records += [_ptr(self.q_ref), _ptr(self.phase)]
        self._records = tuple(records)
        self._locate = self.fast.lib.crane_locate_touchdown
        self._locate.restype = ctypes.c_double

    def set_time_limit(self, t_s: float) -> None:
        """The compiled loop stops before a period that would start at or past ``t_s`` [s]."""
        self.params.max_time_s = t_s

    @property
    def armed(self) -> bool:
        """The touchdown arming flag after the last :meth:`run`."""
        return bool(self.state.armed)

    def run(self, state: HybridState, armed: bool, max_ticks: int) -> int:
        """Commit up to ``max_ticks`` quiet ticks from ``state`` (updated in place); returns how many.

        The records of the committed ticks are ``self.t[:n]`` etc.; :attr:`armed` is the arming flag
        after them; the Python controller is synced with what the compiled one changed.
        """
        st = self.state
        st.qp[:] = state.qp.tolist()
        st.vp[:] = state.vp.tolist()
        st.t_s, st.step_start_s = state.t_s, state.step_start_s
        st.stance_foot_xz[:] = [float(x) for x in state.stance_foot_xz]
        st.stance, st.armed = state.stance, int(armed)
        self.compiled.pack(state, st)
        start = state.copy()
        n = self._fn(*self._head, min(max_ticks, self.chunk), *self._records)
        if n:
            state.qp = self.qp[n - 1].copy()
            state.vp = self.vp[n - 1].copy()
            state.t_s = st.t_s
            self.compiled.unpack(self, n, start)
        return n

    @property
    def chunk_was_full(self) -> bool:
        """The last :meth:`run` stopped at its tick budget, not at a period for the reference code."""
        return self.state.stop == STOP_MAX_TICKS

    def locate_touchdown(
        self, state: HybridState, tau_p: np.ndarray, ap_start: np.ndarray
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """:meth:`HybridSimulator._locate_touchdown <crane_dynamics.simulator.HybridSimulator>` in C:
        the step ``h`` [s] to the touchdown and the state there."""
        q0, v0 = (np.ascontiguousarray(x, dtype=float) for x in (state.qp, state.vp))
        tau_p, ap_start = (np.ascontiguousarray(x, dtype=float) for x in (tau_p, ap_start))
        foot = np.ascontiguousarray(state.stance_foot_xz, dtype=float)
        q, v = np.empty(5), np.empty(5)
        h = self._locate(
            ctypes.byref(self.params),
            ctypes.byref(self.terrain),
            *(_ptr(x) for x in (q0, v0, tau_p, ap_start, foot, q, v)),
        )
        return float(h), q, v


__all__ = [
    "CompiledTicks",
    "Correction",
    "FootholdParams",
    "Mlp",
    "Residual",
    "FootholdState",
    "IkOutcome",
    "LegIk",
    "JointCtrl",
    "joint_ctrl",
    "mirrors",
    "ReferenceLoopWarning",
    "FastDynamics",
    "LAYOUT_MIRRORS",
    "c_field_layout",
    "check_field_layout",
    "check_layouts",
    "STOP_GUARD",
    "STOP_MAX_TICKS",
    "STOP_NONE",
    "STOP_TIME",
    "sim_params",
    "TIMED_GAIT_SETTINGS",
    "timed_gait_params",
]
