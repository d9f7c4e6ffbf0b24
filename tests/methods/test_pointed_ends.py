"""Parts whose sweep ends at a point (a disc, a diamond, a sheet turned 30 deg, a sphere cap):
the sweep range ends where a section has room for its points (twin.parts.surface.with_room), so
every sampler plans them (docs/methods.md, "Where the sections stand")."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from twin.errors import InputError
from twin.parts.load import load_part
from twin.pipeline.plan import profile_spacing
from twin.pipeline.session import plan_part
from twin.registry import default_host
from twin.scanners import resolve_scanner

SAMPLERS = sorted(default_host().names("samplers"))
BUDGET = {"sampler": {"sections": 5, "points": 11}}


def _box(size, deg):
    b = trimesh.creation.box(size)
    b.apply_transform(trimesh.transformations.rotation_matrix(math.radians(deg), [0, 0, 1]))
    return b


MESHES = {
    "disc": lambda: trimesh.creation.cylinder(radius=120, height=30, sections=32),
    "diamond": lambda: _box((200, 200, 20), 45),
    "sheet30": lambda: _box((300, 150, 2), 30),
    # its end sections are in pieces (the cut next to the faceted rim of its upper faces)
    "sphere": lambda: trimesh.creation.icosphere(subdivisions=2, radius=100),
}
@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("pointed")
    out = {}
    for name, make in MESHES.items():
        out[name] = str(root / f"{name}.stl")
        make().export(out[name])
    return out


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("part", sorted(MESHES))
def test_every_sampler_plans_a_pointed_part(files, part, sampler):
    plan = plan_part(files[part], methods={"sampler": sampler}, params=BUDGET).plan
    surface = load_part(files[part])
    lo, hi = surface.bounds
    spacing = profile_spacing(resolve_scanner(default_host()))
    for s in plan.sections:
        p = np.asarray(s.points)
        assert len(p) == 11
        assert np.linalg.norm(np.diff(p, axis=0), axis=1).min() > 1e-6
        assert surface.distance(p).max() < 1e-6
        assert np.all(p >= lo - 1e-9) and np.all(p <= hi + 1e-9)
    for s in (plan.sections[0], plan.sections[-1]):
        p = np.asarray(s.points)
        # the end sections are long enough for their points (the sampler's own arc)
        assert np.linalg.norm(np.diff(p, axis=0), axis=1).sum() >= 0.99 * 10 * spacing


def test_a_part_too_small_for_the_points_is_bad_input(tmp_path):
    path = str(tmp_path / "tiny.stl")
    trimesh.creation.cylinder(radius=3, height=1, sections=32).export(path)
    with pytest.raises(InputError, match="no section is long enough for 41 points"):
        plan_part(path)
