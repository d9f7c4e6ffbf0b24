"""The configuration margin's freedom: a stroke tilted about the laser line where that keeps
joints 1, 4 and 6 in their quadrants; reported where it would, flown only when asked, and then
written as flown."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from twin.geometry.quaternion import quaternion_to_matrix
from twin.planfile import read_plan
from twin.registry import default_host
from twin.robot import opw
from twin.robot.cell import default_cell
from twin.robot.motion import (
    MotionSettings,
    flown_viewpoints,
    laser_poses_in_part,
    motion_report,
    plan_motion,
    stroke_tilt,
)

# The default plan's seat as `twin place` found it (q1 23.4 deg from a quadrant boundary).
PLACED = "555.602,511.404,-212.5,0,0,-45.497"


@pytest.fixture(scope="module")
def placed(default_plan_dir):
    plan = read_plan(default_plan_dir / "plan.json")
    cell = default_cell(part_pose=PLACED)
    plain = plan_motion(plan, cell.robot, cell.base_T_part)
    tilted = plan_motion(plan, cell.robot, cell.base_T_part, MotionSettings(margin_tilt=True))
    return plan, cell, plain, tilted


def test_a_tilt_that_keeps_the_quadrants_is_reported_not_flown(placed):
    plan, cell, plain, _ = placed
    assert plain.tilts == {} and plain.tilt_fixes == {0: pytest.approx(math.radians(10.0))}
    report = motion_report(plan, plain, cell.robot)
    changes = {c["segment"]: c for c in report["configuration_changes"]}
    assert set(changes) == {0, 2}
    assert "tilt of 10 deg" in changes[0]["why"] and "no tilt within" in changes[2]["why"]
    assert report["configuration_tilts_deg"] == {"flown": {}, "would_keep_quadrants": {"0": 10.0}}


def test_flown_tilted_the_stroke_keeps_its_configuration_and_the_program_says_so(placed):
    plan, cell, _, tilted = placed
    assert tilted.tilts == {0: pytest.approx(math.radians(10.0))}
    report = motion_report(plan, tilted, cell.robot)
    assert [c["segment"] for c in report["configuration_changes"]] == [2]
    stroke = tilted.q[(tilted.segment == 0) & (tilted.kind == "scan")]
    assert np.ptp(opw.confdata(cell.robot, stroke)[:, :3], axis=0).max() == 0
    # The viewpoints as flown are where the twin's joints put the laser frame.
    positions, quats = flown_viewpoints(plan, tilted)
    vps = list(plan.path[0].viewpoints)
    at = laser_poses_in_part(cell.robot, cell.base_T_part, tilted.viewpoint_q[vps])
    np.testing.assert_allclose(at[:, :3], positions[vps], atol=1e-9)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", at[:, 3:], quats[vps])), 1, atol=1e-9)
    # The laser line on the surface stays: the pivot at the best stand-off does not move.
    best = plan.scanner.best
    for v, p, q in zip(vps, positions[vps], quats[vps], strict=True):
        plan_v = plan.viewpoints[v]
        was = plan_v.position + best * quaternion_to_matrix(plan_v.quaternion_wxyz[None])[0][:, 2]
        now = p + best * quaternion_to_matrix(q[None])[0][:, 2]
        np.testing.assert_allclose(now, was, atol=1e-9)
    # RAPID writes the flown poses; only the tilted stroke runs with ConfL \On.
    exporter = default_host().create("exporters", "rapid", {"margin_tilt": True})
    text = exporter.module_text(plan, cell, tilted)
    target = re.search(rf"CONST robtarget pV{vps[3]:04d} := \[\[([^\]]*)\]", text).group(1)
    np.testing.assert_allclose([float(x) for x in target.split(",")], positions[vps[3]] * 1e3,
                               atol=1e-3)
    assert text.count("ConfL \\Off;") == 1
    assert MotionSettings(margin_tilt=True) == exporter.motion_settings()


def test_in_the_hand_found_cell_no_tilt_keeps_q1(default_plan_dir):
    plan = read_plan(default_plan_dir / "plan.json")
    cell = default_cell()
    traj = plan_motion(plan, cell.robot, cell.base_T_part)
    assert traj.tilt_fixes == {}
    changes = motion_report(plan, traj, cell.robot)["configuration_changes"]
    assert changes and all("q1" in c["joints"] and "twin place" in c["why"] for c in changes)


@pytest.mark.parametrize("pose", [None, PLACED])
def test_the_tilts_left_unsolved_change_no_choice(default_plan_dir, monkeypatch, pose):
    """Where the plain stroke reaches every pose and joint 1 changes quadrant in either
    shoulder for a tilt, that tilt is not solved (motion._q1_turns): the choice is the full
    search's, and in the hand-found cell the shortcut is taken on every stroke."""
    import twin.robot.motion as motion

    plan = read_plan(default_plan_dir / "plan.json")
    cell = default_cell(part_pose=pose)
    strokes = [k for k, seg in enumerate(plan.path) if seg.kind == "scan"]
    settings = MotionSettings()
    taken = []
    turns = motion._q1_turns

    def counted(robot, poses):
        taken.append(turns(robot, poses))
        return taken[-1]

    monkeypatch.setattr(motion, "_q1_turns", counted)
    quick = [stroke_tilt(plan, k, cell.robot, cell.base_T_part, settings) for k in strokes]
    monkeypatch.setattr(motion, "_q1_turns", lambda robot, poses: False)
    full = [stroke_tilt(plan, k, cell.robot, cell.base_T_part, settings) for k in strokes]
    assert quick == full
    if pose is None:
        assert taken and all(taken)
