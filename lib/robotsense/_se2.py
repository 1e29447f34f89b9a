"""Plane poses (SE(2)) without validation: the shared internals of the pose modules.

Private: the public, validated functions are :func:`robotsense.odometry.wrap_angle`,
:func:`robotsense.posegraph.compose_pose` and the motion and sensor models. Poses are
``(x, y, θ)`` in m, m and rad along the last axis; angles that are results are wrapped to
``[-π, π)`` (the book page "Notation and conventions").
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

_TWO_PI = 2.0 * math.pi


def wrap(theta: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
    """Wrap angles to ``[-π, π)`` without validation; ``out`` may be ``theta`` (in place).

    Angles already in range come back unchanged, so tiny angle differences keep their
    full relative precision (unlike ``(θ + π) mod 2π − π``). Angles within one turn of
    the range (``[-3π, 3π)``, the case of a difference of two wrapped angles) are
    shifted by ±2π, which is exact (Sterbenz); others get
    ``θ − 2π floor((θ + π)/2π)``.
    """
    t = np.asarray(theta, dtype=float)
    if t.ndim == 0:
        v = float(t)
        if not -math.pi <= v < math.pi:
            v -= _TWO_PI * math.floor((v + math.pi) / _TWO_PI)
            if v >= math.pi:
                v -= _TWO_PI
            elif v < -math.pi:
                v += _TWO_PI
        if out is not None:
            out[...] = v
            return out
        return np.asarray(v)
    if out is None:
        res = t.copy()
    else:
        res = out
        if res is not t:
            res[...] = t
    if res.size == 0:
        return res
    high, low = res.max(), res.min()
    if high < math.pi and low >= -math.pi:
        return res
    if not (high < 3.0 * math.pi and low >= -3.0 * math.pi):
        k = np.add(res, math.pi)
        k /= _TWO_PI
        np.floor(k, out=k)
        k *= _TWO_PI
        res -= k
    np.subtract(res, _TWO_PI, out=res, where=res >= math.pi)
    np.add(res, _TWO_PI, out=res, where=res < -math.pi)
    return res
