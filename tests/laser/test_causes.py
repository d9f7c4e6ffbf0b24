"""Uncovered regions carry their largest cause; rays that meet the table are not misses."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from twin.laser.integrate import scan_and_evaluate
from twin.parts.load import load_part
from twin.registry import default_host
from twin.robot.cell import Seat, default_cell, place_seat
from twin.robot.robots import get_robot
from twin.scanners import resolve_scanner


def stroke(surface, x=(-0.2, 0.2), y=0.0, height=0.3, dt=0.004, speed=0.05):
    """Laser poses along +x at `y`, looking down, with a transit sample at each end."""
    n = round((x[1] - x[0]) / speed / dt) + 1
    xs = np.concatenate([[x[0]], np.linspace(*x, n), [x[1]]])
    quat = np.array([0.0, 0.70710678, 0.70710678, 0.0])
    tcp = np.column_stack([xs, np.full(n + 2, y), np.full(n + 2, surface.bounds[1, 2] + height),
                           np.tile(quat, (n + 2, 1))])
    kind = np.array(["transit"] + ["scan"] * n + ["transit"])
    return SimpleNamespace(t=np.arange(n + 2) * dt, tcp=tcp, q=np.zeros((n + 2, 6)),
                           kind=kind, track=None)


@pytest.fixture(scope="module")
def setup():
    surface = load_part(None)
    spec = replace(resolve_scanner(default_host()), points_per_profile=300)
    return surface, SimpleNamespace(scanner=spec, seed=1, sides=())


def test_a_table_cutting_the_part_is_named_as_the_cause(setup, tmp_path):
    surface, plan = setup
    honest = default_cell()
    # A seat 30 mm above the part's lowest point: the table top cuts through the part.
    T = np.array(honest.part_T_seat)
    T[2, 3] += 0.03
    lowered = Seat(T, np.array([[-0.25, -0.125], [0.25, 0.125]]))
    cut = place_seat(get_robot(), lowered, honest.base_T_seat)
    report = scan_and_evaluate(plan, surface, cut, stroke(surface), tmp_path / "cut").report
    assert report["laser"]["rays_lost"]["cell_body"] > 0
    causes = {r["cause"] for r in report["uncovered_regions"]}
    assert "table" in causes
    clean = scan_and_evaluate(plan, surface, honest, stroke(surface), tmp_path / "ok").report
    assert clean["laser"]["rays_lost"]["cell_body"] < report["laser"]["rays_lost"]["cell_body"]
    assert "table" not in {r["cause"] for r in clean["uncovered_regions"]}


def test_a_region_away_from_the_stroke_is_outside_the_strokes(setup, tmp_path):
    surface, plan = setup
    # One short stroke over a corner: most of the part is never under the laser line.
    traj = stroke(surface, x=(-0.24, -0.14), y=0.09)
    report = scan_and_evaluate(plan, surface, default_cell(), traj, tmp_path / "c").report
    regions = report["uncovered_regions"]
    assert regions and regions[0]["cause"] == "outside the strokes"
    far = [r for r in regions if r["centroid_mm"][0] > 0]
    assert far and all(r["cause"] == "outside the strokes" for r in far)
