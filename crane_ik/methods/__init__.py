"""IK methods: one linearised step ``Δq`` from ``(q, J, e)`` each (see :mod:`crane_ik.methods.base`).

* :mod:`~crane_ik.methods.dls`: ``dls`` (eq. 6) and ``dls-clip``;
* :mod:`~crane_ik.methods.phi`: ``dls-phi``, the paper's eq. 10 with Φ(q) of eq. 13–14;
* :mod:`~crane_ik.methods.barrier`: ``dls-barrier`` (Chan–Dubey damping + fraction to the boundary);
* :mod:`~crane_ik.methods.qp`: eq. 7 as an exact box QP (``qp-daqp``, ``qp-proxsuite``, ``qp-osqp``,
  ``qp-<qpsolvers backend>``).
"""
