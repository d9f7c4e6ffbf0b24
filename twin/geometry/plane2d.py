"""Convex polygons in a plane, for the in-plane viewable regions of the viewpoint planner.

Polygons are (k, 2) float arrays of vertices in counter-clockwise order, or rings: lists of
(x, y) pairs of plain floats, for the functions that walk their vertices one by one. Polygons
here have about ten vertices, where numpy's per-call overhead costs twenty times the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Ring = list[Sequence[float]]


def plane_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal in-plane axes (u, v) with u x v = normal."""
    n = np.asarray(normal, dtype=float)
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    v = helper - (helper @ n) * n
    v /= np.linalg.norm(v)
    return np.stack([np.cross(v, n), v])


def sector_polygons(apexes: np.ndarray, directions: np.ndarray, half_angles: np.ndarray,
                    radius: float, arc_steps: int = 8) -> np.ndarray:
    """Circular sectors of `radius`, inscribed: (n, 2) apexes, (n,) directions and half-angles
    (rad) -> (n, arc_steps + 2, 2), the apex then the arc.

    Chords lie inside the disc, so any point of a polygon is within `radius` of its apex. The
    arc angles are spaced as np.linspace spaces them for each sector on its own, bit for bit.
    """
    half = np.asarray(half_angles, dtype=float)[:, None]
    delta = half - (-half)
    step = delta / arc_steps
    k = np.arange(arc_steps + 1.0)
    # linspace's way round a step that underflows to zero
    spread = np.where(step == 0, (k / arc_steps) * delta, k * step) + (-half)
    spread[:, -1] = half[:, 0]
    angles = np.asarray(directions, dtype=float)[:, None] + spread
    apexes = np.asarray(apexes, dtype=float)[:, None, :]
    arc = apexes + radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    return np.concatenate([apexes, arc], axis=1)


def clip(polygon: Ring, a: Sequence[float], b: Sequence[float]) -> Ring:
    """Keep the part of a convex ring left of the directed line a -> b."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    sides = [ex * (y - a[1]) - ey * (x - a[0]) for x, y in polygon]
    if min(sides) >= 0:  # wholly kept, as most edges of two overlapping sectors keep it
        return polygon
    out = []
    n = len(polygon)
    for i in range(n):
        j = (i + 1) % n
        sp, sq = sides[i], sides[j]
        if sp >= 0:
            out.append(polygon[i])
        if (sp >= 0) != (sq >= 0):
            f = sp / (sp - sq)
            (px, py), (qx, qy) = polygon[i], polygon[j]
            out.append((px + (qx - px) * f, py + (qy - py) * f))
    return out


def intersect(subject: Ring, convex: Ring) -> Ring:
    """Intersection of two convex CCW rings (Sutherland-Hodgman), empty when it has fewer than
    three vertices."""
    out = subject
    for a, b in zip(convex, convex[1:] + convex[:1], strict=True):
        out = clip(out, a, b)
        if len(out) < 3:
            return []
    return out


def area(polygon: Ring) -> float:
    """Signed area of a ring, positive when counter-clockwise."""
    total = 0.0
    for (x0, y0), (x1, y1) in zip(polygon, polygon[1:] + polygon[:1], strict=True):
        total += x0 * y1 - y0 * x1
    return 0.5 * total


def closest_point(polygon: Ring, target: np.ndarray) -> np.ndarray:
    """The point of convex CCW ring `polygon` nearest to `target`. (2,) -> (2,).

    The first nearest edge point wins on ties; an edge of zero length (clipping can repeat a
    vertex) offers its vertex.
    """
    tx, ty = (float(v) for v in target)
    edges = [(ax, ay, bx - ax, by - ay)
             for (ax, ay), (bx, by) in zip(polygon, polygon[1:] + polygon[:1], strict=True)]
    if all(ex * (ty - ay) - ey * (tx - ax) >= 0 for ax, ay, ex, ey in edges):
        return np.array([tx, ty])
    best, nearest = math.inf, (tx, ty)
    for ax, ay, ex, ey in edges:
        length2 = ex * ex + ey * ey
        t = min(max(((tx - ax) * ex + (ty - ay) * ey) / length2, 0.0), 1.0) if length2 else 0.0
        px, py = ax + t * ex, ay + t * ey
        dist = math.sqrt((px - tx) * (px - tx) + (py - ty) * (py - ty))
        if dist < best:
            best, nearest = dist, (px, py)
    return np.array(nearest)


def pad_polygons(polygons: list[Ring]) -> tuple[np.ndarray, np.ndarray]:
    """t rings of k_i vertices -> (t, max k_i, 2) and the (t,) counts k_i.

    Each is padded with copies of its first vertex, which only adds edges of zero length.
    """
    counts = [len(p) for p in polygons]
    widest = max(counts)
    padded = np.array([p + p[:1] * (widest - len(p)) for p in polygons])
    return padded, np.array(counts)


def vertex_means(padded: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Mean vertex of each padded polygon. (t, k, 2), (t,) -> (t, 2)."""
    real = np.arange(padded.shape[1]) < counts[:, None]
    return np.where(real[..., None], padded, 0.0).sum(axis=1) / counts[:, None]


def contains_strictly(padded: np.ndarray, points: np.ndarray, margin: float) -> np.ndarray:
    """Whether each point lies inside its convex CCW padded polygon with room to spare.

    (t, k, 2), (t, 2) -> (t,) bool: every edge of nonzero length has the point more than
    `margin` (a cross product, length squared) to its left.
    """
    edges = np.roll(padded, -1, axis=1) - padded
    rel = points[:, None, :] - padded
    cross = edges[..., 0] * rel[..., 1] - edges[..., 1] * rel[..., 0]
    degenerate = (edges == 0).all(axis=-1)
    return ((cross > margin) | degenerate).all(axis=1)
