"""The pinned chain as a MuJoCo model (MJCF), from the same Pinocchio model: the outside anchor of
``crane sim-bench`` (MuJoCo's RK4 on the same chain; its mass matrix is tested equal to ``pin.crba``).

The chain is read by :func:`~crane_dynamics.fast.codegen.planar_chain`; each body's full rotational
inertia comes from the Pinocchio model (only ``I_yy`` matters for the planar motion, the rest keeps the
MJCF valid). The stance pivot is a hinge at the world origin, so no contact is modelled: the benchmark
row measures MuJoCo's integrator and a numpy PD on the single-support chain.
"""

from __future__ import annotations

import pinocchio as pin

from crane_dynamics.fast.codegen import planar_chain


def mjcf(model: pin.Model, control_dt_s: float = 1e-3) -> str:
    """MJCF text of ``model``'s pinned chain (RK4, ``control_dt_s`` [s] steps, contact disabled)."""
    chain = planar_chain(model)
    children: dict[int, list[int]] = {}
    for i, body in enumerate(chain.bodies):
        children.setdefault(body.parent, []).append(i)

    def body_xml(i: int, indent: str) -> str:
        body = chain.bodies[i]
        inertia = model.inertias[i + 1].inertia
        full = " ".join(
            repr(float(x))
            for x in (
                inertia[0, 0],
                inertia[1, 1],
                inertia[2, 2],
                inertia[0, 1],
                inertia[0, 2],
                inertia[1, 2],
            )
        )
        px, pz = body.placement_xz_m
        cx, cz = body.com_xz_m
        lines = [
            f'{indent}<body name="{model.names[i + 1]}" pos="{px!r} 0 {pz!r}" '
            f'euler="0 {body.placement_angle_rad!r} 0">',
            f'{indent}  <joint name="{model.names[i + 1]}" type="hinge" axis="0 1 0"/>',
            f'{indent}  <inertial pos="{cx!r} 0 {cz!r}" mass="{body.mass_kg!r}" fullinertia="{full}"/>',
        ]
        lines += [body_xml(c, indent + "  ") for c in children.get(i, [])]
        lines.append(f"{indent}</body>")
        return "\n".join(lines)

    gx, gz = chain.gravity_xz_mps2
    bodies = "\n".join(body_xml(c, "    ") for c in children.get(-1, []))
    motors = "\n".join(
        f'    <motor joint="{model.names[i + 1]}" ctrllimited="false"/>' for i in range(1, len(chain.bodies))
    )
    return f"""<mujoco model="crane_pinned">
  <compiler angle="radian"/>
  <option timestep="{control_dt_s!r}" integrator="RK4" gravity="{gx!r} 0 {gz!r}">
    <flag contact="disable"/>
  </option>
  <worldbody>
{bodies}
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""


__all__ = ["mjcf"]
