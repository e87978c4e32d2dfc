"""The same walker in a second physics engine: ``crane walk --engine mujoco``.

The walking controller of a run (the timed PD gait, the foothold walker with PD or HF, HFCDDPG,
HFCDDPG-CL: the very object :func:`crane_rl.walking.walks.build_controller` builds) is driven from outside
by MuJoCo instead of crane's hybrid simulator. The robot is
:func:`crane_dynamics.fast.mujoco_model.walker_mjcf` (generated from ``urdf/crane.urdf``: 3 mm sphere feet,
the terrain as boxes eroded by the foot radius, capsules on the links, motors limited to the URDF's
effort), with the run's friction coefficient ``SimConfig.friction_mu`` on every contact and the contact
settings of :class:`~crane_dynamics.fast.mujoco_model.MujocoConfig` (0.5 ms steps, ``implicitfast``,
elliptic cone, solref 1 ms / 2, solimp 0.95 / 0.99 / 1 mm; ``crane walk --set mujoco.KEY=VALUE``).

**What a walker needs from its host** (:class:`MujocoHost`): the state as a
:class:`~crane_dynamics.simulator.HybridState` (pinned coordinates relative to the stance foot, the stance
foot's position), the stance label, the step index, the step's start time, and, at a touchdown, the leg
swap *before* ``on_touchdown``. The host calls only the walker's public protocol: ``reset(state, sim)``
once, ``torque(state, sim)`` once per control period (held over the period), ``on_touchdown(state, sim)``
after each swap. ``sim`` is a :class:`~crane_dynamics.simulator.HybridSimulator` of the same robot and
terrain that is never stepped: the walker reads kinematics, the pinned model (gravity compensation, the
contact filter) and the control period from it. Its velocities are those relative to the stance foot,
as in crane's own frictional model: a sliding stance foot is invisible to the walker.

**One control period** (``SimConfig.control_dt_s``, 1 ms): the walker's torque, clipped to the URDF's
effort limits, is held over ``control_dt_s / timestep_s`` MuJoCo steps; each step's contacts are read
(force on each foot in world x/z, which robot geom touches the terrain, the contact normal).

**Touchdown**: the swing foot's contact becoming active (a MuJoCo contact with a positive normal force in
any step of the period), once the swing foot has risen ``SimConfig.arm_height_m`` above the terrain since
the last touchdown (crane's arming rule) and at least ``MujocoConfig.min_swing_time_s`` (50 ms) has
passed since it. The legs swap at the end of that period (or, with
``MujocoConfig.landing_settle_speed_mps`` set, once the landing foot has come to rest): a pre-swap and a
post-swap sample share its time, as crane's pre- and post-impact samples do. There is no instantaneous
impact (MuJoCo's landing takes a millisecond or two of stiff, soft contact), so the impact record carries
the landing's impulse and no energy loss (NaN); the touchdown time is resolved to the control period
(crane locates its touchdowns to 1e-15 s). A touchdown whose contact normal is more horizontal than
vertical is a hit of a vertical face (``riser_hit`` on stairs, ``edge_hit`` on stones), which ends the
run as in crane.

**Falls**, by crane's own criteria (:meth:`HybridSimulator.check_failure`): torso pitch, hip height above
the stance foot, a knee below the terrain, the swing foot in a gap; besides, the stance foot in a gap
(``missed_stone``) and any contact of a torso, thigh or shank capsule with the terrain (``fall``: "left
shank on the ground"). A joint over its speed limit is counted by the metrics, not stopped (crane's
frictional model does the same). ``SimConfig`` settings MuJoCo has no use for (integrator, substeps,
contact model, physics checks, free step) are ignored; ``backend`` still picks the walker's compiled IK.

**Outputs**: a :class:`~crane_dynamics.simulator.SimResult` as crane's (the same metric code,
:func:`crane_rl.walking.walks.walk_run`, computes ``metrics.json``; ``trajectory.npz``, ``footholds.png``,
``replay.html`` are written by :func:`crane_rl.walking.walks.write_walk`). Per sample ``i``:
``foot_force[i, k]`` is MuJoCo's mean contact force ``(f_x, f_z)`` [N] on foot ``k`` (0 left, 1 right)
over the control period that starts at ``i`` (the last sample and a pre-swap sample: the period that ends
there), ``grf[i]`` the stance foot's, ``contact_mode[i, k]`` the foot's mode over that period (air: no
contact force; stick / slide: slower / faster along the ground than ``MujocoConfig.stick_speed_mps`` at
the period's end), ``stance_foot_v[i]`` the stance foot's velocity [m/s]; ``support`` is None (it names
crane's integrators). ``metrics.json`` names the engine in its ``spec`` and holds the MuJoCo settings
under ``mujoco``.

If the ``mujoco`` package is missing, :func:`require_mujoco` raises :class:`MujocoUnavailableError` (one
line, exit code 2 on the command line) naming the extra that installs it.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin

from crane_dynamics.contact_modes import AIR, SLIDE, STICK, describe_change
from crane_dynamics.coordinates import pinned_from_floating
from crane_dynamics.events import EventKind
from crane_dynamics.exceptions import CraneError
from crane_dynamics.fast.mujoco_model import MujocoConfig, substeps, walker_mjcf
from crane_dynamics.impact import ImpactResult
from crane_dynamics.model import FOOT_FRAMES, CraneModel, default_crane
from crane_dynamics.simulator import Event, HybridSimulator, HybridState, ImpactRecord, SimResult
from crane_dynamics.terrain import Terrain

#: Names of the link capsules as the fall events say them.
_LINK_WORDS = {
    "torso": "torso",
    "left_thigh": "left thigh",
    "right_thigh": "right thigh",
    "left_shank": "left shank",
    "right_shank": "right shank",
}


class MujocoUnavailableError(CraneError):
    """The ``mujoco`` package, which ``--engine mujoco`` needs, is not installed."""


def require_mujoco():
    """The ``mujoco`` module.

    Raises:
        MujocoUnavailableError: it is not installed (the message names the extras that install it).
    """
    try:
        import mujoco
    except ImportError:
        raise MujocoUnavailableError(
            "engine mujoco needs the mujoco package, which is not installed: "
            'pip install -e ".[test]" (or the bench extra, pip install -e ".[bench]")'
        ) from None
    return mujoco


@dataclass
class PeriodContacts:
    """What MuJoCo's contacts did over one control period.

    Attributes:
        foot_force: mean ground force ``(f_x, f_z)`` [N] on each foot (2, 2) over the period.
        touched: each foot had a contact with a positive normal force in some step (2,).
        normal: the last such contact's normal (x, z) pointing out of the terrain, per foot (2, 2).
        links: names of the link capsules that touched the terrain.
    """

    foot_force: np.ndarray
    touched: np.ndarray
    normal: np.ndarray
    links: list[str]


class MujocoEngine:
    """CRANE in MuJoCo on a terrain: its state in crane's floating coordinates and a held-torque period.

    Args:
        crane: the robot.
        terrain: the ground.
        friction_mu: Coulomb friction coefficient of every contact [-].
        config: MuJoCo settings.
        control_dt_s: control period [s]; a whole number of ``config.timestep_s``.

    Raises:
        MujocoUnavailableError: ``mujoco`` is not installed.
        ValueError: the control period is not a whole number of MuJoCo steps.
    """

    def __init__(
        self,
        crane: CraneModel,
        terrain: Terrain,
        friction_mu: float,
        config: MujocoConfig | None = None,
        control_dt_s: float = 1e-3,
    ) -> None:
        self.mujoco = require_mujoco()
        self.config = config or MujocoConfig()
        self.substeps = substeps(control_dt_s, self.config.timestep_s)
        self.control_dt_s = control_dt_s
        self.crane = crane
        self.xml = walker_mjcf(crane, terrain, friction_mu, self.config)
        mj = self.mujoco
        self.model = mj.MjModel.from_xml_string(self.xml)
        self.data = mj.MjData(self.model)
        geom = self.model.geom
        self._foot_geoms = [geom(name).id for name in FOOT_FRAMES]
        self._link_geoms = {
            geom(name).id: name
            for name in _LINK_WORDS
            if mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_GEOM, name) >= 0
        }
        self._force6 = np.zeros(6)
        self._pin_data = crane.floating.createData()
        self._foot_frames = [crane.floating.getFrameId(f) for f in FOOT_FRAMES]

    # -- state -------------------------------------------------------------------------------------------
    def set_floating(self, q: np.ndarray, v: np.ndarray) -> None:
        """Set MuJoCo's state to crane's floating ``q``, ``v`` (7,) each (``(x, z, pitch, q1..q4)``)."""
        self.data.qpos[:] = q
        self.data.qvel[:] = v
        self.mujoco.mj_forward(self.model, self.data)

    def floating(self) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's state as crane's floating ``q``, ``v`` (7,) each (copies)."""
        return self.data.qpos.copy(), self.data.qvel.copy()

    @property
    def time_s(self) -> float:
        """MuJoCo's simulated time [s]."""
        return float(self.data.time)

    def feet(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Both feet's positions and velocities ``(x, z)`` [m, m/s], (2, 2) each, left then right (crane's
        kinematics; the tests hold them to MuJoCo's sites to 1e-12)."""
        model, data = self.crane.floating, self._pin_data
        pin.forwardKinematics(model, data, q, v)
        pos = np.empty((2, 2))
        vel = np.empty((2, 2))
        for k, frame in enumerate(self._foot_frames):
            pos[k] = pin.updateFramePlacement(model, data, frame).translation[[0, 2]]
            vel[k] = pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear[[0, 2]]
        return pos, vel

    # -- stepping ----------------------------------------------------------------------------------------
    def period(self, tau: np.ndarray) -> PeriodContacts:
        """Hold joint torques ``tau`` (q1..q4) [N m] over one control period; its contacts."""
        mj, model, data = self.mujoco, self.model, self.data
        data.ctrl[:] = tau
        force = np.zeros((2, 2))
        touched = np.zeros(2, dtype=bool)
        normal = np.zeros((2, 2))
        links: list[str] = []
        f6 = self._force6
        for _ in range(self.substeps):
            mj.mj_step(model, data)
            # The contacts of this step were found at its start and their forces act over it.
            for i in range(data.ncon):
                contact = data.contact[i]
                g1, g2 = int(contact.geom[0]), int(contact.geom[1])
                mj.mj_contactForce(model, data, i, f6)
                if f6[0] <= 0.0:
                    continue
                frame = contact.frame.reshape(3, 3)
                # The contact frame's normal points from geom1 to geom2; the force acts on geom2 along it.
                on_geom2 = frame.T @ f6[:3]
                for g, sign in ((g1, -1.0), (g2, 1.0)):
                    if g in self._foot_geoms:
                        k = self._foot_geoms.index(g)
                        world = sign * on_geom2
                        force[k] += world[[0, 2]]
                        touched[k] = True
                        out = sign * frame[0]  # out of the terrain, into the foot
                        normal[k] = out[[0, 2]]
                    elif g in self._link_geoms and self._link_geoms[g] not in links:
                        links.append(self._link_geoms[g])
        return PeriodContacts(force / self.substeps, touched, normal, links)


class MujocoHost:
    """The walker's host in MuJoCo: it keeps the walker's view of the robot (:class:`HybridState`),
    runs control periods, tells touchdowns and falls, and records the samples of a :class:`SimResult`.

    Args:
        engine: the MuJoCo robot.
        sim: crane's simulator of the same robot and terrain, used read-only (kinematics, settings).
        controller: the walking controller (reset here).
        initial: the start (a crane state; its floating form is MuJoCo's start).
        n_steps: touchdowns to simulate (None: until ``sim.config.max_time_s``).
        progress: show a tqdm bar over steps.

    Attributes:
        state: the walker's current view (stance label, step index, step start, pinned state).
        done: the run has ended (``termination`` says how).
    """

    def __init__(
        self,
        engine: MujocoEngine,
        sim: HybridSimulator,
        controller,
        initial: HybridState,
        n_steps: int | None = None,
        progress: bool = False,
    ) -> None:
        self.engine, self.sim, self.controller, self.n_steps = engine, sim, controller, n_steps
        cfg = sim.config
        self._dt = engine.control_dt_s
        self._tau_max = np.asarray(sim.params.effort_limits_nm, dtype=float)
        self._clip = cfg.enforce_torque_limits
        self._lowest = sim.terrain.lowest_support_m
        q, v = sim.floating_state(initial)
        engine.set_floating(q, v)
        self.state = self._view(q, v, initial.stance, initial.t_s, initial.step_start_s, initial.step_index)
        self._armed = False
        self._landing: tuple[float, np.ndarray] | None = None  # (contact time [s], impulse so far [N s])
        self._modes: tuple[int, int] | None = None
        self.termination = EventKind.TIME_LIMIT
        self.done = False
        self.wall_time_s = 0.0
        self.events: list[Event] = []
        self.impacts: list[ImpactRecord] = []
        self._rows: dict[str, list] = {
            k: [] for k in ("t", "qp", "vp", "stance", "foot", "tau", "force", "mode", "foot_v")
        }
        self._bar = None
        if progress:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=n_steps, desc="steps", unit="step", disable=None)
        controller.reset(self.state, sim)
        self._add(self.state, np.zeros(4))

    # -- the walker's view ---------------------------------------------------------------------------------
    def _view(self, q, v, stance: int, t_s: float, step_start_s: float, step_index: int) -> HybridState:
        """The walker's state from MuJoCo's: pinned coordinates on ``stance``, its foot where it is."""
        pos, vel = self.engine.feet(q, v)
        self._feet, self._feet_v = pos, vel
        qp, vp = pinned_from_floating(q, v, stance)
        return HybridState(qp, vp, stance, pos[stance].copy(), t_s, step_start_s, step_index)

    def _add(self, state: HybridState, tau: np.ndarray) -> None:
        rows = self._rows
        rows["t"].append(state.t_s)
        rows["qp"].append(state.qp.copy())
        rows["vp"].append(state.vp.copy())
        rows["stance"].append(state.stance)
        rows["foot"].append(state.stance_foot_xz.copy())
        rows["tau"].append(np.asarray(tau, dtype=float).copy())
        rows["force"].append(np.full((2, 2), np.nan))
        rows["mode"].append((AIR, AIR))
        rows["foot_v"].append(self._feet_v[state.stance].copy())

    def _set_last(self, force: np.ndarray, modes: tuple[int, int]) -> None:
        self._rows["force"][-1] = force
        self._rows["mode"][-1] = modes

    def _fail(self, event: Event | None) -> bool:
        if event is None:
            return False
        self.events.append(event)
        self.termination = event.kind
        self.done = True
        return True

    # -- the loop ------------------------------------------------------------------------------------------
    def advance(self, until_t_s: float | None = None) -> bool:
        """Run control periods until the run ends or its time reaches ``until_t_s`` [s] (None: the time
        limit); returns ``done``."""
        t0 = time.perf_counter()
        max_time = self.sim.config.max_time_s
        limit = max_time if until_t_s is None else min(float(until_t_s), max_time)
        while not self.done and self.state.t_s < limit - 1e-12:
            self._period()
        if not self.done and not self.state.t_s < max_time - 1e-12:
            self.done = True
        self.wall_time_s += time.perf_counter() - t0
        return self.done

    def _period(self) -> None:
        sim, cfg, eng, state = self.sim, self.sim.config, self.engine, self.state
        tau = np.asarray(self.controller.torque(state, sim), dtype=float)
        if self._clip:
            tau = np.clip(tau, -self._tau_max, self._tau_max)
        contacts = eng.period(tau)
        q, v = eng.floating()
        t = state.t_s + self._dt
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            self._fail(Event(EventKind.NON_FINITE, t, float("nan"), "state became NaN/inf"))
            return
        post = self._view(q, v, state.stance, t, state.step_start_s, state.step_index)
        modes = self._modes_of(contacts)
        self._set_last(contacts.foot_force, modes)
        self._say_modes(modes, post, contacts.foot_force)
        self.state = post
        self._add(post, tau)
        swing = 1 - post.stance
        swing_xz = self._feet[swing]
        if self._fail(self._fall(post, swing_xz, contacts)):
            self._set_last(contacts.foot_force, modes)
            return
        terrain = sim.terrain
        if not self._armed:
            self._armed = float(swing_xz[1]) - terrain.height(float(swing_xz[0])) > cfg.arm_height_m
        if self._landing is None:
            landed = (
                self._armed
                and contacts.touched[swing]
                and post.time_in_step_s >= eng.config.min_swing_time_s - 1e-12
            )
            if not landed:
                return
            if self._face_hit(post, contacts):
                return
            self._landing = (post.t_s, np.zeros(2))
        since, impulse = self._landing
        impulse += contacts.foot_force[swing] * self._dt
        settle = eng.config.landing_settle_speed_mps
        settled = settle is None or float(np.hypot(*self._feet_v[swing])) <= settle
        if settled or post.t_s - since >= eng.config.max_landing_time_s - 1e-12:
            self._set_last(contacts.foot_force, modes)  # the pre-swap sample: the period that ends there
            self._touchdown(post, q, v, impulse)

    def _modes_of(self, contacts: PeriodContacts) -> tuple[int, int]:
        stick = self.engine.config.stick_speed_mps
        return tuple(  # type: ignore[return-value]
            AIR if not contacts.touched[k] else (STICK if abs(self._feet_v[k][0]) <= stick else SLIDE)
            for k in (0, 1)
        )

    def _say_modes(self, modes: tuple[int, int], state: HybridState, forces: np.ndarray) -> None:
        """A change of the feet's contact modes as an event (as crane's frictional model records them)."""
        before, self._modes = self._modes, modes
        if before is None or before == modes:
            return
        k = next(k for k in range(2) if modes[k] != before[k])
        x = float(self.sim.hip_xz(state)[0][0])
        self.events.append(
            Event(
                EventKind.CONTACT_MODE,
                state.t_s,
                x,
                describe_change(before, modes),
                (float(forces[k][0]), float(forces[k][1])),
            )
        )

    def _fall(self, state: HybridState, swing_xz: np.ndarray, contacts: PeriodContacts) -> Event | None:
        """crane's fall criteria, the stance foot in a gap, and a link capsule on the terrain."""
        event = self.sim.check_failure(state, swing_xz)
        if event is not None:
            return event
        terrain, foot = self.sim.terrain, state.stance_foot_xz
        if not terrain.is_support(float(foot[0])) and foot[1] < self._lowest - self.sim.config.miss_depth_m:
            return Event(EventKind.FALL, state.t_s, float(foot[0]), "the stance foot fell into a gap")
        if contacts.links:
            words = " and ".join(_LINK_WORDS[name] for name in contacts.links)
            x = float(self.sim.hip_xz(state)[0][0])
            return Event(EventKind.FALL, state.t_s, x, f"{words} on the ground (MuJoCo contact)")
        return None

    def _face_hit(self, state: HybridState, contacts: PeriodContacts) -> bool:
        """The swing foot's first contact is on a vertical face (its normal more horizontal than
        vertical): the run ends with the terrain's face-hit event."""
        swing = 1 - state.stance
        nx, nz = contacts.normal[swing]
        if abs(nx) <= abs(nz):
            return False
        terrain, foot = self.sim.terrain, self._feet[swing]
        return self._fail(
            Event(
                terrain.face_hit_event,
                state.t_s,
                float(foot[0]),
                f"swing foot hit a vertical face at z={foot[1]:.4f} m (surface at "
                f"{terrain.height(float(foot[0])):.4f} m)",
            )
        )

    def _touchdown(self, pre: HybridState, q, v, impulse: np.ndarray) -> None:
        """The swing foot's landing has settled in the period that ended at ``pre``: swap the legs and
        tell the walker."""
        sim, terrain = self.sim, self.sim.terrain
        new_stance = 1 - pre.stance
        foot = self._feet[new_stance].copy()
        self._landing = None
        trailing_v = self._feet_v[pre.stance].copy()
        state = self._view(q, v, new_stance, pre.t_s, pre.t_s, pre.step_index + 1)
        self.state = state
        self._add(state, np.zeros(4))
        impact = ImpactResult(
            v_plus=v.copy(),
            impulse_ns=impulse.copy(),
            kinetic_energy_loss_j=float("nan"),
            trailing_foot_velocity_mps=trailing_v,
            valid=True,
            problems=[],
        )
        ground = terrain.height(float(foot[0]))
        self.impacts.append(
            ImpactRecord(state.t_s, len(self._rows["t"]) - 1, foot, ground, new_stance, impact)
        )
        self.events.append(Event(EventKind.TOUCHDOWN, state.t_s, float(foot[0]), "MuJoCo contact"))
        if self._bar is not None:
            self._bar.update(1)
        self.controller.on_touchdown(state, sim)
        self._armed = False
        if self.n_steps is not None and state.step_index >= self.n_steps:
            self.termination = EventKind.STEPS_DONE
            self.done = True

    def finish(self) -> SimResult:
        """The run as a :class:`SimResult` (the time-limit event added if it ended there)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        rows = self._rows
        forces = np.array(rows["force"], dtype=float).reshape(-1, 2, 2)
        modes = np.array(rows["mode"], dtype=np.int8).reshape(-1, 2)
        if len(forces) > 1 and not np.isfinite(forces[-1]).all():
            forces[-1] = forces[-2]  # the last sample starts no period: the one that ends there
            modes[-1] = modes[-2]
        forces[~np.isfinite(forces)] = 0.0
        stance = np.array(rows["stance"], dtype=np.int8)
        events = list(self.events)
        if self.termination == EventKind.TIME_LIMIT:
            events.append(
                Event(EventKind.TIME_LIMIT, self.state.t_s, float(self.sim.hip_xz(self.state)[0][0]), "")
            )
        return SimResult(
            t=np.array(rows["t"], dtype=float),
            qp=np.array(rows["qp"], dtype=float).reshape(-1, 5),
            vp=np.array(rows["vp"], dtype=float).reshape(-1, 5),
            stance=stance,
            stance_foot_xz=np.array(rows["foot"], dtype=float).reshape(-1, 2),
            tau=np.array(rows["tau"], dtype=float).reshape(-1, 4),
            grf=forces[np.arange(len(stance)), stance],
            impacts=list(self.impacts),
            events=events,
            termination=self.termination,
            wall_time_s=self.wall_time_s,
            crane=self.sim.crane,
            friction_mu=self.sim.config.friction_mu,
            grf_end=None,
            contact_mode=modes,
            foot_force=forces,
            stance_foot_v=np.array(rows["foot_v"], dtype=float).reshape(-1, 2),
            support=None,
        )


def simulate_mujoco_walk(spec, crane: CraneModel | None = None, progress: bool = False, correction=None):
    """Run ``spec`` (a :class:`~crane_rl.walking.walks.WalkSpec` with ``engine="mujoco"``) in MuJoCo and
    compute its metrics with crane's own code; a :class:`~crane_rl.walking.walks.WalkRun`.

    The terrain, the standing start, the walker and its configuration are the run's as in crane
    (:func:`~crane_rl.walking.walks.build_terrain`, :func:`~crane_rl.walking.walks.start_state`,
    :func:`~crane_rl.walking.walks.build_controller`); ``correction`` as there.

    Raises:
        MujocoUnavailableError: ``mujoco`` is not installed.
    """
    from crane_rl.walking.walks import build_controller, build_terrain, start_state, walk_run

    require_mujoco()
    spec.validate()
    crane = crane or default_crane()
    terrain = build_terrain(spec)
    sim_config = spec.sim_config()
    sim = HybridSimulator(crane, terrain, sim_config)
    initial = start_state(spec, sim)
    controller = build_controller(spec, crane, terrain, correction)
    mujoco_config = spec.mujoco_config()
    engine = MujocoEngine(crane, terrain, sim_config.friction_mu, mujoco_config, sim_config.control_dt_s)
    host = MujocoHost(engine, sim, controller, initial, spec.steps, progress)
    host.advance()
    run = walk_run(spec, host.finish(), terrain, controller)
    run.metrics["mujoco"] = asdict(mujoco_config)
    return run


__all__ = [
    "MujocoEngine",
    "MujocoHost",
    "MujocoUnavailableError",
    "PeriodContacts",
    "require_mujoco",
    "simulate_mujoco_walk",
]
