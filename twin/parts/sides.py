"""A closed part's sides: its surface split into open pieces the samplers can take.

A section of a closed body is a closed loop, and a sampler takes a curve from one edge of the
surface to the other. With `--faces all` a closed mesh part is therefore scanned side by side
(docs/placement.md, "The sides of a closed part"):

- every face is given the nearest of these directions by its outward normal: up (+Z), down
  (-Z), or one of `SECTORS` horizontal directions, the first along the long side of the part's
  footprint (so a box's walls fall each into one sector, whatever its turn in the file). A
  face within `SIDE_CONE_DEG` of +Z faces up, within it of -Z down; the rest are walls;
- faces facing down cannot be seen by a scanner above the table: those in a connected piece
  touching the part's lowest level are the **seat** the part rests on, any others the
  **underside** (an overhang). Neither is scanned, and the plan says how much of the part
  they are;
- the faces of each direction fall into connected pieces; each piece is a **side**, planned
  on its own in a frame whose +Z is its area-weighted mean normal and whose X is the long side
  of its outline seen from there (twin.pipeline.sweep's rule), so that it is a height field
  the samplers, planners and paths take as they take any open part.

Nothing here is tuned to a shape: boxes, cylinders, rounded and turned parts split by the same
rule. A side none of whose faces faces its own +Z by at least `MIN_FACING` is refused rather
than planned wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import InputError, PlanningError
from .mesh import MeshSurface
from .surface import inset_to_length

SIDE_CONE_DEG = 45.0
SECTORS = 4
# A side's faces must face its frame's +Z by at least this (cosine): a height field with room.
MIN_FACING = math.cos(math.radians(80.0))
# A side's first and last viewpoint planes stand where its section is at least this long, m
# (or a tenth of its widest, if less): a side with a rounded outline (a cylinder's top) ends in
# a point, where a plane at the very end cuts a few micrometres, too short to hold distinct
# points. The sliver left beyond (35 um deep for 5 mm on a 90 mm radius) is within the
# coverage radius.
END_SECTION = 5e-3
# A face touches the lowest level within this share of the part's largest extent.
SEAT_LEVEL = 1e-6
UP, DOWN = -1, -2  # direction codes beside the sectors 0..SECTORS-1


@dataclass(frozen=True, eq=False)
class Side:
    """One side: its name, the faces of the whole mesh it holds (k,) int, its outward mean
    normal (3,) and its planning frame R (3, 3): p_part = R p_side, R[:, 2] the normal."""

    name: str
    faces: np.ndarray
    direction: np.ndarray
    R: np.ndarray
    area: float


@dataclass(frozen=True, eq=False)
class Unscanned:
    """Faces left out: `what` ("seat" or "underside"), their faces (k,) int and area, m^2."""

    what: str
    faces: np.ndarray
    area: float


@dataclass(frozen=True, eq=False)
class SideSplit:
    """A closed mesh's sides and the faces no side holds; `total_area`: the whole mesh's."""

    sides: tuple[Side, ...]
    unscanned: tuple[Unscanned, ...]
    total_area: float
    outward: np.ndarray  # (m, 3) the faces' outward unit normals
    inward: bool  # the mesh is wound facing in (its volume negative): each face turned

    @property
    def scanned(self) -> np.ndarray:
        """(m,) bool: the faces some side holds."""
        keep = np.zeros(len(self.outward), dtype=bool)
        for side in self.sides:
            keep[side.faces] = True
        return keep


def face_directions(normals: np.ndarray, first_deg: float) -> np.ndarray:
    """(m,) int per face of outward `normals` (m, 3): UP, DOWN or its wall sector
    0..SECTORS-1, the first centred on `first_deg` (module docstring)."""
    cone = math.cos(math.radians(SIDE_CONE_DEG))
    azimuth = np.arctan2(normals[:, 1], normals[:, 0]) - math.radians(first_deg)
    sector = np.rint(azimuth / (2 * math.pi / SECTORS)).astype(int) % SECTORS
    return np.where(normals[:, 2] > cone, UP, np.where(normals[:, 2] < -cone, DOWN, sector))


def _pieces(mesh, labels: np.ndarray) -> np.ndarray:
    """(m,) int: the connected piece of each face among the faces of its own label (faces
    joined by an edge)."""
    adjacent = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    same = adjacent[labels[adjacent[:, 0]] == labels[adjacent[:, 1]]]
    m = len(labels)
    graph = coo_matrix((np.ones(len(same)), (same[:, 0], same[:, 1])), shape=(m, m))
    return connected_components(graph, directed=False)[1]


def side_frame(vertices: np.ndarray, normals: np.ndarray, areas: np.ndarray) -> np.ndarray:
    """(3, 3) a side's planning frame R (p_part = R p_side): +Z its area-weighted mean normal,
    X the long side of its outline seen from there (twin.pipeline.sweep.long_axis_deg)."""
    from ..pipeline.sweep import level_rotation, long_axis_deg, rz

    n = (normals * areas[:, None]).sum(axis=0)
    n /= np.linalg.norm(n)
    L = level_rotation(n)
    return L.T @ rz(long_axis_deg(vertices @ L.T))


def _sector_name(sector: int, first_deg: float) -> str:
    angle = round((first_deg + sector * 360.0 / SECTORS + 180.0) % 360.0 - 180.0, 1) + 0.0
    axis = {0.0: "+X", 90.0: "+Y", -180.0: "-X", 180.0: "-X", -90.0: "-Y"}.get(angle)
    return f"side {axis}" if axis else f"side {angle:g} deg"


def split_sides(mesh) -> SideSplit:
    """The sides of closed trimesh `mesh` and its unscanned faces (module docstring)."""
    from ..pipeline.sweep import long_axis_deg

    # A consistent winding may face in (twin.parts.mesh.repair_winding keeps the file's).
    inward = bool(mesh.volume < 0)
    normals = mesh.face_normals * (-1.0 if inward else 1.0)
    first_deg = long_axis_deg(mesh.vertices)
    direction = face_directions(normals, first_deg)
    piece = _pieces(mesh, direction)
    areas = np.asarray(mesh.area_faces)
    tri_z = np.asarray(mesh.vertices)[mesh.faces][:, :, 2]
    bottom = float(tri_z.min())
    level = bottom + SEAT_LEVEL * float(np.max(mesh.extents))
    sides: list[Side] = []
    unscanned: dict[str, list[np.ndarray]] = {"seat": [], "underside": []}
    # Up first, then the walls by sector, each direction's pieces largest first.
    for code in (UP, *range(SECTORS), DOWN):
        mine = np.flatnonzero(direction == code)
        groups = [mine[piece[mine] == p] for p in np.unique(piece[mine])]
        groups.sort(key=lambda f: -float(areas[f].sum()))
        for k, faces in enumerate(groups):
            if code == DOWN:
                unscanned["seat" if tri_z[faces].min() <= level else "underside"].append(faces)
                continue
            name = "top" if code == UP else _sector_name(code, first_deg)
            if len(groups) > 1:
                name += f" #{k + 1}"
            verts = np.asarray(mesh.vertices)[np.unique(mesh.faces[faces])]
            R = side_frame(verts, normals[faces], areas[faces])
            facing = normals[faces] @ R[:, 2]
            if facing.min() < MIN_FACING:
                turn = math.degrees(math.acos(float(facing.min())))
                raise PlanningError(f"{name}: a face turns {turn:.0f} deg from the side's mean "
                                    "normal; it is not one side a scanner can sweep",
                                    stage="part")
            sides.append(Side(name, faces, R[:, 2].copy(), R, float(areas[faces].sum())))
    if not sides:
        raise PlanningError("the part has no face a scanner above the table can see",
                            stage="part")
    return SideSplit(tuple(sides),
                     tuple(Unscanned(what, np.sort(np.concatenate(f)),
                                     float(areas[np.concatenate(f)].sum()))
                           for what, f in unscanned.items() if f),
                     float(areas.sum()), normals, inward)


class SidedSurface(MeshSurface):
    """A closed mesh part scanned on every side but its seat (`faces="all"`): its scanned
    faces are those of its sides, wound outward; `split` says which side holds each."""

    def _scanned_faces(self, mesh, faces: str, up: np.ndarray | None
                       ) -> tuple[np.ndarray, np.ndarray]:
        # The sides are told apart by the table's +Z (the seat is the part's bottom): a plan
        # made levelled would scan another side as its top.
        if up is not None and not np.allclose(up, [0.0, 0.0, 1.0], rtol=0, atol=1e-9):
            raise InputError(f"{Path(self.source).name}: a closed part's sides are split about "
                             f"+Z, not the scanning side {np.round(up, 6).tolist()}; turn the "
                             "part in its file so that it lies on its seat", stage="part")
        self.split = split_sides(mesh)
        return self.split.scanned, np.full(len(mesh.faces), self.split.inward)

    def side_surface(self, side: Side) -> MeshSurface:
        """`side` alone as an open mesh part in its own frame (p_side = R^T p_part)."""
        import trimesh

        whole = self._whole
        faces = np.asarray(whole.faces)[side.faces]
        if self.split.inward:
            faces = faces[:, ::-1]
        used, renumber = np.unique(faces, return_inverse=True)
        mesh = trimesh.Trimesh(np.asarray(whole.vertices)[used] @ side.R,
                               renumber.reshape(-1, 3), process=False)
        # "all": every face of the side is scanned (each faces +Z, split_sides checked it)
        return SideSurface(mesh, name=f"{self.name} {side.name}", source=self.source,
                           unit=self.unit, faces="all")


class SideSurface(MeshSurface):
    """One side of a closed part in its own frame (an open mesh), its sweep range inset to
    where its sections are END_SECTION long."""

    @cached_property
    def _sweep(self) -> tuple[float, float]:
        lo, hi = MeshSurface._sweep.func(self)
        widest = max(self._length(x) for x in np.linspace(lo, hi, 9))
        want = min(END_SECTION, 0.1 * widest)
        return self._inset(lo, hi, want), self._inset(hi, lo, want)

    def _length(self, x: float) -> float:
        try:
            return self._slice(0, float(x), order_axis=1).length
        except PlanningError:  # a plane past the end cuts nothing
            return 0.0

    def _inset(self, end: float, other: float, want: float) -> float:
        """The plane nearest `end` towards `other` whose section is `want` long (bisection
        to a micrometre; the end itself when its section is long enough)."""
        if self._length(end) >= want:
            return end
        return inset_to_length(self._length, end, 0.5 * (end + other), want, 1e-6)
