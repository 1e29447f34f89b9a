"""What the benchmark scripts share: the timer, the printed verdict and a plain-Python loop.

The scripts import it as a sibling (``from _bench import ...``): Python puts a script's own
folder first on ``sys.path``.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """The median wall time of ``repeats`` calls of ``fn`` (seconds)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def timed_once(fn: Callable[[], T]) -> tuple[T, float]:
    """What one call of ``fn`` returns, and its wall time (seconds)."""
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def verdict(ok: bool) -> str:
    """What a benchmark prints for a target: met or not."""
    return "ok" if ok else "MISSED"


def loop_likelihood_field(scan, poses, angles, field, g, p) -> list[float]:
    """The likelihood field (Table 6.3) per pose and beam in plain Python, with ``math``.

    ``field`` is the distance field as a list of lists (``field[i][j]`` in m), ``g`` the
    grid it belongs to (shape, resolution, origin), ``p`` the model's parameters
    (``sigma_hit``, ``w_hit``, ``w_rand``, ``z_max``); poses ``(x, y, theta)`` in m and rad.
    Readings at ``z_max`` or beyond are skipped, end points outside the map get only the
    random term ``w_rand / z_max``. Returns the log-likelihood of the scan at every pose
    (Thrun, Burgard & Fox 2005, section 6.4).
    """
    rows, cols = g.shape
    res, (ox, oy) = g.resolution, g.origin
    var = p.sigma_hit**2
    hit = p.w_hit * (1.0 / math.sqrt(2 * math.pi * var))
    floor_q = p.w_rand / p.z_max
    out = []
    for x, y, th in poses:
        ll = 0.0
        for z, a in zip(scan, angles, strict=True):
            if z >= p.z_max:
                continue
            ex = x + z * math.cos(th + a)
            ey = y + z * math.sin(th + a)
            j = math.floor((ex - ox) / res)
            i = math.floor((ey - oy) / res)
            q = floor_q
            if 0 <= i < rows and 0 <= j < cols:
                d = field[i][j]
                q += hit * math.exp(-0.5 * d * d / var)
            ll += math.log(q)
        out.append(ll)
    return out
