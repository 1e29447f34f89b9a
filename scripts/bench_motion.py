"""Benchmark the motion models of robotsense against their baselines (one run, a table).

Usage (from the repository root)::

    .venv/bin/python scripts/bench_motion.py [--n 1000000] [--repeats 7]

Every time is the median of ``--repeats`` runs (the machines here are noisy). Rows:

1. ``sample_motion_model_odometry`` drawing ``n`` poses, against numpy drawing the
   ``3 n`` standard normal variates it consumes (target: within 2.5x) and against a
   per-sample Python loop of the same algorithm (Table 5.6) with ``random.gauss``
   (target: the loop >= 20x slower). The loop is timed on ``n / 100`` samples and its
   time scaled by 100 (stated in the output).
2. ``motion_model_odometry`` and ``motion_model_velocity`` evaluated at ``n`` poses,
   against per-pose loops using only ``math`` (target >= 20x; loops timed on ``n / 10``
   poses and scaled by 10).
3. ``sample_motion_model_velocity`` for ``n`` poses against its ``3 n`` normal draws
   (informative, no target).
4. Peak memory (tracemalloc) of ``sample_motion_model_odometry`` for ``n`` samples,
   against the size of its result array (target < 10x).

Nothing is asserted: the script prints the figures and "ok"/"MISSED" per target.
"""

from __future__ import annotations

import argparse
import math
import random
import tracemalloc
from collections.abc import Callable

import numpy as np
from _bench import median_time, verdict

from robotsense.motion import (
    motion_model_odometry,
    motion_model_velocity,
    sample_motion_model_odometry,
    sample_motion_model_velocity,
)

U_ODO = ((0.0, 0.0, 0.0), (1.0, 0.5, 0.6))
X_PREV = (2.0, -1.0, 0.3)
ALPHA_ODO = (0.01, 0.005, 0.02, 0.001)
U_VEL = (1.0, -0.4)
DT = 0.5
ALPHA_VEL = (0.01, 0.002, 0.002, 0.01, 0.001, 0.001)


# --------------------------------------------------------------------------- python loops
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _relative(p0, p1):
    dx, dy = p1[0] - p0[0], p1[1] - p0[1]
    trans = math.hypot(dx, dy)
    rot1 = 0.0 if trans < 1e-9 else _wrap(math.atan2(dy, dx) - p0[2])
    return rot1, trans, _wrap(p1[2] - p0[2] - rot1)


def loop_sample_odometry(u, x, alpha, n: int, rnd: random.Random) -> list:
    """Table 5.6 once per sample, with random.gauss (takes the standard deviation)."""
    a1, a2, a3, a4 = alpha
    out = []
    for _ in range(n):
        r1, tr, r2 = _relative(u[0], u[1])
        h1 = r1 - rnd.gauss(0.0, math.sqrt(a1 * r1 * r1 + a2 * tr * tr))
        ht = tr - rnd.gauss(0.0, math.sqrt(a3 * tr * tr + a4 * (r1 * r1 + r2 * r2)))
        h2 = r2 - rnd.gauss(0.0, math.sqrt(a1 * r2 * r2 + a2 * tr * tr))
        out.append(
            (
                x[0] + ht * math.cos(x[2] + h1),
                x[1] + ht * math.sin(x[2] + h1),
                _wrap(x[2] + h1 + h2),
            )
        )
    return out


def _normal(a: float, var: float) -> float:
    return math.exp(-0.5 * a * a / var) / math.sqrt(2.0 * math.pi * var)


def loop_density_odometry(poses, u, x, alpha) -> list:
    a1, a2, a3, a4 = alpha
    out = []
    for xt in poses:
        r1, tr, r2 = _relative(u[0], u[1])
        h1, ht, h2 = _relative(x, xt)
        p1 = _normal(_wrap(r1 - h1), a1 * h1 * h1 + a2 * ht * ht)
        p2 = _normal(tr - ht, a3 * ht * ht + a4 * (h1 * h1 + h2 * h2))
        p3 = _normal(_wrap(r2 - h2), a1 * h2 * h2 + a2 * ht * ht)
        out.append(p1 * p2 * p3)
    return out


def loop_density_velocity(poses, u, x, dt, alpha) -> list:
    """Table 5.1 per pose with the signed radius (ALGORITHMS.md)."""
    a1, a2, a3, a4, a5, a6 = alpha
    v, w = u
    x0, y0, th = x
    out = []
    for x1, y1, th1 in poses:
        den = (y0 - y1) * math.cos(th) - (x0 - x1) * math.sin(th)
        if abs(den) < 1e-12:
            w_hat = 0.0
            v_hat = ((x1 - x0) * math.cos(th) + (y1 - y0) * math.sin(th)) / dt
        else:
            mu = 0.5 * ((x0 - x1) * math.cos(th) + (y0 - y1) * math.sin(th)) / den
            xs = 0.5 * (x0 + x1) + mu * (y0 - y1)
            ys = 0.5 * (y0 + y1) + mu * (x1 - x0)
            dth = _wrap(math.atan2(y1 - ys, x1 - xs) - math.atan2(y0 - ys, x0 - xs))
            w_hat = dth / dt
            v_hat = w_hat * ((ys - y0) * math.cos(th) - (xs - x0) * math.sin(th))
        g_hat = _wrap(th1 - th) / dt - w_hat
        out.append(
            _normal(v - v_hat, a1 * v * v + a2 * w * w)
            * _normal(w - w_hat, a3 * v * v + a4 * w * w)
            * _normal(g_hat, a5 * v * v + a6 * w * w)
        )
    return out


# --------------------------------------------------------------------------- main
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    n, reps = args.n, args.repeats
    rng = np.random.default_rng(1)
    rows: list[tuple[str, float, str]] = []

    def row(name: str, seconds: float, note: str = "") -> None:
        rows.append((name, seconds, note))
        print(f"  {name:<58s} {seconds * 1e3:10.1f} ms  {note}", flush=True)

    def loop_row(loop: Callable[[], object], n_loop: int, t_lib: float) -> None:
        """Time a per-pose loop on ``n_loop`` poses, scale it to ``n``, print its ratio."""
        t_loop = median_time(loop, 3)
        t_loop *= n / n_loop
        r = t_loop / t_lib
        row(
            f"python/math loop (timed on {n_loop:_}, x{n // n_loop})",
            t_loop,
            f"loop/library = {r:.0f}x (target >= 20x: {verdict(r >= 20)})",
        )

    print(f"robotsense motion-model benchmark, n = {n:_}, median of {reps} repeats")
    print(f"numpy {np.__version__}")

    # 1. odometry sampler
    print("\n1. sample_motion_model_odometry")
    t_lib = median_time(
        lambda: sample_motion_model_odometry(U_ODO, X_PREV, ALPHA_ODO, size=n, rng=rng), reps
    )
    row(f"library, {n:_} samples", t_lib)
    t_draw = median_time(lambda: rng.standard_normal((3, n)), reps)
    r = t_lib / t_draw
    row(
        f"numpy rng.standard_normal((3, {n:_}))",
        t_draw,
        f"library/draws = {r:.2f}x (target <= 2.5x: {verdict(r <= 2.5)})",
    )
    n_loop = max(n // 100, 1)
    rnd = random.Random(1)
    t_loop = median_time(lambda: loop_sample_odometry(U_ODO, X_PREV, ALPHA_ODO, n_loop, rnd), 3)
    t_loop *= n / n_loop
    r = t_loop / t_lib
    row(
        f"python loop + random.gauss (timed on {n_loop:_}, x{n // n_loop})",
        t_loop,
        f"loop/library = {r:.0f}x (target >= 20x: {verdict(r >= 20)})",
    )

    # 2. densities
    print("\n2. densities at many poses")
    poses = sample_motion_model_odometry(U_ODO, X_PREV, ALPHA_ODO, size=n, rng=rng)
    t_lib = median_time(lambda: motion_model_odometry(poses, U_ODO, X_PREV, ALPHA_ODO), reps)
    row(f"motion_model_odometry, {n:_} poses", t_lib)
    n_loop = max(n // 10, 1)
    plist = poses[:n_loop].tolist()
    loop_row(lambda: loop_density_odometry(plist, U_ODO, X_PREV, ALPHA_ODO), n_loop, t_lib)

    vposes = sample_motion_model_velocity(U_VEL, X_PREV, DT, ALPHA_VEL, size=n, rng=rng)
    t_lib = median_time(lambda: motion_model_velocity(vposes, U_VEL, X_PREV, DT, ALPHA_VEL), reps)
    row(f"motion_model_velocity, {n:_} poses", t_lib)
    plist = vposes[:n_loop].tolist()
    loop_row(lambda: loop_density_velocity(plist, U_VEL, X_PREV, DT, ALPHA_VEL), n_loop, t_lib)

    # 3. velocity sampler
    print("\n3. sample_motion_model_velocity")
    t_lib = median_time(
        lambda: sample_motion_model_velocity(U_VEL, X_PREV, DT, ALPHA_VEL, size=n, rng=rng), reps
    )
    row(f"library, {n:_} samples", t_lib, f"library/draws = {t_lib / t_draw:.2f}x (no target)")

    # 4. memory
    print("\n4. peak memory of sample_motion_model_odometry")
    tracemalloc.start()
    tracemalloc.reset_peak()
    out = sample_motion_model_odometry(U_ODO, X_PREV, ALPHA_ODO, size=n, rng=rng)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    r = peak / out.nbytes
    print(
        f"  peak {peak / 2**20:.1f} MiB for a result of {out.nbytes / 2**20:.1f} MiB: "
        f"{r:.2f}x (target < 10x: {verdict(r < 10)})"
    )


if __name__ == "__main__":
    main()
