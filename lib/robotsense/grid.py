r"""Occupancy grids, exact ray casting and distance fields for the sensor models.

An :class:`OccupancyGrid` is a boolean array ``occupied[row, col]`` of square cells of
side ``resolution`` metres. Cell ``(0, 0)`` has its lower-left corner at ``origin``;
the row index grows with ``y`` and the column index with ``x``, so cell ``(r, c)``
covers

.. math:: [o_x + c\,\rho,\ o_x + (c+1)\rho) \times [o_y + r\,\rho,\ o_y + (r+1)\rho).

Everything outside the array is free space that nobody has mapped.

- :func:`ray_cast` gives the expected range :math:`z^*` of every beam of a range
  finder at many poses at once: the distance along the beam to the first occupied
  cell (exact grid traversal, Amanatides and Woo 1987), or ``z_max`` if the beam
  leaves the map or reaches ``z_max`` first. It feeds the beam model of
  :mod:`robotsense.sensor_models` (Thrun, Burgard, Fox 2005, Section 6.3, "ray
  casting").
- :func:`distance_field` gives, for every cell, the distance to the nearest occupied
  cell (``scipy.ndimage.distance_transform_edt``): the table behind the likelihood
  field model (Thrun, Burgard, Fox 2005, Section 6.4 and Table 6.3).

Poses are ``(x, y, θ)`` (m, m, rad) of shape ``(..., 3)``; ray casting broadcasts over
the leading dimensions (the book page "Notation and conventions", "Conventions").
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from ._validate import as_array, require_positive, require_shape

__all__ = [
    "OccupancyGrid",
    "distance_field",
    "ray_cast",
]

# Ray-traversal constants (in cell units).
_TIE = 1e-9  # crossings closer than this (major axis) are one crossing of a cell corner
# cones of the jump tables: (m, c), slopes in [c/m, (c + 1)/m] within an octant
_SLOPE_CLASSES = ((1, 0), (2, 0), (2, 1), *((4, c) for c in range(4)), *((8, c) for c in range(8)))
_SLOPE_MARGIN = 1e-6  # a beam uses a cone only if its slope is this far inside (but 0 is in)
_SLOPE_BINS = 1 << 12  # the cone of a slope s is looked up by floor(s * _SLOPE_BINS)
_PAD = 3  # free cells around every octant table (a step looks at most 2 cells ahead)
_BLOCK = 65536  # rays traced together (few iterations) ...
_SETUP = 16384  # ... and set up together (temporaries that fit in the CPU cache)
_STATE_ROWS = 8  # ray, D, s, oc, W, go, L, tie (see _beam_frames)


def _origin(origin: Any) -> tuple[float, float]:
    o = as_array(origin, "origin")
    if o.shape != (2,):
        raise ValueError(f"origin must be a pair (x, y) in metres (got shape {o.shape})")
    return float(o[0]), float(o[1])


def _occupancy(occupied: Any) -> np.ndarray:
    try:
        arr = np.asarray(occupied)
    except (TypeError, ValueError) as exc:
        raise ValueError("occupied must be a 2-D boolean array") from exc
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(
            f"occupied must be a 2-D array with at least one row and column (got shape {arr.shape})"
        )
    if arr.dtype != np.bool_:
        vals = as_array(arr, "occupied")
        if not np.all((vals == 0) | (vals == 1)):
            raise ValueError("occupied must hold booleans (or 0/1)")
        arr = vals.astype(bool)
    out = np.array(arr, dtype=bool, copy=True, order="C")
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    r"""A 2-D occupancy grid map (read-only).

    Attributes
    ----------
    occupied : numpy.ndarray of bool, shape (rows, cols)
        ``True`` where the cell holds an obstacle. Row index = y, column index = x.
    resolution : float
        Side of a cell :math:`\rho` (m), > 0.
    origin : tuple of float
        World coordinates ``(x, y)`` (m) of the lower-left corner of cell ``(0, 0)``.

    Notes
    -----
    The grid is frozen: ``occupied`` is a read-only copy, so a grid can be shared by
    many calls. The tables derived from it (:attr:`clearance`, the distance field in
    cells, and the private tables of :func:`ray_cast`) are computed on first use and
    kept with the grid.
    Two grids compare by identity (``eq=False``), not by content.

    Raises
    ------
    ValueError
        If ``occupied`` is not a 2-D array of booleans or 0/1 with at least one cell,
        ``resolution <= 0`` or ``origin`` is not a finite pair.
    """

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "occupied", _occupancy(self.occupied))
        res = require_positive(self.resolution, "resolution")
        if res.shape != ():
            raise ValueError(f"resolution must be a scalar (got shape {res.shape})")
        object.__setattr__(self, "resolution", float(res))
        object.__setattr__(self, "origin", _origin(self.origin))

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the mapped area (m), e.g. for ``imshow``."""
        rows, cols = self.shape
        ox, oy = self.origin
        return ox, ox + cols * self.resolution, oy, oy + rows * self.resolution

    def world_to_cell(self, points: ArrayLike) -> np.ndarray:
        r"""Cell indices ``(row, col)`` of world points ``(x, y)``.

        .. math:: \text{row} = \lfloor (y - o_y)/\rho \rfloor, \quad
                  \text{col} = \lfloor (x - o_x)/\rho \rfloor

        Parameters
        ----------
        points : array_like, shape (..., 2)
            World coordinates (m).

        Returns
        -------
        numpy.ndarray of int, shape (..., 2)
            ``(row, col)``; points outside the map give indices outside
            ``[0, rows) × [0, cols)`` (check with :meth:`in_bounds`).

        Raises
        ------
        ValueError
            If ``points`` does not have shape ``(..., 2)`` or is not finite.
        """
        p = require_shape(points, "points", (2,))
        out = np.empty(p.shape, dtype=np.int64)
        out[..., 0] = np.floor((p[..., 1] - self.origin[1]) / self.resolution)
        out[..., 1] = np.floor((p[..., 0] - self.origin[0]) / self.resolution)
        return out

    def cell_to_world(self, cells: ArrayLike) -> np.ndarray:
        r"""World coordinates ``(x, y)`` of the centres of cells ``(row, col)``.

        .. math:: x = o_x + (\text{col} + \tfrac12)\rho, \quad
                  y = o_y + (\text{row} + \tfrac12)\rho

        Parameters
        ----------
        cells : array_like, shape (..., 2)
            ``(row, col)`` indices (need not be inside the map; fractional values are
            allowed and map linearly).

        Returns
        -------
        numpy.ndarray, shape (..., 2)
            ``(x, y)`` in metres.

        Raises
        ------
        ValueError
            If ``cells`` does not have shape ``(..., 2)`` or is not finite.
        """
        c = require_shape(cells, "cells", (2,))
        out = np.empty(c.shape)
        out[..., 0] = self.origin[0] + (c[..., 1] + 0.5) * self.resolution
        out[..., 1] = self.origin[1] + (c[..., 0] + 0.5) * self.resolution
        return out

    def in_bounds(self, cells: ArrayLike) -> np.ndarray | bool:
        """Whether cells ``(row, col)`` lie inside the map.

        Parameters
        ----------
        cells : array_like of int, shape (..., 2)

        Returns
        -------
        bool or numpy.ndarray of bool, shape (...)

        Raises
        ------
        ValueError
            If ``cells`` does not have shape ``(..., 2)``.
        """
        c = require_shape(cells, "cells", (2,))
        rows, cols = self.shape
        ok = (c[..., 0] >= 0) & (c[..., 0] < rows) & (c[..., 1] >= 0) & (c[..., 1] < cols)
        return bool(ok) if ok.ndim == 0 else ok

    @classmethod
    def from_points(
        cls,
        points: ArrayLike,
        resolution: float,
        *,
        origin: ArrayLike | None = None,
        shape: tuple[int, int] | None = None,
        margin: float = 0.0,
    ) -> OccupancyGrid:
        r"""Grid whose occupied cells are those holding at least one of ``points``.

        Typically the end points of laser beams, e.g. of a reference scan for scan
        matching. Without ``origin`` the map is the bounding box of the points grown by
        ``margin`` on every side, its origin snapped to a multiple of ``resolution``;
        without ``shape`` it is just large enough to hold every point.

        Parameters
        ----------
        points : array_like, shape (n, 2)
            World points ``(x, y)`` (m).
        resolution : float
            Cell size (m), > 0.
        origin : array_like, shape (2,), optional
            Lower-left corner of cell ``(0, 0)`` (m).
        shape : tuple of int, optional
            ``(rows, cols)``; points that fall outside are left out.
        margin : float, optional
            Free border around the points (m), >= 0 (only when ``origin`` is not given).

        Returns
        -------
        OccupancyGrid

        Raises
        ------
        ValueError
            If ``points`` is not ``(n, 2)`` and finite, ``resolution <= 0``,
            ``margin < 0``, ``shape`` is not two positive integers, or there are no
            points to size the map from.
        """
        p = require_shape(points, "points", (2,))
        if p.ndim != 2:
            raise ValueError(f"points must have shape (n, 2) (got shape {p.shape})")
        res = float(require_positive(resolution, "resolution"))
        m = float(as_array(margin, "margin"))
        if m < 0:
            raise ValueError(f"margin must be >= 0 (got {m})")
        if origin is None:
            if p.shape[0] == 0:
                raise ValueError("points must hold at least one point when origin is not given")
            o = res * np.floor((p.min(axis=0) - m) / res)
        else:
            o = np.asarray(_origin(origin))
        if shape is None:
            if p.shape[0] == 0:
                raise ValueError("points must hold at least one point when shape is not given")
            top = np.floor((p.max(axis=0) + m - o) / res).astype(np.int64) + 1
            rows, cols = int(max(top[1], 1)), int(max(top[0], 1))
        else:
            try:
                rows, cols = (int(s) for s in shape)
                bad = rows < 1 or cols < 1 or (rows, cols) != tuple(shape)
            except (TypeError, ValueError):
                bad = True
            if bad:
                raise ValueError(f"shape must be two positive integers (got {shape!r})")
        occ = np.zeros((rows, cols), dtype=bool)
        col = np.floor((p[:, 0] - o[0]) / res).astype(np.int64)
        row = np.floor((p[:, 1] - o[1]) / res).astype(np.int64)
        keep = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        occ[row[keep], col[keep]] = True
        return cls(occ, res, (float(o[0]), float(o[1])))

    # ------------------------------------------------------------------ cached tables
    @cached_property
    def clearance(self) -> np.ndarray:
        """Distance (in cells) from every cell centre to the nearest occupied cell centre.

        ``0`` in occupied cells, ``inf`` everywhere if nothing is occupied. Read-only;
        :func:`distance_field` gives the same in metres.
        """
        if not self.occupied.any():
            out = np.full(self.shape, np.inf)
        else:
            out = ndimage.distance_transform_edt(~self.occupied)
        out = np.asarray(out, dtype=float)
        out.flags.writeable = False
        return out

    @cached_property
    def _field(self) -> np.ndarray:
        """The field of :func:`distance_field` (m, read-only; private)."""
        field = self.clearance * self.resolution
        field.flags.writeable = False
        return field

    @cached_property
    def _field_levels(self) -> tuple[np.ndarray, np.ndarray]:
        """The distance field by levels, for the likelihood field (private).

        Returns ``(levels, index)``: the distinct values of :attr:`_field` (m, sorted)
        and, for every cell of the map padded with one cell on every side, the index of
        its level (``levels.size`` on the border: outside the map).
        """
        levels, inverse = np.unique(self._field, return_inverse=True)
        rows, cols = self.shape
        index = np.full((rows + 2, cols + 2), levels.size, dtype=np.int32)
        index[1:-1, 1:-1] = inverse.reshape(self.shape)
        levels.flags.writeable = False
        index.flags.writeable = False
        return levels, index

    @cached_property
    def _octant_occupancy(self) -> np.ndarray:
        """The occupancy in the frames of the eight octants, for :func:`ray_cast` (private).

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
    def _octant_tables(self) -> tuple[np.ndarray, np.ndarray]:
        """:attr:`_octant_occupancy` and the jump tables of :func:`ray_cast` (private).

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
        return self._octant_occupancy, jump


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
        r = run[j0:j1]
        f[j0:j1, :, :rows] = np.where(r < m, r, tail)
    return f[:cols, :, :rows].transpose(1, 2, 0)


def _grid(grid: Any) -> OccupancyGrid:
    if not isinstance(grid, OccupancyGrid):
        raise ValueError(f"grid must be an OccupancyGrid (got {type(grid).__name__})")
    return grid


def distance_field(grid: OccupancyGrid) -> np.ndarray:
    r"""Distance (m) from every cell to the nearest occupied cell.

    .. math:: d(r, c) = \rho \min_{(r', c')\ \text{occupied}} \sqrt{(r - r')^2 + (c - c')^2}

    measured between cell centres (Euclidean distance transform,
    ``scipy.ndimage.distance_transform_edt``); ``0`` in occupied cells and ``inf``
    everywhere if the grid has no occupied cell.

    Parameters
    ----------
    grid : OccupancyGrid

    Returns
    -------
    numpy.ndarray, shape (rows, cols)
        A new (writeable) array in metres.

    Raises
    ------
    ValueError
        If ``grid`` is not an :class:`OccupancyGrid`.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 6.4 and Table 6.3 (likelihood field);
    the book page "Notation and conventions", "Likelihood field".
    """
    g = _grid(grid)
    return g.clearance * g.resolution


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


def _beam_blocks(
    g: OccupancyGrid, poses: np.ndarray, angles: np.ndarray, z_cells: float, skip_empty: bool
) -> Iterator[tuple[np.ndarray, list[list[Any]]]]:
    """The beams of ``poses`` ``(n, 3)`` at ``angles`` ``(k,)``, about ``_BLOCK`` at a time.

    Ray ``i * k + j`` is beam ``j`` of pose ``i``; beams that never reach the map within
    ``z_max`` are left out (their ``z*`` is ``z_max``). Every block is the state of its
    rays and the hit parameters of its parts (set up ``_SETUP`` rays at a time, so that
    the temporaries stay small).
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
            state = np.empty((_STATE_ROWS, ins.size * k))
            tables, widths = _pose_tables(g, block[ins])
            parts = []
            for i0 in range(0, ins.size, per):
                i1 = min(i0 + per, ins.size)
                pick = ins[i0:i1]
                out = state[:, i0 * k : i1 * k]
                parts.append(
                    _fan_frames(
                        g,
                        block[pick],
                        tables[:, i0:i1],
                        widths,
                        first[pick],
                        ca,
                        sa,
                        z_cells,
                        skip_empty,
                        out,
                    )  # fmt: skip
                )
            yield state, parts
        if ins.size < inside.size:
            out = block[~inside]
            # cos/sin of (theta + alpha) from the angle sums: 2 (n + k) trigonometric calls
            ct, st = np.cos(out[:, 2:3]), np.sin(out[:, 2:3])
            c = (ct * ca - st * sa).ravel()
            s = (st * ca + ct * sa).ravel()
            x = np.repeat(out[:, 0], k)
            y = np.repeat(out[:, 1], k)
            ray, u0, v0, dx, dy, t_in, t_lim = _ray_setup(g, x, y, c, s, z_cells)
            if ray.size:
                ray = (first[~inside][:, None] + np.arange(k)).ravel()[ray]
                state, extra = _beam_frames(g, ray, u0, v0, dx, dy, t_in, t_lim, skip_empty)
                yield state, [extra]


def _pose_tables(g: OccupancyGrid, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pose (inside the map) and direction code of a beam, for :func:`_fan_frames`.

    The start cell and the start inside it depend only on the pose and on the octant of
    the beam. Returns ``tables`` ``(5, m, 8)``: ``A_s``, ``D_s``, ``ob`` and the distances
    (cells) from the start cell to the far edges of the map along A and along B, for the
    direction code ``4 y_major + 2 (dx < 0) + (dy < 0)``; and the row widths ``W`` ``(8,)``.
    """
    rows, cols = g.shape
    p = _PAD
    size = (rows + 2 * p) * (cols + 2 * p)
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
    tables = np.stack([
        starts[:, y_major, neg_major],  # A_s
        fars[:, 1 - y_major, neg_minor],  # D_s
        _OCTANT * float(size) + (a_cell + p) + (b_cell + p) * widths,  # ob
        n_major - a_cell,  # the far edge of the map along A ...
        n_minor - b_cell,  # ... and along B
    ])  # fmt: skip
    return tables, widths


def _fan_frames(
    g: OccupancyGrid,
    poses: np.ndarray,
    tables: np.ndarray,
    widths: np.ndarray,
    first_ray: np.ndarray,
    ca: np.ndarray,
    sa: np.ndarray,
    z_cells: float,
    skip_empty: bool,
    out: np.ndarray,
) -> list[Any]:
    """:func:`_beam_frames` for all beams of poses inside the map, the state into ``out``.

    The same state, computed per pose where it can (``tables, widths`` of
    :func:`_pose_tables`); the ray ends at the far edge of the map along its major or its
    minor axis, or at ``z_max``. ``first_ray`` is the index of beam 0 of every pose.
    """
    rows, cols = g.shape
    size = (rows + 2 * _PAD) * (cols + 2 * _PAD)
    m, k = poses.shape[0], ca.size
    # per beam
    ct, st = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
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
    at = np.arange(0, 8 * m, 8)[:, None] + code
    state = out.reshape(_STATE_ROWS, m, k)
    ray, d, s, oc, w, go, lim, tie = state
    np.add(first_ray[:, None], np.arange(k), out=ray)
    a = tables[0].take(at)
    tables[1].take(at, out=d)
    tables[2].take(at, out=oc)
    widths.take(code, out=w)
    d_major = np.maximum(ax, ay)
    d_minor = np.minimum(ax, ay, out=ay)
    inv = np.divide(1.0, d_major, out=ax)
    np.multiply(d_minor, inv, out=s)
    d += a * s  # D at the start of the start column (the ray extended backwards)
    # A where the ray leaves the map across its far edge along B, along A, or ends at z_max
    a_lim = tables[4].take(at)
    a_lim -= 1.0
    a_lim += d
    with np.errstate(divide="ignore"):
        a_lim /= s
    np.minimum(a_lim, tables[3].take(at), out=a_lim)
    d_major *= z_cells
    d_major += a
    np.minimum(a_lim, d_major, out=a_lim)
    np.floor(a_lim, out=lim)
    lim += oc
    np.multiply(s, _TIE, out=tie)
    if skip_empty:
        code += _SLOPE_CLASS.take(((s + _SLOPE_MARGIN) * _SLOPE_BINS).astype(np.intp))
    _jump_offsets(size).take(code, out=go)
    ob = oc.ravel().copy()
    return [ray.ravel().astype(np.intp), a.ravel(), ob, 0.0, inv.ravel(), a_lim.ravel()]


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


def _beam_frames(
    g: OccupancyGrid,
    ray: np.ndarray,
    u0: np.ndarray,
    v0: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    t_in: np.ndarray,
    t_lim: np.ndarray,
    skip_empty: bool,
) -> tuple[np.ndarray, list[Any]]:
    """The rays of :func:`_ray_setup` in the frames of their octants (``_octant_tables``).

    A ray starts in the cell ``(row, col)`` where it enters the map (a point on a cell
    boundary belongs to the cell the ray moves into). In its octant's frame, with the
    origin at the corner of that cell where the octant's cone starts, the ray is
    ``A(t) = A_s + (t - t_in) |d_major|``, ``B(t) = B_s + (t - t_in) |d_minor|`` (cells), a
    line of slope ``s = |d_minor| / |d_major|`` in ``[0, 1]`` that starts at ``(A_s, B_s)``
    in ``[0, 1)^2``. The traversal moves from column start to column start, so the state
    begins at ``A = 0``, on the line extended backwards (``B = B_s - A_s s``, possibly
    below the start row; the traversal never looks below it and clips a hit in the start
    cell to ``A_s``). Instead of ``B`` the state holds ``D = 1 - B``, the distance to the
    first row line ahead less the rows crossed: the row is ``1 - ceil(D)``. The state holds
    ``oc = ob + A`` (``ob``: the start cell's index in the occupancy table), so that the
    cell of a column start is ``oc + W (1 - ceil(D))``, and ``+ go`` in the jump table.

    Returns the traversal state, an array ``(_STATE_ROWS, n)`` with the rows ``ray, D, s,
    oc, W, go, L, tie`` (``L = ob + floor(A_lim)``, the last column, where the map or
    ``z_max`` ends the ray at ``A_lim``; ``tie = s _TIE``), and ``[ray, A_s, ob, t_in,
    1/|d_major|, A_lim]`` for the hit parameters.
    """
    rows, cols = g.shape
    p = _PAD
    size = (rows + 2 * p) * (cols + 2 * p)
    if t_in.any():
        u = u0 + t_in * dx
        v = v0 + t_in * dy
    else:
        u, v = u0, v0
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
    w = np.where(y_major, rows + 2.0 * p, cols + 2.0 * p)
    octant = np.where(y_major, 4 + 2 * neg_y + neg_x, 2 * neg_x + neg_y)
    ob = octant * float(size)
    ob += np.where(y_major, row + (col + p) * w, col + (row + p) * w)
    ob += p
    a = np.where(y_major, fv, fu)
    d = np.where(y_major, eu, ev)
    d_major = np.where(y_major, ay, ax)
    inv = 1.0 / d_major
    s = np.where(y_major, ax, ay)
    s *= inv
    a_lim = t_lim - t_in
    a_lim *= d_major
    a_lim += a
    lim = np.floor(a_lim)
    lim += ob
    d += a * s  # at the start of the start column (the ray extended backwards)
    code = 4 * y_major + 2 * neg_x + neg_y
    if skip_empty:
        code += _SLOPE_CLASS.take(((s + _SLOPE_MARGIN) * _SLOPE_BINS).astype(np.intp))
    go = _jump_offsets(size).take(code)
    state = np.empty((_STATE_ROWS, ray.size))
    for row, value in enumerate((ray, d, s, ob, w, go, lim, s * _TIE)):
        state[row] = value
    return state, [ray, a, ob, t_in, inv, a_lim]


class _Tracer:
    """The traversal of :func:`_traverse`: the tables, the hits found so far and the step."""

    def __init__(self, g: OccupancyGrid, n_rays: int, skip_empty: bool) -> None:
        if skip_empty:
            self.occupied, self.jump = g._octant_tables
        else:  # every beam's jump offset points into the zeros of an untouched table
            self.occupied = g._octant_occupancy
            self.jump = np.zeros(self.occupied.size, dtype=np.uint8)
        self.hit_oc = np.full(n_rays, np.nan)  # oc of the column of the first hit ...
        self.hit_frac = np.empty(n_rays)  # ... and A in that column, in [0, 1]

    def advance(self, state: np.ndarray, steep: bool) -> np.ndarray:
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
        ray, d, s, oc, w, go, lim, tie = state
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
            rh = ray.take(h).astype(np.intp)
            self.hit_oc[rh] = oc.take(h)
            self.hit_frac[rh] = r
        oc += 1.0  # to the start of the next column
        d[:] = d1
        done = oc > lim
        done |= hit
        return done


def _traverse(
    g: OccupancyGrid,
    blocks: Iterator[tuple[np.ndarray, list[list[Any]]]],
    n_rays: int,
    skip_empty: bool,
) -> np.ndarray:
    """Trace the rays of ``blocks``; the parameter (cells) of every ray's hit, or ``inf``.

    The rays of a block (the columns of its state, the rows as in :func:`_beam_frames`)
    are traced together. Every iteration moves each ray by one exact step through its
    column and then by a jump (:meth:`_Tracer.advance`), so that between iterations
    every ray is at the start of a column; the rays that are done leave the block.
    """
    tracer = _Tracer(g, n_rays, skip_empty)
    kept = []
    state = np.empty((_STATE_ROWS, 0))
    steep = False  # whether a ray with slope > 1 - _SLOPE_MARGIN was taken
    for block, parts in itertools.chain(blocks, [(None, [])]):
        if block is not None:
            kept.extend(parts)
            steep = steep or bool(np.any(block[2] > 1.0 - _SLOPE_MARGIN))
            state = np.concatenate([state, block], axis=1) if state.shape[1] else block
        # the few slow rays of a block wait for the next one (fewer, fuller iterations)
        while state.shape[1] > (_BLOCK // 8 if block is not None else 0):
            done = tracer.advance(state, steep)
            if done.any():
                state = state.take(np.flatnonzero(~done), axis=1)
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


def ray_cast(
    grid: OccupancyGrid,
    poses: ArrayLike,
    angles: ArrayLike,
    z_max: float,
    *,
    skip_empty: bool = True,
) -> np.ndarray:
    r"""Expected ranges :math:`z^*` of many beams from many poses (exact grid traversal).

    Beam ``k`` from pose :math:`(x, y, \theta)` leaves :math:`(x, y)` in the direction
    :math:`\theta + \alpha_k`. It is traced through the cells it crosses in order
    (Amanatides and Woo 1987): from the current cell it moves to the neighbour across
    the nearer of the next vertical boundary (at parameter :math:`t_x`) and the next
    horizontal one (:math:`t_y`), then :math:`t_x \mathrel{+}= 1/|\cos|` or
    :math:`t_y \mathrel{+}= 1/|\sin|` (in cells). The expected range is the distance at
    which the beam enters its first occupied cell,

    .. math:: z^* = \min\bigl(z_{max},\ \rho\, t_{\text{first occupied cell}}\bigr),

    and :math:`z_{max}` if the beam leaves the map first.

    Conventions (measure-zero cases, stated so that tests can pin them down):

    - a pose inside an occupied cell gives :math:`z^* = 0`; a pose outside the map
      starts its beams where they enter the map (``z*`` is still measured from the
      pose);
    - a point on a cell boundary belongs to the cell the beam moves into, and a beam
      running exactly along a grid line is traced in the cells above it (to the right
      of a vertical one);
    - a beam through a cell corner (its crossings of the row line and of the column
      line less than 1e-9 cells apart along its major axis) touches both cells beside
      the corner and hits it if either is occupied; a grid line the beam starts on is
      not crossed; touching a cell only where the beam leaves the map (at a corner on
      the map's edge) may count as a hit or not.

    All beams are traced at once with numpy, tens of thousands at a time (a beam that
    is done leaves the batch). Each beam is traced in the frame of its octant of
    directions, where it moves along growing columns ("major" axis) with a slope in
    ``[0, 1]``, so that it touches one or two cells of a column (three for an exact
    diagonal): an *exact step* checks the cells of one column in one go. With
    ``skip_empty=True`` (default) a beam first *jumps* at every column start: a table
    gives, for every cell and octant, the number of free columns of the cell's *cone*,
    the cells that a beam of the octant starting the column in that cell can touch
    (``_cone_free_runs``), for cones of slopes ``[c/m, (c + 1)/m]`` (``m`` = 1, 2, 4, 8); a
    beam uses the narrowest cone that holds its slope. No occupied cell (not even a
    touched corner) is skipped, so the result is the same as with exact steps only, up
    to rounding, but open space costs a jump instead of one step per column: in a
    building, two thirds of the beams from free poses need one iteration (a jump to the
    wall, then the exact step that hits it), 1.6 on average. The tables are computed on
    the first call for a grid and kept with it (about 0.5 s and 121 bytes per cell for
    500 x 500 cells). ``skip_empty=False`` traces with exact steps only and builds no
    jump tables (8 bytes per cell): the better choice for a few thousand beams in a
    large map, and for comparison.

    Parameters
    ----------
    grid : OccupancyGrid
    poses : array_like, shape (..., 3)
        Sensor poses ``(x, y, θ)`` (m, m, rad).
    angles : array_like, shape (k,)
        Beam angles relative to the sensor heading (rad).
    z_max : float
        Maximum range (m), > 0.
    skip_empty : bool, optional
        Jump through empty space (same result, faster).

    Returns
    -------
    numpy.ndarray, shape (..., k)
        Expected ranges in metres, in ``[0, z_max]``.

    Raises
    ------
    ValueError
        If ``grid`` is not an :class:`OccupancyGrid`, ``poses`` is not ``(..., 3)``,
        ``angles`` is not 1-D, ``z_max <= 0`` or an input is not finite.

    References
    ----------
    J. Amanatides, A. Woo (1987), "A fast voxel traversal algorithm for ray tracing",
    Eurographics; Thrun, Burgard, Fox (2005), Section 6.3.1; the book page "Notation
    and conventions", "Beam model".
    """
    g = _grid(grid)
    p = require_shape(poses, "poses", (3,))
    a = as_array(angles, "angles")
    if a.ndim != 1:
        raise ValueError(f"angles must have shape (k,) (got shape {a.shape})")
    zm = require_positive(z_max, "z_max")
    if zm.shape != ():
        raise ValueError(f"z_max must be a scalar (got shape {zm.shape})")
    z_max_f = float(zm)
    lead = p.shape[:-1]
    k = a.size
    flat = p.reshape(-1, 3)
    n = flat.shape[0]
    out = np.full(n * k, z_max_f)
    if n * k and g.occupied.any():
        blocks = _beam_blocks(g, flat, a, z_max_f / g.resolution, bool(skip_empty))
        out = _traverse(g, blocks, n * k, bool(skip_empty))  # inf: no hit
        out *= g.resolution
        np.minimum(out, z_max_f, out=out)
    return out.reshape(lead + (k,))
