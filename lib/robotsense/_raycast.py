"""The fast ray caster of :func:`robotsense.grid.ray_cast` and the tables kept per grid.

Private: :mod:`robotsense.grid` validates the arguments and calls :func:`cast`; the
readable algorithm is :func:`robotsense.grid.ray_cast_reference` (Amanatides and Woo
1987). :class:`GridTables` holds everything derived from a grid once and kept with it
(the clearance and the distance field with its levels for the likelihood field, the
occupancy turned into the eight octants and the jump tables for ray casting); a grid
creates its one :class:`GridTables` on first use (:func:`grid_tables`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from scipy import ndimage

if TYPE_CHECKING:
    from .grid import OccupancyGrid

__all__ = ["GridTables", "cast", "grid_tables"]

# Ray-traversal constants (in cell units).
_TIE = 1e-9  # crossings closer than this (major axis) are one crossing of a cell corner
# cones of the jump tables: (m, c), slopes in [c/m, (c + 1)/m] within an octant
_SLOPE_CLASSES = ((1, 0), (2, 0), (2, 1), *((4, c) for c in range(4)), *((8, c) for c in range(8)))
_SLOPE_MARGIN = 1e-6  # a beam uses a cone only if its slope is this far inside (but 0 is in)
_SLOPE_BINS = 1 << 12  # the cone of a slope s is looked up by floor(s * _SLOPE_BINS)
_PAD = 3  # free cells around every octant table (a step looks at most 2 cells ahead)
_BLOCK = 65536  # rays traced together (few iterations) ...
_SETUP = 16384  # ... and set up together (temporaries that fit in the CPU cache)


class GridTables:
    """The tables derived from one grid, each computed on first use and kept (read-only).

    Parameters
    ----------
    occupied : numpy.ndarray of bool, shape (rows, cols)
        The grid's (read-only) occupancy.
    resolution : float
        Cell side (m).
    """

    def __init__(self, occupied: np.ndarray, resolution: float) -> None:
        self.occupied = occupied
        self.resolution = resolution
        rows, cols = occupied.shape
        self.shape = (int(rows), int(cols))

    @cached_property
    def clearance(self) -> np.ndarray:
        """Distance (in cells) from every cell centre to the nearest occupied cell centre.

        ``0`` in occupied cells, ``inf`` everywhere if nothing is occupied. Read-only;
        :func:`~robotsense.grid.distance_field` gives the same in metres.
        """
        if not self.occupied.any():
            out = np.full(self.shape, np.inf)
        else:
            out = ndimage.distance_transform_edt(~self.occupied)
        out = np.asarray(out, dtype=float)
        out.flags.writeable = False
        return out

    @cached_property
    def field(self) -> np.ndarray:
        """The field of :func:`~robotsense.grid.distance_field` (m, read-only)."""
        field = self.clearance * self.resolution
        field.flags.writeable = False
        return field

    def field_if_built(self) -> np.ndarray | None:
        """:attr:`field` if it was computed already, else ``None`` (never computes it)."""
        return self.__dict__.get("field")

    @cached_property
    def field_levels(self) -> tuple[np.ndarray, np.ndarray]:
        """The distance field by levels, for the likelihood field.

        Returns ``(levels, index)``: the distinct values of :attr:`field` (m, sorted)
        and, for every cell of the map padded with one cell on every side, the index of
        its level (``levels.size`` on the border: outside the map).
        """
        levels, inverse = np.unique(self.field, return_inverse=True)
        rows, cols = self.shape
        index = np.full((rows + 2, cols + 2), levels.size, dtype=np.int32)
        index[1:-1, 1:-1] = inverse.reshape(self.shape)
        levels.flags.writeable = False
        index.flags.writeable = False
        return levels, index

    @cached_property
    def octant_occupancy(self) -> np.ndarray:
        """The occupancy in the frames of the eight octants, for :func:`cast`.

        Octant ``o = 4 * y_major + 2 * (major < 0) + (minor < 0)`` (``y_major``: the beam
        moves more along y than along x). In the octant's frame the grid is turned
        (transposed if ``y_major``, flipped along every negative component) so that the
        beam moves towards growing column ("major", ``A``) and row ("minor", ``B``) indices
        with a slope ``dB/dA`` in ``[0, 1]``; each turned grid is padded with ``_PAD`` free
        cells on every side, a block of ``S = (rows + 2 _PAD)(cols + 2 _PAD)`` cells.
        Returns the eight blocks (bool, ``8 S``).
        """
        p = _PAD
        size = (self.shape[0] + 2 * p) * (self.shape[1] + 2 * p)
        occupied = np.zeros(8 * size, dtype=bool)
        for k, turned in enumerate(self._turned()):
            occupied[k * size : (k + 1) * size] = np.pad(turned, p).ravel()
        occupied.flags.writeable = False
        return occupied

    def _turned(self) -> list[np.ndarray]:
        """The grid turned into the frame of each octant ``0 .. 7`` (unpadded)."""
        out = []
        for y_major in (0, 1):
            base = self.occupied.T if y_major else self.occupied
            for o in range(4):
                out.append(base[:: -1 if o % 2 else 1, :: -1 if (o // 2) % 2 else 1])
        return out

    @cached_property
    def octant_tables(self) -> tuple[np.ndarray, np.ndarray]:
        """:attr:`octant_occupancy` and the jump tables of :func:`cast`.

        Returns ``(occupied, jump)``: ``jump`` (uint8, ``(1 + 8 Q) S``) is a block of
        zeros, then for every cone ``(m, c)`` of ``_SLOPE_CLASSES`` the eight tables of
        ``F`` from :func:`_cone_free_runs` (at most 255): a beam of that octant with a
        slope in the cone that starts a column in the cell can move ``F`` columns along
        its major axis without touching an occupied cell.
        """
        p = _PAD
        size = (self.shape[0] + 2 * p) * (self.shape[1] + 2 * p)
        jump = np.zeros((1 + 8 * len(_SLOPE_CLASSES)) * size, dtype=np.uint8)
        turned = self._turned()
        for y_major in (0, 1):
            stack = np.stack(turned[4 * y_major : 4 * y_major + 4])  # rows = minor, cols = major
            for q, (m, c) in enumerate(_SLOPE_CLASSES):
                f = np.minimum(_cone_free_runs(stack, m, c), 255.0).astype(np.uint8)
                for o in range(4):
                    k = 1 + 8 * q + 4 * y_major + o
                    jump[k * size : (k + 1) * size] = np.pad(f[o], p).ravel()
        jump.flags.writeable = False
        return self.octant_occupancy, jump


def grid_tables(grid: OccupancyGrid) -> GridTables:
    """The tables of ``grid`` (created on first use, then kept with the grid)."""
    return grid._tables


def _cone_free_runs(occ: np.ndarray, m: int, c: int = 0) -> np.ndarray:
    """Free columns ahead of every cell for beams with slopes in ``[c/m, (c + 1)/m]`` (cells).

    ``occ`` is a stack ``(k, rows, cols)`` of grids turned so that the beams move right
    (growing column) and up (growing row). A beam that starts column ``j`` (``A = j``) at
    a height ``B`` in ``[i, i + 1]`` with such a slope (``lo <= dB/dA <= hi``) lies, in
    column ``j + e`` (``e < m``), between rows ``i + floor(lo e)`` and
    ``i + ceil(1 + hi (e + 1)) - 1`` (its *cone*), and enters column ``j + m`` in row
    ``i + c`` or ``i + c + 1``. Hence ``F(i, j)``, the number of leading free columns of
    the cells it can touch, satisfies ``F = r`` if only the first ``r < m`` columns of the
    cone are free, else ``F >= m + min(F(i + c, j + m), F(i + c + 1, j + m))``; the
    recursion gives this lower bound. Outside the map everything is free. ``(1, 0)`` is
    the whole octant ``[0°, 45°]``.
    """
    k, rows, cols = occ.shape
    lo, hi = c / m, (c + 1) / m
    big = 1e9
    top = math.ceil(1 + hi * m)  # rows of free space above the map the cone can reach
    # columns first, so that one column of all k grids is contiguous
    padded = np.zeros((cols, k, rows + top), dtype=bool)
    padded[:, :, :rows] = occ.transpose(2, 0, 1)
    run = np.full((cols, k, rows), float(m))  # the first blocked column of the cone, or m
    for e in range(m - 1, -1, -1):
        r0, r1 = math.floor(lo * e), math.ceil(1 + hi * (e + 1)) - 1
        band = padded[e:, :, r0 : r0 + rows].copy()
        for r in range(r0 + 1, r1 + 1):
            band |= padded[e:, :, r : r + rows]
        run[: cols - e][band] = e
    f = np.full((cols + m, k, rows + c + 2), big)  # free rows above the map, free columns after
    for j1 in range(cols, 0, -m):
        j0 = max(j1 - m, 0)
        ahead = f[j0 + m : j1 + m]
        tail = np.minimum(ahead[:, :, c : c + rows], ahead[:, :, c + 1 : c + 1 + rows])
        tail += m
        blocked = run[j0:j1]
        f[j0:j1, :, :rows] = np.where(blocked < m, blocked, tail)
    return f[:cols, :, :rows].transpose(1, 2, 0)


# --------------------------------------------------------------------------- ray casting
def _ray_setup(
    g: OccupancyGrid, x: np.ndarray, y: np.ndarray, c: np.ndarray, s: np.ndarray, z_cells: float
) -> tuple[np.ndarray, ...]:
    """Clip rays (origin ``x, y`` in m, direction ``c, s``) to the map, in cell units.

    Returns ``ray, u0, v0, dx, dy, t_in, t_lim`` for the rays that enter the map before
    ``z_cells``: their index, origin (cells), direction, the parameter (cells) where
    they enter the map and where the map or ``z_max`` ends.
    """
    rows, cols = g.shape
    u0 = (x - g.origin[0]) / g.resolution  # as world_to_cell
    v0 = (y - g.origin[1]) / g.resolution
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_x = 1.0 / c
        inv_y = 1.0 / s
        # exit from the slabs [0, cols] and [0, rows] (inf for a parallel ray)
        hi_x = (np.where(c > 0, cols, 0.0) - u0) * inv_x
        hi_y = (np.where(s > 0, rows, 0.0) - v0) * inv_y
    hi_x[c == 0] = np.inf
    hi_y[s == 0] = np.inf
    t_lim = np.minimum(np.minimum(hi_x, hi_y), z_cells)
    t_in = np.zeros_like(t_lim)
    outside = (u0 < 0) | (u0 >= cols) | (v0 < 0) | (v0 >= rows)
    if outside.any():
        o = np.flatnonzero(outside)
        uo, vo, co, so = u0[o], v0[o], c[o], s[o]
        with np.errstate(divide="ignore", invalid="ignore"):
            lo_x = (np.where(co > 0, 0.0, cols) - uo) * inv_x[o]
            lo_y = (np.where(so > 0, 0.0, rows) - vo) * inv_y[o]
        lo_x[co == 0] = np.where((uo[co == 0] >= 0) & (uo[co == 0] < cols), -np.inf, np.inf)
        lo_y[so == 0] = np.where((vo[so == 0] >= 0) & (vo[so == 0] < rows), -np.inf, np.inf)
        t_in[o] = np.maximum(np.maximum(lo_x, lo_y), 0.0)
    live = t_in < t_lim
    if live.all():
        return np.arange(live.size), u0, v0, c, s, t_in, t_lim
    ray = np.flatnonzero(live)
    return ray, u0[ray], v0[ray], c[ray], s[ray], t_in[ray], t_lim[ray]


class _Rows(NamedTuple):
    """The traversal state of rays in their octants' frames (:func:`_frames`), one row each.

    ``d``: ``D = 1 - B``, the distance (cells, along the minor axis) from the ray's
    column start to the first row line ahead, less the rows crossed since the start
    cell (the row is ``1 - ceil(D)``); ``s``: the slope ``|d_minor| / |d_major|`` in
    ``[0, 1]``; ``oc``: the index, in the octant occupancy, of the column start's cell in
    the start row; ``w``: the row width of the octant's table; ``go``: the offset of the
    ray's jump table from the occupancy (``+ oc``); ``lim``: ``oc`` of the last column,
    where the map or ``z_max`` ends the ray; ``tie``: ``s _TIE``.
    """

    d: np.ndarray
    s: np.ndarray
    oc: np.ndarray
    w: np.ndarray
    go: np.ndarray
    lim: np.ndarray
    tie: np.ndarray


@dataclass(frozen=True)
class _State:
    """Rays being traced: their output index ``ray`` and their :class:`_Rows`.

    The rows are those of one float array ``data`` ``(7, n)``, so that the rays that
    are done leave the batch with one ``take`` (and one for ``ray``).
    """

    ray: np.ndarray  # intp
    data: np.ndarray

    @classmethod
    def empty(cls, n: int) -> _State:
        return cls(np.empty(n, dtype=np.intp), np.empty((len(_Rows._fields), n)))

    @property
    def size(self) -> int:
        return int(self.ray.size)

    @property
    def rows(self) -> _Rows:
        """The rows, views of ``data`` (writing them changes the state)."""
        return _Rows(*self.data)

    def part(self, i0: int, i1: int) -> _State:
        """The rays ``i0 .. i1 - 1`` (views)."""
        return _State(self.ray[i0:i1], self.data[:, i0:i1])

    def keep(self, index: np.ndarray) -> _State:
        return _State(self.ray.take(index), self.data.take(index, axis=1))

    def join(self, other: _State) -> _State:
        if not self.size:
            return other
        return _State(
            np.concatenate([self.ray, other.ray]), np.concatenate([self.data, other.data], 1)
        )


class _Start(NamedTuple):
    """Where rays start, in the frames of their octants (from :func:`_fan_starts` or
    :func:`_entry_starts`), all arrays of one shape.

    ``code``: the direction code ``4 y_major + 2 (dx < 0) + (dy < 0)`` (uint8; its octant
    block is ``_OCTANT[code]``); ``a_s`` in ``[0, 1)`` and ``d_s`` in ``(0, 1]``: the
    start from the near edge of the start cell along the major axis and to its far edge
    along the minor one; ``ob``: the start cell's index in the octant occupancy;
    ``far_a``, ``far_b``: the distances (cells) from the start cell to the far edges of
    the map along A and B; ``t_in``: the parameter (cells) where the ray enters the map;
    ``ax``, ``ay``: ``|dx|``, ``|dy|`` (scratch: :func:`_frames` overwrites them).
    """

    code: np.ndarray
    a_s: np.ndarray
    d_s: np.ndarray
    ob: np.ndarray
    far_a: np.ndarray
    far_b: np.ndarray
    t_in: np.ndarray
    ax: np.ndarray
    ay: np.ndarray


class _Hits(NamedTuple):
    """What turns the traversal's hit of each ray into its parameter ``t`` (cells).

    ``ray``: the rays' output indices (intp); ``a_s``, ``ob``, ``t_in``: as in
    :class:`_Start`; ``inv``: ``1 / |d_major|``, ``t`` per column; ``a_lim``: ``A`` where
    the map or ``z_max`` ends the ray. All arrays ``(n,)``.
    """

    ray: np.ndarray
    a_s: np.ndarray
    ob: np.ndarray
    t_in: np.ndarray
    inv: np.ndarray
    a_lim: np.ndarray


def _block_size(shape: tuple[int, int]) -> int:
    """Cells ``S`` of one octant's padded table."""
    return (shape[0] + 2 * _PAD) * (shape[1] + 2 * _PAD)


def _widths(shape: tuple[int, int]) -> np.ndarray:
    """Row width ``W`` of the octant table of every direction code ``0 .. 7``."""
    rows, cols = shape
    return np.array([cols + 2 * _PAD] * 4 + [rows + 2 * _PAD] * 4, dtype=float)


def _beam_blocks(
    g: OccupancyGrid, poses: np.ndarray, angles: np.ndarray, z_cells: float, skip_empty: bool
) -> Iterator[tuple[_State, list[_Hits]]]:
    """The beams of ``poses`` ``(n, 3)`` at ``angles`` ``(k,)``, about ``_BLOCK`` at a time.

    Ray ``i * k + j`` is beam ``j`` of pose ``i``; beams that never reach the map within
    ``z_max`` are left out (their ``z*`` is ``z_max``). Every block is the state of its
    rays and the hit parameters of its parts (set up ``_SETUP`` rays at a time, so that
    the temporaries stay small). The beams of poses inside the map start where the pose
    is (:func:`_fan_starts`), the others where they enter the map (:func:`_entry_starts`).
    """
    k = angles.size
    ca, sa = np.cos(angles), np.sin(angles)
    rows, cols = g.shape
    per = max(1, _SETUP // k)  # poses set up together ...
    many = per * max(1, _BLOCK // (per * k))  # ... and traced together
    for p0 in range(0, poses.shape[0], many):
        block = poses[p0 : p0 + many]
        first = np.arange(p0, p0 + block.shape[0]) * k
        u = (block[:, 0] - g.origin[0]) / g.resolution
        v = (block[:, 1] - g.origin[1]) / g.resolution
        inside = (u >= 0) & (u < cols) & (v >= 0) & (v < rows)
        ins = np.flatnonzero(inside)
        if ins.size:
            state = _State.empty(ins.size * k)
            tables = _pose_tables(g, block[ins])
            hits = []
            for i0 in range(0, ins.size, per):
                i1 = min(i0 + per, ins.size)
                pick = ins[i0:i1]
                part = state.part(i0 * k, i1 * k)
                np.add(first[pick][:, None], np.arange(k), out=part.ray.reshape(-1, k))
                start = _fan_starts(tables[:, i0:i1], block[pick, 2], ca, sa)
                hits.append(_frames(g, start, z_cells, skip_empty, part))
            yield state, hits
        if ins.size < inside.size:
            out = block[~inside]
            # cos/sin of (theta + alpha) from the angle sums: 2 (n + k) trigonometric calls
            ct, st = np.cos(out[:, 2:3]), np.sin(out[:, 2:3])
            c = (ct * ca - st * sa).ravel()
            s = (st * ca + ct * sa).ravel()
            x = np.repeat(out[:, 0], k)
            y = np.repeat(out[:, 1], k)
            ray, u0, v0, dx, dy, t_in, _ = _ray_setup(g, x, y, c, s, z_cells)
            if ray.size:
                state = _State.empty(ray.size)
                state.ray[:] = (first[~inside][:, None] + np.arange(k)).ravel()[ray]
                start = _entry_starts(g, u0, v0, dx, dy, t_in)
                yield state, [_frames(g, start, z_cells, skip_empty, state)]


def _pose_tables(g: OccupancyGrid, poses: np.ndarray) -> np.ndarray:
    """Per pose (inside the map) and direction code of a beam, for :func:`_fan_starts`.

    The start cell and the start inside it depend only on the pose and on the octant of
    the beam. Returns ``(5, m, 8)``: ``a_s``, ``d_s``, ``ob``, ``far_a`` and ``far_b`` of
    :class:`_Start` for the direction codes ``0 .. 7``.
    """
    rows, cols = g.shape
    p = _PAD
    # per axis (x, y), pose and direction (+, -): the start cell in the turned grid and
    # the start inside it; on a cell boundary, moving towards -, the cell below it
    uv = (poses[:, :2] - np.asarray(g.origin)) / g.resolution  # as world_to_cell
    cell = np.floor(uv)
    frac = uv - cell
    on_line = frac == 0.0
    ahead = (cell + 1.0) - uv  # to the far edge of the cell, moving towards + ...
    back = np.minimum(ahead, np.nextafter(1.0, 0.0))  # ... from the near edge, towards -
    back[on_line] = 0.0
    frac[on_line] = 1.0  # the far edge of the cell below, towards -
    n_axis = np.array([cols, rows], dtype=float)
    cells = np.stack([cell, n_axis - 1.0 - (cell - on_line)], axis=-1)  # (m, axis, sign)
    starts = np.stack([uv - cell, back], axis=-1)  # from the near edge (A_s)
    fars = np.stack([ahead, frac], axis=-1)  # to the far edge (D_s)
    code = np.arange(8)
    y_major, neg_x, neg_y = code // 4, (code // 2) % 2, code % 2
    neg_major = np.where(y_major, neg_y, neg_x)
    neg_minor = np.where(y_major, neg_x, neg_y)
    a_cell, b_cell = cells[:, y_major, neg_major], cells[:, 1 - y_major, neg_minor]  # (m, 8)
    n_major, n_minor = n_axis[y_major], n_axis[1 - y_major]
    widths = n_major + 2 * p
    return np.stack([
        starts[:, y_major, neg_major],  # A_s
        fars[:, 1 - y_major, neg_minor],  # D_s
        _OCTANT * float(_block_size(g.shape)) + (a_cell + p) + (b_cell + p) * widths,  # ob
        n_major - a_cell,  # the far edge of the map along A ...
        n_minor - b_cell,  # ... and along B
    ])  # fmt: skip


def _fan_starts(tables: np.ndarray, theta: np.ndarray, ca: np.ndarray, sa: np.ndarray) -> _Start:
    """:class:`_Start` of the beams ``(m k,)`` of ``m`` poses inside the map.

    ``tables`` ``(5, m, 8)`` from :func:`_pose_tables`, ``theta`` ``(m,)`` the headings,
    ``ca``, ``sa`` the cosines and sines of the ``k`` beam angles.
    """
    m, k = theta.size, ca.size
    ct, st = np.cos(theta[:, None]), np.sin(theta[:, None])
    dx = ct * ca
    dx -= st * sa
    dy = st * ca
    dy += ct * sa
    ax, ay = np.abs(dx), np.abs(dy)
    code = np.greater(ay, ax).view(np.uint8)  # 4 y_major + 2 (dx < 0) + (dy < 0)
    code <<= 2
    neg = np.less(dx, 0.0).view(np.uint8)
    neg <<= 1
    code |= neg
    code |= np.less(dy, 0.0).view(np.uint8)
    at = (np.arange(0, 8 * m, 8)[:, None] + code).ravel()
    a_s, d_s, ob, far_a, far_b = (t.take(at) for t in tables)
    return _Start(code.ravel(), a_s, d_s, ob, far_a, far_b, np.zeros(m * k), ax.ravel(), ay.ravel())


def _entry_starts(
    g: OccupancyGrid,
    u0: np.ndarray,
    v0: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    t_in: np.ndarray,
) -> _Start:
    """:class:`_Start` of rays ``u0 + t dx, v0 + t dy`` (cells) that enter the map at ``t_in``.

    A ray starts in the cell ``(row, col)`` where it enters the map (a point on a cell
    boundary belongs to the cell the ray moves into).
    """
    rows, cols = g.shape
    p = _PAD
    u = u0 + t_in * dx
    v = v0 + t_in * dy
    pos_x, pos_y = dx >= 0, dy >= 0
    col = np.where(pos_x, np.floor(u), np.ceil(u) - 1.0)
    row = np.where(pos_y, np.floor(v), np.ceil(v) - 1.0)
    np.minimum(np.maximum(col, 0.0, out=col), cols - 1.0, out=col)
    np.minimum(np.maximum(row, 0.0, out=row), rows - 1.0, out=row)
    # the start inside its cell along the direction of motion: from the near edge, in
    # [0, 1), and to the far edge, in (0, 1]
    below_one = np.nextafter(1.0, 0.0)
    fu = np.where(pos_x, u - col, col + 1.0 - u)
    fv = np.where(pos_y, v - row, row + 1.0 - v)
    eu = np.where(pos_x, col + 1.0 - u, u - col)
    ev = np.where(pos_y, row + 1.0 - v, v - row)
    for f, e in ((fu, eu), (fv, ev)):
        np.minimum(np.maximum(f, 0.0, out=f), below_one, out=f)
        np.minimum(np.maximum(e, 5e-324, out=e), 1.0, out=e)
    ax, ay = np.abs(dx), np.abs(dy)
    y_major = ay > ax
    neg_x, neg_y = ~pos_x, ~pos_y
    # the cell in the turned grid: flipped along a negative component, then transposed
    col = np.where(neg_x, cols - 1.0 - col, col)
    row = np.where(neg_y, rows - 1.0 - row, row)
    code = (4 * y_major + 2 * neg_x + neg_y).astype(np.uint8)
    a_cell, b_cell = np.where(y_major, row, col), np.where(y_major, col, row)
    n_major, n_minor = np.where(y_major, rows, cols), np.where(y_major, cols, rows)
    ob = _OCTANT.take(code) * float(_block_size(g.shape))
    ob += (a_cell + p) + (b_cell + p) * (n_major + 2.0 * p)
    return _Start(
        code,
        np.where(y_major, fv, fu),  # A_s
        np.where(y_major, eu, ev),  # D_s
        ob,
        n_major - a_cell,
        n_minor - b_cell,
        t_in,
        ax,
        ay,
    )


def _frames(
    g: OccupancyGrid, start: _Start, z_cells: float, skip_empty: bool, out: _State
) -> _Hits:
    """The traversal state of rays from their :class:`_Start`, into ``out.data``.

    In its octant's frame, with the origin at the corner of the start cell where the
    octant's cone starts, a ray is ``A(t) = A_s + (t - t_in) |d_major|``,
    ``B(t) = B_s + (t - t_in) |d_minor|`` (cells), a line of slope ``s`` in ``[0, 1]``
    that starts at ``(A_s, B_s)`` in ``[0, 1)^2``. The traversal moves from column start
    to column start, so the state begins at ``A = 0``, on the line extended backwards
    (``D = D_s + A_s s``; the traversal never looks below the start row and clips a hit
    in the start cell to ``A_s``). The ray ends at ``A_lim``, where it leaves the map
    across its far edge along B or along A, or reaches ``z_max``. Returns the
    parameters that turn a hit into ``t`` (:class:`_Hits`).
    """
    r = out.rows
    np.copyto(r.d, start.d_s)
    np.copyto(r.oc, start.ob)
    _widths(g.shape).take(start.code, out=r.w)
    d_major = np.maximum(start.ax, start.ay)
    d_minor = np.minimum(start.ax, start.ay, out=start.ay)
    inv = np.divide(1.0, d_major, out=start.ax)
    s = np.multiply(d_minor, inv, out=r.s)
    a = start.a_s
    d = r.d
    d += a * s  # D at the start of the start column (the ray extended backwards)
    a_lim = start.far_b - 1.0  # A where the ray crosses the far edge along B ...
    a_lim += d
    with np.errstate(divide="ignore"):
        a_lim /= s
    np.minimum(a_lim, start.far_a, out=a_lim)  # ... along A ...
    z_lim = z_cells - start.t_in  # ... or reaches z_max
    z_lim *= d_major
    z_lim += a
    np.minimum(a_lim, z_lim, out=a_lim)
    lim = np.floor(a_lim, out=r.lim)
    lim += r.oc
    np.multiply(s, _TIE, out=r.tie)
    code = start.code
    if skip_empty:
        code = code + _SLOPE_CLASS.take(((s + _SLOPE_MARGIN) * _SLOPE_BINS).astype(np.intp))
    _jump_offsets(_block_size(g.shape)).take(code, out=r.go)
    return _Hits(out.ray, a, start.ob, start.t_in, inv, a_lim)


# octant of the code 4 y_major + 2 (dx < 0) + (dy < 0): for y-major beams y is the major axis
_OCTANT = np.array([0, 1, 2, 3, 4, 6, 5, 7], dtype=np.intp)


def _slope_classes() -> np.ndarray:
    """``8 (q + 1)`` for the narrowest cone ``q`` of ``_SLOPE_CLASSES`` that holds every
    slope ``s`` of the bin ``b = floor((s + _SLOPE_MARGIN) _SLOPE_BINS)`` at least
    ``_SLOPE_MARGIN`` inside (a cone starting at slope 0 holds 0), ``0`` if none does;
    bins ``0 .. _SLOPE_BINS`` (the bins end ``_SLOPE_MARGIN`` below multiples of
    ``1 / _SLOPE_BINS``, so that all slopes up to ``1 - _SLOPE_MARGIN`` have a cone)."""
    lo = np.arange(_SLOPE_BINS + 1) / _SLOPE_BINS - _SLOPE_MARGIN
    hi = lo + 1.0 / _SLOPE_BINS
    out = np.zeros(lo.size, dtype=np.uint8)
    width = np.full(lo.size, np.inf)
    for q, (m, c) in enumerate(_SLOPE_CLASSES):
        inside = (hi <= (c + 1) / m - _SLOPE_MARGIN) & ((c == 0) | (lo >= c / m + _SLOPE_MARGIN))
        better = inside & (1.0 / m < width)
        out[better] = 8 * (q + 1)
        width[better] = 1.0 / m
    return out


_SLOPE_CLASS = _slope_classes()


@lru_cache(maxsize=16)
def _jump_offsets(size: int) -> np.ndarray:
    """Jump-table offset for cone ``q`` (``8 (q + 1)``; 0: none, the block of zeros) and a
    beam of direction code ``d`` (octant ``_OCTANT[d]``), at ``8 (q + 1) + d``."""
    blocks = [np.full(8, (1 + 8 * q) * float(size)) for q in range(len(_SLOPE_CLASSES))]
    out = np.concatenate([_OCTANT * -float(size), *blocks])
    out.flags.writeable = False
    return out


class _Tracer:
    """The traversal of :func:`_traverse`: the tables, the hits found so far and the step."""

    def __init__(self, g: OccupancyGrid, n_rays: int, skip_empty: bool) -> None:
        if skip_empty:
            self.occupied, self.jump = grid_tables(g).octant_tables
        else:  # every beam's jump offset points into the zeros of an untouched table
            self.occupied = grid_tables(g).octant_occupancy
            self.jump = np.zeros(self.occupied.size, dtype=np.uint8)
        self.hit_oc = np.full(n_rays, np.nan)  # oc of the column of the first hit ...
        self.hit_frac = np.empty(n_rays)  # ... and A in that column, in [0, 1]

    def advance(self, state: _State, steep: bool) -> np.ndarray:
        """One jump and one exact step of every ray of ``state`` (changed in place).

        Every ray is at the start of a column. It jumps ``F`` columns, the entry of its
        cell (the row where it starts the column, one row lower within the tie of a
        corner) in its cone's jump table (0: no jump), at most to its last column. The
        exact step then checks the cells of that column that the ray can touch: the entry
        cell, taken one row lower within the tie of a corner (never below the row it
        starts in), and the cell where it ends the column, one row higher within the tie
        of a corner (and, if ``steep``, for a diagonal ray the cell between them); a ray
        that touches none of them moves to the start of the next column. Returns whether
        each ray is done: it hit (recorded) or passed its last column.
        """
        d, s, oc, w, go, lim, tie = state.rows
        occupied = self.occupied
        r0 = d + tie  # the row (relative; it is 1 - ceil(D)), lower within the tie
        np.ceil(r0, out=r0)
        np.subtract(1.0, r0, out=r0)
        r0 *= w
        r0 += oc
        r0 += go
        j = self.jump.take(r0.astype(np.intp))
        step = lim - oc
        np.minimum(step, j, out=step)
        oc += step
        step *= s
        d -= step
        # the exact step
        r0 = d + tie  # the entry row ...
        np.ceil(r0, out=r0)
        np.subtract(1.0, r0, out=r0)
        np.maximum(r0, 0.0, out=r0)  # ... never below the row line the ray starts on
        d1 = d - s  # D at the end of the column
        r1 = d1 - tie  # the row at the end of the column
        np.ceil(r1, out=r1)
        np.subtract(1.0, r1, out=r1)
        c0 = r0 * w
        c0 += oc
        c1 = r1 * w
        c1 += oc
        o0 = occupied.take(c0.astype(np.intp))
        hit = occupied.take(c1.astype(np.intp))
        hit |= o0
        om = None
        if steep and np.any(s > 1.0 - _SLOPE_MARGIN):  # three cells of one column
            mid = np.minimum(r1 - r0, 1.0)
            mid *= w
            mid += c0
            om = occupied.take(mid.astype(np.intp))
            hit |= om
        h = np.flatnonzero(hit)
        if h.size:
            # the row of the first occupied cell if the ray enters it across a row line
            # (at the crossing, within the column), -inf if it is the entry cell
            r = r1.take(h)
            if om is not None:
                np.copyto(r, r0.take(h) + 1.0, where=om.take(h))
            r[o0.take(h)] = -np.inf
            r -= 1.0  # A in the column where the ray reaches that row
            r += d.take(h)
            with np.errstate(divide="ignore", invalid="ignore"):
                r /= s.take(h)
            np.minimum(np.maximum(r, 0.0, out=r), 1.0, out=r)
            rh = state.ray.take(h)
            self.hit_oc[rh] = oc.take(h)
            self.hit_frac[rh] = r
        oc += 1.0  # to the start of the next column
        d[:] = d1
        done = oc > lim
        done |= hit
        return done


def _traverse(
    g: OccupancyGrid,
    blocks: Iterator[tuple[_State, list[_Hits]]],
    n_rays: int,
    skip_empty: bool,
) -> np.ndarray:
    """Trace the rays of ``blocks``; the parameter (cells) of every ray's hit, or ``inf``.

    The rays of a block are traced together. Every iteration moves each ray by a jump
    and one exact step through a column (:meth:`_Tracer.advance`), so that between
    iterations every ray is at the start of a column; the rays that are done leave the
    batch.
    """
    tracer = _Tracer(g, n_rays, skip_empty)
    kept: list[_Hits] = []
    state = _State.empty(0)
    steep = False  # whether a ray with slope > 1 - _SLOPE_MARGIN was taken
    for block, hits in itertools.chain(blocks, [(None, [])]):
        if block is not None:
            kept.extend(hits)
            steep = steep or bool(np.any(block.rows.s > 1.0 - _SLOPE_MARGIN))
            state = state.join(block)
        # the few slow rays of a block wait for the next one (fewer, fuller iterations)
        while state.size > (_BLOCK // 8 if block is not None else 0):
            done = tracer.advance(state, steep)
            if done.any():
                state = state.keep(np.flatnonzero(~done))
    return _hit_parameters(tracer, kept, n_rays)


def _hit_parameters(tracer: _Tracer, kept: list[_Hits], n_rays: int) -> np.ndarray:
    """The parameter ``t`` (cells) of every ray's hit (``inf``: none before its end)."""
    hit_t = np.full(n_rays, np.inf)
    for ray, a_s, ob, t_in, inv, a_lim in kept:
        if ray.size and ray[-1] - ray[0] == ray.size - 1:  # a range of rays (all of a fan)
            at: Any = slice(ray[0], ray[-1] + 1)
            a = tracer.hit_oc[at] - ob  # NaN: no hit
            a += tracer.hit_frac[at]
        else:
            at = ray
            a = tracer.hit_oc.take(ray)
            a -= ob
            a += tracer.hit_frac.take(ray)
        found = a < a_lim  # not past the map's edge or z_max
        a -= a_s  # negative only for a hit in the start cell, where the ray starts
        np.maximum(a, 0.0, out=a)
        a *= inv
        a += t_in
        if isinstance(at, slice):
            np.copyto(hit_t[at], a, where=found)
        else:
            hit_t[ray[found]] = a[found]
    return hit_t


def cast(
    g: OccupancyGrid, poses: np.ndarray, angles: np.ndarray, z_max: float, skip_empty: bool
) -> np.ndarray:
    """Expected ranges (m) of the beams ``angles`` ``(k,)`` from ``poses`` ``(n, 3)``.

    The arguments are checked by :func:`robotsense.grid.ray_cast`. Returns the ranges
    flat, ``(n k,)``, beam ``j`` of pose ``i`` at ``i k + j``, in ``[0, z_max]``.
    """
    n, k = poses.shape[0], angles.size
    out = np.full(n * k, z_max)
    if n * k and g.occupied.any():
        blocks = _beam_blocks(g, poses, angles, z_max / g.resolution, skip_empty)
        out = _traverse(g, blocks, n * k, skip_empty)  # inf: no hit
        out *= g.resolution
        np.minimum(out, z_max, out=out)
    return out
