"""STEP/IGES parts: exact against the built-in B-splines they were written from."""

from __future__ import annotations

import numpy as np
import pytest

from twin.errors import InputError
from twin.parts.builtin import load_builtin
from twin.parts.cad import CadSurface
from twin.parts.load import load_part
from twin.pipeline.session import plan_part

from helpers import twin_main

T = np.linspace(0.0, 1.0, 101)
BUDGET = {"sampler": {"sections": "5", "points": "21"}}


def _same_curve(a, b, tol: float) -> None:
    assert np.abs(a.points(T) - b.points(T)).max() < tol
    assert np.abs(a.normals(T) - b.normals(T)).max() < 1e3 * tol
    kappa_a, kappa_b = a.curvature(T), b.curvature(T)
    assert np.abs(kappa_a - kappa_b).max() < 1e3 * tol * max(1.0, kappa_b.max())


@pytest.mark.parametrize("key", ["step-mm", "step-m", "iges"])
def test_sections_and_spine_are_the_builtin_ones(cad_files, key):
    part, truth = CadSurface.from_file(cad_files[key]), load_builtin("freeform-500x250")
    # IGES stores 10 significant digits; STEP 15.
    tol = 1e-9 if key == "iges" else 1e-12
    for x in (-0.25, -0.0731, 0.2, 0.25):  # both ends: planes through boundary edges
        _same_curve(part.section(x), truth.section(x), tol)
    _same_curve(part.spine(), truth.spine(), tol)
    assert np.allclose(part.bounds, truth.bounds, atol=1e-5)
    assert part.sweep_range() == pytest.approx(truth.sweep_range(), abs=1e-12)


def test_unit_comes_from_the_file(cad_files):
    mm, m = (CadSurface.from_file(cad_files[k]) for k in ("step-mm", "step-m"))
    assert (mm.unit, m.unit) == ("mm", "m")
    assert "SI_UNIT(.MILLI.,.METRE.)" in cad_files["step-mm"].read_text()
    assert np.abs(mm.section(0.1).points(T) - m.section(0.1).points(T)).max() < 1e-12
    assert CadSurface.from_file(cad_files["iges"]).unit == "mm"


def test_points_lie_exactly_on_face_and_plane(cad_files):
    part, truth = CadSurface.from_file(cad_files["step-mm"]), load_builtin("freeform-500x250")
    pts = part.section(0.0123).points(np.linspace(0, 1, 257))
    assert np.abs(pts[:, 0] - 0.0123).max() < 1e-15
    assert truth.distance(pts).max() < 1e-10


def test_plan_from_step_matches_the_builtin_plan(cad_files):
    methods = {"sampler": "equal-arc"}
    ref = plan_part(None, methods=methods, params=BUDGET).plan
    for key in ("step-mm", "iges"):
        plan = plan_part(str(cad_files[key]), methods=methods, params=BUDGET).plan
        assert [len(s.points) for s in plan.sections] == [len(s.points) for s in ref.sections]
        assert len(plan.viewpoints) == len(ref.viewpoints)
        assert [g.viewpoints for g in plan.path] == [g.viewpoints for g in ref.path]
        for a, b in zip(plan.sections, ref.sections, strict=True):
            assert np.abs(a.points - b.points).max() < 1e-8
            assert np.abs(a.normals - b.normals).max() < 1e-6
        for a, b in zip(plan.viewpoints, ref.viewpoints, strict=True):
            assert a.covers == b.covers
            assert np.abs(a.position - b.position).max() < 1e-8


def test_adaptive_sampler_places_the_same_samples(cad_files):
    """The paper's sampler decides on thresholds; exact curves keep every decision."""
    from twin.registry import default_host

    sampler = default_host().create("samplers", "adaptive", {"sections": 9, "points": 25})
    part, truth = CadSurface.from_file(cad_files["step-mm"]), load_builtin("freeform-500x250")
    for a, b, role in ((part.spine(), truth.spine(), "sweep"),
                       (part.section(0.05), truth.section(0.05), "section")):
        ta, tb = sampler.place(a, 0, role), sampler.place(b, 0, role)
        assert len(ta) == len(tb)
        assert np.abs(a.points(ta) - b.points(tb)).max() < 1e-9


@pytest.mark.parametrize("key", ["door-split", "door-sheet"])
def test_sections_cross_face_boundaries_seamlessly(cad_files, key):
    part, truth = CadSurface.from_file(cad_files[key]), load_builtin("door-panel")
    assert len(part.chosen) == (2 if key == "door-split" else 3)
    for x in (-0.3, 0.05, 0.21):
        curve, ref = part.section(x), truth.section(x)
        assert len(curve.pieces) == len(part.chosen)
        t = np.linspace(0.0, 1.0, 4001)
        pts = curve.points(t)
        steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        assert steps.max() < 2.0 * curve.length / 4000, "no gap at a boundary"
        assert np.all(np.diff(pts[:, 1]) > 0), "no duplicate point, +Y order"
        assert truth.distance(pts).max() < 1e-10
        assert curve.length == pytest.approx(ref.length, rel=1e-5)
        for b in curve.breaks[1:-1]:  # both sides of a boundary meet
            side = curve.points(np.array([b - 1e-13, b, b + 1e-13]))
            assert np.abs(np.diff(side, axis=0)).max() < 1e-9
        # Equal-arc samples are geometric, so they match the single-face part's.
        s = np.linspace(0.0, curve.length, 31)
        assert np.abs(curve.points(curve.param_at_arc(s))
                      - ref.points(ref.param_at_arc(s * ref.length / curve.length))).max() < 1e-6


def test_face_choice_and_orientation(cad_files):
    path = cad_files["step-mm"]
    part = CadSurface.from_file(path)
    kinds = [f.kind for f in part.model.faces]
    assert kinds.count("bspline") == 2 and len(kinds) == 6
    top, bottom = (f for f in part.model.faces if f.kind == "bspline" and f.in_solid)
    assert part.chosen == (top.index,) and top.normal[2] > 0.99
    # The bottom is REVERSED in the solid: its outward normals point down.
    assert bottom.normal[2] < -0.99
    below = CadSurface.from_file(path, faces=str(bottom.index))
    assert np.all(below.section(0.0).normals(T)[:, 2] < 0)
    assert np.all(part.section(0.0).normals(T)[:, 2] > 0)
    with pytest.raises(InputError, match="closed loop"):
        CadSurface.from_file(path, faces="all").section(0.0)
    with pytest.raises(InputError, match=r"faces 0\.\.5"):
        load_part(str(path), faces="0,9")


def test_distance_and_mesh(cad_files):
    part, truth = CadSurface.from_file(cad_files["step-mm"]), load_builtin("freeform-500x250")
    rng = np.random.default_rng(3)
    u, v = rng.uniform(0.02, 0.98, (2, 300))
    offset = rng.uniform(-2e-3, 2e-3, 300)
    pts = truth.points(u, v) + offset[:, None] * truth.normals(u, v)
    assert np.abs(part.distance(pts) - np.abs(offset)).max() < 1e-9
    mesh = part.to_mesh()
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(0.5 * 0.25 * 0.01, rel=1e-3)


def test_cli_plans_and_inspects_a_step_file(cad_files, tmp_path):
    path = str(cad_files["step-m"])
    inspect = twin_main("parts", "--inspect", path, "--json")
    assert inspect.returncode == 0, inspect.stderr
    assert '"unit": "m"' in inspect.stdout and '"scanned_by_default": true' in inspect.stdout
    out = tmp_path / "plan"
    result = twin_main("plan", "--part", path, "--sampler", "equal-arc", "--set",
                       "sampler.sections=3", "--set", "sampler.points=11", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert '"source": "' + path in (out / "plan.json").read_text()


def test_a_crash_inside_opencascade_is_an_input_error(cad_files, monkeypatch):
    """OpenCascade dies of SIGSEGV on some broken files: the read is tried in a child first."""
    import os
    import signal

    from twin.parts import cad

    def dies(path):
        os.kill(os.getpid(), signal.SIGKILL)

    monkeypatch.setattr(cad, "_build", dies)
    with pytest.raises(InputError, match="OpenCascade crashes reading this file"):
        cad.read_cad(cad_files["step-mm"])


def test_a_read_that_never_ends_is_stopped_and_refused(cad_files, monkeypatch):
    import time

    from twin.parts import cad

    def loops(path):
        while True:
            time.sleep(1)

    monkeypatch.setattr(cad, "_build", loops)
    monkeypatch.setattr(cad, "READ_LIMIT_S", 0.3)
    start = time.monotonic()
    with pytest.raises(InputError, match=r"did not finish reading this file in 1 s"):
        cad.read_cad(cad_files["step-mm"])  # 0.3 s + 2 s/MB of a 0.18 MB file
    assert time.monotonic() - start < 5


def test_analytic_faces_are_exact(tmp_path):
    """A half cylinder (axis X, radius 0.1 m): GeomConvert's rational form, evaluated exactly."""
    import math

    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    from twin.parts.cad import write_cad

    radius = 0.1
    axis = gp_Ax2(gp_Pnt(-0.2, 0.0, 0.0), gp_Dir(1.0, 0.0, 0.0), gp_Dir(0.0, 1.0, 0.0))
    shape = BRepPrimAPI_MakeCylinder(axis, radius, 0.4, math.pi).Shape()
    part = CadSurface.from_file(write_cad(shape, tmp_path / "half-cylinder.stp"))
    assert [part.model.faces[i].kind for i in part.chosen] == ["cylinder"]
    assert part.sweep_range() == (-0.2, 0.2)
    for x in (-0.2, 0.05):
        curve = part.section(x)
        pts, normals = curve.points(T), curve.normals(T)
        assert np.abs(np.hypot(pts[:, 1], pts[:, 2]) - radius).max() < 1e-15
        assert np.all(np.diff(pts[:, 1]) > 0) and pts[:, 2].min() > -1e-12
        assert np.abs(normals[:, 1:] - pts[:, 1:] / radius).max() < 1e-12
        assert np.abs(curve.curvature(T) - 1 / radius).max() < 1e-9
    rng = np.random.default_rng(5)
    a, x = rng.uniform(0.1, 3.0, 200), rng.uniform(-0.19, 0.19, 200)
    d = rng.uniform(-5e-3, 5e-3, 200)
    near = np.c_[x, (radius + d) * np.cos(a), (radius + d) * np.sin(a)]
    assert np.abs(part.distance(near) - np.abs(d)).max() < 1e-12


def test_a_hole_in_the_face_is_skipped_like_a_mesh_gap(tmp_path):
    """A trimmed B-spline face (a 30 mm hole drilled through the default part): the section
    across the hole is its two runs in +Y order, the gap taking no parameter range."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    from twin.parts.cad import write_cad
    from twin_parts.export_step import part_shape

    truth = load_builtin("freeform-500x250")
    drill = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0.05, 0.02, -0.1), gp_Dir(0, 0, 1)), 0.03,
                                     0.3).Shape()
    shape = BRepAlgoAPI_Cut(part_shape(truth), drill).Shape()
    part = CadSurface.from_file(write_cad(shape, tmp_path / "drilled.step"))
    t = np.linspace(0.0, 1.0, 2001)
    across = part.section(0.05)
    assert len(across.pieces) == 2
    pts = across.points(t)
    assert truth.distance(pts).max() < 1e-10
    assert np.all(np.diff(pts[:, 1]) > 0)
    assert np.hypot(pts[:, 0] - 0.05, pts[:, 1] - 0.02).min() > 0.03 - 1e-9
    # Away from the hole the trimmed face is the untrimmed one, parametrisation included.
    assert np.abs(part.section(0.2).points(t) - truth.section(0.2).points(t)).max() < 1e-12


def test_flipped_face_orientations_are_fixed_by_orientation(tmp_path):
    """Every face's same_sense flag inverted in the file: OpenCascade's reader re-orients the
    closed shell, so the normals still point out of the solid and the top is scanned (for CAD,
    flipped normals are fixed, not refused: the solid defines outside)."""
    import re

    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox

    from twin.parts.cad import write_cad

    path = write_cad(BRepPrimAPI_MakeBox(0.05, 0.025, 0.005).Shape(), tmp_path / "box.step")
    text = path.read_text()
    flipped, n = re.subn(r"(ADVANCED_FACE\('',\([^;]*?\),#\d+,)\.([TF])\.\)",
                         lambda m: m.group(1) + (".F.)" if m.group(2) == "T" else ".T.)"), text)
    assert n == 6
    path.write_text(flipped)
    part = CadSurface.from_file(path)
    (top,) = part.chosen
    assert part.model.faces[top].normal[2] == pytest.approx(1.0)
    assert np.all(part.section(0.02).normals(T)[:, 2] > 0.999)


def test_a_plan_of_chosen_faces_is_simulated_on_those_faces(cad_files):
    from twin.pipeline.simulate import plan_surface

    path = cad_files["door-split"]
    up = CadSurface.from_file(path)
    assert len(up.chosen) == 2  # the top is split in two faces
    one = str(up.chosen[1])
    plan = plan_part(str(path), faces=one, methods={"sampler": "equal-arc"},
                     params={"sampler": {"sections": 3, "points": 9}}).plan
    assert plan.part.faces == one
    again = plan_surface(plan)  # "up" would be both faces: another hash, refused
    assert again.chosen == (int(one),) and again.sha256 == plan.part.sha256
    assert up.faces == ",".join(map(str, up.chosen))


def test_a_lone_piece_shorter_than_the_join_tolerance_is_no_loop():
    """A plane grazing a face's end cuts a piece whose ends lie within _JOIN_TOL of each other:
    that is a piece, not a closed loop (a whole solid)."""
    from twin.parts.cad import _JOIN_TOL, _chain

    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.3 * _JOIN_TOL, 0.0]])
    assert len(_chain([("piece", pts)], 1, "x = 0")) == 1
