"""Parts given as triangle meshes (STL, OBJ, PLY), read through trimesh.

Scanned faces. A closed solid has a bottom and side walls no scanner above it can see; with
`faces="up"` (the default) only faces whose unit normal has n_z > cos(75 deg) are scanned, i.e.
faces tilted at most 75 degrees from facing straight up (+Z, the scanner side). `faces="all"`
scans every face, each normal flipped to face +Z where it points down (an open sheet's winding is
arbitrary).

Sections are the plane x = const cut through the scanned faces (trimesh.intersections.mesh_plane),
chained into polylines along +Y. A `PolylineCurve` over them gives:
- points: on the polyline itself, so exactly on the mesh and on the plane; t is the polyline arc
  length over the total, so the speed |C'| is that length everywhere;
- normals: the vertex normals (area-weighted face normals) interpolated barycentrically at each
  polyline vertex, then linearly along the segment, which is the same barycentric interpolation
  inside the face the segment crosses;
- derivatives and curvature: from a least-squares cubic spline in arc length with a knot at every
  fourth polyline vertex (so a span always holds several points), which smooths the facet-scale
  kinks of the polyline; C' is the fit's unit tangent times the length, C'' its curvature vector
  times the length squared, so |C' x C''| / |C'|^3 is the fit's curvature.
A section that falls into several disjoint pieces (a hole, a steep face left out) is one curve
over the pieces in +Y order whose parameter runs over their lengths only: the gaps take no
parameter range, so no sampler can put a point in one.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np
from scipy.interpolate import make_lsq_spline
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..errors import InputError, PlanningError
from ..geometry.curve import Curve
from ..memory import return_large_frees
from .surface import Surface, mesh_sha256

UP_MAX_TILT_DEG = 75.0
MIN_SIZE, MAX_SIZE = 5e-3, 10.0  # m: largest extent a plausible part has
_UNIT_SCALE = {"mm": 1e-3, "m": 1.0}
_FIT_EVERY = 4  # polyline vertices per spline knot span


class PolylineCurve(Curve):
    """A curve over ordered polyline pieces with normals at their vertices.

    pieces : list of (m_k, 3) float vertex chains, m_k >= 2, in curve order.
    normals : list of (m_k, 3) float unit normals at those vertices.
    """

    def __init__(self, pieces: list[np.ndarray], normals: list[np.ndarray]) -> None:
        lengths = [np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
                   for p in pieces]
        offsets = np.cumsum([0.0] + [s[-1] for s in lengths])
        self._total = float(offsets[-1])
        if not self._total > 0:
            raise PlanningError("a mesh section has zero length", stage="part")
        self._starts = offsets[:-1]
        self._s = np.concatenate([s + o for s, o in zip(lengths, offsets, strict=False)])
        self._p = np.concatenate(pieces)
        self._n = np.concatenate(normals)
        self._fits = [_fit(s, p) for s, p in zip(lengths, pieces, strict=True)]

    def _arc(self, t: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(t, dtype=float), 0.0, 1.0) * self._total

    def points(self, t: np.ndarray) -> np.ndarray:
        s = self._arc(t)
        return np.stack([np.interp(s, self._s, self._p[:, k]) for k in range(3)], axis=1)

    def normals(self, t: np.ndarray) -> np.ndarray:
        s = self._arc(t)
        n = np.stack([np.interp(s, self._s, self._n[:, k]) for k in range(3)], axis=1)
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self._arc(t)
        piece = np.clip(np.searchsorted(self._starts, s, side="right") - 1, 0, len(self._fits) - 1)
        d1, d2 = np.empty((len(s), 3)), np.empty((len(s), 3))
        for k in np.unique(piece):
            at = piece == k
            r1, r2 = (f(s[at] - self._starts[k]) for f in self._fits[k])
            speed = np.linalg.norm(r1, axis=1, keepdims=True)
            tangent = r1 / speed
            # Curvature vector of the fit: the part of r'' normal to the tangent, over |r'|^2.
            kvec = (r2 - np.sum(r2 * tangent, axis=1, keepdims=True) * tangent) / speed**2
            d1[at] = self._total * tangent
            d2[at] = self._total**2 * kvec
        return d1, d2


def _fit(s: np.ndarray, p: np.ndarray):
    """(d/ds, d2/ds2) of a least-squares cubic in arc length through one polyline piece."""
    k = min(3, len(s) - 1)
    inner = s[_FIT_EVERY:-_FIT_EVERY:_FIT_EVERY] if len(s) > 2 * _FIT_EVERY else s[:0]
    knots = np.concatenate([[s[0]] * (k + 1), inner, [s[-1]] * (k + 1)])
    spline = make_lsq_spline(s, p, knots, k)
    if k < 2:
        # A straight piece: zero second derivative.
        return spline.derivative(1), lambda x: np.zeros((len(x), 3))
    return spline.derivative(1), spline.derivative(2)


Chain = tuple[np.ndarray, np.ndarray]  # (k, 3) vertices, (k - 1,) face of each segment


def chain_segments(lines: np.ndarray, faces: np.ndarray, axis: int, tol: float) -> list[Chain]:
    """lines : (m, 2, 3) float segments, faces : (m,) int their faces -> chains along `axis`.

    Endpoints closer than `tol` are one vertex. A closed loop is opened at its lowest vertex along
    `axis`. Each chain runs towards +axis; chains are sorted by their start.
    """
    ends = lines.reshape(-1, 3)
    pairs = cKDTree(ends).query_pairs(tol, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(ends), len(ends)))
    _, label = connected_components(graph, directed=False)
    where = np.zeros((label.max() + 1, 3))
    where[label] = ends
    # The distinct joins of two different vertices, each with the first segment's face, in
    # segment order.
    pair = np.sort(label.reshape(-1, 2), axis=1)
    real = np.flatnonzero(pair[:, 0] != pair[:, 1])
    first = np.sort(np.unique(pair[real, 0] * len(where) + pair[real, 1], return_index=True)[1])
    edges, edge_face = pair[real[first]], faces[real[first]]
    flat = edges.ravel()
    nodes = flat[np.sort(np.unique(flat, return_index=True)[1])]  # in order of first use
    degree = np.bincount(flat, minlength=len(where))
    # Chain ends (odd degree) first; what is left after them are loops.
    starts = nodes[np.lexsort((where[nodes, axis], degree[nodes] % 2 == 0))]
    walk = _walk_simple if len(edges) and degree.max() <= 2 else _walk_any
    chains = []
    for path, steps in walk(edges, starts):
        pts, fcs = where[path], edge_face[steps]
        if pts[-1, axis] < pts[0, axis]:
            pts, fcs = pts[::-1], fcs[::-1]
        chains.append((pts, fcs))
    return sorted(chains, key=lambda c: c[0][0, axis])


Walk = tuple[np.ndarray, np.ndarray]  # (k,) int vertices, (k - 1,) int joins between them


def _walk_any(edges: np.ndarray, starts: np.ndarray) -> list[Walk]:
    """The walks along the joins `edges` (e, 2) int from each of `starts` in turn while it has
    joins left, each step by the vertex's first join left in join order."""
    joins: list[list[int]] = [[] for _ in range(int(edges.max(initial=-1)) + 1)]
    for e, (a, b) in enumerate(edges.tolist()):
        joins[a].append(e)
        joins[b].append(e)
    ends_of = edges.tolist()
    used = [False] * len(edges)

    def next_join(node: int) -> int | None:
        return next((e for e in joins[node] if not used[e]), None)

    walks = []
    for start in starts.tolist():
        while (edge := next_join(start)) is not None:
            path, steps, node = [start], [], start
            while edge is not None:
                used[edge] = True
                steps.append(edge)
                a, b = ends_of[edge]
                node = a if b == node else b
                path.append(node)
                edge = next_join(node)
            walks.append((np.array(path), np.array(steps, dtype=int)))
    return walks


def _walk_simple(edges: np.ndarray, starts: np.ndarray) -> list[Walk]:
    """`_walk_any` where no vertex has more than two joins (every section of a manifold mesh
    but one through a saddle vertex): its lines and loops, each walked in C by a depth-first
    search from its first vertex among `starts`; a loop's closing join (its start's second) is
    left out of the search and stepped last."""
    from scipy.sparse.csgraph import depth_first_order

    size = int(edges.max()) + 1
    _, part = connected_components(
        coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(size, size)),
        directed=False)
    firsts = starts[np.sort(np.unique(part[starts], return_index=True)[1])]
    joined = np.bincount(edges.ravel(), minlength=size)
    closing = {}
    for start in firsts[joined[firsts] == 2].tolist():
        closing[start] = int(np.flatnonzero((edges == start).any(axis=1))[1])
    kept = np.setdiff1d(np.arange(len(edges)), list(closing.values()))
    graph = coo_matrix((np.ones(len(kept)), (edges[kept, 0], edges[kept, 1])),
                       shape=(size, size)).tocsr()
    a, b = edges[kept, 0], edges[kept, 1]
    walks = []
    for start in firsts.tolist():
        path, before = depth_first_order(graph, start, directed=False, return_predecessors=True)
        step_to = np.empty(size, dtype=int)
        into_b, into_a = before[b] == a, before[a] == b
        step_to[b[into_b]], step_to[a[into_a]] = kept[into_b], kept[into_a]
        steps = step_to[path[1:]]
        if start in closing:
            path, steps = np.append(path, start), np.append(steps, closing[start])
        walks.append((path, steps))
    return walks


def clip_chain(chain: Chain, axis: int, lo: float, hi: float) -> list[Chain]:
    """The parts of a chain with lo <= vertex[axis] <= hi, cut exactly at lo and hi."""
    pts, fcs = chain
    a, b = pts[:-1], pts[1:]
    ca, cb = a[:, axis], b[:, axis]
    inside = (ca >= lo) & (ca <= hi)
    flat = cb == ca
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lo, t_hi = (lo - ca) / (cb - ca), (hi - ca) / (cb - ca)
    t0 = np.clip(np.where(flat, np.where(inside, 0.0, 1.0), np.minimum(t_lo, t_hi)), 0.0, 1.0)
    t1 = np.clip(np.where(flat, np.where(inside, 1.0, 0.0), np.maximum(t_lo, t_hi)), 0.0, 1.0)
    pieces: list[tuple[list[np.ndarray], list[int]]] = []
    for i in np.flatnonzero(t1 > t0):
        p, q = a[i] + t0[i] * (b[i] - a[i]), a[i] + t1[i] * (b[i] - a[i])
        if pieces and np.array_equal(pieces[-1][0][-1], p):
            pieces[-1][0].append(q)
            pieces[-1][1].append(int(fcs[i]))
        else:
            pieces.append(([p, q], [int(fcs[i])]))
    return [(np.array(p), np.array(f, dtype=int)) for p, f in pieces]


@dataclass(frozen=True)
class MeshArrays:
    """A mesh's vertices (n, 3) float and faces (m, 3) int as plain arrays: all that
    trimesh.intersections.mesh_plane reads of a mesh given its vertices' distances."""

    vertices: np.ndarray
    faces: np.ndarray


class FaceSpans:
    """The faces of trimesh `mesh` ordered by their least coordinate along `axis`, to find the
    ones a plane across that axis may cut without testing every face."""

    def __init__(self, mesh: MeshArrays, axis: int) -> None:
        coord = mesh.vertices[:, axis][mesh.faces]
        lo, self._hi = coord.min(axis=1), coord.max(axis=1)
        self._order = np.argsort(lo, kind="stable")
        self._lo = lo[self._order]
        self._width = float(np.max(self._hi - lo)) if len(lo) else 0.0

    def across(self, value: float) -> np.ndarray:
        """(k,) int, ascending: every face with a vertex within trimesh's plane tolerance
        (tol.merge) of the plane at `value` or vertices on both sides of it."""
        from trimesh.constants import tol

        reach = tol.merge * 2  # beyond trimesh's own test, so no face at its margin is missed
        first, last = np.searchsorted(self._lo, [value - self._width - reach, value + reach],
                                      side="left")
        near = self._order[first:last]
        return np.sort(near[self._hi[near] >= value - reach])


class MeshSurface(Surface):
    """A triangle-mesh part; geometry in metres.

    mesh : trimesh.Trimesh, already in metres.
    faces : "up" or "all", which faces are scanned (module docstring).
    up : (3,) float, the scanning side's direction in the mesh's frame, +Z by default: a part
        planned levelled (twin.pipeline.sweep) is scanned from its levelled +Z, and its scanned
        faces must be the same ones in the file's frame.
    """

    @property
    def closed(self) -> bool:
        """Whether the whole mesh is a closed body (every edge shared by exactly two faces)."""
        return bool(self._whole.is_watertight)

    def __init__(self, mesh, *, name: str, source: str, unit: str = "m",
                 faces: str = "up", up: np.ndarray | None = None) -> None:
        import trimesh

        self.name, self.source, self.unit, self.faces = name, source, unit, faces
        self._whole = mesh
        keep, flip = self._scanned_faces(mesh, faces, up)
        tri = np.where(flip[keep][:, None], mesh.faces[keep][:, ::-1], mesh.faces[keep])
        # the used vertices in their order, as np.unique(tri) gives them, without its sort
        used = np.zeros(len(mesh.vertices), dtype=bool)
        used[tri] = True
        if keep.all() and not flip.any() and used.all():  # a sheet: one mesh, not two alike
            self.scanned = mesh
        else:
            renumber = np.cumsum(used) - 1
            self.scanned = trimesh.Trimesh(mesh.vertices[used], renumber[tri], process=False)
        # Plain arrays for the queries: trimesh re-hashes a mesh's whole arrays to check its
        # cache after any view of them is taken (tens of ms a section at 1 M faces).
        # (views, not copies: at 1 M faces the triangles alone are 72 MB)
        self._arrays = MeshArrays(*(a.view(np.ndarray) for a in (self.scanned.vertices,
                                                                 self.scanned.faces)))
        self._triangles = self.scanned.triangles.view(np.ndarray)
        area = self.scanned.area_faces[:, None] * self.scanned.face_normals
        # The area-weighted normals at each vertex summed face by face, corner 0 of every face
        # first, as np.add.at would, in one pass.
        at = self._arrays.faces.T.ravel()
        vn = np.stack([np.bincount(at, np.tile(area[:, k], 3), minlength=len(self._arrays.vertices))
                       for k in range(3)], axis=1)
        self._vertex_normals = vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-300)
        lo, hi = self.scanned.bounds
        self._tol = 1e-9 * max(float(np.max(hi - lo)), 1e-3)
        # how far a section may run back along Y before it folds (facets' rounding, not walls)
        self._fold_tol = 1e-5 * max(float(np.max(hi - lo)), 1e-3)
        # What the checks and the normals left in trimesh's caches and nothing reads again
        # (edges, triangles, cross products): 225 MB at 1 M faces, copied by every to_mesh.
        _drop_arrays(self.scanned, keep=("face_normals", "area_faces", "triangles"))
        if self.scanned is not self._whole:
            _drop_arrays(self._whole, keep=("face_normals",))

    def _scanned_faces(self, mesh, faces: str, up: np.ndarray | None
                       ) -> tuple[np.ndarray, np.ndarray]:
        """(keep, flip), (m,) bool each: the faces scanned, and those whose winding is turned
        so that their normal faces the scanning side (module docstring)."""
        facing = mesh.face_normals @ (np.array([0.0, 0.0, 1.0]) if up is None
                                      else np.asarray(up, float))
        if faces == "up":
            keep = facing > math.cos(math.radians(UP_MAX_TILT_DEG))
            if not keep.any():
                raise InputError(f"{Path(self.source).name}: no face faces the scanner (+Z) "
                                 f"within {UP_MAX_TILT_DEG:g} deg; turn the part or use --faces "
                                 "all", stage="part")
            return keep, np.zeros(len(keep), dtype=bool)
        return np.ones(len(facing), dtype=bool), facing < 0

    @classmethod
    def from_file(cls, path: str | Path, unit: str = "mm", faces: str = "up",
                  up: np.ndarray | None = None) -> MeshSurface:
        """Read an STL/OBJ/PLY file given in `unit` ("mm" or "m")."""
        path = Path(path)
        return cls(read_mesh(path, unit), name=path.stem, source=str(path), unit=unit,
                   faces=faces, up=up)

    @property
    def bounds(self) -> np.ndarray:
        return np.array(self.scanned.bounds)

    @cached_property
    def _sweep(self) -> tuple[float, float]:
        # A plane exactly on the first or last edge cuts nothing reliably: stand just inside.
        lo, hi = self.scanned.bounds[:, 0]
        inset = 1e-6 * float(np.max(self.scanned.extents))
        return float(lo + inset), float(hi - inset)

    def sweep_range(self) -> tuple[float, float]:
        return self._sweep

    @cached_property
    def _spans(self) -> tuple[FaceSpans, FaceSpans]:
        return FaceSpans(self._arrays, 0), FaceSpans(self._arrays, 1)

    def _slice(self, axis: int, value: float, order_axis: int) -> PolylineCurve:
        import trimesh

        normal = np.eye(3)[axis]
        # Only the faces spanning the plane, with the vertices' signed distances as trimesh
        # would compute them (the other coordinates times 0 add exactly nothing): the same
        # segments, in the same order, as the cut through every face, at the cost of those few.
        lines, face_index = trimesh.intersections.mesh_plane(
            self._arrays, plane_normal=normal, plane_origin=normal * value, return_faces=True,
            local_faces=self._spans[axis].across(value),
            cached_dots=self._arrays.vertices[:, axis] - value)
        chains = (chain_segments(np.asarray(lines), np.asarray(face_index), order_axis,
                                 self._tol) if len(lines) else [])
        if axis != 0:
            lo, hi = self.sweep_range()
            chains = [p for c in chains for p in clip_chain(c, 0, lo, hi)]
        if not chains:
            raise PlanningError(f"{self.name}: the plane {'xyz'[axis]} = {value:.6g} m cuts no "
                                "scanned face", stage="part")
        if axis == 0:
            self._check_height_field(chains, value)
        # A chain's vertices (k, 3) lie in the faces (k - 1,) of their segments, both ends of
        # a segment in its face: the last vertex takes the last segment's.
        return PolylineCurve([p for p, _ in chains],
                             [self._interpolated_normals(p, np.append(f, f[-1]))
                              for p, f in chains])

    def _check_height_field(self, chains: list[Chain], x: float) -> None:
        """A section must run forward along +Y (Surface.section): one that turns back has two
        layers of scanned faces over the same (x, y), which no sampler orders and no scanner
        from +Z sees both of. A vertical wall (y constant) is allowed; a fold is refused."""
        y = [c[0][:, 1] for c in chains]
        back = max([float(np.max(-np.diff(v), initial=0.0)) for v in y]
                   + [float(a[-1] - b[0]) for a, b in itertools.pairwise(y)])
        if back <= self._fold_tol:
            return
        why = ("; --faces all takes every face of a mesh that is not closed as one sheet: "
               "close the mesh (a closed part's sides are planned one by one) or use --faces "
               "up" if self.faces == "all" and not self.closed else
               "; turn the part (--part-pose / --up) so the faces to scan face +Z, or plan a "
               "file of those faces")
        raise InputError(f"{Path(self.source).name}: the section at x = {x * 1e3:.3f} mm turns "
                         f"back along Y by {back * 1e3:.3f} mm: its scanned faces overlap seen "
                         f"from the scanning side" + why, stage="part")

    def _interpolated_normals(self, points: np.ndarray, tri: np.ndarray) -> np.ndarray:
        """Vertex normals interpolated barycentrically at points (k, 3) in faces tri (k,)."""
        import trimesh

        bary = trimesh.triangles.points_to_barycentric(self._triangles[tri], points)
        n = np.einsum("nk,nkj->nj", bary, self._vertex_normals[self._arrays.faces[tri]])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def section(self, x: float) -> Curve:
        return self._slice(0, float(x), order_axis=1)

    def spine(self) -> Curve:
        """The cut by the plane y = the middle of the scanned faces' y range, along +X."""
        lo, hi = self.scanned.bounds[:, 1]
        return self._slice(1, 0.5 * float(lo + hi), order_axis=0)

    @cached_property
    def _closest(self) -> ClosestFaces:
        return ClosestFaces(self._arrays.vertices, self._arrays.faces, self._triangles)

    def distance(self, points: np.ndarray) -> np.ndarray:
        return self._closest.query(points)[1]

    def normals_at(self, points: np.ndarray) -> np.ndarray:
        """The sections' normals at the closest points: interpolated vertex normals are
        continuous across edges, so the face the query lands in does not matter."""
        foot, _, tri = self._closest.query(points)
        return self._interpolated_normals(foot, tri)

    def to_mesh(self):
        # with its face normals (a second to compute at a million faces), not the arrays the
        # sections and distances keep (the scanned faces' triangles may be cached on it)
        mesh = self._whole.copy(include_cache=False)
        mesh.face_normals = self._whole.face_normals.copy()
        return mesh

    def mesh_arrays(self) -> MeshArrays:
        # the whole mesh's own (36 MB at 1 M faces), as plain read-only views
        arrays = [a.view(np.ndarray) for a in (self._whole.vertices, self._whole.faces)]
        for a in arrays:
            a.flags.writeable = False
        return MeshArrays(*arrays)

    @cached_property
    def sha256(self) -> str:
        """Surface.sha256 of the mesh, without copying it first."""
        return mesh_sha256(self._whole.vertices, self._whole.faces)


def read_mesh(path: str | Path, unit: str = "mm"):  # -> trimesh.Trimesh
    """An STL/OBJ/PLY file given in `unit` ("mm" or "m") as the checked, merged and repaired
    trimesh mesh a MeshSurface is made of, metres (a cell's obstacle needs no more of it)."""
    import trimesh

    from .load import check_part_file

    path = Path(path)
    check_part_file(path)
    count = header_face_count(path)
    check_face_count(count, path.name)
    # A fine mesh's stages free arrays of tens of MB one after another: from here on they
    # go back to the system, not into a heap that only grows (1.08-1.13 -> 0.90 GiB at the
    # peak of a 1 M-face simulation).
    return_large_frees()
    try:
        mesh = (read_binary_stl(path, count)
                if path.suffix.lower() == ".stl" and count is not None
                else trimesh.load(path, force="mesh", process=False))
    except Exception as exc:  # trimesh raises many kinds on a bad file
        raise InputError(f"{path.name}: cannot read the mesh ({exc})", stage="part") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{path.name}: the file holds no triangle faces", stage="part")
    check_face_count(len(mesh.faces), path.name)
    if mesh.vertices.ndim != 2 or mesh.vertices.shape[1] != 3 or mesh.faces.shape[1:] != (3,):
        raise InputError(f"{path.name}: vertices need 3 coordinates and faces 3 vertices "
                         f"(read {mesh.vertices.shape} and {mesh.faces.shape})", stage="part")
    if not np.all(np.isfinite(mesh.vertices)):
        raise InputError(f"{path.name}: the mesh has NaN or infinite coordinates",
                         stage="part")
    if mesh.faces.min() < 0 or mesh.faces.max() >= len(mesh.vertices):
        raise InputError(f"{path.name}: a face refers to vertex {int(mesh.faces.max())} but "
                         f"the file has {len(mesh.vertices)} vertices", stage="part")
    # Before anything computes with the coordinates: 1e308 overflows their products.
    check_size(mesh.vertices, mesh.faces, unit, path.name)
    check_reach(mesh.vertices, unit, path.name)
    if path.suffix.lower() == ".stl":
        merge_vertices(mesh)
    else:  # trimesh's also keys on vertex normals and texture coordinates, which STL lacks
        mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    if len(mesh.faces) == 0:
        raise InputError(f"{path.name}: every face is degenerate (zero area)", stage="part")
    check_manifold(mesh, path.name)
    repair_winding(mesh, path.name)
    mesh.apply_scale(_UNIT_SCALE[unit])
    return mesh


def _drop_arrays(mesh, keep: tuple[str, ...]) -> None:
    """Delete the arrays trimesh cached on `mesh` but those named in `keep`; its cached flags
    (is_watertight, is_winding_consistent) stay."""
    cache = mesh._cache
    for key in list(cache.cache):
        if key not in keep and isinstance(cache.cache[key], np.ndarray):
            cache.delete(key)


class ClosestFaces:
    """Exact closest points on a triangle mesh through KD-trees, built in a second at a million
    faces (trimesh's r-tree took 25 s there).

    The nearest vertex bounds a query's distance to the mesh by R; a face holding a point within
    R of the query has its centroid within R plus its own radius (the farthest corner from the
    centroid). Faces are kept in trees by radius, in classes a factor of two apart, so a sliver
    fan's long faces widen the search of their own tree only.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray,
                 triangles: np.ndarray | None = None) -> None:
        """triangles : (m, 3, 3) vertices[faces], where the caller has them already."""
        self._triangles = np.asarray(vertices, dtype=float)[faces] if triangles is None \
            else triangles
        centre = self._triangles.mean(axis=1)
        # corner by corner, one (m, 3) difference at a time: at 1 M faces a (m, 3, 3) one is
        # 72 MB, a (m, 3) one 24, and this is built at the peak of a simulation (the deviation)
        radius = np.zeros(len(centre))
        for j in range(3):
            gap = self._triangles[:, j] - centre
            np.maximum(radius, np.linalg.norm(gap, axis=1), out=radius)
        del gap
        used = np.zeros(len(vertices), dtype=bool)
        used[faces] = True
        vertices = np.asarray(vertices, dtype=float)
        self._vertices = cKDTree(vertices if used.all() else vertices[used])
        largest = float(radius.max()) if len(radius) else 0.0
        with np.errstate(divide="ignore"):
            level = np.floor(np.log2(largest / radius)) if largest > 0 else np.zeros(len(radius))
        level = np.clip(np.nan_to_num(level, posinf=40.0), 0, 40).astype(int)
        self._classes = []
        for k in np.unique(level):
            members = np.flatnonzero(level == k)
            # one class (faces alike, as a fine tessellation's are): the centres, not a copy
            at = centre if len(members) == len(centre) else centre[members]
            self._classes.append((cKDTree(at), members, largest / 2.0**k))

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """points (n, 3) float -> the closest mesh point to each (n, 3), its distance (n,) and
        its face (n,) int (the lowest-numbered of equally near faces)."""
        import trimesh

        points = np.asarray(points, dtype=float).reshape(-1, 3)
        # a hair over the bound, so that a face exactly at it is not lost to rounding
        bound = self._vertices.query(points)[0] * (1 + 1e-9) + 1e-12
        found = []
        for tree, members, radius in self._classes:
            near = tree.query_ball_point(points, bound + radius)
            counts = np.fromiter(map(len, near), dtype=np.int64, count=len(near))
            if counts.sum():
                found.append((np.repeat(np.arange(len(points)), counts),
                              members[np.concatenate(near).astype(np.int64)]))
        owner = np.concatenate([o for o, _ in found])
        faces = np.concatenate([f for _, f in found])
        feet = trimesh.triangles.closest_point(self._triangles[faces], points[owner])
        gap = feet - points[owner]
        d2 = np.einsum("ij,ij->i", gap, gap)
        # Each point's candidates by distance, then face: its first is the nearest (every point
        # has one: a face at its nearest vertex).
        order = np.lexsort((faces, d2, owner))
        best = order[np.searchsorted(owner[order], np.arange(len(points)))]
        return feet[best], np.sqrt(d2[best]), faces[best]


def merge_vertices(mesh) -> None:
    """trimesh's Trimesh.merge_vertices() for a mesh without vertex normals or texture
    coordinates, in place: vertices equal at trimesh's merge tolerance (tol.merge) become one,
    numbered in the order of their first use.

    The same vertices and faces as trimesh's, ~5x faster at a million faces: its rows are
    grouped by a sort of 24-byte keys, these by one of 8-byte hashes, checked exact.
    """
    from trimesh.constants import tol
    from trimesh.util import decimal_to_digits

    if len(mesh.vertices) == 0 or len(mesh.faces) == 0:
        return
    referenced = np.zeros(len(mesh.vertices), dtype=bool)
    referenced[mesh.faces] = True
    where = np.flatnonzero(referenced)
    key = (np.asarray(mesh.vertices)[where] * 10.0 ** decimal_to_digits(tol.merge)).round()
    key = key.astype(np.int64)
    bits = key.view(np.uint64)
    hashed = _mix64(_mix64(_mix64(bits[:, 0]) ^ bits[:, 1]) ^ bits[:, 2])
    _, first, group = np.unique(hashed, return_index=True, return_inverse=True)
    if not np.array_equal(key[first[group]], key):  # two different vertices hashed alike
        _, first, group = np.unique(key, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    inverse = np.zeros(len(mesh.vertices), dtype=np.int64)
    inverse[where] = rank[group.ravel()]
    mesh.update_vertices(mask=where[first[order]], inverse=inverse)


def _mix64(x: np.ndarray) -> np.ndarray:
    """The finaliser of SplitMix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number
    generators", OOPSLA 2014; constants and shifts of Stafford's "Mix13", as in Vigna's
    splitmix64.c) on uint64 x: every input bit flips about half the output bits, so coordinates
    with many trailing zero bits still hash apart (a product alone keeps those zeros)."""
    with np.errstate(over="ignore"):
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def shared_edges(mesh) -> np.ndarray:
    """(k, 2) int, sorted: the edges of trimesh `mesh` that more than two faces share."""
    sorted_edges = np.asarray(mesh.edges_sorted, dtype=np.int64)
    # one integer per edge, ordered as the edges' rows are: a sort of 8-byte keys, not 16-byte rows
    size = max(len(mesh.vertices), 1)
    code, counts = np.unique(sorted_edges[:, 0] * size + sorted_edges[:, 1], return_counts=True)
    many = code[counts > 2]
    return np.stack([many // size, many % size], axis=1)


def check_manifold(mesh, what: str) -> None:
    """Refuse a mesh with an edge shared by more than two faces: its sections would branch."""
    shared = shared_edges(mesh)
    if len(shared):
        at = ", ".join(f"{c:.4g}" for c in mesh.vertices[shared[0, 0]])
        raise InputError(f"{what}: the mesh is not manifold: {len(shared)} edge(s) shared by "
                         f"more than two faces (one at {at} in the file's unit); repair it",
                         stage="part")


def repair_winding(mesh, what: str) -> None:
    """Make the faces' winding agree across shared edges where the file's does not (exporters
    flip triangles, and a flipped face's normal points into the part, so the section cutting it
    finds no scanned face there).

    A consistent winding, even one facing down, is the file's statement and kept. A repaired
    one has no orientation left to trust: a closed body is turned outward, an open sheet to
    face +Z, the scanning side, with most of its area.
    """
    import trimesh

    if mesh.is_winding_consistent:
        return
    trimesh.repair.fix_winding(mesh)
    if not mesh.is_winding_consistent:
        raise InputError(f"{what}: the faces' winding cannot be made consistent (a one-sided "
                         "surface such as a Moebius strip?); repair the mesh", stage="part")
    if mesh.is_watertight:
        trimesh.repair.fix_inversion(mesh, multibody=True)
    elif np.sum(mesh.area_faces * mesh.face_normals[:, 2]) < 0:
        mesh.invert()


def check_reach(vertices: np.ndarray, unit: str, what: str) -> None:
    """Refuse a mesh with a vertex further than MAX_SIZE from the part origin, as read in `unit`
    (its size checked first): the part frame is the file's frame, and the cell places that
    origin, not the part."""
    reach = float(np.max(np.abs(vertices))) * _UNIT_SCALE[unit]
    if reach <= MAX_SIZE:
        return
    raise InputError(f"{what}: a vertex lies {reach:.4g} m from the origin when read as {unit}, "
                     f"beyond the {MAX_SIZE:g} m a part may reach: move the part near its "
                     "origin in the CAD system", stage="part")


def check_size(vertices: np.ndarray, faces: np.ndarray, unit: str, what: str) -> None:
    """Refuse a mesh whose size as read in `unit` only makes sense in the other unit.

    The size is the part's robust extent (`robust_extent`), so that one stray triangle far off
    does not make a part in metres read as millimetres look plausible; the whole extent must
    not exceed MAX_SIZE either.
    """
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    # Halved before the difference, which overflows for coordinates near +-1e308; the rest
    # is Python float arithmetic, where an overflow is inf without a warning.
    scale = _UNIT_SCALE[unit]
    whole = float(np.max(hi / 2 - lo / 2)) * 2 * scale
    size = robust_extent(vertices, faces) * scale
    if MIN_SIZE <= size <= MAX_SIZE:
        if whole <= MAX_SIZE:
            return
        raise InputError(f"{what}: part is {_shown(size)} across when read as {unit}, but its "
                         f"outermost triangles reach {_shown(whole)} across, beyond the "
                         f"{MAX_SIZE:g} m a part may have: remove the stray triangles",
                         stage="part")
    stray = (f" (all but its outermost triangles, which reach {_shown(whole)})"
             if size < whole * (1 - 1e-9) else "")
    other = "m" if unit == "mm" else "mm"
    fits = MIN_SIZE <= size / scale * _UNIT_SCALE[other] <= MAX_SIZE
    hint = (f"is it in {'metres' if other == 'm' else 'millimetres'}? use --unit {other}" if fits
            else "check the file's unit and scale")
    raise InputError(f"{what}: part is {_shown(size)} across when read as {unit}{stray}: {hint}",
                     stage="part")


def _shown(size: float) -> str:
    return f"{size * 1e3:.4g} mm" if size < 1.0 else f"{size:.4g} m"


STRAY_SHARE = 1e-3
"""Share of the triangles at each end of an axis that `robust_extent` leaves out (at least one)."""


def robust_extent(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The largest extent along x, y or z of the mesh's triangles without the STRAY_SHARE (at
    least one, where there are three or more) reaching furthest out at each end: a stray
    triangle far off does not count, a part's own shape does (its outermost faces come many
    to a side, a box's two)."""
    corners = [vertices[faces[:, k]] for k in range(3)]
    # halved, as in check_size: the coordinates may be near +-1e308
    lo = np.minimum(np.minimum(corners[0], corners[1]), corners[2]) / 2
    hi = np.maximum(np.maximum(corners[0], corners[1]), corners[2]) / 2
    drop = min(max(1, int(STRAY_SHARE * len(faces))), (len(faces) - 1) // 2)
    low = np.partition(lo, drop, axis=0)[drop]
    high = -np.partition(-hi, drop, axis=0)[drop]
    return float(np.max(high - low)) * 2


def header_face_count(path: Path) -> int | None:
    """The triangle count a binary STL or a PLY file states before its data, None where the
    format states none (ASCII STL, OBJ: their file size bounds it)."""
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    suffix = path.suffix.lower()
    if suffix == ".stl" and len(head) >= 84:
        count = int.from_bytes(head[80:84], "little")
        # only a binary STL is exactly this long; the bytes of an ASCII one mean nothing here
        return count if path.stat().st_size == 84 + 50 * count else None
    if suffix == ".ply" and head.startswith(b"ply"):
        found = re.search(rb"^element\s+face\s+(\d+)", head.split(b"end_header")[0], re.M)
        return int(found.group(1)) if found else None
    return None


def read_binary_stl(path: Path, count: int):  # -> trimesh.Trimesh
    """The binary STL `path` of `count` triangles (its length checked: header_face_count) as
    trimesh reads it with process=False: three vertices per triangle in file order, as float64.
    The file's normals are not kept (trimesh's are recomputed from the vertices once they
    change, as they do when merged); read in one piece, at a third of trimesh's peak memory
    (its reader took 430 MB at 1 M triangles)."""
    import trimesh

    record = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
    data = np.fromfile(path, dtype=record, count=count, offset=84)
    vertices = data["vertices"].reshape(-1, 3).astype(np.float64)
    del data
    return trimesh.Trimesh(vertices, np.arange(3 * count, dtype=np.int64).reshape(-1, 3),
                           process=False)


def check_face_count(count: int | None, what: str) -> None:
    """Refuse a mesh of more triangles than the limit in force (twin.parts.load.PartLimits)."""
    from .load import part_limits

    limit = part_limits().max_faces
    if count is not None and count > limit:
        raise InputError(f"{what}: the mesh has {count:,} triangles, more than the {limit:,} a "
                         f"part may have; if it is meant, raise the limit with --max-faces "
                         f"{count}", stage="part")


def clean_mesh(mesh, what: str):
    """A copy of trimesh `mesh` fit for native mesh solvers (potpourri3d's geometry-central
    dies of SIGSEGV, it does not raise, on what it cannot take): duplicate vertices merged,
    zero-area and repeated faces dropped, unused vertices removed. Refused (PlanningError
    naming `what`) when a coordinate is not finite or an edge joins more than two faces."""
    import trimesh

    clean = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=float),
                            np.asarray(mesh.faces, dtype=np.int64), process=False)
    if not np.all(np.isfinite(clean.vertices)):
        raise PlanningError(f"{what}: the mesh has NaN or infinite coordinates", stage="part")
    merge_vertices(clean)
    clean.update_faces(clean.nondegenerate_faces() & clean.unique_faces())
    clean.remove_unreferenced_vertices()
    if len(clean.faces) == 0:
        raise PlanningError(f"{what}: every face of the mesh is degenerate", stage="part")
    shared = shared_edges(clean)
    if len(shared):
        raise PlanningError(f"{what}: the mesh is not manifold ({len(shared)} "
                            "edge(s) shared by more than two faces)", stage="part")
    return clean


@lru_cache(maxsize=2)
def closest_faces(mesh) -> ClosestFaces:
    """The closest-point index of trimesh `mesh`, kept while the mesh is unchanged (a
    Trimesh hashes by its content and compares by identity)."""
    return ClosestFaces(np.asarray(mesh.vertices), np.asarray(mesh.faces))


MAX_BISECTIONS = 64
"""Rounds of `separate_points`: two halve a crowded face, so points ~2e-10 of a face's size apart
are parted within them."""


def separate_points(mesh, points: np.ndarray):
    """Trimesh `mesh`, or a copy whose faces each hold at most one of `points` (n, 3), distinct
    points near the surface: crowded faces bisected on their longest edge until they do.

    A point inserted into a face holding another is inserted into a sliver of it, and so on:
    along a long straight edge (OpenCascade meshes one with a fan of slivers, a CAD box has
    two faces a side) the slivers' barycentric solves end in 0/0 and NaN vertices. Bisection
    splits both faces on an edge at its midpoint, so the mesh stays conforming and manifold,
    the surface is unchanged, and a face's angles stay bounded below (Rivara's longest-edge
    bisection); a mesh no face of which is crowded is returned itself.
    """
    import trimesh

    current = mesh
    face = closest_faces(mesh).query(points)[2]
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    for _ in range(MAX_BISECTIONS):
        crowded = np.flatnonzero(np.bincount(face, minlength=len(faces)) > 1)
        if not len(crowded):
            if current is not None:
                return current  # its closest-point index, built here, serves the caller's
            # The split faces were followed by barycentric weight; a point on an edge may be
            # closest to the face across it, and the caller's insertion goes by closest faces.
            current = trimesh.Trimesh(vertices, faces, process=False)
            face = closest_faces(current).query(points)[2]
            continue
        current = None
        corners = vertices[faces[face]]
        vertices, faces, half, edge = _bisect(vertices, faces, crowded)
        # A point in a face split on its edge k (corner k to k + 1) goes with the corner of
        # the two it is nearer in barycentric weight.
        split = np.flatnonzero(half[face] >= 0)
        k = edge[face[split]]
        weight = trimesh.triangles.points_to_barycentric(corners[split], points[split])
        rows = np.arange(len(split))
        over = weight[rows, (k + 1) % 3] > weight[rows, k]
        face[split[over]] = half[face[split[over]]]
    raise PlanningError(f"{len(points)} points on the mesh could not be separated into faces of "
                        f"their own in {MAX_BISECTIONS} bisections (two all but equal?)",
                        stage="part")


def _bisect(vertices: np.ndarray, faces: np.ndarray, crowded: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split the longest edge of each crowded face, with the other face on it, at its midpoint;
    a face is split once a round (an edge whose faces another split took waits a round).

    Returns the vertices and faces after, and for each face before: the index of its new half
    (-1: not split) and which of its edges was split (k: corner k to corner k + 1). A split face
    (p, q, r) on edge p-q keeps its index as (p, m, r); its new half is (m, q, r).
    """
    corners = vertices[faces[crowded]]
    length = np.linalg.norm(corners - np.roll(corners, -1, axis=1), axis=2)
    longest = length.argmax(axis=1)
    a = faces[crowded, longest]
    b = faces[crowded, (longest + 1) % 3]
    edges = np.unique(np.sort(np.stack([a, b], axis=1), axis=1), axis=0)
    order = np.argsort(-np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1),
                       kind="stable")
    on_edge: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for f, tri in enumerate(faces.tolist()):
        for k in range(3):
            u, v = tri[k], tri[(k + 1) % 3]
            on_edge.setdefault((min(u, v), max(u, v)), []).append((f, k))
    half = np.full(len(faces), -1)
    edge = np.zeros(len(faces), dtype=int)
    out = faces.copy()
    mids, halves = [], []
    for u, v in edges[order].tolist():
        sides = on_edge[(u, v)]
        if any(half[f] >= 0 for f, _ in sides):
            continue
        mid = len(vertices) + len(mids)
        mids.append(0.5 * (vertices[u] + vertices[v]))
        for f, k in sides:
            p, q, r = faces[f, k], faces[f, (k + 1) % 3], faces[f, (k + 2) % 3]
            out[f] = (p, mid, r)
            half[f], edge[f] = len(faces) + len(halves), k
            halves.append((mid, q, r))
    return (np.concatenate([vertices, np.array(mids)]),
            np.concatenate([out, np.array(halves, dtype=np.int64)]), half, edge)
