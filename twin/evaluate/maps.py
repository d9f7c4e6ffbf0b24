"""Top-view maps of the part (coverage, deviation) drawn with matplotlib, written atomically.

Values are averaged into a pixel grid over the part's XY extent, so a map of millions of points
costs one histogram, and axes are in millimetres as inspection reports show them. A map is made
in two steps: `TopView`, the pixels and what is drawn over them (numpy only), then `draw_map`
(matplotlib). The view is small, so it can be drawn in another process (`twin simulate` draws
its maps in a child prepared while the robot twin works).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_write_bytes

MM = 1e-3
MAP_PIXELS = 700


@dataclass(frozen=True, eq=False)
class TopView:
    """One map, ready to draw, in mm.

    image : (ny, nx) float, NaN where no value fell; extent : [xmin, xmax, ymin, ymax] (imshow).
    colours : a matplotlib colormap name, or a tuple of colours for a listed one.
    boxes : (x0, y0, x1, y1) rectangles, numbered from 1 at their upper corner.
    lines : polylines (k, 2) drawn in black. crosses : (m, 2) points marked with
        `crosses_label` in a legend.
    """

    image: np.ndarray
    extent: list[float]
    colours: str | tuple[str, ...]
    vmin: float
    vmax: float
    label: str
    title: str
    boxes: tuple[tuple[float, float, float, float], ...] = ()
    lines: tuple[np.ndarray, ...] = ()
    crosses: np.ndarray | None = None
    crosses_label: str = ""


def draw_map(view: TopView, path: str | Path) -> Path:
    """Draw `view` and write it to `path` as PNG."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    cmap = view.colours if isinstance(view.colours, str) else ListedColormap(list(view.colours))
    fig, ax = new_figure(view.extent)
    shown = ax.imshow(view.image, origin="lower", extent=view.extent, vmin=view.vmin,
                      vmax=view.vmax, cmap=cmap, interpolation="nearest")
    fig.colorbar(shown, ax=ax, label=view.label, shrink=0.8)
    for k, (x0, y0, x1, y1) in enumerate(view.boxes):
        ax.add_patch(Rectangle((x0, y0), max(x1 - x0, 0.5), max(y1 - y0, 0.5), fill=False,
                               edgecolor="black", linewidth=0.8))
        ax.annotate(str(k + 1), (x1, y1), fontsize=7)
    for line in view.lines:
        ax.plot(line[:, 0], line[:, 1], color="black", linewidth=0.7)
    if view.crosses is not None and len(view.crosses):
        ax.plot(view.crosses[:, 0], view.crosses[:, 1], "x", color="magenta", markersize=3,
                label=view.crosses_label)
        ax.legend(loc="upper right", fontsize=7)
    ax.set_title(view.title)
    return save_figure(fig, path)


def prepare_matplotlib() -> None:
    """Import what `draw_map` needs (about half a second), e.g. in a child ahead of its work."""
    import matplotlib.colors
    import matplotlib.figure
    import matplotlib.patches  # noqa: F401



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
    # histogram2d's binning (a value on the last edge in the last bin), done once for the sums
    # and the counts rather than once each.
    col, row = (np.searchsorted(e, xy[:, j], side="right") - 1 for j, e in enumerate(edges))
    col[xy[:, 0] == edges[0][-1]] -= 1
    row[xy[:, 1] == edges[1][-1]] -= 1
    pixel = row * nx + col
    total = np.bincount(pixel, values, minlength=nx * ny).reshape(ny, nx)
    count = np.bincount(pixel, minlength=nx * ny).reshape(ny, nx)
    with np.errstate(invalid="ignore", divide="ignore"):
        image = total / count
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
