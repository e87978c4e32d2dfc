"""The corrector networks' forward pass as a kernel (restricted style: :mod:`crane_dynamics.kernels`).

:func:`mlp_raw` is :meth:`crane_rl.learning.corrector.Corrector.raw` — ``x = input / obs_scale``, then
``W x + b`` with ReLU between layers, then ``dq_max · tanh`` — for networks packed side by side by
:func:`crane_rl.learning.corrector.pack_networks`: every weight and bias in one flat array, and per network
and layer ``(rows, cols, weight offset, bias offset)`` in ``layout`` (a layer with 0 rows ends the
network). The numpy ``Corrector`` is the reference (matrix products in numpy's summation order; the kernel
sums in row order: the two agree to rounding, tested).
"""

from __future__ import annotations

import math

#: Inputs, layers per network and units per layer the packed form holds at most.
MAX_INPUTS = 8
MAX_LAYERS = 4
MAX_WIDTH = 512


def mlp_raw(weights, layout, obs_scale, dq_max, net, x_in, out, a, b):
    """Network ``net``'s raw increment (2) [rad] for the input ``x_in`` into ``out``; returns 0.

    Args:
        weights: every network's weights and biases, flat.
        layout: ``(networks, MAX_LAYERS, 4)`` ints: rows, cols, weight offset, bias offset.
        obs_scale: ``(networks, MAX_INPUTS)`` input divisors.
        dq_max: ``(networks, 2)`` output scales [rad].
        net: which network.
        x_in: the input (``layout[net, 0, 1]`` entries).
        out: two floats, written.
        a, b: scratch of ``MAX_WIDTH`` floats each.
    """
    n_in = layout[net, 0, 1]
    for i in range(n_in):
        a[i] = x_in[i] / obs_scale[net, i]
    n_layers = 0
    for k in range(layout.shape[1]):
        if layout[net, k, 0] == 0:
            break
        n_layers += 1
    for k in range(n_layers):
        rows = layout[net, k, 0]
        cols = layout[net, k, 1]
        w0 = layout[net, k, 2]
        b0 = layout[net, k, 3]
        for r in range(rows):
            acc = 0.0
            base = w0 + r * cols
            for c in range(cols):
                acc += weights[base + c] * a[c]
            acc = acc + weights[b0 + r]
            b[r] = 0.0 if (k < n_layers - 1 and acc < 0.0) else acc
        for r in range(rows):
            a[r] = b[r]
    out[0] = dq_max[net, 0] * math.tanh(a[0])
    out[1] = dq_max[net, 1] * math.tanh(a[1])
    return 0
