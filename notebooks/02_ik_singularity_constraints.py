# %% [markdown]
# # 02 — Constrained IK: the singularity and the joint limits (paper §2.2.2, §3.2, §4.1, Fig. 3–6)
#
# The swing foot's target relative to the hip is turned into swing hip/knee references (q3, q4) by
# damped least squares. The paper adds Φ(q) = diag(k (q − q_min)(q_max − q)) to the damping (eq. 10,
# 13–14) to keep the joints in range. This notebook reproduces the two §4.1 checks and asks what Φ
# really does; it compares Φ with a real barrier, DLS + clipping, and eq. 7 solved as an exact box QP.
#
# Conventions: code angles in radians, plots in degrees; knee 0 = straight (the singularity), positive
# = flexion; the paper's q4 safety range "0°–100°" is the knee box [0°, 100°]
# (`crane_dynamics.limits.PAPER_SWING_LEG_LIMITS`, hip [−90°, 0°]).

# %%
import matplotlib.pyplot as plt
import numpy as np

from crane_dynamics.limits import PAPER_SWING_LEG_LIMITS
from crane_ik.analytic import TwoLinkLeg
from crane_ik.experiments import (
    constraint_experiment,
    phi_iterations,
    plot_joint_velocities,
    plot_knee_references,
    plot_phi_iterations,
    plot_phi_profile,
    singularity_experiment,
)
from crane_ik.kinematics import crane_swing_foot_from_hip
from crane_ik.solve import make_method, solve_ik
from crane_ik.swing_trajectory import SwingTrajectory, flat_ground_foothold_offset_m

limits = PAPER_SWING_LEG_LIMITS
print("swing-leg limits [deg]: lower", np.rad2deg(limits.lower_rad), "upper", np.rad2deg(limits.upper_rad))

# %% [markdown]
# ## (a) Singularity: drive the knee to 0 (Fig. 3 vs Fig. 4)
# The target moves on a straight line to the foot position of a straight leg (reached at 0.6 s), then
# stays. At 1 kHz, one IK step per tick; joint velocity = Δq / dt. The direct inverse is DLS with
# λ = 0; DLS uses λ = 0.05 m/rad.

# %%
exact = singularity_experiment()
past = singularity_experiment(beyond_reach_m=0.002)
fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
plot_joint_velocities(exact.direct, axes[0, 0])
plot_joint_velocities(exact.dls, axes[0, 1])
plot_joint_velocities(past.direct, axes[1, 0])
plot_joint_velocities(past.dls, axes[1, 1])
axes[0, 0].set_title("direct inverse, target at the straight knee\n" + axes[0, 0].get_title())
axes[1, 0].set_title("direct inverse, target 2 mm past full extension\n" + axes[1, 0].get_title())
axes[1, 0].set_yscale("symlog", linthresh=10)
fig.tight_layout()
plt.show()
for label, run in (("exact", exact), ("2 mm past", past)):
    print(
        f"{label:>9}: max |q̇| direct {np.max(run.direct.max_speed_radps):9.1f} rad/s, "
        f"DLS {np.max(run.dls.max_speed_radps):5.2f} rad/s; final error DLS {run.dls.error_m[-1] * 1e3:.2f} mm"
    )

# %% [markdown]
# With the target exactly at the straight knee the direct inverse still gets there, but its knee
# velocity grows like 1/sin(q4) on the way. Two millimetres past full extension (a foothold just out
# of reach) the undamped Newton map has no fixed point: its knee reference keeps jumping, typically by
# tenths of a radian to radians every millisecond (thousands of rad/s): the "severe shaking" of Fig. 3. DLS (Fig. 4) keeps the velocities
# bounded and smooth in both cases, at the price of a sub-millimetre lag near the singularity.

# %% [markdown]
# ## (b) Constraints: a target that needs q4 beyond 100° (Fig. 5 vs Fig. 6)
# The target is the foot position of (hip −34°, knee 115°). Every method tracks it at 1 kHz.

# %%
cons = constraint_experiment()
fig, ax = plt.subplots(figsize=(9, 4.5))
plot_knee_references(cons, ax)
ax.set_title("knee reference q4 under each method (limit 100°)")
plt.show()
print(f"{'method':<14}{'max q4 [deg]':>13}{'violation [deg]':>17}{'final error [mm]':>18}")
for name, run in cons.runs.items():
    print(
        f"{name:<14}{np.rad2deg(run.q_rad[:, 1].max()):>13.3f}{np.rad2deg(cons.max_violation_rad(name)):>17.3e}"
        f"{run.error_m[-1] * 1e3:>18.3f}"
    )
leg = TwoLinkLeg(0.401, 0.300)
best = leg.closest_feasible(cons.target_xz_m, limits)
print(
    f"closed-form best feasible point: q = {np.rad2deg(best.q_rad).round(4)} deg, distance {best.distance_m * 1e3:.3f} mm"
)

# %% [markdown]
# Plain DLS follows the target to 115° (Fig. 5). The exact box QP (DAQP, ProxSuite, OSQP, quadprog: all
# the same answer) stops the knee at 100° and moves the hip to the closest feasible foot position, which
# matches the closed-form optimum; DLS + clip also stays inside but lands on a worse point (clipping
# does not let the hip compensate within a step); the barrier approaches 100° from inside without
# touching it (Fig. 6). The paper's Φ form (k = 0.1, λ = 0.01) crosses the limit and, once outside,
# where Φ is negative, oscillates between roughly 104° and 119° around the unconstrained solution.

# %% [markdown]
# ## What Φ(q) really does
# A barrier has to grow without bound as a joint approaches its limit. Φ is the opposite:

# %%
fig, axes = plt.subplots(1, 2, figsize=(12, 4))
plot_phi_profile(axes[0], limits, gain=1.0)
sweep = phi_iterations(gains=(1e-3, 0.1, 1.0, 10.0), iterations=200)
plot_phi_iterations(sweep, axes[1])
axes[1].set_title("eq. 10 iterated (q ← q + Δq) on the 115° target")
axes[1].set_ylim(-20, 360)
plt.show()
for gain, q, err, indefinite in zip(sweep.gains, sweep.q_rad, sweep.error_m, sweep.indefinite, strict=True):
    print(
        f"k = {gain:<6g} final q4 {np.rad2deg(q[-1, 1]):8.2f} deg, max q4 {np.rad2deg(q[:, 1].max()):8.2f} deg, "
        f"error {err[-1] * 1e3:8.2f} mm, indefinite steps {int(indefinite.sum())}/{len(indefinite)}"
    )

# %% [markdown]
# **Measured here:** φ(q) = k (q − q_min)(q_max − q) is largest at mid-range, exactly zero at
# both limits and negative outside. It is extra damping where none is needed, none at the limit, and
# negative damping beyond it, where JᵀJ + λ²I + Φ turns indefinite. Damping only scales the step, so the
# fixed points are still the points where Jᵀe = 0; for this square 2-DoF leg the solution on the knee
# branch is unique, and no gain can hold a limit that the target needs crossed:
# small k converges to 115°, k = 0.1 overshoots and oscillates around 115°, k = 1 goes indefinite
# and diverges, k = 10 crawls towards the limit for ~120 iterations and then crosses it anyway, with an
# indefinite matrix. The tests (`tests/test_ik_methods.py`,
# `tests/test_ik_experiments.py`) check each of these facts.

# %% [markdown]
# ## Swing-foot trajectory and the IK that walking uses
# Cubic path from lift-off to the foothold p_d = T_s/2 · v ahead of the hip, with clearance over a
# 3 cm stair edge; the walking controller tracks it with the exact box QP on DAQP, warm-started.

# %%
kin = crane_swing_foot_from_hip("right")
step_time, speed = 0.35, 0.8
foothold_x = flat_ground_foothold_offset_m(step_time, speed)
hip_height = 0.68
traj = SwingTrajectory(
    (-foothold_x, -hip_height),
    (foothold_x, -hip_height + 0.03),
    step_time,
    clearance_m=0.04,
    obstacle_height_m=-hip_height + 0.03,
)
method = make_method("qp-daqp", limits=limits)
q = solve_ik(kin, method, [-0.3, 0.6], traj.position(0.0)).q_rad
times = np.arange(0.0, step_time + 1e-9, 1e-3)
qs, errors = [], []
for t in times:
    result = solve_ik(kin, method, q, traj.position(t), max_iterations=20)
    q = result.q_rad
    qs.append(q)
    errors.append(result.error_m)
qs = np.array(qs)
fig, axes = plt.subplots(1, 2, figsize=(12, 4))
path = traj.position(times)
axes[0].plot(path[:, 0], path[:, 1] + hip_height, label="swing foot")
axes[0].plot(
    [-foothold_x, 0.08, 0.08, foothold_x + 0.05], [0, 0, 0.03, 0.03], "k", label="terrain (3 cm stair)"
)
axes[0].set_xlabel("x relative to the hip [m]")
axes[0].set_ylabel("height above the lower tread [m]")
axes[0].axis("equal")
axes[0].legend()
axes[1].plot(times, np.rad2deg(qs))
axes[1].axhline(100.0, color="k", ls="--", lw=1)
axes[1].set_xlabel("time [s]")
axes[1].set_ylabel("reference [deg]")
axes[1].legend(["q3 hip", "q4 knee", "knee limit"])
plt.show()
print(
    f"max IK error along the swing {max(errors):.2e} m; largest limit violation {max(limits.violation_rad(q) for q in qs):.1e} rad"
)
