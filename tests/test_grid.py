"""Tests of robotsense.grid: occupancy grids, exact ray casting (Amanatides-Woo) and the
distance field (Thrun et al. 2005, Sections 6.3 and 6.4).

Ray casting is checked against hand-made maps with known answers, against a brute-force
ray march in steps of 1e-3 cells on random maps (so the tolerance there is one step) and
against an exact traversal in rational arithmetic that spells out the conventions (cell
boundaries, corners). Everything is deterministic (fixed seeds).
"""

import functools
import math
from fractions import Fraction

import numpy as np
import pytest

from robotsense._raycast import _cone_free_runs
from robotsense.grid import (
    OccupancyGrid,
    distance_field,
    ray_cast,
    ray_cast_reference,
    traverse_ray,
)

MARCH_STEP = 1e-3  # cells, the brute-force ray march
# the fast path with jumps through empty space, with exact steps only, and the reference
CASTERS = {
    "jumps": functools.partial(ray_cast, skip_empty=True),
    "exact steps": functools.partial(ray_cast, skip_empty=False),
    "reference": ray_cast_reference,
}


def march(grid, poses, angles, z_max, step=MARCH_STEP):
    """Brute force: walk along every beam in tiny steps, stop in the first occupied cell."""
    res = grid.resolution
    rows, cols = grid.shape
    ts = np.arange(0.0, z_max / res, step)
    out = np.full((len(poses), len(angles)), float(z_max))
    for n, (x, y, th) in enumerate(poses):
        for k, a in enumerate(angles):
            u = (x - grid.origin[0]) / res + ts * math.cos(th + a)
            v = (y - grid.origin[1]) / res + ts * math.sin(th + a)
            j, i = np.floor(u).astype(int), np.floor(v).astype(int)
            inside = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
            occ = np.zeros(ts.size, dtype=bool)
            occ[inside] = grid.occupied[i[inside], j[inside]]
            first = np.flatnonzero(occ)
            if first.size:
                out[n, k] = ts[first[0]] * res
    return out


def walls(rows=20, cols=30, res=1.0, origin=(0.0, 0.0)):
    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return occ, OccupancyGrid(occ, res, origin)


# --------------------------------------------------------------------------- the grid
def test_grid_copies_and_freezes_occupancy():
    occ = np.zeros((3, 4), dtype=bool)
    g = OccupancyGrid(occ, 0.5, (1.0, -2.0))
    occ[0, 0] = True
    assert not g.occupied[0, 0]  # a copy
    with pytest.raises(ValueError):
        g.occupied[0, 0] = True  # read-only
    assert g.shape == (3, 4)
    assert g.extent == (1.0, 3.0, -2.0, -0.5)
    assert isinstance(g.resolution, float) and g.origin == (1.0, -2.0)


def test_grid_accepts_zero_one_arrays():
    g = OccupancyGrid([[0, 1], [1, 0]], 1.0)
    np.testing.assert_array_equal(g.occupied, [[False, True], [True, False]])


def test_world_to_cell_row_is_y_col_is_x():
    g = OccupancyGrid(np.zeros((4, 6), dtype=bool), 0.5, (-1.0, 2.0))
    # x = -0.9 is 0.1 m right of the origin (col 0), y = 2.6 is 0.6 m above (row 1)
    np.testing.assert_array_equal(g.world_to_cell([-0.9, 2.6]), [1, 0])
    np.testing.assert_array_equal(g.world_to_cell([[0.5, 3.99], [-1.01, 1.0]]), [[3, 3], [-2, -1]])
    np.testing.assert_allclose(g.cell_to_world([1, 0]), [-0.75, 2.75])
    assert g.world_to_cell(np.zeros((2, 5, 2))).shape == (2, 5, 2)


def test_world_cell_round_trip(rng):
    g = OccupancyGrid(np.zeros((7, 9), dtype=bool), 0.3, (2.0, -1.0))
    cells = np.column_stack([rng.integers(-3, 10, 50), rng.integers(-3, 12, 50)])
    np.testing.assert_array_equal(g.world_to_cell(g.cell_to_world(cells)), cells)
    pts = rng.uniform(-5, 5, (50, 2))
    back = g.cell_to_world(g.world_to_cell(pts))
    assert np.all(np.abs(back - pts) <= 0.15 + 1e-12)  # within half a cell


def test_in_bounds():
    g = OccupancyGrid(np.zeros((2, 3), dtype=bool), 1.0)
    np.testing.assert_array_equal(
        g.in_bounds([[0, 0], [1, 2], [2, 0], [0, 3], [-1, 0]]), [True, True, False, False, False]
    )
    assert g.in_bounds([1, 1]) is True


def test_from_points_marks_every_point(rng):
    pts = rng.uniform(-3, 4, (200, 2))
    g = OccupancyGrid.from_points(pts, 0.1, margin=0.5)
    cells = g.world_to_cell(pts)
    assert np.all(g.in_bounds(cells))
    assert np.all(g.occupied[cells[:, 0], cells[:, 1]])
    assert g.occupied.sum() == len({tuple(c) for c in cells})
    # origin snapped to the resolution, margin free all around
    assert g.origin[0] == pytest.approx(0.1 * math.floor((pts[:, 0].min() - 0.5) / 0.1))
    x0, x1, y0, y1 = g.extent
    assert x0 <= pts[:, 0].min() - 0.5 + 1e-9 and x1 >= pts[:, 0].max() + 0.5 - 0.1
    assert y0 <= pts[:, 1].min() - 0.5 + 1e-9 and y1 >= pts[:, 1].max() + 0.5 - 0.1


def test_from_points_with_fixed_shape_leaves_out_points_outside():
    g = OccupancyGrid.from_points([[0.5, 0.5], [10.0, 0.5], [1.5, 2.5]], 1.0, origin=(0, 0),
                                  shape=(2, 2))  # fmt: skip
    np.testing.assert_array_equal(g.occupied, [[True, False], [False, False]])


# --------------------------------------------------------------------------- distance field
def test_distance_field_matches_brute_force(rng):
    occ = rng.random((9, 13)) < 0.08
    occ[4, 6] = True
    g = OccupancyGrid(occ, 0.25, (3.0, 1.0))
    f = distance_field(g)
    centres = np.argwhere(np.ones_like(occ))
    obstacles = np.argwhere(occ)
    d = np.sqrt(((centres[:, None, :] - obstacles[None, :, :]) ** 2).sum(-1)).min(axis=1)
    np.testing.assert_allclose(f.ravel(), 0.25 * d, rtol=0, atol=1e-12)
    assert np.all(f[occ] == 0)


def test_distance_field_of_empty_grid_is_inf():
    assert np.all(np.isinf(distance_field(OccupancyGrid(np.zeros((3, 3), dtype=bool), 1.0))))


# --------------------------------------------------------------------------- ray casting
@pytest.mark.parametrize("how", CASTERS)
def test_ray_cast_wall_at_known_distance(how):
    occ = np.zeros((10, 40), dtype=bool)
    occ[:, 30] = True  # a wall whose near face is at x = 30 cells
    g = OccupancyGrid(occ, 0.1, (-1.0, 2.0))
    pose = [-1.0 + 0.1 * 2.5, 2.0 + 0.1 * 4.5, 0.0]  # centre of cell (4, 2)
    z = CASTERS[how](g, pose, [0.0, math.pi], 10.0)
    assert z[0] == pytest.approx(0.1 * 27.5, abs=1e-12)
    assert z[1] == 10.0  # leaves the map on the left
    # a beam at angle a reaches the wall plane after 27.5 / cos(a) cells
    a = np.linspace(-0.15, 0.15, 7)
    z = CASTERS[how](g, pose, a, 10.0)
    np.testing.assert_allclose(z, 2.75 / np.cos(a), rtol=1e-12)


@pytest.mark.parametrize("how", CASTERS)
def test_ray_cast_z_max_shorter_than_the_wall(how):
    occ, g = walls()
    z = CASTERS[how](g, [15.5, 10.5, 0.0], [0.0], 5.0)
    assert z[0] == 5.0
    assert CASTERS[how](g, [15.5, 10.5, 0.0], [0.0], 13.5)[0] == 13.5  # exactly at the wall
    assert CASTERS[how](g, [15.5, 10.5, 0.0], [0.0], 13.6)[0] == pytest.approx(13.5)


@pytest.mark.parametrize("how", CASTERS)
def test_ray_cast_diagonal_rays(how):
    occ = np.zeros((12, 12), dtype=bool)
    occ[8, 8] = True
    g = OccupancyGrid(occ, 1.0)
    # from the centre of cell (0, 0) at 45 degrees: through the cell corners into (8, 8)
    z = CASTERS[how](g, [0.5, 0.5, math.pi / 4], [0.0], 50.0)
    assert z[0] == pytest.approx(7.5 * math.sqrt(2), rel=1e-12)
    # off the diagonal the ray passes above the cell (y > 9 at x = 8)
    z = CASTERS[how](g, [0.5, 0.5, math.pi / 4 + 0.1], [0.0], 50.0)
    assert z[0] == 50.0


@pytest.mark.parametrize("how", CASTERS)
def test_diagonal_wall_of_touching_cells_does_not_leak(how):
    occ = np.zeros((10, 10), dtype=bool)
    occ[np.arange(10), np.arange(10)] = True  # cells touch only at their corners
    g = OccupancyGrid(occ, 1.0)
    # from (0.5, 9.5) towards (1, -1): crosses the staircase exactly at the corner (5, 5)
    z = CASTERS[how](g, [0.5, 9.5, -math.pi / 4], [0.0], 50.0)
    assert z[0] == pytest.approx(4.5 * math.sqrt(2), rel=1e-9)


@pytest.mark.parametrize("how", CASTERS)
def test_ray_through_a_corner_touches_the_side_cells(how):
    occ = np.zeros((10, 10), dtype=bool)
    occ[5, 4] = True  # row 5, col 4: its lower-right corner is the point (5, 5)
    g = OccupancyGrid(occ, 1.0)
    z = CASTERS[how](g, [0.5, 0.5, math.pi / 4], [0.0], 50.0)
    assert z[0] == pytest.approx(4.5 * math.sqrt(2), rel=1e-9)


@pytest.mark.parametrize("how", CASTERS)
def test_ray_along_a_grid_line_is_traced_in_the_cells_above(how):
    occ = np.zeros((6, 12), dtype=bool)
    occ[3, 8] = True  # above the line y = 3
    occ[2, 5] = True  # below it
    g = OccupancyGrid(occ, 1.0)
    z = CASTERS[how](g, [0.5, 3.0, 0.0], [0.0], 50.0)[0]
    assert z == pytest.approx(7.5, rel=1e-12)


@pytest.mark.parametrize("how", CASTERS)
def test_ray_cast_from_outside_the_map(how):
    occ = np.zeros((5, 10), dtype=bool)
    occ[:, 6] = True
    g = OccupancyGrid(occ, 1.0)
    # enters at x = 0 and hits the wall at x = 6: distance from the pose, 8
    assert CASTERS[how](g, [-2.0, 2.5, 0.0], [0.0], 50.0)[0] == 8.0
    # enters from above at an angle, direction (3, -4) / 5: reaches x = 6 after 25 / 3
    z = CASTERS[how](g, [1.0, 9.0, -math.atan2(4.0, 3.0)], [0.0], 50.0)
    assert z[0] == pytest.approx(25.0 / 3.0, rel=1e-12)
    # pointing away from the map, and passing beside it
    assert CASTERS[how](g, [-2.0, 2.5, math.pi], [0.0], 50.0)[0] == 50.0
    assert CASTERS[how](g, [-2.0, 6.0, 0.0], [0.0], 50.0)[0] == 50.0
    # too far away to reach the map within z_max
    assert CASTERS[how](g, [-60.0, 2.5, 0.0], [0.0], 50.0)[0] == 50.0


@pytest.mark.parametrize("how", CASTERS)
def test_ray_cast_enters_an_occupied_border_cell(how):
    occ = np.zeros((5, 5), dtype=bool)
    occ[2, 0] = True
    g = OccupancyGrid(occ, 0.5, (1.0, 1.0))
    assert CASTERS[how](g, [0.0, 2.25, 0.0], [0.0], 10.0)[0] == pytest.approx(1.0)


@pytest.mark.parametrize("how", CASTERS)
def test_pose_inside_an_occupied_cell_gives_zero(how):
    occ, g = walls()
    assert np.all(CASTERS[how](g, [0.5, 0.5, 0.3], np.linspace(-3, 3, 7), 10.0) == 0.0)


@pytest.mark.parametrize("how", CASTERS)
def test_ray_cast_on_empty_grid_gives_z_max(how):
    g = OccupancyGrid(np.zeros((5, 5), dtype=bool), 1.0)
    assert np.all(CASTERS[how](g, [[2.5, 2.5, 0.0], [9.0, 9.0, 1.0]], [0.0, 1.0, 2.0], 7.0) == 7.0)


def occupied_at(grid, poses, angles, z):
    """Whether the point just past range ``z`` along each beam lies in an occupied cell."""
    th = poses[:, 2:3] + angles[None, :]
    r = z + 1e-9
    pts = np.stack([poses[:, 0:1] + r * np.cos(th), poses[:, 1:2] + r * np.sin(th)], axis=-1)
    cells = grid.world_to_cell(pts)
    inside = grid.in_bounds(cells)
    out = np.zeros(z.shape, dtype=bool)
    out[inside] = grid.occupied[cells[inside][:, 0], cells[inside][:, 1]]
    return out


@pytest.mark.parametrize("how", CASTERS)
def test_ray_cast_matches_brute_force_march_on_random_maps(rng, how):
    tol = MARCH_STEP * 0.1  # one march step, in metres
    n_sliver = 0
    for _ in range(12):
        occ = rng.random((15, 20)) < 0.15
        g = OccupancyGrid(occ, 0.1, (-0.3, 0.2))
        poses = np.column_stack(
            [rng.uniform(-1.0, 2.5, 6), rng.uniform(-0.5, 2.5, 6), rng.uniform(-np.pi, np.pi, 6)]
        )
        angles = rng.uniform(-np.pi, np.pi, 10)
        z = CASTERS[how](g, poses, angles, 1.5)
        ref = march(g, poses, angles, 1.5)
        # never later than the march (up to one step) ...
        assert np.all(z <= ref + tol + 1e-12)
        # ... and earlier only where the beam clips a corner of a cell for less than a
        # march step: then the point just past z really is in an occupied cell
        early = z < ref - tol
        hits = occupied_at(g, poses, angles, z)
        assert np.all(hits[z < 1.5])  # every hit is real
        assert np.all(hits[early])
        n_sliver += early.sum()
        assert np.all(np.abs(z - ref)[~early] <= tol + 1e-12)
    assert n_sliver <= 3  # rare: a few of 720 beams


def test_empty_space_skipping_changes_nothing(rng):
    # a large sparse map, where most of every ray is skipped
    occ = rng.random((200, 300)) < 0.002
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    g = OccupancyGrid(occ, 0.05, (0.0, 0.0))
    poses = np.column_stack(
        [rng.uniform(0, 15, 300), rng.uniform(0, 10, 300), rng.uniform(-np.pi, np.pi, 300)]
    )
    angles = np.linspace(-np.pi, np.pi, 90, endpoint=False)
    fast = ray_cast(g, poses, angles, 20.0)
    plain = ray_cast(g, poses, angles, 20.0, skip_empty=False)
    np.testing.assert_allclose(fast, plain, rtol=0, atol=1e-9)
    sub = slice(0, 3)
    np.testing.assert_allclose(
        fast[sub, ::9], march(g, poses[sub], angles[::9], 20.0), atol=MARCH_STEP * 0.05
    )


@pytest.mark.parametrize("how", CASTERS)
def test_ray_cast_matches_exact_traversal_on_lattice_poses(rng, how):
    # poses on cell corners, edges and centres and beams through lattice points: every
    # convention (start cell, corners, grid lines) is exercised; the reference is exact
    n_rays = 0
    for trial in range(10):
        rows, cols = rng.integers(3, 16, 2)
        occ = rng.random((rows, cols)) < rng.choice([0.1, 0.3, 0.5])
        # a free border: a beam that touches an occupied cell's corner exactly where it
        # leaves the map is a tie between "hit" and "left the map", either is right
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = False
        res = [1.0, 0.1, 0.05][trial % 3]
        g = OccupancyGrid(occ, res, (0.0, 0.0) if trial % 2 else (-0.3, 0.7))
        cells = np.column_stack([rng.integers(0, cols, 6), rng.integers(0, rows, 6)])
        uv = cells + rng.choice([0.0, 0.5], (6, 2))
        poses = np.column_stack([
            g.origin[0] + uv[:, 0] * res, g.origin[1] + uv[:, 1] * res,
            rng.integers(-4, 4, 6) * math.pi / 4,
        ])  # fmt: skip
        angles = np.concatenate(
            [np.arange(-4, 4) * math.pi / 4, np.arctan2([1, 2, 1, -1, 3], [2, 1, 3, 2, 1])]
        )
        z_max = float(max(rows, cols) * res)
        z = CASTERS[how](g, poses, angles, z_max)
        th = poses[:, 2:3]
        dx = np.cos(th) * np.cos(angles) - np.sin(th) * np.sin(angles)  # as the library
        dy = np.sin(th) * np.cos(angles) + np.cos(th) * np.sin(angles)
        for n in range(poses.shape[0]):
            u0 = (poses[n, 0] - g.origin[0]) / res
            v0 = (poses[n, 1] - g.origin[1]) / res
            for k in range(angles.size):
                # the library's Amanatides-Woo traversal in exact rational arithmetic
                exact = (Fraction(q) for q in (u0, v0, dx[n, k], dy[n, k], z_max / res))
                t = traverse_ray(occ, *exact, tie=Fraction(1e-9))
                expected = z_max if t is None else min(float(t) * res, z_max)
                assert z[n, k] == pytest.approx(expected, abs=1e-12), (trial, n, k)
                n_rays += 1
    assert n_rays == 10 * 6 * 13


@pytest.mark.parametrize("skip_empty", [True, False])
def test_ray_cast_matches_the_reference_on_random_maps(rng, skip_empty):
    # poses inside and outside the map, obstacles of every density, any direction: the
    # fast path gives the reference's ranges (Amanatides-Woo, one beam at a time)
    n_rays = 0
    for trial in range(8):
        rows, cols = rng.integers(5, 40, 2)
        occ = rng.random((rows, cols)) < rng.choice([0.02, 0.1, 0.3])
        res = [0.1, 0.05, 1.0, 0.25][trial % 4]
        g = OccupancyGrid(occ, res, (rng.uniform(-2, 2), rng.uniform(-2, 2)))
        x0, x1, y0, y1 = g.extent
        poses = np.column_stack([
            rng.uniform(x0 - 0.3 * (x1 - x0), x1 + 0.3 * (x1 - x0), 12),
            rng.uniform(y0 - 0.3 * (y1 - y0), y1 + 0.3 * (y1 - y0), 12),
            rng.uniform(-np.pi, np.pi, 12),
        ])  # fmt: skip
        angles = np.concatenate([rng.uniform(-np.pi, np.pi, 20), np.arange(-4, 4) * np.pi / 4])
        z_max = float(max(rows, cols) * res * rng.choice([0.3, 1.5]))
        fast = ray_cast(g, poses, angles, z_max, skip_empty=skip_empty)
        ref = ray_cast_reference(g, poses, angles, z_max)
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12 * max(1.0, z_max))
        n_rays += fast.size
        assert (ref < z_max).any()  # some beams hit something
    assert n_rays == 8 * 12 * 28


def test_jump_tables_are_safe(rng):
    # a beam that starts a column in a cell, with a slope in the cone [c/m, (c + 1)/m],
    # stays in free cells for as many columns as the table says (dense sampling)
    cones = [(1, 0), (2, 0), (2, 1), (4, 0), (4, 1), (4, 2), (4, 3)]
    checked = 0
    for _ in range(40):
        rows, cols = rng.integers(2, 20, 2)
        occ = rng.random((rows, cols)) < rng.choice([0.05, 0.15, 0.3])
        for m, c in cones:
            free = _cone_free_runs(occ[None], m, c)[0]
            for _ in range(20):
                i, j = rng.integers(0, rows), rng.integers(0, cols)
                x0, y0 = float(j), i + rng.random()
                slope = rng.uniform(c / m, (c + 1) / m)
                end = min(j + free[i, j], cols) - 1e-9
                if end <= x0:
                    continue
                x = np.linspace(x0, end, 2000)
                r, col = np.floor(y0 + (x - x0) * slope).astype(int), np.floor(x).astype(int)
                inside = r < rows
                assert not occ[r[inside], col[inside]].any(), (m, c, i, j, y0, slope)
                checked += 1
    assert checked > 1000
    # and they are not trivial: in an empty strip the octant cone runs to the map's edge,
    # and a steep cone passes an obstacle that blocks the flat one
    occ = np.zeros((3, 10), dtype=bool)
    occ[0, 7] = True
    np.testing.assert_array_equal(_cone_free_runs(occ[None], 1)[0][0, :8], [7, 6, 5, 4, 3, 2, 1, 0])
    occ = np.zeros((12, 12), dtype=bool)
    occ[0, 3] = True  # ahead of a flat beam from cell (0, 0), below a steep one
    assert _cone_free_runs(occ[None], 4, 0)[0][0, 0] == 3
    assert _cone_free_runs(occ[None], 4, 3)[0][0, 0] > 3


def test_many_rays_at_once_match_small_batches(rng):
    # more rays than are traced together (two batches, the slow rays of the first carried
    # into the second, poses inside and outside the map): batching changes nothing
    from robotsense import _raycast

    occ = rng.random((60, 80)) < 0.05
    g = OccupancyGrid(occ, 0.1, (0.0, 0.0))
    n = 1300
    poses = np.column_stack(
        [rng.uniform(-1, 9, n), rng.uniform(-1, 7, n), rng.uniform(-np.pi, np.pi, n)]
    )
    angles = np.linspace(-np.pi, np.pi, 60, endpoint=False)
    assert n * angles.size > _raycast._BLOCK
    together = ray_cast(g, poses, angles, 6.0)
    alone = np.concatenate([ray_cast(g, poses[i : i + 7], angles, 6.0) for i in range(0, n, 7)])
    np.testing.assert_array_equal(together, alone)
    plain = ray_cast(g, poses, angles, 6.0, skip_empty=False)
    np.testing.assert_allclose(together, plain, rtol=0, atol=1e-9)


@pytest.mark.parametrize("how", CASTERS)
def test_ray_cast_shapes(how):
    occ, g = walls()
    assert CASTERS[how](g, [5.5, 5.5, 0.0], np.zeros(4), 10.0).shape == (4,)
    assert CASTERS[how](g, np.full((2, 3, 3), 5.5), np.zeros(7), 10.0).shape == (2, 3, 7)
    assert CASTERS[how](g, np.zeros((0, 3)), np.zeros(7), 10.0).shape == (0, 7)


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"occupied": np.zeros(3)}, "occupied must be a 2-D array"),
        ({"occupied": np.zeros((0, 3))}, "occupied must be a 2-D array"),
        ({"occupied": [[0, 2]]}, "occupied must hold booleans"),
        ({"occupied": [["a"]]}, "occupied must be numeric"),
        ({"resolution": 0.0}, "resolution must be > 0"),
        ({"resolution": [1.0, 2.0]}, "resolution must be a scalar"),
        ({"origin": (1.0,)}, "origin must be a pair"),
        ({"origin": (np.nan, 0.0)}, "origin must be finite"),
    ],
)
def test_grid_rejects_bad_input_naming_the_argument(kwargs, message):
    args = {"occupied": np.zeros((2, 2), dtype=bool), "resolution": 1.0, "origin": (0.0, 0.0)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        OccupancyGrid(**args)


def test_grid_methods_reject_bad_input():
    g = OccupancyGrid(np.zeros((2, 2), dtype=bool), 1.0)
    with pytest.raises(ValueError, match=r"points must have shape \(\.\.\., 2\)"):
        g.world_to_cell([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"cells must have shape \(\.\.\., 2\)"):
        g.cell_to_world([1.0])
    with pytest.raises(ValueError, match=r"cells must have shape \(\.\.\., 2\)"):
        g.in_bounds(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"points must have shape \(n, 2\)"):
        OccupancyGrid.from_points(np.zeros((2, 2, 2)), 1.0)
    with pytest.raises(ValueError, match="resolution must be > 0"):
        OccupancyGrid.from_points(np.zeros((2, 2)), -1.0)
    with pytest.raises(ValueError, match="margin must be >= 0"):
        OccupancyGrid.from_points(np.zeros((2, 2)), 1.0, margin=-1.0)
    with pytest.raises(ValueError, match="points must hold at least one point"):
        OccupancyGrid.from_points(np.zeros((0, 2)), 1.0)
    with pytest.raises(ValueError, match="shape must be two positive integers"):
        OccupancyGrid.from_points(np.zeros((1, 2)), 1.0, origin=(0, 0), shape=(2, 0))
    with pytest.raises(ValueError, match="shape must be two positive integers"):
        OccupancyGrid.from_points(np.zeros((1, 2)), 1.0, origin=(0, 0), shape=(2.5, 2))
    with pytest.raises(ValueError, match="grid must be an OccupancyGrid"):
        distance_field(np.zeros((2, 2)))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((np.zeros((2, 2)), [0.0, 0.0, 0.0], [0.0], 1.0), "grid must be an OccupancyGrid"),
        ((None, [0.0, 0.0], [0.0], 1.0), r"poses must have shape \(\.\.\., 3\)"),
        ((None, [0.0, 0.0, np.inf], [0.0], 1.0), "poses must be finite"),
        ((None, [0.0, 0.0, 0.0], [[0.0]], 1.0), r"angles must have shape \(k,\)"),
        ((None, [0.0, 0.0, 0.0], [0.0], 0.0), "z_max must be > 0"),
        ((None, [0.0, 0.0, 0.0], [0.0], [1.0, 2.0]), "z_max must be a scalar"),
    ],
)
@pytest.mark.parametrize("how", CASTERS)
def test_ray_cast_rejects_bad_input_naming_the_argument(args, message, how):
    g = OccupancyGrid(np.zeros((2, 2), dtype=bool), 1.0)
    args = tuple(g if a is None else a for a in args)
    with pytest.raises(ValueError, match=message):
        CASTERS[how](*args)
