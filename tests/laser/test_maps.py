"""The maps' pixels: the same means as numpy's histogram2d gives, and every value counted."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from twin.evaluate.maps import MAP_PIXELS, raster_mean

coordinate = st.floats(-0.4, 0.4, allow_nan=False, width=64)


def _edges(xy: np.ndarray, pixels: int) -> list[np.ndarray]:
    """The pixel edges raster_mean draws on (its docstring's rule)."""
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    size = max(float(np.max(hi - lo)) / pixels, 1e-9)
    nx, ny = (max(int(np.ceil((h - low) / size)), 1) for low, h in zip(lo, hi, strict=True))
    return [np.linspace(lo[0], lo[0] + nx * size, nx + 1),
            np.linspace(lo[1], lo[1] + ny * size, ny + 1)]


def _histogram_mean(xy: np.ndarray, values: np.ndarray, edges: list[np.ndarray]) -> np.ndarray:
    total, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=edges, weights=values)
    count, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=edges)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (total / count).T


@settings(max_examples=200, deadline=None)
@given(points=st.lists(st.tuples(coordinate, coordinate, st.floats(-1, 1)), min_size=1,
                       max_size=60),
       pixels=st.sampled_from([1, 3, 7, 50]), on_edges=st.booleans())
def test_pixels_are_histogram2ds_bit_for_bit(points, pixels, on_edges):
    data = np.array(points)
    xy, values = data[:, :2], data[:, 2]
    if on_edges:  # values exactly on an inner edge and on the last one
        edges = _edges(xy, pixels)
        xy = np.vstack([xy, [e[len(e) // 2] for e in edges], xy.max(axis=0)])
        values = np.r_[values, 0.25, -0.5]
    edges = _edges(xy, pixels)
    image, _ = raster_mean(xy, values, pixels=pixels)
    if all(e[-1] >= h for e, h in zip(edges, xy.max(axis=0), strict=True)):
        assert image.tobytes() == _histogram_mean(xy, values, edges).tobytes()
    # else histogram2d would drop the highest values: the next test


def test_a_value_beyond_the_rounded_last_edge_is_counted_in_the_last_pixel():
    lo = np.array([0.05397635558971842, 0.11772906366207397])
    hi = np.array([0.17907523345520576, 0.3396566695677182])
    xy = np.array([lo, hi, [lo[0], hi[1]], [hi[0], lo[1]]])
    edges = _edges(xy, MAP_PIXELS)
    assert edges[0][-1] < hi[0] or edges[1][-1] < hi[1]  # lo + n * size rounds below hi here
    image, _ = raster_mean(xy, np.array([1.0, 2.0, 3.0, 4.0]))
    assert np.count_nonzero(np.isfinite(image)) == 4
    assert image[0, 0] == 1.0 and image[-1, -1] == 2.0
    assert image[-1, 0] == 3.0 and image[0, -1] == 4.0
