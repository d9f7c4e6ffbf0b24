"""The surface a part presents to the scanner.

Sweep convention: the scanner sweeps along the part's +X axis. Viewpoint planes are the planes
x = const (normal +X), and a section is the curve such a plane cuts from the scanned faces,
ordered along +Y. Orient a part so its long direction is X (as built-in parts and the paper's
workpiece are) or place it with a rotation.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import cached_property

import numpy as np

from ..geometry.curve import Curve

SWEEP_AXIS = np.array([1.0, 0.0, 0.0])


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
