"""Vectorised first-order recursions (exact zero-order-hold steps over a block of samples)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
#: a per-sample mask (contact, fault windows, lost samples)
BoolArray = NDArray[np.bool_]


def first_order_response(
    y0: float, decay: FloatArray | float, target: FloatArray, *, count: int | None = None
) -> FloatArray:
    """States of ``y[k+1] = a_k y[k] + (1 - a_k) u_k`` for ``k = 0..n-1``, with ``y[0] = y0``.

    This is the exact step of ``tau dy/dt = u - y`` with ``u`` held over each sample
    (``a_k = exp(-dt / tau_k)``); ``a_k`` may vary from sample to sample.

    Args:
        y0: the state at the start of the block.
        decay: ``a_k`` per sample (or one value for all).
        target: ``u_k`` per sample.
        count: number of steps (defaults to ``len(target)``).

    Returns:
        ``n + 1`` states ``y[0] .. y[n]``.
    """
    u = np.asarray(target, dtype=float)
    n = len(u) if count is None else count
    a = np.broadcast_to(np.asarray(decay, dtype=float), (n,))
    # y[k] = P_k (y0 + sum_{j<k} c_j / P_{j+1}), with P_k = prod_{i<k} a_i
    prod = np.empty(n + 1)
    prod[0] = 1.0
    np.cumprod(a, out=prod[1:])
    increments = (1.0 - a) * u / prod[1:]
    out = np.empty(n + 1)
    out[0] = 0.0
    np.cumsum(increments, out=out[1:])
    out += y0
    out *= prod
    return out


def ramp_towards(
    start: float, goal: float, max_rate_per_s: float, times_s: FloatArray
) -> FloatArray:
    """Positions moving from ``start`` to ``goal`` at ``max_rate_per_s`` at ``times_s``."""
    delta = goal - start
    reach = max_rate_per_s * np.asarray(times_s, dtype=float)
    moved = start + np.copysign(np.minimum(abs(delta), reach), delta)
    return np.where(reach >= abs(delta), goal, moved)
