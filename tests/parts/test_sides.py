"""A closed part's sides (twin.parts.sides, twin.pipeline.sides): the split, each side's plan
and the joined plan. Parts are generated here; plans use a small sampling budget."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh

from twin.errors import InputError
from twin.parts.load import load_part
from twin.parts.sides import SidedSurface
from twin.planfile import plan_from_dict, plan_to_dict

BUDGET = {"sampler": {"sections": 4, "points": 12}}
CHEAP = {"sampler": "equal-arc"}  # the sides' plans are the subject, not the sampler


def _write(mesh: trimesh.Trimesh, path) -> str:
    mesh.export(path)
    return str(path)


@pytest.fixture(scope="module")
def parts(tmp_path_factory) -> dict[str, str]:
    """A 300 x 200 x 120 mm box, a cylinder (r 90, h 150 mm), a rounded box, and the box
    turned by 30 deg and moved 2 m off its file's origin, all in mm."""
    folder = tmp_path_factory.mktemp("sides")
    box = trimesh.creation.box(extents=(300.0, 200.0, 120.0))
    box.apply_translation((0, 0, 60))
    cylinder = trimesh.creation.cylinder(radius=90.0, height=150.0, sections=64)
    rounded = trimesh.creation.capsule(height=100.0, radius=40.0, count=(16, 16))
    rounded.apply_scale((2.0, 1.0, 1.0))  # a rounded slab lying on its side
    turned = box.copy()
    turned.apply_transform(trimesh.transformations.rotation_matrix(math.radians(30), (0, 0, 1)))
    turned.apply_translation((2000.0, -500.0, 300.0))
    return {name: _write(mesh, folder / f"{name}.stl")
            for name, mesh in (("box", box), ("cylinder", cylinder), ("rounded", rounded),
                               ("turned", turned))}


@pytest.mark.parametrize("name", ["box", "cylinder", "rounded", "turned"])
def test_every_face_but_the_seat_is_in_one_side(parts, name):
    part = load_part(parts[name], faces="all")
    assert isinstance(part, SidedSurface)
    split = part.split
    owner = np.zeros(len(split.outward), dtype=int)
    for side in split.sides:
        owner[side.faces] += 1
        # each side faces its own direction: an open height field in its frame
        assert np.all(split.outward[side.faces] @ side.direction > 0.3)
        assert np.allclose(side.R.T @ side.R, np.eye(3), atol=1e-12)
        assert np.allclose(side.R[:, 2], side.direction)
    for u in split.unscanned:
        owner[u.faces] += 1
        assert np.all(split.outward[u.faces][:, 2] < -math.cos(math.radians(45)))
    assert np.all(owner == 1)
    seat = [u for u in split.unscanned if u.what == "seat"]
    assert len(seat) == 1
    area = sum(s.area for s in split.sides) + sum(u.area for u in split.unscanned)
    assert area == pytest.approx(split.total_area)


def test_a_box_has_a_top_and_four_walls_whatever_its_turn(parts):
    for name, turn in (("box", 0.0), ("turned", 30.0)):
        split = load_part(parts[name], faces="all").split
        assert [s.name.split()[0] for s in split.sides] == ["top"] + ["side"] * 4
        c, s = math.cos(math.radians(turn)), math.sin(math.radians(turn))
        want = [(0, 0, 1), (c, s, 0), (-s, c, 0), (-c, -s, 0), (s, -c, 0)]
        assert np.allclose([d.direction for d in split.sides], want, atol=1e-9)
        assert [round(d.area * 1e6) for d in split.sides] == [60000, 24000, 36000, 24000, 36000]
        assert split.unscanned[0].area * 1e6 == pytest.approx(60000)


@pytest.fixture(scope="module")
def cylinder_plan(parts):
    from twin.pipeline.session import plan_part

    return plan_part(parts["cylinder"], faces="all", methods=CHEAP, params=BUDGET).plan


def test_each_side_is_planned_on_the_part(cylinder_plan, parts):
    plan = cylinder_plan
    part = load_part(parts["cylinder"], faces="all")
    assert [s.name for s in plan.sides] == [s.name for s in part.split.sides]
    for side in plan.sides:
        first, last = side.sections
        pts = np.concatenate([plan.sections[k].points for k in range(first, last + 1)])
        normals = np.concatenate([plan.sections[k].normals for k in range(first, last + 1)])
        assert part.distance(pts).max() < 1e-9
        # the side's points face its way, out of the part
        assert np.all(normals @ side.direction > 0.3)
        for k in range(first, last + 1):
            # each plane runs along the side's sweep, across the side's normal
            assert abs(plan.sections[k].normal @ side.direction) < 1e-9
    # every viewpoint looks at its points from outside the part
    for v in plan.viewpoints:
        sec = plan.sections[v.section]
        for c in v.covers:
            assert (v.position - sec.points[c]) @ sec.normals[c] > 0.1
    assert not plan.uncovered
    seat = plan.unscanned[0]
    assert seat.what == "seat" and seat.share == pytest.approx(math.pi * 0.09**2 / (
        2 * math.pi * 0.09**2 + 2 * math.pi * 0.09 * 0.15), rel=0.01)


def test_the_plan_file_records_each_strokes_side(cylinder_plan):
    data = json.loads(json.dumps(plan_to_dict(cylinder_plan)))
    sides = [g["side"] for g in data["path"] if g["kind"] == "scan"]
    assert sorted(set(sides)) == list(range(len(data["sides"])))
    assert data["unscanned"][0]["what"] == "seat"
    again = plan_from_dict(data)
    assert [s.sections for s in again.sides] == [s.sections for s in cylinder_plan.sides]
    scans = [g for g in data["path"] if g["kind"] == "scan"]
    scans[0]["side"] = scans[-1]["side"]
    with pytest.raises(InputError, match="scan segment 0 says side"):
        plan_from_dict(data)
    data = json.loads(json.dumps(plan_to_dict(cylinder_plan)))
    data["sides"][1]["sections"][0] += 1
    with pytest.raises(InputError, match="sides must hold the sections in order"):
        plan_from_dict(data)


def test_a_fixed_sweep_is_refused_for_a_sided_part(parts):
    from twin.pipeline.session import plan_part

    with pytest.raises(InputError, match="each swept along their own long side"):
        plan_part(parts["box"], faces="all", sweep="x", methods=CHEAP, params=BUDGET)


def test_a_closed_part_is_split_about_the_scanning_side_it_is_given_or_refused(parts):
    """load_part's `up` (the plan's scanning side, twin simulate passes it) reaches a closed
    part's sides: +Z is what they are split about; another is refused, not dropped (a part
    levelled for its plan would otherwise be scanned on other sides than planned)."""
    part = load_part(parts["box"], faces="all", up=np.array([0.0, 0.0, 1.0]))
    assert isinstance(part, SidedSurface) and part.split.sides[0].name == "top"
    with pytest.raises(InputError, match=r"split about \+Z"):
        load_part(parts["box"], faces="all", up=np.array([1.0, 0.0, 0.0]))


def test_coverage_counts_each_side_and_splits_no_slivers(parts, cylinder_plan):
    """The coverage split of a cylinder's sliver faces (64 wall faces 150 x 9 mm) keeps their
    area without 1 x 0.06 mm triangles; a cloud on one side covers that side alone."""
    from twin.evaluate.coverage import covered_by, scanned_surface
    from twin.evaluate.sides import sides_of_coverage, split_sides_of
    from twin.laser.integrate import coverage_faces

    part = load_part(parts["cylinder"], faces="all")
    mesh, min_z = coverage_faces(part)
    assert len(mesh.faces) == np.count_nonzero(part.split.scanned)  # the seat is left out
    scanned = scanned_surface(mesh, 2e-3, min_z)
    assert scanned.areas.sum() == pytest.approx(part.scanned.area, rel=1e-12)
    assert len(scanned.areas) < 0.5 * sum(
        int(np.ceil(np.linalg.norm(t - np.roll(t, 1, axis=0), axis=1).max() / 2e-3)) ** 2
        for t in mesh.triangles)
    label = split_sides_of(part, scanned)
    # each split triangle lies in a face of its own side
    for k, side in enumerate(part.split.sides):
        mine = scanned.centroids[label == k]
        assert np.all(part.normals_at(mine[::97]) @ side.direction > 0.3)
    # A cloud on side 1's own faces (every 1 mm of them), found covered as any cloud is.
    cloud = []
    for a, b, c in np.asarray(part.to_mesh().triangles)[part.split.sides[1].faces]:
        n = int(np.ceil(max(np.linalg.norm(a - b), np.linalg.norm(b - c),
                            np.linalg.norm(c - a)) / 1e-3))
        i, j = np.array([(i, j) for i in range(n + 1) for j in range(n + 1 - i)]).T / n
        cloud.append(i[:, None] * a + j[:, None] * b + (1 - i - j)[:, None] * c)
    covered = covered_by(scanned, np.concatenate(cloud))
    fractions = [s["coverage_fraction"] for s in
                 sides_of_coverage(cylinder_plan, part, scanned, covered)["sides"]]
    # Side 1 whole; the others only along their borders with it (within the 2 mm radius).
    assert fractions[1] == 1.0
    assert all(f < 0.05 for k, f in enumerate(fractions) if k != 1)
    report = sides_of_coverage(cylinder_plan, part, scanned, covered)
    assert report["unscanned"][0]["what"] == "seat"


def test_a_rounded_lower_edge_is_seen_from_below_the_seat_beside_the_table(tmp_path):
    """A rounded box's walls face down near its bottom: their viewpoints stand below the
    part's lowest point, beside the table, which a plan with sides may hold (the twin judges
    reach, collisions and the table's shadow); an open part's plan may not."""
    from twin.pipeline.session import plan_part

    mesh = trimesh.creation.box(extents=(300.0, 200.0, 120.0)).subdivide().subdivide()
    v = mesh.vertices / (150.0, 100.0, 60.0)
    mesh.vertices = v / ((v**6).sum(axis=1) ** (1 / 6))[:, None] * (150.0, 100.0, 60.0)
    path = _write(mesh, tmp_path / "rounded.stl")
    plan = plan_part(path, faces="all", methods=CHEAP, params=BUDGET).plan
    bottom = plan.part.bounds[0][2]
    assert any(v.position[2] < bottom for v in plan.viewpoints)
    assert not plan.uncovered
    data = json.loads(json.dumps(plan_to_dict(plan)))
    assert len(plan_from_dict(data).sides) == 5
    del data["sides"], data["unscanned"]
    with pytest.raises(InputError, match="below the part's lowest point"):
        plan_from_dict(data)
