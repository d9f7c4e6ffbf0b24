"""Coverage and deviation of emulated scans on plates with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from laser.laser_scenes import PART, make_caster, plate, scanner_spec, scene_of, sweep_frames, wavy

from twin.errors import InputError
from twin.evaluate.coverage import coverage, coverage_map, coverage_of
from twin.evaluate.deviation import CmmLines, deviation, deviation_map
from twin.evaluate.maps import draw_map
from twin.laser.emulate import emulate


class _SheetSurface:
    """The wavy test sheet as a `Surface` stand-in: bounds and distance."""

    def __init__(self, mesh):
        self.mesh = mesh
        self.bounds = np.array(mesh.bounds)

    def distance(self, points):
        from trimesh.proximity import closest_point

        return closest_point(self.mesh, points)[1]


def _swept(host, mesh, y_stop, noise=0.0, x=0.2):
    """A stroke along +y over `mesh` from y = -0.01 to `y_stop`, fan across x."""
    caster = make_caster(host, "embree", scene_of(part=mesh))
    spec = scanner_spec(points_per_profile=800, noise_sigma=noise, fov_deg=70.0)
    cloud = emulate(sweep_frames(np.arange(-0.01, y_stop, 0.0005), x=x), spec, caster,
                    np.random.default_rng(0), targets=[PART])
    return cloud, caster


def test_coverage_of_a_fully_and_a_half_swept_plate(host, tmp_path):
    mesh = plate((0.4, 0.2))
    full, _ = _swept(host, mesh, 0.21)
    half, _ = _swept(host, mesh, 0.10)
    whole = coverage(mesh, full.points)
    part = coverage(mesh, half.points)
    assert whole.fraction > 0.995 and len(whole.regions) <= 4
    assert part.fraction == pytest.approx(0.5, abs=0.01)
    # One uncovered region: the half beyond y = 0.10, reported in mm.
    (region, *_) = part.regions
    assert region.area_mm2 == pytest.approx(0.4 * 0.1 * 1e6, rel=0.03)
    assert region.bbox_mm[0][1] == pytest.approx(101.0, abs=1.5)
    assert region.bbox_mm[1][1] == pytest.approx(200.0, abs=1e-6)
    report = part.to_report()
    assert report["uncovered_regions_total"] == len(part.regions)
    view = coverage_map(part)
    assert np.nanmean(view.image) == pytest.approx(0.5, abs=0.02)
    assert view.boxes == ((*region.bbox_mm[0][:2], *region.bbox_mm[1][:2]),)
    png = draw_map(view, tmp_path / "coverage.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_coverage_needs_points_within_the_radius():
    mesh = plate((0.1, 0.1))
    grid = np.stack(np.meshgrid(np.arange(0, 0.1, 0.004), np.arange(0, 0.1, 0.004)), -1)
    points = np.column_stack([grid.reshape(-1, 2), np.zeros(grid.size // 2)])
    sparse = coverage(mesh, points, radius=1e-3)
    dense = coverage(mesh, points, radius=3e-3)
    assert sparse.fraction < 0.3 < 0.95 < dense.fraction
    assert coverage(mesh, np.zeros((0, 3))).fraction == 0.0
    with pytest.raises(InputError):
        coverage(mesh, points, radius=0.0)


def test_cmm_lines_follow_the_paper():
    xy, line = CmmLines().layout(np.array([[0, 0, 0], [0.5, 0.25, 0.05]]))
    assert len(xy) == 1634 and set(line) == set(range(10))
    along_x = xy[line == 0]
    assert along_x[-1, 0] - along_x[0, 0] == pytest.approx(0.4808)
    along_y = xy[line == 9]
    assert along_y[-1, 1] - along_y[0, 1] == pytest.approx(0.2304)
    with pytest.raises(InputError):
        CmmLines(inset_x=0.3).layout(np.array([[0, 0, 0], [0.5, 0.25, 0.05]]))


@pytest.mark.parametrize("fit", ["nearest", "mean"])
def test_deviation_of_a_noiseless_scan_is_zero(host, tmp_path, fit):
    mesh = wavy()
    cloud, caster = _swept(host, mesh, 0.21)
    dev = deviation(cloud.points, _SheetSurface(mesh), caster, np.random.default_rng(0),
                    lines=CmmLines(points=400), fit=fit, normal_sample=500)
    report = dev.to_report()
    assert report["deviation_cmm_lines"]["missing"] == 0
    # Single-precision ray casts leave ~0.1 um.
    assert report["max_deviation_mm"] <= 2e-4
    assert report["deviation_cloud"]["max_deviation_mm"] <= 2e-4
    assert report["deviation_cloud_normal"]["max_deviation_mm"] <= 2e-4
    view = deviation_map(dev, cloud.points)
    assert len(view.lines) == 10 and sum(map(len, view.lines)) == 400
    assert np.nanmax(np.abs(view.image)) <= 2e-4 and view.vmax <= 2e-4
    assert view.crosses is not None and len(view.crosses) == 0
    png = draw_map(view, tmp_path / "deviation.png")
    assert png.stat().st_size > 1000


def test_deviation_of_a_noisy_scan_matches_the_noise(host):
    """Noise along nearly vertical rays: the Z deviations' spread is the model's sigma."""
    mesh = plate((0.4, 0.2))
    cloud, caster = _swept(host, mesh, 0.21, noise=20e-6)
    dev = deviation(cloud.points, _SheetSurface(mesh), caster, np.random.default_rng(0))
    at_lines = dev.to_report()["deviation_cmm_lines"]
    # At 0.3 m (best 0.3) and up to 35 deg incidence, sigma is 20-25 um.
    assert 0.019 < at_lines["std_deviation_mm"] < 0.026
    assert at_lines["missing"] == 0
    smoothed = deviation(cloud.points, _SheetSurface(mesh), caster, np.random.default_rng(0),
                         fit="mean").to_report()
    assert smoothed["std_deviation_mm"] < 0.5 * at_lines["std_deviation_mm"]


def test_near_cells_keep_every_point_within_the_radius():
    from twin.evaluate.deviation import _near_cells

    rng = np.random.default_rng(5)
    points = rng.uniform(-0.05, 0.05, (20_000, 2))
    xy = rng.uniform(-0.05, 0.05, (40, 2))
    radius = 2e-3
    kept = set(_near_cells(points, xy, radius).tolist())
    close = np.flatnonzero((np.linalg.norm(points[:, None] - xy[None], axis=2) <= radius)
                           .any(axis=1))
    assert set(close.tolist()) <= kept and len(kept) < len(points) / 4


def test_coverage_voxel_shortcut_matches_a_tree_over_the_whole_cloud():
    from scipy.spatial import cKDTree

    from twin.evaluate.coverage import scanned_surface

    radius = 1e-3
    surface = scanned_surface(wavy(), radius)
    rng = np.random.default_rng(7)
    # Points about the surface at random, many just inside and just outside the radius of a
    # centroid, and some far off the grid: the hard cases of the shortcut and the tree.
    c = surface.centroids[rng.choice(len(surface.centroids), 3000)]
    u = rng.normal(size=(len(c), 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    points = np.concatenate([
        surface.centroids[rng.choice(len(surface.centroids), 2000)]
        + rng.normal(0, 0.6 * radius, (2000, 3)),
        c + u * radius * rng.choice([1 - 1e-9, 1 + 1e-9, 0.999, 1.001], (len(c), 1)),
        rng.uniform(-1, 1, (50, 3))])
    expected = np.isfinite(cKDTree(points).query(surface.centroids,
                                                 distance_upper_bound=radius)[0])
    got = coverage_of(surface, points).covered
    assert 0.05 < expected.mean() < 0.95
    np.testing.assert_array_equal(got, expected)


def test_voxel_windows_number_every_voxel_near_the_given_ones_once():
    from twin.evaluate.coverage import VoxelGrid, VoxelWindows

    reach = 2
    grid = VoxelGrid(np.zeros(3), 1.0, np.array([40, 30, 50]))
    rng = np.random.default_rng(3)
    # A wavy sheet of voxels and a few stacked above it, all reach + 1 from the sides.
    ix = rng.integers(reach + 1, 40 - reach - 1, 300)
    iy = rng.integers(reach + 1, 30 - reach - 1, 300)
    iz = np.clip(10 + (ix // 3) + rng.integers(0, 3, 300), reach + 1, 50 - reach - 2)
    iz[:20] += 25
    iz = np.minimum(iz, 50 - reach - 2)
    windows = VoxelWindows.around(grid, ix * 30 + iy, iz, reach)
    steps = np.arange(-reach, reach + 1)
    near = {(a + i, b + j, c + k) for a, b, c in zip(ix, iy, iz, strict=True)
            for i in steps for j in steps for k in steps}
    every = np.array([(a, b, c) for a in range(40) for b in range(30) for c in range(50)])
    numbers = windows.numbers(every[:, 0] * 30 + every[:, 1], every[:, 2])
    is_near = np.array([tuple(v) in near for v in every.tolist()])
    inside = numbers < windows.size - 1
    assert inside[is_near].all()
    assert len(np.unique(numbers[inside])) == np.count_nonzero(inside)  # one number each
    assert windows.size - 1 < len(every) / 3  # compact: not the grid's whole height
