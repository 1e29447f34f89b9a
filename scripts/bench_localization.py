"""Benchmark Monte Carlo localisation of robotsense on Killian Court (one run, a table).

Usage (from the repository root)::

    .venv/bin/python scripts/bench_localization.py [--repeats 7] [--loop-particles 40]

The map is built as in chapter 9, with finer cells: an occupancy grid of 10 cm cells
(the chapter uses 20 cm) occupied by the end points (readings below 20 m) of every scan
of the MIT Killian Court log placed at the log's optimised poses
(``datasets.load_killian()``), 3059 x 2633 cells. The odometry is
the log's consecutive edges degraded as chapter 8 does (2 % scale error, 4 mrad of
heading bias and seeded noise of 1 cm and 5 mrad per step; the degradation is the
book's, not the robot's). The filter uses the likelihood field (sigma_hit 0.2 m,
w_hit 0.9, w_rand 0.1, z_max 50 m) on all 180 beams. Rows:

1. One MCL step (prediction with ``sample_motion_model_odometry``, weights with the
   likelihood field, low-variance resampling forced at every step: ``ess_threshold = 1``)
   with 1000, 5000 and 20000 particles spread around the optimised pose of scan 1000
   (sd 0.5 m, 0.1 rad); the step is ``mcl_step`` from those particles to scan 1001.
2. The same step as a plain-Python loop over particles and beams (``random.gauss`` for
   the motion, ``math`` for the end points and the field, a list-of-lists copy of the
   distance field, the log-sum-exp and Table 4.4 as loops), timed on
   ``--loop-particles`` particles and scaled to 5000; library and loop runs alternate so
   that both see the same load. Target: >= 50x.
3. One step with 5000 particles against one ``likelihood_field_model`` call on the same
   5000 poses (the floor of the step). Target: within 5x.
4. The whole log (3872 steps) tracked from the first optimised pose with 2000 particles
   (``ess_threshold = 0.5``): wall time, steps per second, the position error against
   the optimised poses, and the time the robot took to drive it (the scans' timestamps).
   Target: faster than the robot.

Every time is the median of ``--repeats`` runs (row 4: one run). Nothing is asserted: the
script prints the figures and "ok"/"MISSED" per target.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import statistics
import time

import numpy as np
from _bench import loop_likelihood_field, median_time, verdict

from robotsense._raycast import grid_tables
from robotsense.datasets import load_killian
from robotsense.grid import OccupancyGrid
from robotsense.localization import MCLParams, mcl_step, weighted_mean_pose
from robotsense.motion import relative_motion
from robotsense.sensor_models import LikelihoodFieldParams, likelihood_field_model

RESOLUTION = 0.1  # m, cells of the map
MAP_RANGE = 20.0  # m, readings used for the map
ALPHA = (0.02, 0.002, 0.003, 0.001)  # odometry noise (variances, Table 5.6)
SENSOR = LikelihoodFieldParams(50.0, sigma_hit=0.2, w_hit=0.9, w_rand=0.1)
STEP_AT = 1000  # the step timed in rows 1-3: scan 1000 -> 1001


def killian_map(poses: np.ndarray, ranges: np.ndarray, angles: np.ndarray) -> OccupancyGrid:
    use = ranges < MAP_RANGE
    heading = poses[:, 2:3] + angles
    x = poses[:, 0:1] + ranges * np.cos(heading)
    y = poses[:, 1:2] + ranges * np.sin(heading)
    return OccupancyGrid.from_points(np.column_stack([x[use], y[use]]), RESOLUTION, margin=2.0)


def degraded_odometry(z: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Chapter 8's degradation of the consecutive edges (the book's, not the robot's)."""
    out = z * np.array([1.02, 1.02, 1.0]) + np.array([0.0, 0.0, 0.004])
    return out + rng.normal(0.0, [0.01, 0.01, 0.005], size=z.shape)


# --------------------------------------------------------------------------- python loop
def loop_mcl_step(particles, u, scan, angles, field, g, p, alpha, seed):
    """One MCL step (prediction, likelihood field, log-sum-exp, Table 4.4) in plain Python."""
    gen = random.Random(seed)
    (x0, y0, t0), (x1, y1, t1) = u
    r1 = math.atan2(y1 - y0, x1 - x0) - t0
    tr = math.hypot(x1 - x0, y1 - y0)
    r2 = t1 - t0 - r1
    sd1 = math.sqrt(alpha[0] * r1 * r1 + alpha[1] * tr * tr)
    sd2 = math.sqrt(alpha[2] * tr * tr + alpha[3] * (r1 * r1 + r2 * r2))
    sd3 = math.sqrt(alpha[0] * r2 * r2 + alpha[1] * tr * tr)
    moved = []
    for x, y, th in particles:
        h1 = r1 - gen.gauss(0.0, sd1)
        ht = tr - gen.gauss(0.0, sd2)
        h2 = r2 - gen.gauss(0.0, sd3)
        nx = x + ht * math.cos(th + h1)
        ny = y + ht * math.sin(th + h1)
        nt = (th + h1 + h2 + math.pi) % (2 * math.pi) - math.pi
        moved.append((nx, ny, nt))
    log_w = loop_likelihood_field(scan, moved, angles, field, g, p)
    top = max(log_w)
    w = [math.exp(v - top) for v in log_w]
    total = sum(w)
    w = [v / total for v in w]
    m = len(w)
    r = gen.uniform(0.0, 1.0 / m)
    c, i, out = w[0], 0, []
    for k in range(m):
        target = r + k / m
        while target > c and i < m - 1:
            i += 1
            c += w[i]
        out.append(moved[i])
    return out


# --------------------------------------------------------------------------- main
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--loop-particles", type=int, default=40)
    parser.add_argument("--track-particles", type=int, default=2000)
    args = parser.parse_args()
    reps = args.repeats
    rng = np.random.default_rng(9)

    def row(name: str, seconds: float, note: str = "") -> None:
        print(f"  {name:<58s} {seconds * 1e3:10.1f} ms  {note}", flush=True)

    log = load_killian()
    scans = log.scans
    assert scans is not None
    poses, ranges, angles = log.poses, scans.ranges, scans.angles
    t0 = time.perf_counter()
    g = killian_map(poses, ranges, angles)
    t_map = time.perf_counter() - t0
    t0 = time.perf_counter()
    tables = grid_tables(g)
    tables.field_levels  # noqa: B018  (the distance field and its levels, once per map)
    t_tables = time.perf_counter() - t0
    odo = degraded_odometry(log.odometry_edges.measurement, rng)
    origin = np.zeros(3)
    load = os.getloadavg()
    print(
        f"robotsense localisation benchmark: Killian Court map {g.shape[1]} x {g.shape[0]} "
        f"cells of {g.resolution} m, {angles.size} beams, median of {reps} repeats"
    )
    print(f"numpy {np.__version__}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    row("map from the optimised poses and scans (once)", t_map)
    row("distance field and its levels (once per map)", t_tables)

    params = MCLParams(alpha=ALPHA, sensor=SENSOR, ess_threshold=1.0)
    u = (origin, odo[STEP_AT])
    scan = ranges[STEP_AT + 1]
    start = poses[STEP_AT]

    def particles(n: int) -> np.ndarray:
        return start + rng.normal(0.0, [0.5, 0.5, 0.1], (n, 3))

    print("\n1. one MCL step (prediction, likelihood field, low-variance resampling)")
    t_step = {}
    for n in (1000, 5000, 20000):
        p = particles(n)
        t_step[n] = median_time(
            lambda p=p: mcl_step(p, None, u, scan, angles, g, params, rng), reps
        )
        row(f"mcl_step, {n} particles x {angles.size} beams", t_step[n],
            f"{t_step[n] / n * 1e6:.2f} us per particle")  # fmt: skip

    print("\n2. against a plain-Python loop over particles and beams (5000 particles)")
    p5 = particles(5000)
    n_loop = min(args.loop_particles, 5000)
    sub = p5[:n_loop].tolist()
    field = tables.field.tolist()
    u_list = (tuple(origin), tuple(odo[STEP_AT]))
    scan_list, angle_list = scan.tolist(), angles.tolist()
    t_lib, t_loop = [], []
    for k in range(reps):  # alternating: both see the same load
        t0 = time.perf_counter()
        mcl_step(p5, None, u, scan, angles, g, params, rng)
        t_lib.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        loop_mcl_step(sub, u_list, scan_list, angle_list, field, g, SENSOR, ALPHA, k)
        t_loop.append((time.perf_counter() - t0) * 5000 / n_loop)
    lib5, loop5 = statistics.median(t_lib), statistics.median(t_loop)
    row("mcl_step, 5000 particles", lib5)
    ratio = loop5 / lib5
    row(f"python loop (timed on {n_loop} particles, x{5000 / n_loop:g})", loop5,
        f"loop/library = {ratio:.0f}x (target >= 50x: {verdict(ratio >= 50)})")  # fmt: skip

    print("\n3. one step against one likelihood_field_model call on the same 5000 poses")
    t_lf = median_time(
        lambda: likelihood_field_model(scan, p5, angles, tables.field, g, SENSOR), reps
    )
    row("likelihood_field_model, 5000 poses", t_lf)
    ratio = lib5 / t_lf
    row("mcl_step, 5000 particles", lib5,
        f"step/likelihood field = {ratio:.2f}x (target <= 5x: {verdict(ratio <= 5)})")  # fmt: skip

    print(f"\n4. the whole log tracked with {args.track_particles} particles")
    track = MCLParams(alpha=ALPHA, sensor=SENSOR, ess_threshold=0.5)
    parts = poses[0] + rng.normal(0.0, [0.1, 0.1, 0.02], (args.track_particles, 3))
    weights = None
    n_steps = len(odo)
    err = np.empty(n_steps)
    resampled = 0
    t0 = time.perf_counter()
    for k in range(n_steps):
        out = mcl_step(parts, weights, (origin, odo[k]), ranges[k + 1], angles, g, track, rng)
        parts, weights = out.poses, out.weights
        resampled += out.resampled
        est = weighted_mean_pose(parts, weights)
        err[k] = math.hypot(est[0] - poses[k + 1, 0], est[1] - poses[k + 1, 1])
    wall = time.perf_counter() - t0
    driven = float(scans.timestamps[-1] - scans.timestamps[0])
    dist = float(np.sum(np.abs(relative_motion(poses[:-1], poses[1:])[1])))
    row(f"{n_steps} steps ({dist / 1000:.2f} km), wall time", wall,
        f"{n_steps / wall:.0f} steps/s; the robot drove it in {driven:.0f} s: "
        f"{driven / wall:.0f}x faster (target > 1x: {verdict(wall < driven)})")  # fmt: skip
    print(f"  position error against the optimised poses: median {np.median(err) * 100:.1f} cm, "
          f"95 % {np.percentile(err, 95) * 100:.1f} cm, max {err.max() * 100:.1f} cm; "
          f"resampled at {resampled} of {n_steps} steps")  # fmt: skip
    load = os.getloadavg()
    print(f"load average at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


if __name__ == "__main__":
    main()
