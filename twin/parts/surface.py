"""The surface a part presents to the scanner.

Sweep convention: the scanner sweeps along the part's +X axis. Viewpoint planes are the planes
x = const (normal +X), and a section is the curve such a plane cuts from the scanned faces,
ordered along +Y. Orient a part so its long direction is X (as built-in parts and the paper's
workpiece are) or place it with a rotation.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from functools import cached_property

import numpy as np

from ..errors import InputError, PlanningError
from ..geometry.curve import Curve, SubCurve

SWEEP_AXIS = np.array([1.0, 0.0, 0.0])
# Where an end section is too short, the section length is looked at on this many planes across
# the sweep, and the end found between the last too short and the first long enough one by
# bisection to this share of the sweep (2^-16: 3 um on a 200 mm part).
ROOM_GRID = 17
ROOM_TOL = 2.0**-16


class Surface(ABC):
    """A part's scanned faces, with exact evaluation where the part is parametric.

    name : the part's name.
    source : "builtin" or the file it came from.
    unit : the unit the part was given in ("mm" or "m"); geometry itself is always metres.
    faces : which of a file's faces are scanned, as `load_part` takes it ("up", "all", or
        face indices such as "0,3,5"), so that the same faces can be loaded again.
    """

    name: str
    source: str
    unit: str = "m"
    faces: str = "up"

    @property
    @abstractmethod
    def bounds(self) -> np.ndarray:
        """(2, 3) float: [min, max] corners of the scanned faces, m."""

    @abstractmethod
    def sweep_range(self) -> tuple[float, float]:
        """(x_start, x_end) between which viewpoint planes may stand, m."""

    @abstractmethod
    def section(self, x: float) -> Curve:
        """The curve cut by the plane at `x` (normal +X), ordered along +Y."""

    @abstractmethod
    def spine(self) -> Curve:
        """A curve across the sweep range (along +X): samplers place the planes on it."""

    @abstractmethod
    def distance(self, points: np.ndarray) -> np.ndarray:
        """points : (n, 3) float -> (n,) float unsigned distance to the scanned faces, m."""

    @abstractmethod
    def normals_at(self, points: np.ndarray) -> np.ndarray:
        """points : (n, 3) float -> (n, 3) float unit normals, towards the scanning side, at the
        closest points of the scanned faces (what a section's normals must equal there)."""

    @abstractmethod
    def to_mesh(self):  # -> trimesh.Trimesh
        """The part as a triangle mesh (a closed solid where the part is one), metres."""

    def mesh_arrays(self):  # -> anything with `vertices` and `faces`
        """to_mesh()'s vertices and faces for a caller that only reads them: a mesh part gives
        its own arrays, read-only, not a copy (to_mesh() is the caller's to change)."""
        return self.to_mesh()

    @cached_property
    def sha256(self) -> str:
        """Content hash of the geometry, for caching and for the plan's provenance."""
        mesh = self.to_mesh()
        return mesh_sha256(mesh.vertices, mesh.faces)


def mesh_sha256(vertices: np.ndarray, faces: np.ndarray) -> str:
    """The hash of a triangle mesh's vertices (as little-endian doubles) and faces (int64)."""
    import hashlib

    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
    return h.hexdigest()


def section_length(surface: Surface, x: float) -> float:
    """The arc length of the section at `x`, m (0 where the plane cuts nothing). Not its
    chord: a section in pieces (the cut next to a faceted cap's rim) spans gaps it has no
    points on."""
    try:
        return surface.section(x).length
    except PlanningError:
        return 0.0


def inset_to_length(length: Callable[[float], float], bad: float, good: float, want: float,
                    tol: float) -> float:
    """Bisect between `bad` (a plane whose section is shorter than `want`) and `good` (one at
    least that long) to within `tol`: the plane nearest `bad` found long enough, m. `length`
    gives the section length at a plane."""
    while abs(good - bad) > tol:
        middle = 0.5 * (bad + good)
        if length(middle) >= want:
            good = middle
        else:
            bad = middle
    return float(good)


def with_room(surface: Surface, min_length: float, need: str, hint: str) -> Surface:
    """`surface`, or the same surface whose sweep range ends where its sections are at least
    `min_length` long (docs/methods.md, "Where the sections stand").

    A round or pointed part's section at its extreme x is a point (a disc, a sphere, a square
    turned 45 deg): the points a sampler must put on it would coincide. Each end of the range
    moves in to the first plane whose section is long enough; the strip beyond is not sampled
    (the coverage stage reports it). A part whose end sections are long enough is returned as
    it is. `need` says what the length is for and `hint` what to do, in the error raised when no
    section has it.
    """
    lo, hi = surface.sweep_range()
    ends = [section_length(surface, x) for x in (lo, hi)]
    if min(ends) >= min_length:
        return surface
    xs = np.linspace(lo, hi, ROOM_GRID)  # its ends are lo and hi, cut already
    lengths = np.array([ends[0], *(section_length(surface, x) for x in xs[1:-1]), ends[1]])
    ok = np.flatnonzero(lengths >= min_length)
    if not len(ok):
        raise InputError(f"{surface.name}: no section is long enough for {need}: the longest "
                         f"of {ROOM_GRID} across the part is {lengths.max() * 1e3:.3g} mm; {hint}",
                         stage="part")

    def bisect(bad: float, good: float) -> float:
        return inset_to_length(lambda x: section_length(surface, x), bad, good, min_length,
                               ROOM_TOL * (hi - lo))

    start = xs[0] if ok[0] == 0 else bisect(xs[ok[0] - 1], xs[ok[0]])
    end = xs[-1] if ok[-1] == len(xs) - 1 else bisect(xs[ok[-1] + 1], xs[ok[-1]])
    return SweptBetween(surface, float(start), float(end))


class SweptBetween(Surface):
    """`surface` with its sweep range narrowed to [start, end]; everything else is its own."""

    def __init__(self, surface: Surface, start: float, end: float) -> None:
        self.inner, self._range = surface, (start, end)
        self.name, self.source, self.unit, self.faces = (surface.name, surface.source,
                                                         surface.unit, surface.faces)

    def __getattr__(self, name: str):
        # what a part kind has beyond the contract (a mesh's faces, a CAD part's patches)
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def bounds(self) -> np.ndarray:
        return self.inner.bounds

    def sweep_range(self) -> tuple[float, float]:
        return self._range

    def section(self, x: float) -> Curve:
        return self.inner.section(x)

    def spine(self) -> Curve:
        """The part's spine between the planes x = start and x = end (it runs along +X)."""
        spine = self.inner.spine()
        return SubCurve(spine, *(_param_at(spine, x) for x in self._range))

    def distance(self, points: np.ndarray) -> np.ndarray:
        return self.inner.distance(points)

    def normals_at(self, points: np.ndarray) -> np.ndarray:
        return self.inner.normals_at(points)

    def to_mesh(self):  # -> trimesh.Trimesh
        return self.inner.to_mesh()

    def mesh_arrays(self):  # -> anything with `vertices` and `faces`
        return self.inner.mesh_arrays()

    @property
    def sha256(self) -> str:
        return self.inner.sha256


def _param_at(curve: Curve, x: float) -> float:
    """The parameter where `curve`, running along +X, crosses the plane at `x` (0 or 1 where
    it starts beyond or ends before it), by bisection to the doubles' resolution."""
    ends = curve.points(np.array([0.0, 1.0]))[:, 0]
    if x <= ends[0] or x >= ends[1]:
        return 0.0 if x <= ends[0] else 1.0
    t0, t1 = 0.0, 1.0
    for _ in range(52):
        mid = 0.5 * (t0 + t1)
        t0, t1 = (mid, t1) if curve.points(np.array([mid]))[0, 0] < x else (t0, mid)
    return t1
