"""The `embree` ray caster: Intel Embree through embreex (the library trimesh's ray_pyembree wraps).

embreex is called directly rather than through trimesh's intersector because only the direct call
returns Embree's own hit distance and face normal; trimesh recomputes both in numpy, which costs
more than the ray cast itself. Embree releases the GIL, so large batches are split over threads.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from twin.errors import InputError
from twin.hookspecs import hookimpl
from twin.laser.raycast import Scene, SceneRayCaster

# Below this many rays per thread, starting threads costs more than it saves.
_MIN_RAYS_PER_THREAD = 20_000


@dataclass(frozen=True)
class _EmbreeScene:
    scene: Any
    centre: np.ndarray
    face_body: np.ndarray
    face_normals: np.ndarray


@dataclass(frozen=True)
class EmbreeCaster(SceneRayCaster):
    """Embree BVH in single precision, relative to the scene centre.

    threads : how many threads share a batch of rays.
    """

    name: ClassVar[str] = "embree"
    summary: ClassVar[str] = "Intel Embree via embreex (the embree extra), multi-threaded"
    threads: int = 2

    def __post_init__(self) -> None:
        if self.threads < 1:
            raise ValueError(f"threads must be >= 1, got {self.threads}")

    def build(self, scene: Scene) -> _EmbreeScene:
        try:
            from embreex import rtcore_scene
            from embreex.mesh_construction import TriangleMesh
        except ImportError:
            raise InputError("the embree ray caster needs embreex: pip install .[embree] "
                             "(or choose --raycaster pybullet)", stage="laser",
                             component=self.name) from None
        vertices, faces, face_body = scene.merged
        embree = rtcore_scene.EmbreeScene()
        TriangleMesh(scene=embree, vertices=vertices.astype(np.float32),
                     indices=faces.astype(np.int32))
        # embreex builds the BVH on the first query: one ray builds it here, once, so threads
        # share a finished scene and a build can run ahead in a thread of its own.
        embree.run(np.zeros((1, 3), dtype=np.float32), np.array([[0, 0, 1]], dtype=np.float32))
        return _EmbreeScene(embree, scene.centre, face_body, scene.face_normals)

    def raw_inputs(self, origins: np.ndarray, directions: np.ndarray,
                   max_distance: float | np.ndarray) -> tuple[np.ndarray, ...]:
        """The float32 arrays Embree is called with (exposed for the benchmark's raw call)."""
        n = len(origins)
        # Shifted in double precision, then rounded once: no float64 temporary of the rays.
        o32 = np.empty((n, 3), dtype=np.float32)
        np.subtract(origins, self.backend.centre, out=o32, casting="same_kind")
        # Embree writes its hit distances into `far`: always a fresh array.
        far = np.empty(n, dtype=np.float32)
        far[:] = max_distance
        return o32, np.asarray(directions, dtype=np.float32), far

    def _run(self, origins: np.ndarray, directions: np.ndarray,
             max_distance: float | np.ndarray, **query: Any) -> list[Any]:
        """Embree's answers for consecutive slices of the rays, one slice per thread."""
        scene = self.backend.scene
        o32, d32, far = self.raw_inputs(origins, directions, max_distance)
        n = len(o32)
        parts = max(1, min(self.threads, n // _MIN_RAYS_PER_THREAD))
        bounds = np.linspace(0, n, parts + 1).astype(int)

        def run(i: int) -> Any:
            lo, hi = bounds[i], bounds[i + 1]
            return scene.run(o32[lo:hi], d32[lo:hi], dists=far[lo:hi], **query)

        if parts == 1:
            return [run(0)]
        with ThreadPoolExecutor(parts) as pool:
            return list(pool.map(run, range(parts)))

    def occluded(self, origins: np.ndarray, directions: np.ndarray,
                 max_distance: float | np.ndarray) -> np.ndarray:
        # Embree's occlusion query stops at any hit: about a quarter cheaper than the first hit.
        return np.concatenate(self._run(origins, directions, max_distance,
                                        query="OCCLUDED")) >= 0

    def _first_hits(self, origins: np.ndarray, directions: np.ndarray,
                    max_distance: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Face index (n,) int32, -1 on a miss, and hit distance (n,) float (inf on a miss)."""
        results = self._run(origins, directions, max_distance, output=1)
        join = (lambda key: results[0][key]) if len(results) == 1 else (
            lambda key: np.concatenate([r[key] for r in results]))
        prim = join("primID")
        distance = join("tfar").astype(float)
        distance[prim < 0] = np.inf
        return prim, distance

    def first_hits(self, origins: np.ndarray, directions: np.ndarray,
                   max_distance: float | np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, Callable[[Any], np.ndarray]]:
        backend = self.backend
        prim, distance = self._first_hits(origins, directions, max_distance)
        miss = prim < 0
        # Gathers over all rays (a miss reads the last face, then is reset) beat masked ones.
        body = backend.face_body[prim]
        body[miss] = -1

        def normals(index: Any) -> np.ndarray:
            face = prim[index]
            normal = backend.face_normals[face]
            normal *= -np.sign(np.einsum("ij,ij->i", normal, directions[index]))[:, None]
            normal[face < 0] = 0.0
            return normal

        return distance, body, normals

    def intersect(self, origins: np.ndarray, directions: np.ndarray,
                  max_distance: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        distance, body, normals = self.first_hits(origins, directions, max_distance)
        return distance, body, normals(slice(None))


@hookimpl
def twin_register_raycasters(registry) -> None:
    registry.add(EmbreeCaster)
