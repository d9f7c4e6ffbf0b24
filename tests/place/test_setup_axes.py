"""Set-ups on a cell's external axes: a turntable whose first-found angle turns into the
robot, and a cell with both a track under the robot and a turntable under the part."""

from __future__ import annotations

import json

from helpers import track_axis, turntable_cell, twin_main

# The default part on a turntable 600 mm out turning -90..180 deg, a 1100 mm bar fixed to the
# seat beside it: the search's first angle (70 deg) serves the plan and flies cleanly, but
# every turn to a positive angle sweeps the bar's end through the robot's base; the negative
# ones clear it.
BAR = turntable_cell("600,0,0,0,0,0", (-90, 180), extra="""
[[obstacle]]
name = "bar"
box_mm = [1100, 80, 150]
frame = "seat"
pose = "0,220,75,0,0,0"
""")

# The robot on a 1 m track along the cell's +Y, the part on a turntable 600 mm out.
TRACK = track_axis((-500, 500), name="track", jerk_mm_s3=200000)


def test_the_set_up_search_avoids_an_angle_whose_turn_collides(tmp_path, default_plan_dir):
    (tmp_path / "bar.toml").write_text(BAR)
    r = twin_main("place", str(default_plan_dir / "plan.json"), "--cell",
                  str(tmp_path / "bar.toml"), "--out", str(tmp_path / "P"), "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    place = json.loads((tmp_path / "P" / "place.json").read_text())
    assert place["served"] and all(t["clear"] for t in place["turntable_turns"])
    assert all(s["turntable_deg"] <= 0 for s in place["setups"])
    assert json.loads(r.stdout)["turntable_turns"] == place["turntable_turns"]


def test_a_cell_with_a_track_and_a_turntable_flies_the_angles_with_the_track(
        tmp_path, default_plan_dir):
    (tmp_path / "both.toml").write_text(turntable_cell("600,0,0,0,0,0", extra=TRACK))
    out = tmp_path / "S"
    r = twin_main("simulate", str(default_plan_dir / "plan.json"), "--cell",
                  str(tmp_path / "both.toml"), "--no-laser", "--no-view", "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["ok"] and "turntable" in report and "the robot on track track" in r.stdout
    own = [json.loads((out / s["folder"] / "report.json").read_text())["track"]
           for s in report["setups"]]
    track = report["track"]
    assert [s["range_mm"] for s in track["setups"]] == [t["range_mm"] for t in own]
    assert track["range_mm"] == [min(t["range_mm"][0] for t in own),
                                 max(t["range_mm"][1] for t in own)]
    assert -500 <= track["range_mm"][0] < track["range_mm"][1] <= 500
    assert track["max_speed_ratio"] == max(t["max_speed_ratio"] for t in own) <= 1.0
    # The turns are checked with the robot at its home on the track.
    assert all(t["clear"] for t in report["turntable"]["turns"])
    assert "track track: follows the laser in every set-up" in r.stdout
