# %% [markdown]
# # 01 — The CRANE model and its hybrid dynamics
#
# CRANE from Table 2 of the paper, loaded by Pinocchio; single support integrated with ABA on the
# stance-rooted chain, touchdown located against the terrain, rigid impact, legs relabelled. This
# notebook checks the invariants that make the simulator trustworthy (the test suite checks them too)
# and walks the robot on flat ground.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

from crane_dynamics.gait import TimedGait, standing_start, timed_gait_start
from crane_dynamics.metrics import step_to_step_convergence, walk_metrics
from crane_dynamics.model import default_crane
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import Terrain, flat

QUICK = os.environ.get("CRANE_QUICK", "1") != "0"  # the notebooks' one rule (README)
crane = default_crane()
p = crane.params
print(f"total mass {p.total_mass_kg:.3f} kg, leg length {p.leg_length_m:.3f} m")
print(f"floating model nq={crane.floating.nq}, pinned model nq={crane.pinned.nq}")

# %% [markdown]
# ## Energy with zero torque, and its convergence with the time step
# Zero torque, no impact (the terrain is far below): the mechanical energy of an RK4 rollout drifts by
# O(dt^4).


# %%
class ZeroTorque:
    def reset(self, state, sim): ...
    def on_touchdown(self, state, sim): ...
    def torque(self, state, sim):
        return np.zeros(4)


def energy_drift(dt: float, duration: float = 0.3) -> float:
    start = standing_start(HybridSimulator(crane, flat()))
    # A terrain 5 m below the feet: nothing to touch down on, nothing to fall onto in 0.3 s.
    pit = Terrain("pit", [], [-5.0])
    # The contact checks are off: the limp robot's pinned foot would pull; only the ODE is under test here.
    config = SimConfig(
        control_dt_s=dt,
        max_time_s=duration,
        min_hip_height_m=-10,
        physics_checks="record",
        contact_model="pinned",
    )
    sim = HybridSimulator(crane, pit, config)
    state = start.copy()
    e0 = sim.mechanical_energy(state)
    result = sim.run(ZeroTorque(), state)
    q, v = result.floating()
    energies = [
        pin.computeMechanicalEnergy(crane.floating, crane.floating.createData(), qi, vi)
        for qi, vi in zip(q, v, strict=True)
    ]
    return float(np.max(np.abs(np.array(energies) - e0)))


dts = [4e-3, 2e-3, 1e-3]
drifts = [energy_drift(dt) for dt in dts]
for dt, d in zip(dts, drifts, strict=True):
    print(f"dt = {dt * 1e3:.0f} ms: max |E - E0| = {d:.3e} J")
print("observed order:", np.round(np.log2(np.array(drifts[:-1]) / np.array(drifts[1:])), 2))

# %% [markdown]
# ## Walking on flat ground
# Time-parametrised joint references reset at each touchdown, PD + gravity compensation; the step-to-step
# change of the post-impact state shrinks geometrically: a periodic gait.

# %%
steps = 12 if QUICK else 30
sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=40))
result = sim.run(TimedGait(), timed_gait_start(sim), n_steps=steps)
m = walk_metrics(result, steps)
print({k: m[k] for k in ("success", "steps", "distance_m", "mean_speed_mps", "realtime_factor")})
conv = step_to_step_convergence(result)

fig, axes = plt.subplots(1, 3, figsize=(13, 3.5))
q, v = result.floating()
axes[0].plot(q[:, 0], q[:, 1])
axes[0].set(xlabel="hip x [m]", ylabel="hip z [m]", title="hip path")
axes[1].plot(result.t, np.rad2deg(q[:, 3:]))
axes[1].set(xlabel="t [s]", ylabel="joint angle [deg]", title="q1..q4")
axes[1].legend(["q1 L hip", "q2 L knee", "q3 R hip", "q4 R knee"], fontsize=7)
axes[2].semilogy(np.arange(1, conv.size + 1), conv, "o-")
axes[2].set(xlabel="step", ylabel="|x_{k+1} - x_k|", title="step-to-step convergence")
fig.tight_layout()

# %% [markdown]
# ## Impact: what is conserved
# At each touchdown: the new stance foot stops, the energy lost equals ½ Δvᵀ M Δv.

# %%
imp = result.impacts[-1]
i = imp.sample_index
q_minus, v_minus = q[i - 1], v[i - 1]
v_plus = v[i]
data = crane.floating.createData()
M = pin.crba(crane.floating, data, q_minus)
M = np.triu(M) + np.triu(M, 1).T
dv = v_plus - v_minus
print(
    f"kinetic energy lost {imp.result.kinetic_energy_loss_j:.6f} J, 1/2 dv^T M dv = {0.5 * dv @ M @ dv:.6f} J"
)
print("impulse [N s]:", imp.result.impulse_ns, "valid:", imp.result.valid)
