"""Faces whose planes x = const are not iso-lines (turned, trimmed, analytic): the general plane
cut of twin.parts.cad, checked against OpenCascade's own projection, boundary and section."""

from __future__ import annotations

import numpy as np
import pytest

from twin.parts.cad import CadSurface
from twin.pipeline.session import plan_part

KINDS = ["turned", "turned-wavy", "notched", "drilled", "cylinder", "bent"]


def _boundary(face):
    """The face's wires as one compound (its trim boundary and its sides)."""
    from OCP.BRep import BRep_Builder
    from OCP.TopAbs import TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS_Compound

    compound, builder = TopoDS_Compound(), BRep_Builder()
    builder.MakeCompound(compound)
    wires = TopExp_Explorer(face, TopAbs_WIRE)
    while wires.More():
        builder.Add(compound, wires.Current())
        wires.Next()
    return compound


def _distance(shape, point) -> float:
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt

    vertex = BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, point))).Vertex()
    return BRepExtrema_DistShapeShape(vertex, shape).Value()


def _edge_tolerance(face) -> float:
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    edges, tol = TopExp_Explorer(face, TopAbs_EDGE), 0.0
    while edges.More():
        tol = max(tol, BRep_Tool.Tolerance_s(TopoDS.Edge(edges.Current())))
        edges.Next()
    return tol


def _occ_section_length(face, x: float) -> float:
    """OpenCascade's own section of the face by the plane x (BRepAlgoAPI_Section), its length."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Section
    from OCP.BRepGProp import BRepGProp
    from OCP.gp import gp_Dir, gp_Pln, gp_Pnt
    from OCP.GProp import GProp_GProps

    cut = BRepAlgoAPI_Section(face, gp_Pln(gp_Pnt(x, 0, 0), gp_Dir(1, 0, 0)))
    props = GProp_GProps()
    BRepGProp.LinearProperties_s(cut.Shape(), props)
    return props.Mass()


@pytest.mark.parametrize("kind", KINDS)
def test_general_sections_lie_on_the_face_and_end_on_its_boundary(general_files, kind):
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    part = CadSurface.from_file(general_files[kind])
    assert len(part.chosen) == 1
    face = part.model.faces[part.chosen[0]]
    assert face.iso_runs[0] is None  # the general cut, not the iso-line one
    boundary, surface = _boundary(face.face), BRep_Tool.Surface_s(face.face)
    tol = _edge_tolerance(face.face)
    x0, x1 = part.sweep_range()
    for x in (x0, x0 + 0.0123, 0.5 * (x0 + x1) + 0.0071, 0.05, x1 - 0.0077, x1):
        curve = part.section(x)
        t = curve.param_at_arc(np.linspace(0.0, curve.length, 41))
        pts = curve.points(t)
        assert np.abs(pts[:, 0] - x).max() < 1e-15
        assert np.all(np.diff(pts[:, 1]) > 0)
        for p in pts[::4]:
            assert GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, p)), surface
                                              ).LowerDistance() < 1e-12
        for k in range(len(curve.pieces)):
            for end in curve.points(curve.breaks[k: k + 2]):
                assert _distance(boundary, end) < tol + 1e-9, (x, end)
        if x0 < x < x1:  # OpenCascade's section: the same curve, trimmed the same
            # (its section curves are approximations, to ~1e-7 m)
            assert curve.length == pytest.approx(_occ_section_length(face.face, x), abs=1e-6)


def test_a_hole_splits_the_general_section(general_files):
    part = CadSurface.from_file(general_files["drilled"])
    across = part.section(0.05)  # through the hole's centre (x 0.05, y 0.02, radius 30 mm)
    assert len(across.pieces) == 2
    pts = across.points(np.linspace(0.0, 1.0, 2001))
    assert np.hypot(pts[:, 0] - 0.05, pts[:, 1] - 0.02).min() > 0.03 - 1e-7
    gap = across.points(across.breaks[1:2] + np.array([-1e-12, 1e-12]))
    assert gap[1, 1] - gap[0, 1] == pytest.approx(0.06, abs=1e-7)


@pytest.mark.parametrize("kind", ["turned", "cylinder"])
def test_general_faces_plan(general_files, kind):
    """A turned and trimmed face failed to plan (a point 1.2e-6 m off its plane, its end
    solved past the face's side); both plan now, every point on its plane."""
    result = plan_part(str(general_files[kind]), methods={"sampler": "equal-arc"},
                       params={"sampler": {"sections": "5", "points": "15"}})
    for section in result.plan.sections:
        assert np.abs(section.points[:, 0] - section.origin[0]).max() < 1e-12



def test_faces_of_one_patch_trimmed_differently_are_different_parts(tmp_path):
    """The default solid drilled in two places: one top patch, trimmed differently. A plan of
    one must not pass for the other (plan.json's part sha256), nor the matrix share one's
    sections with the other; before, their hashes were equal (only the patch was hashed)."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    from twin.parts.builtin import load_builtin
    from twin.parts.cad import write_cad
    from twin_parts.export_step import occ, part_shape

    occ()
    solid = part_shape(load_builtin("freeform-500x250"))
    parts = []
    for x in (0.05, -0.12):
        drill = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x, 0.02, -0.1), gp_Dir(0, 0, 1)), 0.03,
                                         0.3).Shape()
        path = write_cad(BRepAlgoAPI_Cut(solid, drill).Shape(), tmp_path / f"drilled{x}.step")
        parts.append(CadSurface.from_file(path))
    a, b = (p.model.faces[p.chosen[0]].patch for p in parts)
    assert np.array_equal(a._hpoles, b._hpoles)
    assert all(np.array_equal(u, v) for u, v in zip(a.knots, b.knots, strict=True))
    assert parts[0].sha256 != parts[1].sha256


# At the circle's seam (x 0.08) the hole's second edge curve on the face ends 7e-8 m short of
# it (the face's own pcurve; OpenCascade's section follows the 3-D circle), which 2 um from the
# extreme moves a chord end 4 um along y.
@pytest.mark.parametrize(("x", "tol"), [(0.02 + 2e-6, 1e-6), (0.08 - 2e-6, 1e-5)])
def test_a_plane_grazing_a_hole_leaves_it_out(general_files, x, tol):
    """A plane 2 um inside the hole's x-extreme (x 0.02, and 0.08 at the circle's seam): the
    trim edge's samples do not cross it there, and the sampled polygon lies inside the true hole
    by more than 2 um; the section still leaves out the 0.7 mm chord across the hole."""
    part = CadSurface.from_file(general_files["drilled"])
    face = part.model.faces[part.chosen[0]].face
    curve = part.section(x)
    assert len(curve.pieces) == 2
    assert curve.length == pytest.approx(_occ_section_length(face, x), abs=tol)
    pts = curve.points(np.linspace(0.0, 1.0, 4001))
    assert np.hypot(pts[:, 0] - 0.05, pts[:, 1] - 0.02).min() > 0.03 - 1e-7
