"""A large mesh part, built at test time (twin.parts.synthetic): it loads and plans, its plan
lies on the part, and the whole twin flies it with the laser, whose cloud lies on the part the
mesh was cut from. Speed is bench/bench_aims_mesh.py's; this checks what the fast paths return."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from twin.laser.cloud import read_ply
from twin.parts.mesh import ClosestFaces
from twin.parts.synthetic import wavy_sheet, write_sheet_stl
from twin.planfile import read_plan

from helpers import twin_main

FACES = 200_000
SIZE_MM = (400.0, 300.0)
# The tessellation's chordal error: cells of ~1.1 mm on a wave of curvature <= 5 /m deviate
# by ~d^2 k / 8 ~ 1 um from the B-spline.
CHORD_M = 5e-6
SCAN_RATE_HZ = 25.0


@pytest.fixture(scope="module")
def big_sheet(tmp_path_factory):
    return write_sheet_stl(tmp_path_factory.mktemp("big") / "sheet.stl", FACES, SIZE_MM)


@pytest.fixture(scope="module")
def sheet_plan(big_sheet, tmp_path_factory):
    """`twin plan` of the sheet at a small budget: its plan.json."""
    out = tmp_path_factory.mktemp("big-plan")
    r = twin_main("plan", "--part", str(big_sheet), "--sampler", "equal-arc", "--set",
                  "sampler.sections=7", "--set", "sampler.points=31", "--out", str(out), "-q")
    assert r.returncode == 0, r.stdout + r.stderr
    return out / "plan.json"


@pytest.fixture(scope="module")
def sheet_scan(sheet_plan, tmp_path_factory):
    """`twin simulate` of that plan, the laser at a sixteenth of the scanner's points (25
    profiles a second of 200 points, ~68 k points; ~3 CPU s after the imports). Its coverage
    radius holds such a cloud's gaps: the plan's profiles, 0.5 mm apart at 100 Hz, lie 2 mm
    apart at 25 Hz."""
    out = tmp_path_factory.mktemp("big-scan")
    r = twin_main("simulate", str(sheet_plan), "--out", str(out), "--no-view", "-q",
                  "--profile-rate-hz", str(SCAN_RATE_HZ), "--points-per-profile", "200",
                  "--coverage-radius-mm", "3")
    return r, out


def test_a_large_mesh_plans_on_its_surface(sheet_plan):
    plan, exact = read_plan(sheet_plan), wavy_sheet(SIZE_MM)
    assert len(plan.sections) == 7 and plan.n_points == 7 * 31
    assert not plan.uncovered
    points = np.concatenate([s.points for s in plan.sections])
    normals = np.concatenate([s.normals for s in plan.sections])
    # on the part the mesh was cut from, as closely as its facets allow, with its normals
    assert exact.distance(points).max() < CHORD_M
    assert np.degrees(np.arccos(np.clip(np.sum(normals * exact.normals_at(points), axis=1),
                                        -1, 1))).max() < 0.5
    # the plan spans the sheet: first and last section near its ends, points across its width
    xs = [float(s.origin[0]) for s in plan.sections]
    assert xs[0] < -0.19 and xs[-1] > 0.19
    assert np.ptp(points[:, 1]) > 0.29
    # the reconstruction of a sheet this smooth from 7 x 31 points is within a millimetre
    assert 0 < plan.stats_extra["surface_max_mm"] < 1.0


def test_a_large_mesh_flies_and_scans_onto_its_surface(sheet_plan, sheet_scan):
    """The twin and the laser on the 200 k-face sheet. A broken stage shows here: a cloud in
    the wrong frame lies centimetres off the sheet, a scene missing the part captures nothing
    (coverage 0), a noise model not applied gives a spread of ~0, a mesh placed apart from
    the robot's world collides or loses its rays to the range."""
    result, out = sheet_scan
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((out / "report.json").read_text())
    plan = read_plan(sheet_plan)
    # every viewpoint and every sample of the trajectory reachable and clear
    assert report["ok"] and report["n_viewpoints"] == len(plan.viewpoints) == 14
    assert report["reachable_fraction"] == 1.0 == report["sample_reachable_fraction"]
    assert report["unreachable"] == [] and report["collisions"] == []
    with open(out / "trajectory.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == report["n_samples"]
    assert float(rows[-1]["time_s"]) == pytest.approx(report["home"]["program_time_s"])
    # a profile every 1/25 s of the scan strokes, each segment's profiles counted from its start
    laser = report["laser"]
    assert laser["frames_unreachable"] == 0
    assert abs(laser["frames"] - report["scan_time_s"] * SCAN_RATE_HZ) <= 2
    # the whole 400 x 300 mm sheet is seen (its wave adds ~1.6 % of area)
    assert report["coverage_fraction"] >= 0.99 and report["uncovered_regions_total"] == 0
    assert 400 * 300 < report["scanned_area_mm2"] < 1.03 * 400 * 300
    cloud = read_ply(out / "cloud.ply")[0]
    assert len(cloud.points) == report["points_captured"] > 50_000
    assert (np.abs(cloud.points[:, :2]) <= np.array(SIZE_MM) * 5e-4 + 1e-4).all()
    # On the exact sheet within the error model: sigma0 (1 + k_d u^2) / cos^p (incidence),
    # u <= 1 within the depth of field (twin.laser.scanner_model), five sigma per point at
    # most, plus the facets' chord; 68 k draws exceed 5 sigma with a chance of ~4 %.
    error = laser["error_model"]
    sigma = (error["sigma0_mm"] * 1e-3 * (1 + error["distance_gain"])
             / np.cos(cloud.incidence) ** error["incidence_power"])
    off = wavy_sheet(SIZE_MM).distance(cloud.points)
    assert (off < 5 * sigma + CHORD_M).all()
    rms = float(np.sqrt(np.mean(off ** 2))) * 1e3
    assert 0.5 * error["sigma0_mm"] < rms < 2 * error["sigma0_mm"]
    # the report's deviation figures are the cloud's own (against the mesh, a chord apart)
    for figures in (report["deviation_cloud"], report["deviation_cmm_lines"]):
        assert np.isfinite([figures["max_deviation_mm"], figures["std_deviation_mm"]]).all()
        assert figures["rms_deviation_mm"] == pytest.approx(rms, rel=0.15)
        assert figures["max_deviation_mm"] < 10 * error["sigma0_mm"]
    assert report["deviation_cloud"]["n"] >= 0.99 * len(cloud.points)
    lines = report["deviation_cmm_lines"]
    assert lines["n"] > 0.9 * lines["points"]


def test_closest_faces_among_faces_of_very_different_sizes():
    """The radius classes: a fan of long slivers beside small faces, and points near both,
    against every face."""
    from trimesh.triangles import closest_point

    rng = np.random.default_rng(5)
    fan = np.array([[0.0, 0.0, 0.0]] + [[1.0, y, 0.0] for y in np.linspace(0, 0.05, 9)])
    fan_faces = np.array([[0, k, k + 1] for k in range(1, 9)])
    grid = rng.uniform(-0.2, 0.0, (60, 3)) * [1, 1, 0.05]
    small = np.arange(60).reshape(20, 3) + len(fan)
    vertices, faces = np.vstack([fan, grid]), np.vstack([fan_faces, small])
    points = rng.uniform([-0.2, -0.2, -0.02], [1.0, 0.1, 0.02], (200, 3))
    feet, dist, which = ClosestFaces(vertices, faces).query(points)
    triangles = vertices[faces]
    for p, d, k, f in zip(points, dist, which, feet, strict=True):
        every = np.linalg.norm(closest_point(triangles, np.repeat(p[None], len(faces), 0)) - p,
                               axis=1)
        assert d == pytest.approx(every.min(), abs=1e-15)
        assert every[k] == pytest.approx(d, abs=1e-15)
        assert np.linalg.norm(f - p) == pytest.approx(d, abs=1e-15)
