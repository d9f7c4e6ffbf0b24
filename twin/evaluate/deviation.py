"""Deviation of the scan from the CAD surface, measured as the paper did (docs/methods.md §9.2).

The paper's reference was a CMM measuring 5 lines along X and 5 along Y across the 500 x 250 mm
part (480.8 and 230.4 mm long: insets of 9.6 mm and 9.8 mm at the ends), 1634 points, and the
error was the Z difference between the scanner and the CMM at those points. Here:

- CMM points: `CmmLines` (counts, insets and the total point count configurable; defaults the
  paper's). Lines along X stand at evenly spaced y across the part (same insets), lines along Y at
  evenly spaced x; points are spread over the lines in proportion to their length.
- CAD Z at any (x, y): a vertical ray cast from above onto the reference mesh of the part (a fine
  tessellation of the CAD surface, within a few micrometres; `reference` caster), unless the
  caller knows it already (`cad_z`: the laser stage takes it from the face each laser ray hit).
- Scanned Z at a CMM point, `fit`:
  "nearest" (default): the captured point nearest in XY (within `radius`) gives the deviation
  z_p - z_CAD(x_p, y_p), the CAD Z at that point's own XY, so the slope between the two does not
  count. This compares raw scanner points, as the paper's figures imply: a 20 um noise gives
  the 0.020-0.023 mm standard deviation and ~0.07 mm maxima it reported.
  "mean": the mean of those deviations over every captured point within `radius`: a local height
  fit of the scanned surface, which averages the noise down.
- Whole cloud: the same Z difference for every captured point, plus the exact normal distance to
  the CAD surface (`Surface.distance`, signed like the Z difference) on a seeded subsample.

max_deviation is the largest |deviation|, std_deviation the standard deviation, both in mm.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from .maps import MM, TopView, column_bounds, raster_mean

if TYPE_CHECKING:
    from ..laser.raycast import SceneRayCaster
    from ..parts.surface import Surface

FITS = ("nearest", "mean")
DEFAULT_RADIUS = 1e-3
NORMAL_SAMPLE = 2000
CAST_BLOCK = 1 << 18  # rays cast at once by cad_heights: enough for every thread of a caster


@dataclass(frozen=True)
class CmmLines:
    """CMM-style measurement lines across the part (defaults: the paper's).

    along_x, along_y : number of lines running along X and along Y.
    inset_x, inset_y : distance from the part's edges in x and in y to the lines' ends, m.
    points : total number of points over all lines.
    """

    along_x: int = 5
    along_y: int = 5
    inset_x: float = 0.0096
    inset_y: float = 0.0098
    points: int = 1634

    def __post_init__(self) -> None:
        if self.along_x < 0 or self.along_y < 0 or self.along_x + self.along_y == 0:
            raise InputError("CMM lines: need at least one line", stage="evaluate")
        if self.inset_x < 0 or self.inset_y < 0:
            raise InputError("CMM lines: insets must be >= 0", stage="evaluate")
        if self.points < 2 * (self.along_x + self.along_y):
            raise InputError("CMM lines: too few points for the lines", stage="evaluate")

    def layout(self, bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """bounds : (2, 3) part bounds, m -> (xy (k, 2) float m, line index (k,) int).

        Lines 0 .. along_x - 1 run along X, the rest along Y.
        """
        (x0, y0), (x1, y1) = bounds[0, :2], bounds[1, :2]
        xa, xb, ya, yb = x0 + self.inset_x, x1 - self.inset_x, y0 + self.inset_y, y1 - self.inset_y
        if not (xb > xa and yb > ya):
            raise InputError("CMM lines: the insets leave no room on this part", stage="evaluate")
        lines = [((xa, y), (xb, y)) for y in _spread(ya, yb, self.along_x)]
        lines += [((x, ya), (x, yb)) for x in _spread(xa, xb, self.along_y)]
        lengths = np.array([np.hypot(b[0] - a[0], b[1] - a[1]) for a, b in lines])
        counts = np.maximum(np.round(self.points * lengths / lengths.sum()).astype(int), 2)
        counts[np.argmax(counts)] += self.points - counts.sum()
        xy = np.concatenate([np.linspace(a, b, k) for (a, b), k in zip(lines, counts,
                                                                         strict=True)])
        return xy, np.repeat(np.arange(len(lines)), counts)


def _spread(lo: float, hi: float, n: int) -> np.ndarray:
    return np.linspace(lo, hi, n) if n > 1 else np.array([0.5 * (lo + hi)])[:n]


def cad_heights(reference: SceneRayCaster, xy: np.ndarray, body: int | None = None
                ) -> np.ndarray:
    """CAD Z at (k, 2) XY positions, m: the top of the reference mesh (NaN off the part).

    body : the part's body id where the reference scene holds other bodies too (a table).
    """
    centre, radius = reference.scene.bounding_sphere
    top = centre[2] + radius + 0.01
    heights = np.empty(len(xy))
    # In blocks: a mesh part's whole cloud is cast (a million rays), and the caster's arrays of
    # them came at the peak of its simulation; each ray's hit is its own.
    for first in range(0, len(xy), CAST_BLOCK):
        at = xy[first:first + CAST_BLOCK]
        origins = np.column_stack([at, np.full(len(at), top)])
        down = np.broadcast_to([0.0, 0.0, -1.0], (len(at), 3))  # one direction: no copy
        distance, hit = reference.cast(origins, down, 2 * radius + 0.02)
        on_part = hit >= 0 if body is None else hit == body
        heights[first:first + len(at)] = np.where(on_part, top - distance, np.nan)
    return heights


def _near_cells(points_xy: np.ndarray, xy: np.ndarray, radius: float) -> np.ndarray:
    """Indices of the points (n, 2) in the grid cells (edge `radius`) around the CMM points
    (k, 2): every point within `radius` of a CMM point is among them, and the search tree over
    them is a few percent of the cloud's."""
    if len(points_xy) == 0:
        return np.zeros(0, dtype=int)
    lo, hi = column_bounds(points_xy, xy)
    lo = lo - 2 * radius
    span = int(np.ceil((hi[1] - lo[1]) / radius)) + 3

    def cells(at: np.ndarray, j: int) -> np.ndarray:
        # in place: the cloud's columns are a million points, and this runs at the peak of
        # a large part's simulation
        index = at[:, j] - lo[j]
        index /= radius
        np.floor(index, out=index)
        return index.astype(np.int64)

    def numbers(at: np.ndarray) -> np.ndarray:
        number = cells(at, 0)
        number *= span
        number += cells(at, 1)
        return number

    cmm = np.column_stack([cells(xy, 0), cells(xy, 1)])
    around = np.concatenate([cmm + np.array([i, j]) for i in (-1, 0, 1) for j in (-1, 0, 1)])
    near = np.unique(around[:, 0] * span + around[:, 1])
    # a look-up table over the few cells' range, not a sort of the whole cloud's numbers
    return np.flatnonzero(np.isin(numbers(points_xy), near, kind="table"))


def stats_mm(deviation: np.ndarray) -> dict[str, Any]:
    """Statistics of deviations (m) for the report, in mm (NaN entries ignored)."""
    d = deviation[np.isfinite(deviation)]
    if len(d) == 0:
        return {"n": 0, "max_deviation_mm": None, "std_deviation_mm": None,
                "mean_deviation_mm": None, "rms_deviation_mm": None}
    return {"n": len(d), "max_deviation_mm": round(float(np.abs(d).max()) / MM, 4),
            "std_deviation_mm": round(float(d.std()) / MM, 4),
            "mean_deviation_mm": round(float(d.mean()) / MM, 4),
            "rms_deviation_mm": round(float(np.sqrt(np.mean(d * d))) / MM, 4)}


@dataclass(frozen=True, eq=False)
class Deviation:
    """Deviations of a cloud from the CAD surface.

    cmm_xy : (k, 2) float, the CMM points, m; cmm_line : (k,) int; cmm : (k,) float, the
        deviation at each CMM point, m (NaN where no captured point lies within the radius).
    cloud : (n,) float, Z deviation of every captured point, m.
    normal : (s,) float, signed normal distance of a subsample of the points, m.
    """

    cmm_xy: np.ndarray
    cmm_line: np.ndarray
    cmm: np.ndarray
    cloud: np.ndarray
    normal: np.ndarray
    fit: str
    radius: float

    def to_report(self) -> dict[str, Any]:
        at_lines = stats_mm(self.cmm)
        return {"max_deviation_mm": at_lines["max_deviation_mm"],
                "std_deviation_mm": at_lines["std_deviation_mm"],
                "deviation_cmm_lines": {**at_lines, "points": len(self.cmm),
                                        "missing": int(np.count_nonzero(np.isnan(self.cmm))),
                                        "fit": self.fit, "radius_mm": self.radius / MM},
                "deviation_cloud": stats_mm(self.cloud),
                "deviation_cloud_normal": stats_mm(self.normal)}


def deviation(points: np.ndarray, surface: Surface, reference: SceneRayCaster,
              rng: np.random.Generator, lines: CmmLines | None = None, fit: str = "nearest",
              radius: float = DEFAULT_RADIUS, normal_sample: int = NORMAL_SAMPLE,
              body: int | None = None, cad_z: np.ndarray | None = None,
              normals: np.ndarray | None = None) -> Deviation:
    """Deviations of the captured `points` (n, 3) float, m (part frame) from `surface`.

    reference : a caster bound to the part's reference mesh (see `cad_heights`); body : the
        part's id in it, where it holds other bodies too.
    rng : picks the subsample for the normal distances.
    cad_z : (n,) float, m: the reference mesh's Z under each point where the caller knows it,
        NaN where it does not (those are cast); None: all are cast.
    normals : (n, 3) float, the points' surface normals, for a part scanned on its sides too
        (twin.parts.sides): a Z deviation is only a measure where the surface faces up, so
        points facing up by less than the top side's cone (twin.parts.sides.SIDE_CONE_DEG:
        its walls, and the steep part of a rounded edge, where a Z difference of 15 mm stood
        for a normal distance of 0.1 mm) have none (NaN) and no CMM point takes them; the
        normal distances keep every point. None: every point.
    """
    from scipy.spatial import cKDTree  # here: importing the laser's options stays light

    if fit not in FITS:
        raise InputError(f"deviation fit must be one of {', '.join(FITS)}, got {fit!r}",
                         stage="evaluate")
    lines = lines or CmmLines()
    xy, line = lines.layout(np.asarray(surface.bounds))
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if cad_z is None:
        cloud = points[:, 2] - cad_heights(reference, points[:, :2], body)
    else:
        heights = np.array(cad_z, dtype=float).reshape(len(points))
        unknown = np.flatnonzero(np.isnan(heights))
        if len(unknown):
            heights[unknown] = cad_heights(reference, points[unknown, :2], body)
        cloud = points[:, 2] - heights
    cmm = np.full(len(xy), np.nan)
    close = _near_cells(points[:, :2], xy, radius)
    if normals is not None:
        # a wall's point beside a CMM point would give the Z step down the wall (147 mm on a
        # cylinder whose CMM lines, across its box, run past the disc)
        from ..parts.sides import SIDE_CONE_DEG

        cloud[np.asarray(normals)[:, 2] <= np.cos(np.radians(SIDE_CONE_DEG))] = np.nan
        close = close[np.isfinite(cloud[close])]
    if len(close):
        tree = cKDTree(points[close, :2])
        near_cloud = cloud[close]
        if fit == "nearest":
            dist, idx = tree.query(xy, distance_upper_bound=radius, workers=-1)
            found = np.isfinite(dist)
            cmm[found] = near_cloud[idx[found]]
        else:
            for k, near in enumerate(tree.query_ball_point(xy, radius)):
                if near:
                    cmm[k] = float(np.nanmean(near_cloud[near]))
    size = min(normal_sample, len(points))
    pick = np.sort(rng.choice(len(points), size=size, replace=False)) if size else np.zeros(0, int)
    # signed like the Z deviation; a wall's point, which has none, unsigned
    side = np.where(np.isnan(cloud[pick]), 1.0, cloud[pick])
    normal = np.copysign(surface.distance(points[pick]), side) if len(pick) else cloud[:0]
    return Deviation(cmm_xy=xy, cmm_line=line, cmm=cmm, cloud=cloud, normal=normal, fit=fit,
                     radius=radius)


def deviation_map(dev: Deviation, points: np.ndarray, title: str = "") -> TopView:
    """The deviation over the part as a colour map with the CMM lines on it (cf. the paper's
    Figure 17), in mm; the colour scale is symmetric, clipped at the 99.5th percentile.

    points : (n, 3) float, the cloud `dev` was measured on, m.
    """
    ok = np.isfinite(dev.cloud)
    finite = dev.cloud[ok] / MM
    # no point with a Z deviation (a set-up scanning a closed part's walls alone): an empty
    # map over the CMM lines
    xy, values = (points[ok, :2], finite) if ok.any() else (dev.cmm_xy, np.full(len(dev.cmm_xy),
                                                                               np.nan))
    image, extent = raster_mean(xy, values, min_pixel=0.8e-3)
    limit = float(np.percentile(np.abs(finite), 99.5)) if len(finite) else 0.1
    bad = np.isnan(dev.cmm)
    s = stats_mm(dev.cmm)
    return TopView(image, extent, colours="RdBu_r", vmin=-limit, vmax=limit,
                   label="Z deviation from CAD (mm)",
                   lines=tuple(dev.cmm_xy[dev.cmm_line == k] / MM
                               for k in np.unique(dev.cmm_line)),
                   crosses=dev.cmm_xy[bad] / MM, crosses_label="CMM point without a scan point",
                   title=title or f"deviation at the CMM lines: max {s['max_deviation_mm']} mm, "
                                  f"std {s['std_deviation_mm']} mm ({dev.fit})")
