"""Sampler `geodesic`: the paper's GD baseline, a reading of Chen et al., Sensors 2023, 23(6), 3224
("An Adaptive Hybrid Sampling Method for Free-Form Surfaces Based on Geodesic Distance").

What the abstract says (docs/methods.md §3.4): the free-form surface is divided into segments; the
sum of the geodesic distances of each segment is its global fluctuation index; the number and
location of the points in each segment are distributed from that index, in place of curvature.
The full algorithm was not available here. This reading fills the rest, each choice a parameter:

- Segments (segments): the part's footprint is cut into equal pieces, as a CMM plan cuts a NURBS
  surface's parameter domain: the sweep range into `segments` equal slabs of X, and each section
  into `segments` pieces of equal extent in Y. Planes are allocated to slabs and points to
  pieces, so the method fits the line-laser layout (points on viewpoint planes) that every
  sampler here must produce; Chen et al.'s CMM points were not arranged on planes, which is why
  the paper's GD path took four times as long (Table 1). Here that shows only in where the
  planes and points go.
- Pre-samples: each segment is pre-sampled at SUB + 1 points of equal footprint step (the
  segment's ends included): along the sweep, on `lines` curves joining the points of equal
  normalised arc length of SUB sections per slab; along a section, on the section itself.
- Geodesic distances: the true shortest path on the part's surface between each two consecutive
  pre-samples, on the part's triangle mesh (`Surface.to_mesh()`, one code path for B-spline, CAD
  and mesh parts) with the pre-samples inserted as vertices, by potpourri3d's edge-flip solver
  (FlipOut: Sharp & Crane, "You Can Find Geodesic Paths in Triangle Meshes by Just Flipping
  Edges", ACM TOG 39(6), 2020), which shortens the mesh's shortest edge path into an exact
  polyhedral geodesic. The mesh of a built-in part lies within ~0.01 mm of the exact surface.
- index: the fluctuation index of a segment. "sum" (default, the abstract taken literally): the
  sum of its geodesic distances, i.e. the length of the surface over the segment, summed over
  the lines. Over segments of equal footprint it is the segment's footprint where the surface is
  flat and level and grows as the surface slopes and undulates: a fluctuation index. "excess"
  (this reading's own, not the abstract's): that length minus the straight distance between
  the segment's ends, zero on a straight segment, so it weighs bending rather than slope.
- uniform_share: the "hybrid": this share of the points is spread evenly over the footprint
  (the plain CMM grid), the rest in proportion to the index. Within a segment points are evenly
  spaced by geodesic length. A surface with no fluctuation at all gets the even spread. With
  "sum" the result lies between equal footprint and equal arc length at segment resolution:
  the index is a length, and the abstract names nothing that would make it favour curvature.
  Measured at 11 x 41 on the built-in parts (bench.bench_sampling): "sum" gives 0.90-1.14x equal
  arc length's reconstruction errors, "excess" 0.06-0.73x; the default stays the abstract's.
- The budget: the n points are the n equally spaced quantiles of the cumulative allocation
  (both ends included), so the count is exact and every segment gets its share to within one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from twin.components import Sampler
from twin.errors import InputError, PlanningError
from twin.hookspecs import hookimpl
from twin.model import ScannerSpec, Section
from twin_plugins.samplers.chord_height import DenseCurve

# trimesh (networkx, scipy) and twin.parts.surface (scipy.interpolate) are imported where the
# sampler runs: loading the plugins must not import them.
if TYPE_CHECKING:
    import trimesh

    from twin.geometry.curve import Curve
    from twin.parts.surface import Surface

INDICES = ("sum", "excess")
SUB = 6
"""Pre-sampled steps per segment: the resolution of the geodesic lengths and of the placement."""
INSET = 1e-6
"""Least barycentric weight of an inserted vertex: a point on an edge or at a vertex is moved this
far into its face (~4 nm on a 4 mm face) so that no inserted triangle is degenerate."""


def segment_bounds(count: int, segments: int) -> np.ndarray:
    """(segments + 1,) grid indices cutting `count` grid points into equal runs."""
    return np.unique(np.round(np.linspace(0, count - 1, segments + 1)).astype(int))


def fluctuation(lines: np.ndarray, steps: np.ndarray, bounds: np.ndarray,
                index: str) -> np.ndarray:
    """Fluctuation index of each segment, m.

    lines : (L, G, 3) pre-samples on L lines sharing a grid of G; steps : (L, G - 1) geodesic
    distances between consecutive pre-samples; bounds : (K + 1,) grid indices of the segment
    ends. Returns (K,) float.
    """
    walked = np.concatenate([np.zeros((len(steps), 1)), np.cumsum(steps, axis=1)], axis=1)
    length = walked[:, bounds[1:]] - walked[:, bounds[:-1]]
    if index == "sum":
        return length.sum(axis=0)
    chord = np.linalg.norm(lines[:, bounds[1:]] - lines[:, bounds[:-1]], axis=2)
    return np.maximum(length - chord, 0.0).sum(axis=0)


def allocation(lines: np.ndarray, steps: np.ndarray, bounds: np.ndarray, index: str,
               uniform_share: float) -> np.ndarray:
    """(K,) share of the samples each segment gets (sums to 1); shapes as in `fluctuation`."""
    uniform = np.diff(bounds) / bounds[-1]
    fluct = fluctuation(lines, steps, bounds, index)
    if not fluct.sum() > 1e-15 * steps.sum():
        return uniform
    return uniform_share * uniform + (1.0 - uniform_share) * fluct / fluct.sum()


def place(lines: np.ndarray, steps: np.ndarray, grid: np.ndarray, segments: int, n: int,
          index: str, uniform_share: float) -> np.ndarray:
    """(n,) increasing grid parameters of n samples allocated from the fluctuation index.

    lines : (L, G, 3) pre-samples over the parameter grid `grid` (G,); steps : (L, G - 1)
    geodesic distances between consecutive pre-samples.
    """
    bounds = segment_bounds(len(grid), segments)
    share = allocation(lines, steps, bounds, index, uniform_share)
    walked = np.concatenate([[0.0], np.cumsum(steps.mean(axis=0))])
    # the cumulative allocation rises linearly in geodesic length within each segment
    weight = np.interp(walked, walked[bounds], np.concatenate([[0.0], np.cumsum(share)]))
    return np.interp(np.linspace(0.0, weight[-1], n), weight, grid)


@lru_cache(maxsize=4)
def part_mesh(surface: Surface) -> trimesh.Trimesh:
    """The part's mesh, kept per surface (surfaces are not modified once built) so its spatial
    index is built once for all the sampler's runs on the part."""
    from twin.parts.mesh import clean_mesh

    return clean_mesh(surface.to_mesh(), f"part '{surface.name}'")


def embed(mesh: trimesh.Trimesh, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mesh with `points` (n, 3) inserted as vertices, each projected onto its closest face.

    Returns vertices (V + n, 3), faces (F + 2n, 3) int and the vertex index (n,) of each point.
    Each face holding a point is split into three around it; points that share a face are
    inserted in later rounds, each into the one of the three new faces that holds it.
    """
    import trimesh

    from twin.parts.mesh import closest_faces

    closest, _, face = closest_faces(mesh).query(points)
    vertices = np.concatenate([mesh.vertices, closest])
    faces = np.asarray(mesh.faces, dtype=np.int64)
    index = len(mesh.vertices) + np.arange(len(points))
    pending = np.arange(len(points))
    while len(pending):
        _, first = np.unique(face[pending], return_index=True)
        now, later = pending[first], np.delete(pending, first)
        corners = vertices[faces[face[now]]]
        bary = np.maximum(trimesh.triangles.points_to_barycentric(corners, vertices[index[now]]),
                          INSET)
        bary /= bary.sum(axis=1, keepdims=True)
        vertices[index[now]] = np.einsum("nk,nkj->nj", bary, corners)
        a, b, c = faces[face[now]].T
        children = np.stack([face[now], len(faces) + np.arange(len(now)),
                             len(faces) + len(now) + np.arange(len(now))], axis=1)
        faces = np.concatenate([faces, np.stack([b, c, index[now]], axis=1),
                                np.stack([c, a, index[now]], axis=1)])
        faces[face[now]] = np.stack([a, b, index[now]], axis=1)
        if len(later):
            split = np.full(len(faces), -1)
            split[face[now]] = np.arange(len(now))
            moved = later[split[face[later]] >= 0]
            options = children[split[face[moved]]]
            tri = vertices[faces[options]]
            inside = trimesh.triangles.points_to_barycentric(
                tri.reshape(-1, 3, 3), np.repeat(vertices[index[moved]], 3, axis=0))
            best = inside.reshape(-1, 3, 3).min(axis=2).argmax(axis=1)
            face[moved] = options[np.arange(len(moved)), best]
        pending = later
    return vertices, faces, index


def surface_steps(mesh: trimesh.Trimesh, lines: np.ndarray) -> np.ndarray:
    """(L, G - 1) geodesic distances on the mesh between consecutive points of each line, m.

    lines : (L, G, 3) points on (or within a hair of) the mesh's surface.
    """
    from twin.parallel import isolated
    from twin.parts.mesh import separate_points

    # Equal points are one vertex (a path from a vertex to itself is not asked for): the
    # solver is given no zero-area face, no NaN, nothing it could die of.
    points = lines.reshape(-1, 3)
    _, first, inverse = np.unique(points, axis=0, return_index=True, return_inverse=True)
    kept = np.argsort(first)  # the distinct points in their given order
    rank = np.empty_like(kept)
    rank[kept] = np.arange(len(kept))
    distinct = points[first[kept]]
    vertices, faces, index = embed(separate_points(mesh, distinct), distinct)
    area = np.linalg.norm(np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]],
                                   vertices[faces[:, 2]] - vertices[faces[:, 0]]), axis=1)
    if not (np.all(np.isfinite(vertices)) and np.all(area > 0)):
        raise PlanningError("inserting the pre-samples into the part's mesh left degenerate "
                            "faces", stage="sampler", component=Geodesic.name)
    index = index[rank[inverse.ravel()]].reshape(lines.shape[:2])
    # potpourri3d is C++ that dies of SIGSEGV on inputs it cannot take: in a child, such a
    # death is an error naming this step, not the end of the command
    return isolated(lambda: _geodesic_lengths(vertices, faces, index),
                    f"sampler {Geodesic.name}: potpourri3d's edge-flip geodesic solver")


def _geodesic_lengths(vertices: np.ndarray, faces: np.ndarray, index: np.ndarray) -> np.ndarray:
    """(L, G - 1) lengths of the geodesics between consecutive vertices of each row of index
    (L, G)."""
    import potpourri3d as pp3d

    solver = pp3d.EdgeFlipGeodesicSolver(vertices, faces)
    steps = np.zeros((len(index), index.shape[1] - 1))
    # the solver answers one path per call: this loop is the library's interface
    for (row, col), a in np.ndenumerate(index[:, :-1]):
        b = index[row, col + 1]
        if a != b:
            path = solver.find_geodesic_path(int(a), int(b))
            steps[row, col] = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    return steps


def footprint_params(curve: Curve, count: int) -> np.ndarray:
    """(count,) parameters of `count` points of equal Y step along a section (ends included)."""
    dense = DenseCurve.of(curve)
    # the small arc term keeps the footprint increasing where a section runs straight up; a
    # step of Y beyond two arc steps is a gap between a section's pieces (no continuous step
    # is longer than its arc), which carries no points: it counts as two steps
    walked = np.concatenate([[0.0], np.cumsum(np.minimum(np.abs(np.diff(dense.points[:, 1])),
                                                         2.0 * dense.step)
                                              + 1e-9 * dense.step)])
    return np.interp(np.linspace(0.0, walked[-1], count), walked, dense.t)


@dataclass(frozen=True)
class Geodesic(Sampler):
    """GD baseline (Chen et al. 2023), read from its abstract; see the module docstring."""

    name: ClassVar[str] = "geodesic"
    summary: ClassVar[str] = "geodesic fluctuation index per segment allocates the points"
    default_sections: ClassVar[int] = 11
    default_points: ClassVar[int] = 41
    segments: int = 8
    lines: int = 9
    index: str = "sum"
    uniform_share: float = 0.5

    def __post_init__(self) -> None:
        problems = []
        if self.segments < 1:
            problems.append("segments must be >= 1")
        if self.lines < 1:
            problems.append("lines must be >= 1")
        if self.index not in INDICES:
            problems.append(f"index must be one of {', '.join(INDICES)}")
        if not (math.isfinite(self.uniform_share) and 0.0 < self.uniform_share <= 1.0):
            problems.append("uniform_share must lie in (0, 1] (0 would leave flat segments "
                            "empty and put points on top of each other)")
        if problems:
            raise InputError("; ".join(problems), stage="sampler", component=self.name)

    def _place(self, lines: np.ndarray, steps: np.ndarray, grid: np.ndarray,
               n: int) -> np.ndarray:
        if n == 1:
            return np.array([0.5 * (grid[0] + grid[-1])])
        return place(lines, steps, grid, self.segments, n, self.index, self.uniform_share)

    def plane_positions(self, surface: Surface, m: int) -> np.ndarray:
        """(m,) x of the viewpoint planes."""
        x0, x1 = surface.sweep_range()
        grid = np.linspace(x0, x1, self.segments * SUB + 1)
        sigma = np.linspace(0.0, 1.0, self.lines)
        across = []
        for x in grid:
            curve = surface.section(float(x))
            across.append(curve.points(curve.param_at_arc(sigma * curve.length)))
        lines = np.stack(across, axis=1)
        return self._place(lines, surface_steps(part_mesh(surface), lines), grid, m)

    def sample(self, surface: Surface, scanner: ScannerSpec,
               rng: np.random.Generator) -> tuple[Section, ...]:
        from twin.parts.surface import SWEEP_AXIS

        n = self.points or self.default_points
        xs = self.plane_positions(surface, self.sections or self.default_sections)
        curves = [surface.section(float(x)) for x in xs]
        grids = [footprint_params(curve, self.segments * SUB + 1) for curve in curves]
        pre = np.stack([curve.points(t) for curve, t in zip(curves, grids, strict=True)])
        # one mesh insertion and one solver for every section's pre-samples
        steps = surface_steps(part_mesh(surface), pre)
        sections = []
        for x, curve, grid, line, step in zip(xs, curves, grids, pre, steps, strict=True):
            t = self._place(line[None], step[None], grid, n)
            sections.append(Section(origin=[x, 0.0, 0.0], normal=SWEEP_AXIS,
                                    points=curve.points(t), normals=curve.normals(t)))
        return tuple(sections)


@hookimpl
def twin_register_samplers(registry) -> None:
    registry.add(Geodesic)
