"""A sceptic's check of a walk on a cell no table, tuning or training used (stairs 0.025 m, HF, seeded
start noise), recomputed from its ``trajectory.npz`` alone with the floating model's contact KKT
(independent of the simulator's force code).

Tolerances: the cone checks are strict (|f_x| <= 0.8 f_z, f_z > 0) at both ends of every single-support
period under the torque held over it, every 3rd period; recorded foot forces inside their cones to
1e-9 N; the energy balance of a single-support period with zero-order-hold torque is exact up to RK4's
error (measured ≤ 2e-7 J; bound 1e-5 J).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from crane_dynamics.model import default_crane
from crane_rl.cli import main

try:  # the floating model's contact KKT, written once
    from tests.test_contact import kkt_force
except ImportError:  # pragma: no cover - depends on how pytest was started
    from test_contact import kkt_force


def test_an_unseen_stair_walk_is_physical_from_its_files_alone(tmp_path) -> None:
    out = tmp_path / "walk"
    args = ["walk", "--terrain", "stairs", "--height", "0.025", "--controller", "hf", "--steps", "20"]
    assert main([*args, "--init-noise", "0.01", "--no-replay", "--out", str(out)]) == 0
    z = np.load(out / "trajectory.npz")
    t, q, v, tau, stance, support = z["t"], z["q"], z["v"], z["tau"], z["stance"], z["support"]
    crane = default_crane()
    model, data = crane.floating, crane.floating.createData()
    post = set(z["impact_index"].tolist())
    checked = 0
    for i in range(1, len(t)):
        if t[i] <= t[i - 1] or support[i - 1] != 0 or i in post:
            continue  # no period, or one the time-stepper or double support integrated
        energy = [pin.computeMechanicalEnergy(model, data, q[j], v[j]) for j in (i - 1, i)]
        assert abs(energy[1] - energy[0] - tau[i] @ (q[i, 3:] - q[i - 1, 3:])) < 1e-5, i
        if i % 3:
            continue
        for j in (i - 1, i):  # the period's start and end, under the torque held over it
            fx, fz = kkt_force(crane, q[j], v[j], tau[i], int(stance[i - 1]))
            assert fz > 0.0 and abs(fx) <= 0.8 * fz, (i, j, fx, fz)
            checked += 1
    assert checked > 5000
    forces = z["foot_force"].reshape(-1, 2)
    forces = forces[np.isfinite(forces).all(axis=1)]
    assert np.all(forces[:, 1] >= -1e-9) and np.all(np.abs(forces[:, 0]) <= 0.8 * forces[:, 1] + 1e-9)
    assert np.abs(tau).max() <= 50.0 + 1e-9 and np.abs(v[:, 3:]).max() <= 15.0
