"""Several set-ups (`twin place --setups`, `twin simulate --setups`): a part longer than the arm
reaches from one seat pose, split into regions each flown from its own pose, the clouds merged."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from twin.place.setups import (
    Piece,
    Reach,
    cover,
    holders,
    setups_from_file,
    subplan,
    units_of,
)
from twin.planfile import read_plan

from helpers import twin_main

ROOT = Path(__file__).resolve().parents[2]

# A cheap laser: the strip is 100 mm wide and the line far wider, so a sparse emulation still
# covers it (the coverage radius raised to the profile spacing).
SPARSE = ("--profile-rate-hz", "20", "--points-per-profile", "40", "--coverage-radius-mm", "15",
          "--no-view")


@pytest.fixture(scope="module")
def strip(tmp_path_factory):
    """The default part stretched to a 1.7 m x 0.1 m strip (the 0.9 m arm reaches ~1.2 m of a
    stroke across its front), planned at 7 x 7 and placed in set-ups."""
    from twin.parts.load import load_part

    tmp = tmp_path_factory.mktemp("setups")
    mesh = load_part().to_mesh()
    mesh.apply_transform(np.diag([3400.0, 400.0, 1000.0, 1.0]))
    mesh.export(tmp / "strip.stl")
    r = twin_main("plan", "--part", str(tmp / "strip.stl"), "--set", "sampler.sections=7",
                  "--set", "sampler.points=7", "--out", str(tmp / "p"))
    assert r.returncode == 0, r.stderr
    placed = twin_main("place", str(tmp / "p" / "plan.json"), "--setups", "auto", "--out",
                       str(tmp / "pl"), "--json")
    return tmp, placed


def test_no_single_seat_serves_the_strip_and_two_set_ups_do(strip):
    tmp, placed = strip
    assert placed.returncode == 0, placed.stdout + placed.stderr
    found = json.loads((tmp / "pl" / "place.json").read_text())
    summary = json.loads(placed.stdout)
    assert found["served"] and found["n_setups"] == 2 == summary["n_setups"]
    assert found["setups_asked"] == "auto" and found["unserved"] == []
    plan = read_plan(tmp / "p" / "plan.json")
    units = units_of(plan)
    # Every stretch of every stroke is flown by some set-up, and each set-up flew cleanly.
    for k in range(len(plan.scan_segments)):
        flown = [(p["from_mm"], p["to_mm"]) for s in found["setups"] for p in s["strokes"]
                 if p["stroke"] == k]
        for lo, hi in zip(units.start[units.stroke == k], units.end[units.stroke == k],
                          strict=True):
            assert any(a <= lo * 1e3 + 1e-2 and hi * 1e3 <= b + 1e-2 for a, b in flown)
    assert all(s["flown_ok"] and s["reachable_fraction"] == 1.0 for s in found["setups"])


def test_the_set_ups_fly_and_their_clouds_merge_with_an_overlap(strip):
    tmp, _ = strip
    r = twin_main("simulate", str(tmp / "p" / "plan.json"), "--setups",
                  str(tmp / "pl" / "place.json"), *SPARSE, "--out", str(tmp / "s"))
    assert r.returncode == 0, r.stdout + r.stderr
    report = json.loads((tmp / "s" / "report.json").read_text())
    assert report["ok"] and report["passed"] and report["n_setups"] == 2
    assert report["reachable_fraction"] == 1.0 and report["collisions"] == []
    own = [s["coverage_fraction"] for s in report["setups"]]
    assert report["coverage_fraction"] >= 0.99 and max(own) < report["coverage_fraction"]
    overlap = report["overlap"]
    assert 0 < overlap["area_mm2"] == overlap["pairs"][0]["area_mm2"]
    # Union = one + two - both, by area.
    area = report["scanned_area_mm2"]
    union = sum(own) * area - overlap["area_mm2"]
    assert union == pytest.approx(report["coverage_fraction"] * area, abs=2.0)
    # Each set-up flies as twin place reported it (test_the_search_flies_... says why).
    found = json.loads((tmp / "pl" / "place.json").read_text())
    assert [s["cycle_time_s"] for s in report["setups"]] == [
        s["cycle_time_s"] for s in found["setups"]]
    assert report["cycle_time_s"] == pytest.approx(
        sum(json.loads((tmp / "s" / s["folder"] / "report.json").read_text())["cycle_time_s"]
            for s in report["setups"]), abs=1e-3)
    assert (tmp / "s" / "cloud.ply").stat().st_size > 0
    assert "union of the set-ups" in r.stdout and "set-up 2:" in r.stdout


def test_the_search_flies_each_set_up_as_its_place_json_records_it(strip):
    """What twin place reports of a set-up is the flight that twin simulate --setups makes of
    its place.json entry: the same strokes, a cut between viewpoints to the bit, and the same
    seat pose. (door-skin's set-up 2 showed 39.84 s in place and flew 47.92 s: its cut ends,
    read back 0.4 um off, tipped its first stroke's IK branch between two mirrored ones whose
    costs differ by 1e-16.) The twin is not needed here: the flights are recorded."""
    from twin.pipeline.simulate import plan_surface
    from twin.place.search import turned_strokes
    from twin.place.setups import FreeSeats, search_setups
    from twin.robot.cell import surface_seat
    from twin.robot.robots import DEFAULT_ROBOT, get_robot

    tmp, _ = strip
    plan = read_plan(tmp / "p" / "plan.json")
    robot = get_robot(DEFAULT_ROBOT, mount=plan.scanner.mount)
    seat = surface_seat(plan_surface(plan))
    flown = []
    found = search_setups(plan, robot, seat, FreeSeats(robot, seat), fly=recording(flown))
    recorded = setups_from_file(json.loads(json.dumps(found.to_dict())), plan, "place.json")
    assert len(flown) == len(recorded) == len(found.setups) >= 2
    for (sub, pose), (part_pose, pieces, _) in zip(flown, recorded, strict=True):
        again, _, turned = subplan(plan, pieces)
        again = turned_strokes(again, turned)
        assert np.array_equal(pose, part_pose)
        assert [s.viewpoints for s in sub.path] == [s.viewpoints for s in again.path]
        for a, b in zip(sub.viewpoints, again.viewpoints, strict=True):
            assert np.array_equal(a.position, b.position)
            assert np.array_equal(a.quaternion_wxyz, b.quaternion_wxyz)


def recording(flown: list):
    """A set-up search's `fly` that records each flight (plan, seat pose) and reports it clean,
    without the twin: for what the search decides by IK alone."""
    def fly(sub, pose):
        flown.append((sub, pose))
        return {"ok": True, "reachable_fraction": 1.0, "sample_reachable_fraction": 1.0,
                "cycle_time_s": float(len(flown)), "collisions": [], "unreachable": []}
    return fly


def test_on_a_track_the_set_up_search_moves_the_base_under_each_pose(strip):
    """On examples/cells/linear-track.toml one seat pose serves the 1.7 m strip that the arm
    alone serves in two set-ups: the search scores each pose with the base moved under it (as
    the flights and twin place without --setups do), and place.json names the track."""
    from twin.pipeline.simulate import plan_surface
    from twin.place.auto import fixed_spec
    from twin.place.setups import FreeSeats, search_setups
    from twin.robot.cell import place_seat, surface_seat
    from twin.robot.cell_file import read_cell
    from twin.robot.robots import get_robot

    tmp, placed = strip
    plan = read_plan(tmp / "p" / "plan.json")
    spec = read_cell(ROOT / "examples" / "cells" / "linear-track.toml")
    robot = get_robot(spec.robot, mount=plan.scanner.mount)
    seat = surface_seat(plan_surface(plan))
    track = place_seat(robot, seat, np.eye(4), fixed_spec(spec)).track
    flown = []
    found = search_setups(plan, robot, seat, FreeSeats(robot, seat), fly=recording(flown),
                          track=track)
    assert json.loads(placed.stdout)["n_setups"] == 2  # without the track
    assert len(found.setups) == 1 and found.served and not found.unserved
    assert found.to_dict()["track"]["name"] == "track"
    # Not turned about axis 1 (the track does not turn with the layout): one flight.
    assert len(flown) == 1


def test_set_ups_of_another_plan_are_refused(strip, default_plan_dir):
    tmp, _ = strip
    with pytest.raises(Exception, match="another plan"):
        setups_from_file(json.loads((tmp / "pl" / "place.json").read_text()),
                         read_plan(default_plan_dir / "plan.json"), "place.json")


def test_a_cut_between_viewpoints_lies_on_the_stroke(default_plan_dir):
    plan = read_plan(default_plan_dir / "plan.json")
    seg = plan.scan_segments[0]
    ends = [plan.viewpoints[v].position for v in seg.viewpoints]
    total = float(sum(np.linalg.norm(np.diff(ends, axis=0), axis=1)))
    sub, order, turned = subplan(plan, [Piece(0, 0.25 * total, 0.75 * total, turned=True)])
    assert turned == (0,) and len(sub.scan_segments) == 1
    assert order[0] == -1 and order[-1] == -1 and all(v >= 0 for v in order[1:-1])
    cut = sub.viewpoints[0].position
    # On the polyline through the stroke's viewpoints: between two consecutive ones.
    gaps = [np.linalg.norm(cut - a) + np.linalg.norm(cut - b) - np.linalg.norm(b - a)
            for a, b in itertools.pairwise(ends)]
    assert min(gaps) < 1e-9


def test_the_cover_takes_the_fewest_and_holds_each_stretch_once():
    # Three poses over six stretches of one stroke: 0 serves 0..3, 1 serves 2..5, 2 serves 5.
    served = np.zeros((3, 6), dtype=bool)
    served[0, :4] = served[1, 2:] = served[2, 5] = True
    margin = np.where(served, 0.2, -np.inf)
    chosen, held = cover(Reach(served, margin, served.astype(int)), np.ones(6),
                         np.zeros(6, dtype=int), None)
    assert sorted(chosen) == [0, 1]
    assert [chosen[h] for h in held] in ([0, 0, 0, 0, 1, 1], [0, 0, 1, 1, 1, 1], [0, 0, 0, 1, 1, 1])
    # Nothing serves stretch 2: it is held by none, and one set-up leaves some unserved.
    served[:, 2] = False
    assert holders(served[:2], np.where(served[:2], 0.2, -np.inf),
                   np.zeros(6, dtype=int))[2] == -1
    chosen, held = cover(Reach(served, np.where(served, 0.2, -np.inf), served.astype(int)),
                         np.ones(6), np.zeros(6, dtype=int), 1)
    assert len(chosen) == 1 and (held == -1).sum() >= 2


def test_a_turntable_set_up_turns_the_seat_about_the_turntables_axis(tmp_path):
    from twin.place.auto import fixed_spec, setup_space
    from twin.robot.cell import default_seat, format_pose
    from twin.robot.cell_file import read_cell
    from twin.robot.robots import get_robot

    spec = read_cell("examples/cells/turntable.toml")
    space = setup_space(get_robot("irb1200-5-90"), default_seat(), spec)
    assert not space.centre and space.grid()[[0, -1], 0].tolist() == [-180.0, 180.0]
    poses = space.poses(np.array([[0.0], [90.0]]))
    assert format_pose(poses[0]) == "1050,0,-100,0,0,0"
    assert format_pose(poses[1]) == "1050,0,-100,0,0,90"  # turned in place about its axis
    assert space.describe(np.array([90.0])) == {"turntable_deg": 90.0}
    assert fixed_spec(spec).axes == () and fixed_spec(None) is None


def test_a_turntable_turn_is_timed_by_its_speed_and_acceleration():
    from twin.pipeline.setups import turn_time

    # 90 deg/s, 180 deg/s^2: full speed after 0.5 s and 22.5 deg.
    speed, acc = np.radians(90.0), np.radians(180.0)
    assert turn_time(np.radians(180.0), speed, acc) == pytest.approx(2.5)
    assert turn_time(np.radians(45.0), speed, acc) == pytest.approx(1.0)
    assert turn_time(0.0, speed, acc) == 0.0


def test_a_set_up_holding_no_stretch_has_no_units(default_plan_dir):
    """A candidate that serves nothing yields an empty subset (the turntable's refinement met
    one on the default part and crashed), and a subset keeps its units' own poses."""
    units = units_of(read_plan(default_plan_dir / "plan.json"))
    empty = units.subset([])
    assert len(empty) == 0 and empty.poses.shape == (0, 4, 4)
    last = units.subset([len(units) - 1])
    assert np.array_equal(last.poses, units.poses[units.starts[-1]:])
