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
  casting"). :func:`ray_cast_reference` computes the same one beam at a time with
  :func:`traverse_ray`, the traversal as the paper states it, in plain Python: the
  version to read (the fast one, in the private module ``robotsense._raycast``, is
  tested against it).
- :func:`distance_field` gives, for every cell, the distance to the nearest occupied
  cell (``scipy.ndimage.distance_transform_edt``): the table behind the likelihood
  field model (Thrun, Burgard, Fox 2005, Section 6.4 and Table 6.3).

Poses are ``(x, y, θ)`` (m, m, rad) of shape ``(..., 3)``; ray casting broadcasts over
the leading dimensions (the book page "Notation and conventions", "Conventions").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._raycast import _TIE, GridTables, cast
from ._validate import as_array, require_positive, require_shape

__all__ = [
    "OccupancyGrid",
    "distance_field",
    "ray_cast",
    "ray_cast_reference",
    "traverse_ray",
]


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
    many calls. The tables derived from it (:attr:`clearance`, the distance field and
    its levels for the likelihood field, the octant and jump tables of
    :func:`ray_cast`) are computed on first use and kept in one object of their own
    (``robotsense._raycast.GridTables``), which the grid holds.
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
        return self.occupied.shape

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
    def _tables(self) -> GridTables:
        """The tables derived from this grid, created on first use (one object, kept)."""
        return GridTables(self.occupied, self.resolution)

    @property
    def clearance(self) -> np.ndarray:
        """Distance (in cells) from every cell centre to the nearest occupied cell centre.

        ``0`` in occupied cells, ``inf`` everywhere if nothing is occupied. Read-only,
        computed on first use and kept; :func:`distance_field` gives the same in metres.
        """
        return self._tables.clearance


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
def _cast_args(
    grid: Any, poses: ArrayLike, angles: ArrayLike, z_max: float
) -> tuple[OccupancyGrid, np.ndarray, np.ndarray, float]:
    """Check the arguments of :func:`ray_cast`: the grid, poses ``(..., 3)``, angles ``(k,)``
    and ``z_max``."""
    g = _grid(grid)
    p = require_shape(poses, "poses", (3,))
    a = as_array(angles, "angles")
    if a.ndim != 1:
        raise ValueError(f"angles must have shape (k,) (got shape {a.shape})")
    zm = require_positive(z_max, "z_max")
    if zm.shape != ():
        raise ValueError(f"z_max must be a scalar (got shape {zm.shape})")
    return g, p, a, float(zm)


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
    :math:`\theta + \alpha_k`. The expected range is the distance at which it enters
    its first occupied cell,

    .. math:: z^* = \min\bigl(z_{max},\ \rho\, t_{\text{first occupied cell}}\bigr),

    and :math:`z_{max}` if the beam leaves the map first: the result of the voxel
    traversal of Amanatides and Woo (1987), which :func:`ray_cast_reference` spells out
    one beam at a time (and which the tests compare this function with). The
    conventions for the measure-zero cases are those stated there (a pose in an
    occupied cell gives 0, a point on a cell boundary belongs to the cell the beam moves
    into, a beam through a cell corner touches both cells beside it, ...).

    How it is computed (the same numbers, to rounding, much faster): all beams are
    traced at once with numpy, tens of thousands at a time (a beam that is done leaves
    the batch). Each beam is traced in the frame of its octant of directions, where it
    moves along growing columns ("major" axis) with a slope in ``[0, 1]``, so that it
    touches one or two cells of a column (three for an exact diagonal). Every iteration
    of a beam is a *jump* then one *exact step*:

    - the jump: a table gives, for every cell and octant, the number of free columns of
      the cell's *cone*, the cells that a beam of the octant starting the column in that
      cell can touch (``_raycast._cone_free_runs``), for cones of slopes
      ``[c/m, (c + 1)/m]`` (``m`` = 1, 2, 4, 8); the beam uses the narrowest cone that
      holds its slope and moves that many columns at once. No occupied cell (not even a
      touched corner) is skipped;
    - the exact step checks the cells of the next column that the beam touches in one
      go, and either records the hit or moves to the start of the following column.

    In a building, two thirds of the beams from free poses need one iteration (a jump
    to the wall, then the exact step that hits it), 1.6 on average. The tables are
    computed on the first call for a grid and kept with it (about 0.5 s and 121 bytes
    per cell for 500 x 500 cells). ``skip_empty=False`` makes every jump zero (exact
    steps only, one per column) and builds no jump tables (8 bytes per cell): the
    better choice for a few thousand beams in a large map, and for comparison.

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
    g, p, a, z_max_f = _cast_args(grid, poses, angles, z_max)
    out = cast(g, p.reshape(-1, 3), a, z_max_f, bool(skip_empty))
    return out.reshape(p.shape[:-1] + (a.size,))


def _sign(d: Any) -> int:
    return (d > 0) - (d < 0)


def _clip_to_map(
    shape: tuple[int, int], u0: Any, v0: Any, dx: Any, dy: Any, t_max: Any
) -> tuple[Any, Any] | None:
    """``(t_in, t_out)``: the part ``[t_in, t_out)`` of the ray (cells, ``t_out <= t_max``)
    inside the map ``[0, cols) x [0, rows)`` (slab clipping); ``None`` if it misses."""
    rows, cols = shape
    t_in, t_out = 0 * t_max, t_max
    for p0, d, n in ((u0, dx, cols), (v0, dy, rows)):
        if d == 0:
            if not 0 <= p0 < n:
                return None
            continue
        t0, t1 = (0 - p0) / d, (n - p0) / d
        t_in, t_out = max(t_in, min(t0, t1)), min(t_out, max(t0, t1))
    return (t_in, t_out) if t_in < t_out else None


def traverse_ray(
    occupied: np.ndarray, u0: Any, v0: Any, dx: Any, dy: Any, t_max: Any, tie: Any = _TIE
) -> Any:
    r"""Amanatides and Woo's traversal of one ray: where it enters its first occupied cell.

    The ray :math:`(u_0 + t\,d_x,\ v_0 + t\,d_y)`, :math:`t \ge 0`, in cell units (column
    ``u``, row ``v``; cell ``(i, j)`` covers :math:`[j, j+1) \times [i, i+1)`), with a
    unit direction, is clipped to the map, :math:`t \in [t_{in}, t_{out})`
    (:math:`t_{out} \le t_{max}`). From the cell where it starts it moves cell by cell:
    with :math:`t_x` and :math:`t_y` the parameters of the next column line and of the
    next row line it crosses, it steps into the neighbour across the nearer one and
    advances that parameter by :math:`1/|d_x|` or :math:`1/|d_y|`, until it enters an
    occupied cell or passes :math:`t_{out}`. Conventions:

    - the start cell is the one the ray moves into (a point on a cell boundary belongs
      to the cell ahead; a ray along a grid line runs in the cells above it, or right of
      it), and a grid line the ray starts on is not crossed;
    - a start cell that is occupied gives :math:`t_{in}` (0 for a start in the map);
    - a ray through a cell corner (its crossings of the two lines less than ``tie``
      apart along its major axis) touches both cells beside the corner and the cell
      beyond, and hits if any is occupied; a cell outside the map is free.

    In plain Python: any real numbers work (``fractions.Fraction`` for exact arithmetic).

    Parameters
    ----------
    occupied : numpy.ndarray of bool, shape (rows, cols)
    u0, v0 : real
        Start of the ray (cells).
    dx, dy : real
        Unit direction.
    t_max : real
        Longest ray (cells), > 0.
    tie : real, optional
        Corner tolerance along the major axis (cells).

    Returns
    -------
    real or None
        The parameter :math:`t` (cells) of the hit, ``None`` if none before :math:`t_{out}`.

    References
    ----------
    J. Amanatides, A. Woo (1987), "A fast voxel traversal algorithm for ray tracing",
    Eurographics, pp. 3-10.
    """
    rows, cols = occupied.shape
    inside = _clip_to_map(occupied.shape, u0, v0, dx, dy, t_max)
    if inside is None:
        return None
    t_in, t_out = inside
    pu, pv = u0 + t_in * dx, v0 + t_in * dy  # the start, and its cell
    j = math.floor(pu) if dx >= 0 else math.ceil(pu) - 1
    i = math.floor(pv) if dy >= 0 else math.ceil(pv) - 1
    j, i = min(max(j, 0), cols - 1), min(max(i, 0), rows - 1)
    if occupied[i, j]:
        return t_in
    sx, sy = _sign(dx), _sign(dy)
    tx = ((j + (sx > 0)) - u0) / dx if sx else None  # next column line ...
    ty = ((i + (sy > 0)) - v0) / dy if sy else None  # ... and row line
    major = max(abs(dx), abs(dy))

    def hit(a: int, b: int) -> bool:
        return 0 <= a < rows and 0 <= b < cols and bool(occupied[a, b])

    while True:
        if ty is None or (tx is not None and (ty - tx) * major > tie):  # a column line
            t, j, tx = tx, j + sx, tx + 1 / abs(dx)
            found = hit(i, j)
        elif tx is None or (tx - ty) * major > tie:  # a row line
            t, i, ty = ty, i + sy, ty + 1 / abs(dy)
            found = hit(i, j)
        else:  # a corner: both cells beside it and the one beyond
            t = min(tx, ty)
            found = hit(i, j + sx) or hit(i + sy, j) or hit(i + sy, j + sx)
            i, j, tx, ty = i + sy, j + sx, tx + 1 / abs(dx), ty + 1 / abs(dy)
        if t >= t_out:
            return None
        if found:
            return t


def ray_cast_reference(
    grid: OccupancyGrid, poses: ArrayLike, angles: ArrayLike, z_max: float
) -> np.ndarray:
    r"""Expected ranges :math:`z^*` beam by beam, by the voxel traversal (a plain reference).

    The same arguments and results as :func:`ray_cast` (to rounding), one beam at a
    time in plain Python::

        for every pose (x, y, θ) and beam angle α:
            (u0, v0) = ((x - o_x) / ρ, (y - o_y) / ρ)        (cells)
            d = (cos(θ + α), sin(θ + α))
            t = traverse_ray(occupied, u0, v0, d, z_max / ρ)
            z* = z_max if no hit, else min(ρ t, z_max)

    with :func:`traverse_ray` the traversal of Amanatides and Woo (1987), which also
    states the conventions (start cell, grid lines, corners). A pose outside the map
    starts its beams where they enter the map (``z*`` is still measured from the pose).
    Meant for reading and for testing :func:`ray_cast` against: it is thousands of
    times slower.

    Parameters
    ----------
    grid : OccupancyGrid
    poses : array_like, shape (..., 3)
        Sensor poses ``(x, y, θ)`` (m, m, rad).
    angles : array_like, shape (k,)
        Beam angles relative to the sensor heading (rad).
    z_max : float
        Maximum range (m), > 0.

    Returns
    -------
    numpy.ndarray, shape (..., k)
        Expected ranges in metres, in ``[0, z_max]``.

    Raises
    ------
    ValueError
        As :func:`ray_cast`.

    References
    ----------
    J. Amanatides, A. Woo (1987), "A fast voxel traversal algorithm for ray tracing",
    Eurographics; Thrun, Burgard, Fox (2005), Section 6.3.1.
    """
    g, p, a, z_max_f = _cast_args(grid, poses, angles, z_max)
    flat = p.reshape(-1, 3)
    out = np.full((flat.shape[0], a.size), z_max_f)
    ca, sa = np.cos(a), np.sin(a)
    for n, (x, y, th) in enumerate(flat.tolist()):
        u0 = (x - g.origin[0]) / g.resolution
        v0 = (y - g.origin[1]) / g.resolution
        ct, st = math.cos(th), math.sin(th)
        for k in range(a.size):
            dx = ct * float(ca[k]) - st * float(sa[k])  # cos(θ + α), as ray_cast
            dy = st * float(ca[k]) + ct * float(sa[k])
            t = traverse_ray(g.occupied, u0, v0, dx, dy, z_max_f / g.resolution)
            if t is not None:
                out[n, k] = min(t * g.resolution, z_max_f)
    return out.reshape(p.shape[:-1] + (a.size,))
