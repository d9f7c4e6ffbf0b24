"""The plan records which faces were scanned, and `twin simulate` loads those faces again."""

from __future__ import annotations

import json

import numpy as np
import trimesh

from twin.parts.load import load_part
from twin.pipeline.session import plan_part
from twin.pipeline.simulate import plan_surface
from twin.planfile import read_plan, write_plan


def _sheet_with_a_wall(path):
    """An open 200 x 100 mm sheet facing +Z whose height steps up 10 mm over 1 mm of y: a wall
    tilted ~84 deg that `--faces up` leaves out and `--faces all` scans."""
    x, y = np.linspace(0, 200, 21), np.concatenate([np.linspace(0, 50, 11), [51.0],
                                                   np.linspace(55, 100, 10)])
    xx, yy = np.meshgrid(x, y, indexing="ij")
    zz = 20 + 10 * (yy > 50.5)
    n = len(y)
    faces = [f for i in range(len(x) - 1) for j in range(n - 1)
             for f in ((i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1),
                       (i * n + j, (i + 1) * n + j + 1, i * n + j + 1))]
    trimesh.Trimesh(np.column_stack([xx.ravel(), yy.ravel(), zz.ravel()]), faces).export(path)
    return path


def test_a_plan_of_all_faces_is_simulated_on_all_faces(tmp_path):
    path = _sheet_with_a_wall(tmp_path / "wall.stl")
    plan = plan_part(str(path), faces="all", methods={"sampler": "equal-arc"},
                     params={"sampler": {"sections": 3, "points": 21}}).plan
    assert plan.part.faces == "all"
    write_plan(plan, tmp_path / "plan.json")
    again = read_plan(tmp_path / "plan.json")
    assert again.part.faces == "all"
    surface = plan_surface(again)
    assert surface.faces == "all"
    # The wall is part of every section: the reloaded part's section is the planned one.
    x = float(plan.sections[1].origin[0])
    planned, up = load_part(str(path), faces="all"), load_part(str(path))
    assert surface.section(x).length == planned.section(x).length
    assert planned.section(x).length > up.section(x).length + 0.009


def test_a_plan_file_without_faces_means_up(tmp_path):
    plan = plan_part(methods={"sampler": "equal-arc"},
                     params={"sampler": {"sections": 3, "points": 5}}).plan
    write_plan(plan, tmp_path / "plan.json")
    data = json.loads((tmp_path / "plan.json").read_text())
    assert data["part"].pop("faces") == "up"
    (tmp_path / "old.json").write_text(json.dumps(data))
    assert read_plan(tmp_path / "old.json").part.faces == "up"
