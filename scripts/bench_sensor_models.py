"""Benchmark the sensor models of robotsense against per-beam Python loops (one run, a table).

Usage (from the repository root)::

    .venv/bin/python scripts/bench_sensor_models.py [--poses 1000] [--repeats 7] [--closures 100]

Every time is the median of ``--repeats`` runs (the machines here are shared and noisy).
The map is a 500 x 500 grid of 5 cm cells (25 m x 25 m): outer walls, 4 x 4 rooms of
5 m with doorways, and 60 boxes of furniture (seeded). The poses are ``--poses`` random
free poses (at least 0.3 m from any obstacle, random headings, like the particles of a
global localisation), the scan has 180 beams (-90 deg .. +89 deg, 1 deg apart) and was
simulated at one more such pose with 2 cm noise; ``z_max = 30 m``. Rows:

1. ``beam_range_finder_model`` for all poses, ray casting included (the grid's tables are
   built on the first call, timed separately), against a per-beam Python loop of the same
   algorithm (Amanatides-Woo traversal over a list-of-lists copy of the grid, then the
   four densities with ``math``). The loop is timed on ``--loop-poses`` poses and scaled
   (stated); its results are checked against the library's. Library and loop runs
   alternate, so that both see the same load of the machine; the ratio is that of the
   two medians. Target: >= 50x. For information, also ``ray_cast`` alone, with
   ``skip_empty=False`` (exact steps only, no jumps through empty space), and the plain
   reference ``ray_cast_reference`` (once, on the loop's poses, scaled).
2. ``likelihood_field_model`` for the same poses and scan (the distance field is computed
   once beforehand, and the grid's levels of it on the first call: both timed
   separately), against the beam model (target >= 10x) and a per-beam Python loop
   (target >= 100x); for information, the plain ``likelihood_field_model_reference``.
3. ``scan_match`` on Killian Court (``datasets.load_killian()``):

   - one pair of consecutive scans (``i`` and ``i + 1``, ``--pair``), guess = the
     odometry edge ``i -> i + 1`` or the relative pose of the two vertices: its time and
     its difference to that edge;
   - ``--closures`` loop-closure edges ``i -> j`` of the graph (a seeded sample, without
     repetition; 0: all 1115): scan ``j`` matched against scan ``i``, starting from the
     edge's measurement perturbed by seeded Gaussian noise (sd 0.10 m in x and y, 0.05 rad
     in theta, `GUESS_SD`). The error of a match is its difference to the measurement:
     translation ``|(dx, dy)|`` and rotation ``|wrap(dtheta)|``; reported are their median
     and 90th percentile, the fraction of matches within 10 cm and 2 deg of the
     measurement ("converged") and the median time per match, for all sampled edges and
     split by the heading change of the edge: below 90 deg both scans (180 deg fields of
     view) see the same side of the place, from 90 deg on they look mostly at opposite
     sides. For scale, the file's own vertices agree with the same measurements to the
     printed median.

Nothing is asserted: the script prints the figures and "ok"/"MISSED" per target.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
from _bench import loop_likelihood_field, median_time, timed_once, verdict

from robotsense._raycast import grid_tables
from robotsense.datasets import load_killian
from robotsense.grid import OccupancyGrid, distance_field, ray_cast, ray_cast_reference
from robotsense.odometry import wrap_angle
from robotsense.sensor_models import (
    BeamParams,
    LikelihoodFieldParams,
    beam_range_finder_model,
    likelihood_field_model,
    likelihood_field_model_reference,
    scan_match,
)

Z_MAX = 30.0
BEAM = BeamParams(Z_MAX, sigma_hit=0.05, lambda_short=0.5, w_hit=0.8, w_short=0.05,
                  w_max=0.05, w_rand=0.1)  # fmt: skip
FIELD = LikelihoodFieldParams(Z_MAX, sigma_hit=0.1, w_hit=0.9, w_rand=0.1)
ANGLES = np.deg2rad(np.arange(-90.0, 90.0, 1.0))
GUESS_SD = np.array([0.10, 0.10, 0.05])  # noise of the loop-closure guesses (m, m, rad)
CONVERGED = (0.10, math.radians(2.0))  # a match within this of the measurement (m, rad)


def building(rng: np.random.Generator, n: int = 500, res: float = 0.05) -> OccupancyGrid:
    occ = np.zeros((n, n), dtype=bool)
    occ[:3, :] = occ[-3:, :] = occ[:, :3] = occ[:, -3:] = True
    for k in (100, 200, 300, 400):  # interior walls, 15 cm thick
        occ[k : k + 3, :] = True
        occ[:, k : k + 3] = True
    for k in (100, 200, 300, 400):  # 1 m doorways
        for m in (50, 150, 250, 350, 450):
            occ[k : k + 3, m - 10 : m + 10] = False
            occ[m - 10 : m + 10, k : k + 3] = False
    for _ in range(60):  # furniture
        r, c = rng.integers(10, n - 30, 2)
        h, w = rng.integers(4, 25, 2)
        occ[r : r + h, c : c + w] = True
    return OccupancyGrid(occ, res, (0.0, 0.0))


def free_poses(g: OccupancyGrid, n: int, rng: np.random.Generator) -> np.ndarray:
    cells = np.argwhere(g.clearance * g.resolution >= 0.3)
    xy = g.cell_to_world(cells[rng.choice(len(cells), n)])
    return np.column_stack([xy, rng.uniform(-math.pi, math.pi, n)])


# --------------------------------------------------------------------------- python loops
def _axis(d, cell, at):
    """Step, parameter of the first cell boundary and parameter per cell along one axis."""
    if d > 0:
        return 1, (cell + 1 - at) / d, 1 / d
    if d < 0:
        return -1, (cell - at) / d, -1 / d
    return 0, math.inf, math.inf


def cast_loop(occ, rows, cols, res, ox, oy, x, y, phi, z_max):
    """Amanatides-Woo traversal of one beam in plain Python (poses inside the map)."""
    u, v = (x - ox) / res, (y - oy) / res
    dx, dy = math.cos(phi), math.sin(phi)
    j, i = math.floor(u), math.floor(v)
    if occ[i][j]:
        return 0.0
    zc = z_max / res
    sx, tx, tdx = _axis(dx, j, u)
    sy, ty, tdy = _axis(dy, i, v)
    while True:
        if tx < ty:
            t, tx, j = tx, tx + tdx, j + sx
            if j < 0 or j >= cols:
                return z_max
        else:
            t, ty, i = ty, ty + tdy, i + sy
            if i < 0 or i >= rows:
                return z_max
        if t >= zc:
            return z_max
        if occ[i][j]:
            return t * res


def beam_p(z, ze, p):
    """Table 6.1 for one reading, with math."""
    s, zm, lam = p.sigma_hit, p.z_max, p.lambda_short
    out = 0.0
    if z <= zm:
        eta = 0.5 * (math.erf((zm - ze) / (s * math.sqrt(2))) - math.erf(-ze / (s * math.sqrt(2))))
        out += p.w_hit * math.exp(-0.5 * ((z - ze) / s) ** 2) / (s * math.sqrt(2 * math.pi)) / eta
    if 0 < ze and z <= ze:
        out += p.w_short * lam * math.exp(-lam * z) / (1 - math.exp(-lam * ze))
    if z >= zm:
        out += p.w_max
    else:
        out += p.w_rand / zm
    return out


def loop_beam_model(scan, poses, g, p, angles):
    occ = g.occupied.tolist()
    rows, cols = g.shape
    res, (ox, oy) = g.resolution, g.origin
    out = []
    for x, y, th in poses:
        ll = 0.0
        for z, a in zip(scan, angles, strict=True):
            ze = cast_loop(occ, rows, cols, res, ox, oy, x, y, th + a, p.z_max)
            ll += math.log(beam_p(z, ze, p))
        out.append(ll)
    return out


def relative(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    c, s = math.cos(p0[2]), math.sin(p0[2])
    d = p1[:2] - p0[:2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], wrap_angle(p1[2] - p0[2])])


# --------------------------------------------------------------------------- main
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=1000)
    parser.add_argument("--loop-poses", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--pair", type=int, default=100, help="Killian scan pair i, i + 1")
    parser.add_argument(
        "--closures", type=int, default=100, help="loop closures to match (0: all 1115)"
    )
    args = parser.parse_args()
    n, reps = args.poses, args.repeats
    n_loop = min(args.loop_poses, n)
    scale = n / n_loop
    rng = np.random.default_rng(7)

    def row(name: str, seconds: float, note: str = "") -> None:
        print(f"  {name:<60s} {seconds * 1e3:10.1f} ms  {note}", flush=True)

    def loop_row(name: str, seconds: float, t_lib: float, target: float, got, want) -> None:
        """A plain loop's row: its ratio to the library's time ``t_lib`` against ``target``
        and the largest difference of its results ``got`` from the library's ``want``."""
        diff = float(np.max(np.abs(np.asarray(got) - want)))
        r = seconds / t_lib
        ratio = f"loop/library = {r:.0f}x (target >= {target:g}x: {verdict(r >= target)})"
        row(name, seconds, f"{ratio}; max |diff| {diff:.1e}")

    g = building(rng)

    def tables() -> None:  # what the first ray_cast on a new grid computes
        fresh = OccupancyGrid(g.occupied, g.resolution, g.origin)
        grid_tables(fresh).octant_tables  # noqa: B018

    t_tables = median_time(tables, 3)
    poses = free_poses(g, n, rng)
    true = free_poses(g, 1, rng)[0]
    scan = np.clip(ray_cast(g, true, ANGLES, Z_MAX) + rng.normal(0, 0.02, ANGLES.size), 0, Z_MAX)
    print(
        f"robotsense sensor-model benchmark: {n} poses x {ANGLES.size} beams on a "
        f"{g.shape[0]} x {g.shape[1]} grid ({g.resolution} m cells), median of {reps} repeats"
    )
    print(f"numpy {np.__version__}")

    # 1. beam model
    print("\n1. beam_range_finder_model (ray casting included)")
    row("tables for ray casting (once per grid, on its first call)", t_tables)
    beam_range_finder_model(scan, poses, g, BEAM, ANGLES)  # warm: tables cached
    loop_poses = poses[:n_loop].tolist()
    t_lib, t_loops = [], []
    for _ in range(reps):  # alternating, so that both see the same load of the machine
        t0 = time.perf_counter()
        beam_range_finder_model(scan, poses, g, BEAM, ANGLES)
        t_lib.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        loop_out = loop_beam_model(scan, loop_poses, g, BEAM, ANGLES.tolist())
        t_loops.append((time.perf_counter() - t0) * scale)
    t_beam, t_loop = statistics.median(t_lib), statistics.median(t_loops)
    row(f"library, {n} poses", t_beam)
    t_cast = median_time(lambda: ray_cast(g, poses, ANGLES, Z_MAX), reps)
    row("  of which ray_cast", t_cast)
    t_plain = median_time(lambda: ray_cast(g, poses, ANGLES, Z_MAX, skip_empty=False), 3)
    row("  (ray_cast with exact steps only, no jumps, for information)", t_plain)
    lib_out = beam_range_finder_model(scan, poses[:n_loop], g, BEAM, ANGLES)
    loop_row(f"per-beam python loop (timed on {n_loop} poses, x{scale:g})", t_loop, t_beam, 50,
             loop_out, lib_out)  # fmt: skip
    ref_cast, t_ref = timed_once(lambda: ray_cast_reference(g, poses[:n_loop], ANGLES, Z_MAX))
    t_ref *= scale
    diff = float(np.max(np.abs(ref_cast - ray_cast(g, poses[:n_loop], ANGLES, Z_MAX))))
    row(
        f"  (ray_cast_reference, once on {n_loop} poses, x{scale:g}, for information)",
        t_ref,
        f"reference/ray_cast = {t_ref / t_cast:.0f}x; max |diff| {diff:.1e}",
    )

    # 2. likelihood field
    print("\n2. likelihood_field_model")
    t_field = median_time(
        lambda: distance_field(OccupancyGrid(g.occupied, g.resolution, g.origin)), 3
    )
    field = distance_field(g)
    row("distance_field (once per map, new grid)", t_field)

    def levels() -> None:  # what the first likelihood_field_model on a new grid computes
        fresh = OccupancyGrid(g.occupied, g.resolution, g.origin)
        grid_tables(fresh).field_levels  # noqa: B018

    row("levels of the field (once per grid, on its first call)", median_time(levels, 3))
    likelihood_field_model(scan, poses, ANGLES, field, g, FIELD)  # warm: levels cached
    t_lf = median_time(lambda: likelihood_field_model(scan, poses, ANGLES, field, g, FIELD), reps)
    r_beam = t_beam / t_lf
    row(
        f"library, {n} poses",
        t_lf,
        f"beam model/likelihood field = {r_beam:.0f}x (target >= 10x: {verdict(r_beam >= 10)})",
    )
    n_lf = min(5 * n_loop, n)
    lf_loop, t_lf_loop = timed_once(
        lambda: loop_likelihood_field(
            scan, poses[:n_lf].tolist(), ANGLES.tolist(), field.tolist(), g, FIELD
        )
    )
    t_lf_loop = t_lf_loop * n / n_lf
    lf_lib = likelihood_field_model(scan, poses[:n_lf], ANGLES, field, g, FIELD)
    loop_row(f"per-beam python loop (timed on {n_lf} poses, x{n / n_lf:g})", t_lf_loop, t_lf, 100,
             lf_loop, lf_lib)  # fmt: skip
    lf_ref, t_lf_ref = timed_once(
        lambda: likelihood_field_model_reference(scan, poses[:n_lf], ANGLES, field, g, FIELD)
    )
    t_lf_ref = t_lf_ref * n / n_lf
    diff = float(np.max(np.abs(lf_ref - lf_lib)))
    row(
        f"  (likelihood_field_model_reference, once on {n_lf} poses, for information)",
        t_lf_ref,
        f"reference/library = {t_lf_ref / t_lf:.0f}x; max |diff| {diff:.1e}",
    )

    # 3. scan matching on real data
    i = args.pair
    print(f"\n3. scan_match, Killian Court: scans {i} and {i + 1}")
    log = load_killian()
    scans, edges = log.scans, log.odometry_edges
    assert scans is not None
    k = int(np.flatnonzero(edges.i == i)[0])
    edge = np.asarray(edges.measurement[k])
    odo = relative(np.asarray(log.poses[i]), np.asarray(log.poses[i + 1]))

    def match(guess: np.ndarray) -> tuple[np.ndarray, float]:
        return scan_match(scans.ranges[i], scans.ranges[i + 1], scans.angles, guess,
                          z_max=scans.max_range, max_range=30.0)  # fmt: skip

    for name, guess in (("guess = odometry edge", edge), ("guess = odometry vertices", odo)):
        t_sm = median_time(lambda guess=guess: match(guess), max(3, reps // 2))
        pose, score = match(guess)
        d = pose - edge
        row(
            f"{name}",
            t_sm,
            f"pose ({pose[0]:.4f}, {pose[1]:.4f}, {pose[2]:.4f}), edge ({edge[0]:.4f}, "
            f"{edge[1]:.4f}, {edge[2]:.4f}): |dxy| {math.hypot(d[0], d[1]) * 100:.1f} cm, "
            f"|dtheta| {abs(wrap_angle(d[2])) * 1e3:.1f} mrad, score {score:.1f}",
        )

    # loop closures: scan j against scan i, from a perturbed measurement
    lc = log.loop_closures
    m_all = len(lc.i)
    k = m_all if args.closures <= 0 else min(args.closures, m_all)
    rng_lc = np.random.default_rng(11)
    pick = np.sort(rng_lc.choice(m_all, k, replace=False)) if k < m_all else np.arange(m_all)
    noise = rng_lc.normal(0.0, GUESS_SD, (k, 3))
    print(
        f"\n   {k} of the {m_all} loop closures i -> j (seeded sample): scan j against scan i,"
        f" guess = measurement + N(0, sd {GUESS_SD[0]:.2f} m, {GUESS_SD[1]:.2f} m,"
        f" {GUESS_SD[2]:.2f} rad); error = match - measurement; converged: within"
        f" {CONVERGED[0] * 100:.0f} cm and {math.degrees(CONVERGED[1]):.0f} deg"
    )
    err = np.empty((k, 2))
    t_match = np.empty(k)
    turn = np.empty(k)
    graph = np.empty((k, 2))
    poses_g = np.asarray(log.poses)
    for n_e, e in enumerate(pick):
        a, b = int(lc.i[e]), int(lc.j[e])
        meas = np.asarray(lc.measurement[e], dtype=float)
        t0 = time.perf_counter()
        pose, _ = scan_match(scans.ranges[a], scans.ranges[b], scans.angles, meas + noise[n_e],
                             z_max=scans.max_range, max_range=30.0)  # fmt: skip
        t_match[n_e] = time.perf_counter() - t0
        d = pose - meas
        err[n_e] = math.hypot(d[0], d[1]), abs(wrap_angle(d[2]))
        turn[n_e] = abs(wrap_angle(meas[2]))
        v = relative(poses_g[a], poses_g[b]) - meas
        graph[n_e] = math.hypot(v[0], v[1]), abs(wrap_angle(v[2]))
    same = turn < math.pi / 2
    for name, m in (("all", np.ones(k, dtype=bool)), ("heading change < 90 deg", same),
                    ("heading change >= 90 deg", ~same)):  # fmt: skip
        if not m.any():
            continue
        t_err, r_err = err[m, 0], err[m, 1]
        ok = (t_err < CONVERGED[0]) & (r_err < CONVERGED[1])
        row(
            f"{name} ({m.sum()} edges), median per match",
            float(np.median(t_match[m])),
            f"translation median {np.median(t_err) * 100:.1f} cm, 90% "
            f"{np.percentile(t_err, 90) * 100:.1f} cm; rotation median "
            f"{np.median(r_err) * 1e3:.1f} mrad, 90% {np.percentile(r_err, 90) * 1e3:.1f} mrad;"
            f" converged {ok.mean() * 100:.0f}%",
        )
    print(
        f"   (the file's vertices against the same measurements: median "
        f"{np.median(graph[:, 0]) * 100:.1f} cm, {np.median(graph[:, 1]) * 1e3:.1f} mrad)"
    )


if __name__ == "__main__":
    main()
