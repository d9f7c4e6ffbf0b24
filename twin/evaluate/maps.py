"""Top-view maps of the part (coverage, deviation) drawn with matplotlib, written atomically.

Values are averaged into a pixel grid over the part's XY extent, so a map of millions of points
costs one histogram, and axes are in millimetres as inspection reports show them.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_write_bytes

MM = 1e-3
MAP_PIXELS = 700



def column_bounds(*arrays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """arrays (n_i, d) -> (d,) lowest and (d,) highest of each column over all of them."""
    # Column by column: a reduction along the rows of an (n, d) view is ten times slower.
    columns = range(arrays[0].shape[1])
    lo = np.array([min(a[:, j].min() for a in arrays) for j in columns])
    hi = np.array([max(a[:, j].max() for a in arrays) for j in columns])
    return lo, hi

def raster_mean(xy: np.ndarray, values: np.ndarray, min_pixel: float = 0.0,
                pixels: int = MAP_PIXELS) -> tuple[np.ndarray, list[float]]:
    """Mean of `values` (n,) per pixel of the XY extent of `xy` (n, 2) m.

    pixels : pixels along the longer side, unless that makes them smaller than `min_pixel` (m):
        pixels no finer than the samples' spacing leave no holes.

    Returns the image (ny, nx) float (NaN where no value fell) and its extent in mm
    [xmin, xmax, ymin, ymax] for imshow.
    """
    lo, hi = column_bounds(xy)
    size = max(float(np.max(hi - lo)) / pixels, min_pixel, 1e-9)
    nx, ny = (max(int(np.ceil((h - low) / size)), 1) for low, h in zip(lo, hi, strict=True))
    edges = [np.linspace(lo[0], lo[0] + nx * size, nx + 1),
             np.linspace(lo[1], lo[1] + ny * size, ny + 1)]
    total, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=edges, weights=values)
    count, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=edges)
    with np.errstate(invalid="ignore", divide="ignore"):
        image = (total / count).T
    extent = [float(lo[0]) / MM, float(edges[0][-1]) / MM, float(lo[1]) / MM,
              float(edges[1][-1]) / MM]
    return image, extent


def new_figure(extent: list[float]) -> tuple[Any, Any]:
    """A figure (no pyplot state, works headless) and axes sized to the map's aspect."""
    from matplotlib.figure import Figure

    aspect = (extent[3] - extent[2]) / max(extent[1] - extent[0], 1e-9)
    fig = Figure(figsize=(9.0, max(2.5, 9.0 * aspect * 0.9 + 1.0)), layout="constrained")
    ax = fig.add_subplot()
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal")
    return fig, ax


def save_figure(fig: Any, path: str | Path, dpi: int = 110) -> Path:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return atomic_write_bytes(path, buffer.getvalue())
