"""The scene a ray caster sees, and the ray-caster base that binds one.

`twin.components.RayCaster` fixes the call (`cast(origins, directions, max_distance)`); where the
meshes come from is added here: `caster.with_scene(scene)` returns a copy of the caster bound to
`scene`, a set of triangle meshes each carrying the body id that `cast` reports for its hits.
Backends build their acceleration structure once, on the first cast.

Both built-in casters shift the scene to its centre before going to single precision, so a part
half a metre from the origin keeps sub-micrometre hit distances.
"""

from __future__ import annotations

import copy
from abc import abstractmethod
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from ..components import RayCaster
from ..errors import InputError, SimulationError


@dataclass(frozen=True, eq=False)
class SceneBody:
    """One rigid body of a scene.

    body : the id `cast` reports for hits on this body (>= 0).
    vertices : (k, 3) float, m, in the scene frame.
    faces : (f, 3) int, vertex indices.
    """

    body: int
    vertices: np.ndarray
    faces: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        vertices = np.ascontiguousarray(self.vertices, dtype=float)
        faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        if self.body < 0:
            raise InputError(f"scene body ids must be >= 0, got {self.body}", stage="laser")
        if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
            raise InputError(f"scene body {self.name or self.body}: vertices (k, 3) and faces "
                             "(f, 3) expected", stage="laser")
        if len(faces) == 0 or faces.min() < 0 or faces.max() >= len(vertices):
            raise InputError(f"scene body {self.name or self.body}: faces must index its "
                             "vertices and there must be at least one", stage="laser")
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "faces", faces)

    @classmethod
    def from_mesh(cls, body: int, mesh: Any, name: str = "") -> SceneBody:
        """A body from anything with `vertices` and `faces` (a trimesh.Trimesh)."""
        return cls(body=body, vertices=mesh.vertices, faces=mesh.faces, name=name)

    def transformed(self, T: np.ndarray) -> SceneBody:
        """The same body moved by the (4, 4) transform `T`."""
        return SceneBody(self.body, self.vertices @ T[:3, :3].T + T[:3, 3], self.faces, self.name)


@dataclass(frozen=True, eq=False)
class Scene:
    """Rigid bodies with distinct ids, in one frame."""

    bodies: tuple[SceneBody, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "bodies", tuple(self.bodies))
        ids = [b.body for b in self.bodies]
        if not ids or len(set(ids)) != len(ids):
            raise InputError(f"a scene needs at least one body and distinct body ids, got {ids}",
                             stage="laser")

    @classmethod
    def of(cls, bodies: Iterable[SceneBody]) -> Scene:
        return cls(tuple(bodies))

    @cached_property
    def centre(self) -> np.ndarray:
        """(3,) float: centre of the bounding box; backends work relative to it."""
        allv = np.concatenate([b.vertices for b in self.bodies])
        return 0.5 * (allv.min(axis=0) + allv.max(axis=0))

    @cached_property
    def merged(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(vertices (K, 3) relative to `centre`, faces (F, 3), body id of each face (F,))."""
        offsets = np.cumsum([0] + [len(b.vertices) for b in self.bodies])[:-1]
        vertices = np.concatenate([b.vertices for b in self.bodies]) - self.centre
        faces = np.concatenate([b.faces + o for b, o in zip(self.bodies, offsets, strict=True)])
        face_body = np.concatenate([np.full(len(b.faces), b.body) for b in self.bodies])
        return vertices, faces, face_body

    @cached_property
    def face_normals(self) -> np.ndarray:
        """(F, 3) float: unit normals of the merged faces, by their winding (zero if degenerate)."""
        vertices, faces, _ = self.merged
        tri = vertices[faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)

    @cached_property
    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(centre (3,), radius): a sphere holding every vertex, m."""
        allv = np.concatenate([b.vertices for b in self.bodies])
        return self.centre, float(np.linalg.norm(allv - self.centre, axis=1).max())


@dataclass(frozen=True)
class SceneRayCaster(RayCaster):
    """A ray caster over a `Scene` (what both built-in casters are).

    Subclasses implement `build` (the backend's acceleration structure, made once on first use)
    and `intersect`; `cast` is the interface's reduced form of `intersect`.
    thread_safe : whether several threads may cast at once once the backend is built.
    """

    thread_safe: ClassVar[bool] = True

    def with_scene(self, scene: Scene) -> SceneRayCaster:
        """A copy of this caster (same parameters) bound to `scene`."""
        bound = copy.copy(self)
        bound.__dict__.pop("backend", None)  # built for another scene
        object.__setattr__(bound, "_scene", scene)
        return bound

    @abstractmethod
    def build(self, scene: Scene) -> Any:
        """The backend object for `scene`."""

    @cached_property
    def backend(self) -> Any:
        built = self.build(self.scene)
        # The merged arrays are a build's input, not its backend's (embree takes float32
        # copies): 36 MB at a million faces not held through the scan. A later reader merges
        # them again.
        self.scene.__dict__.pop("merged", None)
        return built

    @property
    def scene(self) -> Scene:
        try:
            return self.__dict__["_scene"]
        except KeyError:
            raise SimulationError("the ray caster has no scene: call with_scene(scene) first",
                                  stage="laser", component=self.name) from None

    def cast(self, origins: np.ndarray, directions: np.ndarray,
             max_distance: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # Through first_hits: a caster that can leave the normals out then does so here too.
        distance, body, _ = self.first_hits(origins, directions, max_distance)
        return distance, body

    def first_hits(self, origins: np.ndarray, directions: np.ndarray,
                   max_distance: float | np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, Callable[[np.ndarray], np.ndarray]]:
        """`intersect` with the normals on demand: distance (n,), body (n,) and a function
        giving, for indices (k,) of some of the rays, their normals (k, 3) as `intersect` would.
        A caller needing the normals of a few of many rays saves the rest."""
        distance, body, normal = self.intersect(origins, directions, max_distance)
        return distance, body, normal.__getitem__

    def occluded(self, origins: np.ndarray, directions: np.ndarray,
                 max_distance: float | np.ndarray) -> np.ndarray:
        """(n,) bool: something lies on the ray within max_distance (any hit, not the first)."""
        return self.cast(origins, directions, max_distance)[1] >= 0

    @abstractmethod
    def intersect(self, origins: np.ndarray, directions: np.ndarray,
                  max_distance: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """First hits of the rays.

        origins : (n, 3) float, m; directions : (n, 3) float, unit.
        max_distance : float or (n,) float, m: hits farther away are misses.
        Returns distance (n,) float (inf on a miss), body (n,) int (-1 on a miss) and the unit
        normal of the hit face (n, 3) float, turned towards the ray origin (zeros on a miss).
        """


def facing(normals: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Unit face normals (n, 3) turned against the rays (n, 3), whatever the mesh winding."""
    norm = np.linalg.norm(normals, axis=1, keepdims=True)
    unit = np.divide(normals, norm, out=np.zeros_like(normals), where=norm > 0)
    flip = np.einsum("ij,ij->i", unit, directions) > 0
    unit[flip] *= -1.0
    return unit
