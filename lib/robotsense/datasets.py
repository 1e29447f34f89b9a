"""Real robot data: the MIT Killian Court log as a g2o pose graph with laser scans.

The file ``data/killian.g2o.gz`` ships with the package (source, licence and checksums
in ``data/PROVENANCE.md``). It is a 2-D pose graph in the text format of g2o
(Kümmerle et al. 2011) with one laser scan per pose, recorded in 2002 with a B21 robot
("iB21") in and around Killian Court at MIT:

- ``VERTEX_SE2 id x y θ``: 3873 poses (m, m, rad), an optimised estimate of the
  trajectory, not raw odometry (see below);
- ``EDGE_SE2 i j dx dy dθ I11 I12 I13 I22 I23 I33``: 4987 relative-pose constraints,
  the pose of ``j`` in the frame of ``i`` and the upper triangle of its 3×3 information
  matrix (inverse covariance), row by row: 3872 between consecutive poses
  (``j == i + 1``, "odometry edges") and 1115 loop closures;
- ``ROBOTLASER1``: one scan per pose in the CARMEN log format (Montemerlo et al. 2003),
  read from the lines themselves as ``laser_type start_angle field_of_view resolution
  max_range accuracy remission_mode n r_1 .. r_n m rem_1 .. rem_m laser_x laser_y
  laser_θ robot_x robot_y robot_θ tv rv forward_safety side_safety turn_axis timestamp
  hostname logger_timestamp``. In this file every scan has 180 beams, start angle
  -π/2, resolution 1° (beam k at -π/2 + k·π/180, so -90° .. +89°), maximum range 50 m
  (readings of 50 m and more mean "no echo"), no remissions; the laser pose equals
  the robot pose, which equals the scan's vertex to 5e-6; tv, rv and the safety fields
  are all 0.

The vertices agree with the 1115 loop closures to about 2 cm (median), while chaining
the consecutive edges misses the loop closures by metres: the vertices are the solution
of a pose-graph optimisation, and the consecutive edges are the relative motions
measured along the way (odometry, possibly refined by scan matching before the file was
written). Consecutive vertex differences and edges differ by a median of 2.9 mm (at most
0.13 m) in translation and 0.44 mrad (at most 0.042 rad) in rotation. Every consecutive
edge carries the same information matrix, diag(500, 500, 5000): a convention of the
file, not a measured uncertainty. The edges add up to a path of about 1.9 km.
Dead reckoning is therefore the chain of the consecutive edges, not the vertices.

:func:`read_g2o` parses any such file; :func:`load_killian` reads the shipped one and
checks its counts. Results are frozen dataclasses of read-only numpy arrays.
"""

from __future__ import annotations

import gzip
import io
import math
import os
import zipfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from typing import IO, cast

import numpy as np

__all__ = [
    "KILLIAN_FILE",
    "KILLIAN_LOOP_CLOSURES",
    "KILLIAN_ODOMETRY_EDGES",
    "KILLIAN_POSES",
    "LaserScans",
    "PoseGraphEdges",
    "PoseGraphLog",
    "load_killian",
    "read_g2o",
]

#: Name of the shipped Killian Court file inside ``robotsense/data``.
KILLIAN_FILE = "killian.g2o.gz"
#: Number of poses (VERTEX_SE2 records) of the Killian Court log.
KILLIAN_POSES = 3873
#: Number of edges between consecutive poses (``j == i + 1``).
KILLIAN_ODOMETRY_EDGES = 3872
#: Number of the other edges (loop closures).
KILLIAN_LOOP_CLOSURES = 1115

# number of fields after the tag
_VERTEX_FIELDS = 4
_EDGE_FIELDS = 11
# ROBOTLASER1: fields after the range and remission lists (laser pose 3, robot pose 3,
# tv, rv, forward_safety_dist, side_safety_dist, turn_axis, timestamp, hostname,
# logger_timestamp)
_LASER_TAIL = 14
_IGNORED_TAGS = frozenset({"FIX"})


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


# --------------------------------------------------------------------------- containers
@dataclass(frozen=True)
class PoseGraphEdges:
    """Relative-pose constraints of a pose graph (read-only arrays).

    Attributes
    ----------
    i, j : numpy.ndarray of int, shape (m,)
        Row indices into :attr:`PoseGraphLog.poses` of the two poses (equal to the vertex
        ids when those are 0..n-1, as in the Killian Court file).
    measurement : numpy.ndarray, shape (m, 3)
        Pose of ``j`` in the frame of ``i``: ``(dx, dy, dθ)`` (m, m, rad).
    information : numpy.ndarray, shape (m, 3, 3)
        Symmetric positive-definite information matrices (inverse covariances) in the
        units 1/m², 1/(m rad), 1/rad².
    line : numpy.ndarray of int, shape (m,)
        Line of each edge in the file (1-based), for messages.
    """

    i: np.ndarray
    j: np.ndarray
    measurement: np.ndarray
    information: np.ndarray
    line: np.ndarray

    def __len__(self) -> int:
        return int(self.i.shape[0])


@dataclass(frozen=True)
class LaserScans:
    """Laser scans of a log, one per row (read-only arrays).

    Attributes
    ----------
    ranges : numpy.ndarray, shape (n, k)
        Ranges (m) of the ``k`` beams; values >= :attr:`max_range` are "no echo".
    angles : numpy.ndarray, shape (k,)
        Beam angles relative to the laser heading (rad): ``start + arange(k) * resolution``.
    max_range : float
        Maximum range (m).
    accuracy : float
        Range accuracy stated in the log (m).
    laser_poses, robot_poses : numpy.ndarray, shape (n, 3)
        Poses of the laser and of the robot recorded with each scan (odometry frame).
    timestamps : numpy.ndarray, shape (n,)
        Time of each scan (s, Unix time).
    vertex : numpy.ndarray of int, shape (n,)
        Row index of the pose the scan belongs to (the VERTEX_SE2 before it in the file).
    """

    ranges: np.ndarray
    angles: np.ndarray
    max_range: float
    accuracy: float
    laser_poses: np.ndarray
    robot_poses: np.ndarray
    timestamps: np.ndarray
    vertex: np.ndarray

    def __len__(self) -> int:
        return int(self.ranges.shape[0])


@dataclass(frozen=True)
class PoseGraphLog:
    """A 2-D pose graph read from a g2o file (see :func:`read_g2o`).

    Attributes
    ----------
    poses : numpy.ndarray, shape (n, 3)
        The VERTEX_SE2 poses ``(x, y, θ)`` sorted by vertex id (m, m, rad).
    ids : numpy.ndarray of int, shape (n,)
        Their vertex ids.
    odometry_edges : PoseGraphEdges
        Edges between consecutive vertex ids (``id_j == id_i + 1``), sorted by ``i``.
    loop_closures : PoseGraphEdges
        All other edges, in file order.
    scans : LaserScans or None
        The ROBOTLASER1 scans, or None if the file has none.
    """

    poses: np.ndarray
    ids: np.ndarray
    odometry_edges: PoseGraphEdges
    loop_closures: PoseGraphEdges
    scans: LaserScans | None

    def __len__(self) -> int:
        return int(self.poses.shape[0])


# --------------------------------------------------------------------------- parsing
class _Line:
    """Converts the fields of one line, raising ValueError with the line number."""

    __slots__ = ("source", "number", "tag")

    def __init__(self, source: str, number: int, tag: str) -> None:
        self.source, self.number, self.tag = source, number, tag

    def error(self, message: str) -> ValueError:
        return ValueError(f"{self.source}, line {self.number}: {self.tag} {message}")

    def floats(self, tokens: list[str], first: int) -> list[float]:
        """Fields ``first, first+1, ...`` (1-based after the tag) as finite floats."""
        try:
            values = [float(t) for t in tokens]
        except ValueError:
            for k, t in enumerate(tokens):
                try:
                    float(t)
                except ValueError:
                    raise self.error(f"field {first + k} is not a number ({t!r})") from None
            raise  # pragma: no cover - one of the tokens failed above
        if not math.isfinite(sum(values)):  # fast check; the loop finds the culprit
            for k, v in enumerate(values):
                if not math.isfinite(v):
                    raise self.error(f"field {first + k} must be finite (got {tokens[k]!r})")
        return values

    def integer(self, token: str, field: int, what: str) -> int:
        try:
            value = int(token)
        except ValueError:
            raise self.error(f"field {field} ({what}) must be an integer (got {token!r})") from None
        if value < 0:
            raise self.error(f"field {field} ({what}) must be >= 0 (got {value})")
        return value


class _Records:
    """The records of a g2o file as read so far, line by line (see :func:`_parse`)."""

    def __init__(self) -> None:
        self.vertex_ids: list[int] = []
        self.vertex_poses: list[list[float]] = []
        self.vertex_lines: list[int] = []
        self.edge_ids: list[tuple[int, int]] = []
        self.edge_values: list[list[float]] = []
        self.edge_lines: list[int] = []
        self.scan_ranges: list[list[float]] = []
        self.scan_values: list[list[float]] = []  # laser pose, robot pose, timestamp
        self.scan_vertex: list[int] = []
        self.scan_header: tuple[float, ...] | None = None

    def add_vertex(self, line: _Line, tokens: list[str]) -> None:
        n_fields = len(tokens) - 1
        if n_fields != _VERTEX_FIELDS:
            raise line.error(f"needs {_VERTEX_FIELDS} fields: id x y theta (got {n_fields})")
        self.vertex_ids.append(line.integer(tokens[1], 1, "id"))
        self.vertex_poses.append(line.floats(tokens[2:5], 2))
        self.vertex_lines.append(line.number)

    def add_edge(self, line: _Line, tokens: list[str]) -> None:
        n_fields = len(tokens) - 1
        if n_fields != _EDGE_FIELDS:
            raise line.error(
                f"needs {_EDGE_FIELDS} fields: i j dx dy dtheta I11 I12 I13 I22 I23 I33 "
                f"(got {n_fields})"
            )
        i = line.integer(tokens[1], 1, "i")
        j = line.integer(tokens[2], 2, "j")
        if i == j:
            raise line.error(f"connects vertex {i} with itself")
        self.edge_ids.append((i, j))
        self.edge_values.append(line.floats(tokens[3:12], 3))
        self.edge_lines.append(line.number)

    def add_scan(self, line: _Line, tokens: list[str]) -> None:
        if not self.vertex_ids:
            raise line.error("comes before any VERTEX_SE2 (a scan belongs to the pose before it)")
        header, n, m = self._scan_layout(line, tokens)
        key = (*header, float(n))
        if self.scan_header is None:
            self.scan_header = key
        elif key != self.scan_header:
            raise line.error(
                "has a different beam layout (start, field of view, resolution, max range, "
                f"accuracy, number of readings) than the first scan: {key} vs {self.scan_header}"
            )
        ranges = line.floats(tokens[9 : 9 + n], 9)
        if any(r < 0 for r in ranges):
            raise line.error("has a negative range")
        tail = 10 + n + m
        pose_pair = line.floats(tokens[tail : tail + 6], tail)
        stamp = line.floats([tokens[tail + 11]], tail + 11)
        self.scan_ranges.append(ranges)
        self.scan_values.append(pose_pair + stamp)
        self.scan_vertex.append(len(self.vertex_ids) - 1)

    @staticmethod
    def _scan_layout(line: _Line, tokens: list[str]) -> tuple[list[float], int, int]:
        """Beam header, numbers of readings and of remissions of a ROBOTLASER1 line."""
        n_fields = len(tokens) - 1
        if n_fields < 9:
            raise line.error(f"is truncated ({n_fields} fields)")
        header = line.floats(tokens[2:7], 2)  # start, fov, resolution, max range, accuracy
        n = line.integer(tokens[8], 8, "number of readings")
        if n_fields < 9 + n:
            raise line.error(f"announces {n} readings but has only {n_fields - 9} more fields")
        m = line.integer(tokens[9 + n], 9 + n, "number of remissions")
        want = 9 + n + m + _LASER_TAIL
        if n_fields != want:
            raise line.error(
                f"with {n} readings and {m} remissions needs {want} fields (got {n_fields})"
            )
        return header, n, m

    def log(self, source: str) -> PoseGraphLog:
        """The pose graph of the records: vertices sorted by id, edges split, scans."""
        if not self.vertex_ids:
            raise ValueError(f"{source}: no VERTEX_SE2 records")
        ids = np.asarray(self.vertex_ids, dtype=np.int64)
        order = np.argsort(ids, kind="stable")
        sorted_ids = ids[order]
        dup = np.flatnonzero(sorted_ids[1:] == sorted_ids[:-1])
        if dup.size:
            k = int(order[dup[0] + 1])
            raise ValueError(
                f"{source}, line {self.vertex_lines[k]}: VERTEX_SE2 id {self.vertex_ids[k]} "
                "is defined twice"
            )
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)  # file position -> row in poses
        poses = np.asarray(self.vertex_poses, dtype=float)[order]
        edges = _edges(source, self.edge_ids, self.edge_values, self.edge_lines, sorted_ids)
        is_odo = sorted_ids[edges["i"]] + 1 == sorted_ids[edges["j"]]
        odo = np.flatnonzero(is_odo)
        odo = odo[np.argsort(edges["i"][odo], kind="stable")]
        return PoseGraphLog(
            poses=_readonly(poses),
            ids=_readonly(sorted_ids),
            odometry_edges=_select(edges, odo),
            loop_closures=_select(edges, np.flatnonzero(~is_odo)),
            scans=self._scans(rank),
        )

    def _scans(self, rank: np.ndarray) -> LaserScans | None:
        """The scans (None if there are none), their vertices as rows of the sorted poses."""
        if not self.scan_ranges:
            return None
        assert self.scan_header is not None
        start, _fov, resolution, max_range, accuracy, n_beams = self.scan_header
        values = np.asarray(self.scan_values, dtype=float)
        return LaserScans(
            ranges=_readonly(np.asarray(self.scan_ranges, dtype=float)),
            angles=_readonly(start + resolution * np.arange(int(n_beams))),
            max_range=float(max_range),
            accuracy=float(accuracy),
            laser_poses=_readonly(values[:, 0:3]),
            robot_poses=_readonly(values[:, 3:6]),
            timestamps=_readonly(values[:, 6]),
            vertex=_readonly(rank[np.asarray(self.scan_vertex, dtype=np.int64)]),
        )


def _parse(lines: Iterable[str], source: str) -> PoseGraphLog:
    records = _Records()
    for number, raw in enumerate(lines, start=1):
        tokens = raw.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        tag = tokens[0]
        line = _Line(source, number, tag)
        if tag == "VERTEX_SE2":
            records.add_vertex(line, tokens)
        elif tag == "EDGE_SE2":
            records.add_edge(line, tokens)
        elif tag == "ROBOTLASER1":
            records.add_scan(line, tokens)
        elif tag not in _IGNORED_TAGS:
            raise line.error("is not a supported record (VERTEX_SE2, EDGE_SE2, ROBOTLASER1)")
    return records.log(source)


def _edges(
    source: str,
    edge_ids: list[tuple[int, int]],
    edge_values: list[list[float]],
    edge_lines: list[int],
    sorted_ids: np.ndarray,
) -> dict[str, np.ndarray]:
    ij = np.asarray(edge_ids, dtype=np.int64).reshape(-1, 2)
    vals = np.asarray(edge_values, dtype=float).reshape(-1, 9)
    lines = np.asarray(edge_lines, dtype=np.int64)
    pos = np.searchsorted(sorted_ids, ij)
    pos_clipped = np.minimum(pos, sorted_ids.size - 1)
    known = sorted_ids[pos_clipped] == ij
    if not known.all():
        k, c = np.argwhere(~known)[0]
        raise ValueError(
            f"{source}, line {lines[k]}: EDGE_SE2 refers to vertex {ij[k, c]}, "
            "which has no VERTEX_SE2"
        )
    u = vals[:, 3:]
    info = np.empty((vals.shape[0], 3, 3))
    info[:, 0, 0], info[:, 0, 1], info[:, 0, 2] = u[:, 0], u[:, 1], u[:, 2]
    info[:, 1, 0], info[:, 1, 1], info[:, 1, 2] = u[:, 1], u[:, 3], u[:, 4]
    info[:, 2, 0], info[:, 2, 1], info[:, 2, 2] = u[:, 2], u[:, 4], u[:, 5]
    if info.shape[0]:
        bad = np.flatnonzero(~(np.linalg.eigvalsh(info)[:, 0] > 0))
        if bad.size:
            raise ValueError(
                f"{source}, line {lines[bad[0]]}: EDGE_SE2 information matrix must be "
                "positive definite"
            )
    return {"i": pos[:, 0], "j": pos[:, 1], "z": vals[:, :3], "info": info, "line": lines}


def _select(edges: dict[str, np.ndarray], rows: np.ndarray) -> PoseGraphEdges:
    return PoseGraphEdges(
        i=_readonly(edges["i"][rows]),
        j=_readonly(edges["j"][rows]),
        measurement=_readonly(edges["z"][rows]),
        information=_readonly(edges["info"][rows]),
        line=_readonly(edges["line"][rows]),
    )


@contextmanager
def _open_text(path: str | os.PathLike[str]) -> Iterator[IO[str]]:
    name = os.fspath(path)
    if name.endswith(".gz"):
        with gzip.open(name, "rt", encoding="ascii") as f:
            yield f
    elif name.endswith(".zip"):
        with zipfile.ZipFile(name) as z:
            members = [
                m for m in z.namelist() if m.endswith(".g2o") and not m.startswith("__MACOSX/")
            ]
            if len(members) != 1:
                raise ValueError(f"{name}: must hold exactly one .g2o file (found {members})")
            with z.open(members[0]) as raw:
                yield io.TextIOWrapper(raw, encoding="ascii")
    else:
        with open(name, encoding="ascii") as f:
            yield f


def read_g2o(source: str | os.PathLike[str] | IO[str]) -> PoseGraphLog:
    """Read a 2-D g2o pose graph, with CARMEN ``ROBOTLASER1`` scans if it has any.

    Parameters
    ----------
    source : str, path-like or text file object
        A ``.g2o`` text file, the same compressed with gzip (``.gz``) or a ``.zip``
        holding one ``.g2o`` file, or an open text stream.

    Returns
    -------
    PoseGraphLog

    Raises
    ------
    ValueError
        On a malformed line, with the file name and line number: wrong number of fields,
        a field that is not a (finite) number, a negative id, an edge to an unknown vertex
        or from a vertex to itself, an information matrix that is not positive definite,
        a duplicate vertex id, a scan before the first vertex or with a beam layout that
        differs from the first scan's, an unsupported record; also for a file that is
        not ASCII text or holds no vertex.

    References
    ----------
    g2o file format (Kümmerle, Grisetti, Strasdat, Konolige, Burgard 2011, "g2o: A
    general framework for graph optimization"); CARMEN log format (Montemerlo, Roy,
    Thrun 2003).
    """
    if hasattr(source, "read"):
        stream = cast(IO[str], source)  # any object with ``read`` is taken as a text stream
        return _parse(stream, str(getattr(stream, "name", "<stream>")))
    name = os.fspath(source)
    try:
        with _open_text(name) as f:
            return _parse(f, os.path.basename(name))
    except UnicodeDecodeError as exc:
        raise ValueError(f"{name}: not an ASCII g2o file ({exc.reason})") from exc
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{name}: cannot be read ({exc})") from exc


def load_killian() -> PoseGraphLog:
    """The MIT Killian Court log shipped with robotsense (see the module docstring).

    Returns
    -------
    PoseGraphLog
        3873 poses, 3872 odometry edges, 1115 loop closures and 3873 laser scans of 180
        beams; ``poses[0] = (1.96, 37.867, -2.01239)``.

    Raises
    ------
    ValueError
        If the shipped file is missing or damaged (its counts differ from the above).

    References
    ----------
    Data: MIT Killian Court, recorded by M. Bosse and J. Leonard (Bosse et al. 2004,
    "Simultaneous localization and map building in large-scale cyclic environments
    using the Atlas framework", IJRR 23(12)); this copy from the PyPI package
    ``rtb-data`` 2.0.0 (``rtbdata/data/killian.g2o.zip``, MIT licence), see
    ``robotsense/data/PROVENANCE.md``.
    """
    resource = resources.files("robotsense") / "data" / KILLIAN_FILE
    if not resource.is_file():
        raise ValueError(f"the data file {KILLIAN_FILE} is not installed with robotsense")
    with resources.as_file(resource) as path:
        log = read_g2o(path)
    got = (len(log), len(log.odometry_edges), len(log.loop_closures))
    want = (KILLIAN_POSES, KILLIAN_ODOMETRY_EDGES, KILLIAN_LOOP_CLOSURES)
    if got != want or log.scans is None or len(log.scans) != KILLIAN_POSES:
        raise ValueError(
            f"{KILLIAN_FILE} is damaged: (poses, odometry edges, loop closures) = {got}, "
            f"expected {want} and one scan per pose"
        )
    return log
