"""Mesh parts: closed solids scanned from above, sections, unit checks, formats, bad files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import example, given, settings
from hypothesis import strategies as st

from twin.errors import InputError
from twin.parts.bspline import plate_from_grid
from twin.parts.builtin import DEFAULT_PART, load_builtin
from twin.parts.load import load_part
from twin.parts.mesh import UP_MAX_TILT_DEG, MeshSurface


def write_mesh(mesh: trimesh.Trimesh, path: Path, scale: float = 1e3) -> Path:
    """Write `mesh` (metres) scaled by `scale` (1e3: millimetres, as CAD exports are)."""
    out = mesh.copy()
    out.apply_scale(scale)
    out.export(path)
    return path


def height_field_plate(height, x: np.ndarray, y: np.ndarray, depth: float = 0.01):
    """A closed plate whose top is z = height(x, y) over the grid x (m,) by y (n,), metres."""
    xx, yy = np.meshgrid(x, y, indexing="ij")
    top = np.stack([xx, yy, height(xx, yy)], axis=-1)
    return trimesh.Trimesh(*plate_from_grid(top, top[..., 2].min() - depth))


@pytest.fixture(scope="module")
def exact():
    return load_builtin(DEFAULT_PART)


@pytest.fixture(scope="module")
def solid_stl(exact, tmp_path_factory) -> Path:
    """The default part's closed solid written as an STL in millimetres."""
    return write_mesh(exact.to_mesh(), tmp_path_factory.mktemp("stl") / "freeform.stl")


@pytest.fixture(scope="module")
def solid(solid_stl) -> MeshSurface:
    return load_part(str(solid_stl))


def test_closed_solid_scans_only_the_top(solid, exact):
    assert solid.to_mesh().is_watertight
    assert solid.scanned.face_normals[:, 2].min() > math.cos(math.radians(UP_MAX_TILT_DEG))
    assert np.allclose(solid.bounds, exact.bounds, atol=2e-4)
    bottom = solid.to_mesh().bounds[0, 2]
    t = np.linspace(0.0, 1.0, 400)
    x0, x1 = solid.sweep_range()
    for x in np.linspace(x0, x1, 7):
        pts = solid.section(x).points(t)
        assert np.abs(pts[:, 0] - x).max() < 1e-12, "points lie on their plane"
        assert solid.distance(pts).max() < 1e-9, "points lie on the scanned faces"
        # On the top (within the tessellation error), never on the bottom or the walls.
        assert exact.distance(pts).max() < 1e-4
        assert pts[:, 2].min() > bottom + 5e-3
        assert np.all(np.diff(pts[:, 1]) >= 0)


@settings(max_examples=40, deadline=None)
@given(a=st.floats(0.0, 1.0), t=st.floats(0.0, 1.0), offset=st.floats(-2e-3, 2e-3))
# At the rim, 0.1 mm under: trimesh's closest point said 0.1096 mm (its tie-break).
@example(a=0.07948363400805648, t=0.0, offset=-0.00010217454227765227)
def test_any_section_point_is_on_its_plane_and_the_mesh(solid, a, t, offset):
    x0, x1 = solid.sweep_range()
    x = x0 + a * (x1 - x0)
    curve = solid.section(x)
    tt = np.array([t])
    p, n = curve.points(tt), curve.normals(tt)
    assert abs(p[0, 0] - x) < 1e-12
    assert solid.distance(p)[0] < 1e-9
    # Along the (smoothed) normal the distance grows like the offset, to first order.
    assert solid.distance(p + offset * n)[0] == pytest.approx(abs(offset), rel=0.05, abs=2e-6)


def test_section_normals_follow_the_exact_surface(solid, exact):
    t = np.linspace(0.0, 1.0, 500)
    curve = solid.section(-0.1)  # through the fold
    pts, n = curve.points(t), curve.normals(t)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    assert n[:, 2].min() > 0.5
    true = exact.normals(*exact.closest_params(pts))
    angle = np.degrees(np.arccos(np.clip(np.sum(n * true, axis=1), -1.0, 1.0)))
    assert angle.max() < 3.0


def test_mesh_section_curvature_matches_the_exact_one(solid, exact):
    x = -0.1
    mesh_curve, exact_curve = solid.section(x), exact.section(x)
    t = np.linspace(0.0, 1.0, 1000)
    k_mesh = mesh_curve.curvature(t)
    k_true = exact_curve.curvature(exact_curve.param_at_arc(mesh_curve.arc_length(t)))
    assert abs(mesh_curve.length - exact_curve.length) < 1e-4
    assert np.abs(k_mesh - k_true).max() < 0.15 * k_true.max()


def test_cylinder_top_has_the_cylinder_curvature(tmp_path):
    radius = 0.08
    plate = height_field_plate(lambda x, y: np.sqrt(radius**2 - y**2),
                               np.linspace(0.0, 0.3, 61), np.linspace(-0.05, 0.05, 101))
    part = load_part(str(write_mesh(plate, tmp_path / "cyl.stl")))
    curve = part.section(0.1234)
    k = curve.curvature(np.linspace(0.02, 0.98, 300))
    # The cut alternates between grid vertices (on the cylinder) and cell diagonals (on chords):
    # the fit smooths that to within a few per cent.
    assert np.abs(k * radius - 1.0).max() < 0.05
    d1, _ = curve.derivatives(np.linspace(0.0, 1.0, 50))
    assert np.allclose(np.linalg.norm(d1, axis=1), curve.length)


def test_spine_runs_along_x_in_the_middle_plane(solid):
    spine = solid.spine()
    pts = spine.points(np.linspace(0.0, 1.0, 300))
    assert np.allclose(pts[:, 1], np.mean(solid.bounds[:, 1]), atol=1e-12)
    assert np.all(np.diff(pts[:, 0]) >= 0)
    assert np.allclose(pts[[0, -1], 0], solid.sweep_range(), atol=1e-12)


def test_section_with_a_hole_has_two_pieces_and_no_points_in_the_gap(tmp_path):
    sheet = height_field_plate(lambda x, y: 0.02 + 0.1 * x**2, np.linspace(0.0, 0.2, 41),
                               np.linspace(0.0, 0.1, 41))
    centre = sheet.triangles_center
    hole = (np.abs(centre[:, 0] - 0.1) < 0.03) & (np.abs(centre[:, 1] - 0.05) < 0.02)
    sheet.update_faces(~hole)
    part = load_part(str(write_mesh(sheet, tmp_path / "holed.stl")))
    curve = part.section(0.1)
    pts = curve.points(np.linspace(0.0, 1.0, 2001))
    gap = (pts[:, 1] > 0.0326) & (pts[:, 1] < 0.0674)
    assert not gap.any()
    assert np.all(np.diff(pts[:, 1]) >= 0)
    assert abs(curve.length - (0.1 - 0.04)) < 0.006
    assert part.distance(pts).max() < 1e-9


def test_faces_all_includes_the_bottom(solid_stl):
    # As a cell's mesh obstacle is read; a part to plan is refused (below).
    part = MeshSurface.from_file(solid_stl, unit="mm", faces="all")
    lo, hi = part.to_mesh().bounds
    bottom = np.array([[0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]]])
    assert part.distance(bottom)[0] < 1e-9
    assert part.normals_at(bottom)[0, 2] > 0.99  # turned to face the scanning side
    # Its sections, top and bottom over the same (x, y), fold back: refused, not ordered.
    with pytest.raises(InputError, match="turns back along Y"):
        part.section(0.0)


def test_unit_mistakes_are_named(tmp_path, exact):
    metres = write_mesh(exact.to_mesh(), tmp_path / "in_metres.stl", scale=1.0)
    with pytest.raises(InputError, match=r"0\.5 mm across when read as mm.*--unit m"):
        load_part(str(metres))
    assert load_part(str(metres), unit="m").bounds == pytest.approx(exact.bounds, abs=2e-4)
    millimetres = write_mesh(exact.to_mesh(), tmp_path / "in_mm.stl")
    with pytest.raises(InputError, match=r"500 m across when read as m.*--unit mm"):
        load_part(str(millimetres), unit="m")


@pytest.mark.parametrize("suffix", [".obj", ".ply"])
def test_obj_and_ply_load_like_stl(tmp_path, exact, solid, suffix):
    part = load_part(str(write_mesh(exact.to_mesh(), tmp_path / f"part{suffix}")))
    assert np.allclose(part.bounds, solid.bounds, atol=1e-9)
    a, b = (p.section(0.05).points(np.linspace(0, 1, 100)) for p in (part, solid))
    assert np.abs(a - b).max() < 1e-7  # the formats store coordinates at different precisions


def test_bad_meshes_are_refused(tmp_path):
    nan = tmp_path / "nan.stl"
    nan.write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 100 0 0\n"
                   "vertex 0 nan 0\nendloop\nendfacet\nendsolid x\n")
    with pytest.raises(InputError, match="NaN"):
        load_part(str(nan))
    cloud = tmp_path / "cloud.ply"
    trimesh.PointCloud(np.random.default_rng(0).uniform(0, 100, (20, 3))).export(cloud)
    with pytest.raises(InputError, match="no triangle faces"):
        load_part(str(cloud))
    down = tmp_path / "down.stl"
    trimesh.Trimesh([[0, 0, 0], [100, 0, 0], [0, 100, 0]], [[0, 2, 1]]).export(down)
    with pytest.raises(InputError, match="--faces all"):
        load_part(str(down))
    assert load_part(str(down), faces="all").section(0.05).normals(np.array([0.5]))[0, 2] > 0.99


def test_closest_points_are_the_nearest_of_all_faces(solid):
    from trimesh.triangles import closest_point

    from twin.parts.mesh import ClosestFaces

    mesh = solid.scanned
    rng = np.random.default_rng(3)
    faces = rng.integers(0, len(mesh.faces), 40)
    on = np.einsum("nk,nkj->nj", rng.dirichlet([1, 1, 1], 40), mesh.triangles[faces])
    # 0.05-1 mm off the surface: where trimesh's own tie-break picked farther faces.
    points = on + rng.normal(0.0, 3e-4, (40, 3))
    feet, dist, tri = ClosestFaces(mesh.vertices, mesh.faces).query(points)
    for p, f, d, k in zip(points, feet, dist, tri, strict=True):
        every = np.linalg.norm(closest_point(mesh.triangles, np.repeat(p[None], len(mesh.faces),
                                                                      axis=0)) - p, axis=1)
        assert d == pytest.approx(every.min(), abs=1e-15)
        assert np.linalg.norm(f - p) == pytest.approx(d, abs=1e-15)
        assert every[k] == pytest.approx(d, abs=1e-15)


def test_faces_all_on_a_closed_part_is_split_into_its_sides(solid_stl, tmp_path):
    """A closed body's sections are loops no sampler takes: it is planned side by side
    (twin.parts.sides; tests/parts/test_sides.py). An open surface is an open surface."""
    from twin.parts.sides import SidedSurface

    assert isinstance(load_part(str(solid_stl), faces="all"), SidedSurface)
    tray = trimesh.creation.box(extents=(300.0, 200.0, 60.0))
    tray.update_faces(tray.face_normals[:, 2] > -0.5)  # no bottom: open
    tray.remove_unreferenced_vertices()
    path = tmp_path / "tray.stl"
    tray.export(path)
    tray_part = load_part(str(path), faces="all")
    assert type(tray_part) is MeshSurface and not tray_part.closed
