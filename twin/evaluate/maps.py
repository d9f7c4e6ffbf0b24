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
    """Draw `view` and write it to `path` as PNG, atomically."""
    return atomic_write_bytes(path, png_bytes(map_figure(view)))


def map_figure(view: TopView) -> Any:
    """The matplotlib figure of `view`."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    cmap = view.colours if isinstance(view.colours, str) else ListedColormap(list(view.colours))
    fig, ax, bar = new_figure(view.extent)
    shown = ax.imshow(view.image, origin="lower", extent=view.extent, vmin=view.vmin,
                      vmax=view.vmax, cmap=cmap, interpolation="nearest")
    fig.colorbar(shown, cax=bar, label=view.label)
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
    ax.set_title(view.title, wrap=True)  # wrapped where a narrow map leaves a narrow figure
    if ax.get_position().width * fig.get_figwidth() < NARROW:
        ax.tick_params(axis="x", labelrotation=90)
    return fig


def prepare_matplotlib() -> None:
    """Import what `draw_map` needs (half a second): a child getting ready ahead of its work
    then only draws. Nothing is drawn here: a first map drawn after these imports costs no more
    than the next (measured: 0.22 s either way), so a warm-up draw would only add its own."""
    import matplotlib.backends.backend_agg  # savefig's canvas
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
    # histogram2d's binning, done once for the sums and the counts rather than once each; a
    # value at or beyond the last edge goes to the last pixel (the edges' sum can round to just
    # below the highest value, where histogram2d would drop it).
    col, row = (np.minimum(np.searchsorted(e, xy[:, j], side="right") - 1, len(e) - 2)
                for j, e in enumerate(edges))
    pixel = row * nx + col
    total = np.bincount(pixel, values, minlength=nx * ny).reshape(ny, nx)
    count = np.bincount(pixel, minlength=nx * ny).reshape(ny, nx)
    with np.errstate(invalid="ignore", divide="ignore"):
        image = total / count
    extent = [float(lo[0]) / MM, float(edges[0][-1]) / MM, float(lo[1]) / MM,
              float(edges[1][-1]) / MM]
    return image, extent


# Margins around the map, inches: room for the tick labels, the axis labels and the title, and
# on the right for the colour bar and its label. Fixed rather than found by a layout engine,
# which costs more than drawing the map itself (~0.1 s a figure).
LEFT, RIGHT, BOTTOM, TOP = 0.85, 1.45, 0.6, 0.45
MAP_WIDTH, MAX_MAP_HEIGHT, MIN_FIGURE = 6.7, 9.0, (5.5, 2.5)
BAR_GAP, BAR_WIDTH, BAR_SHARE = 0.2, 0.18, 0.8
NARROW = 1.5  # inches: a map narrower than this has its x tick labels upright, so they fit


def new_figure(extent: list[float]) -> tuple[Any, Any, Any]:
    """A figure (no pyplot state, works headless), the axes of a map of `extent` (mm, drawn to
    scale, centred) and the axes of its colour bar beside it."""
    from matplotlib.figure import Figure

    aspect = (extent[3] - extent[2]) / max(extent[1] - extent[0], 1e-9)
    width, height = MAP_WIDTH, MAP_WIDTH * aspect
    if height > MAX_MAP_HEIGHT:  # a tall part: narrower, not taller than a page
        width, height = MAX_MAP_HEIGHT / aspect, MAX_MAP_HEIGHT
    fig_w = max(MIN_FIGURE[0], LEFT + width + RIGHT)
    fig_h = max(MIN_FIGURE[1], BOTTOM + height + TOP)
    left = LEFT + 0.5 * (fig_w - LEFT - width - RIGHT)
    bottom = BOTTOM + 0.5 * (fig_h - BOTTOM - height - TOP)
    fig = Figure(figsize=(fig_w, fig_h))
    ax = fig.add_axes((left / fig_w, bottom / fig_h, width / fig_w, height / fig_h))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal")
    bar = fig.add_axes(((left + width + BAR_GAP) / fig_w,
                        (bottom + 0.5 * (1 - BAR_SHARE) * height) / fig_h,
                        BAR_WIDTH / fig_w, BAR_SHARE * height / fig_h))
    return fig, ax, bar


# zlib's level for the PNGs: 3 rather than Pillow's 6 saves a third of the encoding, which is
# most of a map's drawing (measured on the default plan's maps: coverage 0.17 -> 0.11 CPU-s,
# deviation 0.20 -> 0.16), for files of about the same size (27 -> 32 kB, 600 -> 582 kB).
PNG_COMPRESS_LEVEL = 3


def png_bytes(fig: Any, dpi: int = 110) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    return buffer.getvalue()
