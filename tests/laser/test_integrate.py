"""The laser stage as `twin simulate` runs it: files, report entries, determinism, and what a
wrong stand-off does to them (a synthetic one-stroke trajectory over the default part)."""

from __future__ import annotations

import json
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from twin.laser.cloud import read_ply
from twin.laser.integrate import LaserOptions, laser_frames, scan_and_evaluate
from twin.parts.load import load_part
from twin.registry import default_host
from twin.robot.cell import default_cell
from twin.scanners import resolve_scanner


@pytest.fixture(scope="module")
def setup():
    surface = load_part(None)
    # 400 points a profile (0.7 mm apart) keep the 1 mm coverage radius filled at a quarter of
    # the catalogue's rays.
    spec = replace(resolve_scanner(default_host()), points_per_profile=400)
    plan = SimpleNamespace(scanner=spec, seed=3, sides=())
    return surface, plan, default_cell()


def _stroke(surface, height=0.3, x=(-0.1, 0.1), dt=0.004, speed=0.05):
    """Laser poses along +x over the part's middle, looking down (quaternion wxyz of the frame
    X = -y, Y = +x, Z = -z), with a transit sample at each end."""
    n = round((x[1] - x[0]) / speed / dt) + 1
    t = np.arange(n + 2) * dt
    xs = np.concatenate([[x[0]], np.linspace(*x, n), [x[1]]])
    top = surface.bounds[1, 2]
    quat = np.array([0.0, 0.70710678, 0.70710678, 0.0])  # 180 deg about (1, 1, 0)/sqrt(2)
    tcp = np.column_stack([xs, np.zeros(n + 2), np.full(n + 2, top + height),
                           np.tile(quat, (n + 2, 1))])
    kind = np.array(["transit"] + ["scan"] * n + ["transit"])
    return SimpleNamespace(t=t, tcp=tcp, q=np.zeros((n + 2, 6)), kind=kind,
                           track=None)


def test_frames_follow_the_scan_samples(setup):
    surface, _, _ = setup
    traj = _stroke(surface)
    times, frames, joints = laser_frames(traj, 100.0)
    assert times[0] == pytest.approx(0.01) and len(times) == 400  # 0.0 is a transit sample
    np.testing.assert_allclose(frames[:, :3, 2], np.tile([0, 0, -1.0], (len(times), 1)),
                               atol=1e-9)
    np.testing.assert_allclose(frames[:, :3, 1], np.tile([1.0, 0, 0], (len(times), 1)),
                               atol=1e-9)
    assert not np.isnan(joints).any()


def test_scan_and_evaluate_writes_and_reports(setup, tmp_path):
    surface, plan, cell = setup
    traj = _stroke(surface, x=(-0.05, 0.05))
    out = scan_and_evaluate(plan, surface, cell, traj, tmp_path / "a")
    report = out.report
    files = report["laser"]["files"]
    assert set(files) == {"cloud", "coverage_map", "deviation_map"}
    for name in files.values():
        assert (tmp_path / "a" / name).stat().st_size > 0
    cloud, unit = read_ply(tmp_path / "a" / "cloud.ply")
    assert len(cloud) == report["points_captured"] > 50_000 and unit == surface.unit
    # One 0.1 m stroke covers part of the 500 x 250 mm part; the rest is reported.
    assert 0.05 < report["coverage_fraction"] < 0.5
    assert report["uncovered_regions_total"] >= 1
    assert report["uncovered_regions"][0]["area_mm2"] > 10_000
    assert report["deviation_cloud"]["std_deviation_mm"] == pytest.approx(0.02, abs=0.008)
    assert report["laser"]["frames"] == 200 and report["tracker"]["tracked_fraction"] >= 0
    assert out.timings["laser_scan_time_s"] == pytest.approx(2.0)
    json.dumps(report, allow_nan=False)

    again = scan_and_evaluate(plan, surface, cell, traj, tmp_path / "b", LaserOptions(maps=False))
    del report["laser"]["files"], again.report["laser"]["files"]
    assert again.report == report
    assert ((tmp_path / "a" / "cloud.ply").read_bytes()
            == (tmp_path / "b" / "cloud.ply").read_bytes())


def test_a_wrong_stand_off_loses_the_scan(setup, tmp_path):
    surface, plan, cell = setup
    traj = _stroke(surface, height=0.47, x=(-0.02, 0.02))  # beyond far = 0.425 m
    report = scan_and_evaluate(plan, surface, cell, traj, tmp_path,
                               LaserOptions(maps=False, tracker=False)).report
    assert report["points_captured"] == 0 and report["coverage_fraction"] == 0.0
    assert report["laser"]["rays_lost"]["range"] > 0
    assert report["max_deviation_mm"] is None and report["deviation_cmm_lines"]["missing"] > 0
    assert "tracker" not in report


def test_command_line_options():
    import argparse

    from twin.errors import InputError
    from twin.laser.options import add_arguments, options_from_args

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    opts = options_from_args(parser.parse_args(["--cmm-lines", "3,4", "--coverage-radius-mm",
                                                "0.5", "--raycaster", "pybullet"]))
    assert (opts.cmm.along_x, opts.cmm.along_y, opts.coverage_radius) == (3, 4, 0.0005)
    assert opts.raycaster == "pybullet" and opts.tracker is True
    assert options_from_args(parser.parse_args(["--no-laser"])) is None
    for bad in (["--raycaster", "nope"], ["--cmm-lines", "5"], ["--coverage-radius-mm", "0"],
                ["--coverage-radius-mm", "0.05"]):
        with pytest.raises(InputError):
            options_from_args(parser.parse_args(bad))


def test_link_poses_match_the_world(setup):
    from twin.laser.integrate import link_meshes, robot_movers
    from twin.robot.links import link_poses, load_chain
    from twin.sim.world import World

    surface, _, cell = setup
    joints = np.random.default_rng(0).uniform(-1.0, 1.0, (5, 6))
    with World(cell, surface.to_mesh()) as world:
        names = [n for n in link_meshes(cell.robot.urdf_path) if n in world.link_index]
        assert "base_link" in names and len(names) >= 7
        poses = link_poses(load_chain(str(cell.robot.urdf_path)), joints, names)
        for k, q in enumerate(joints):
            world.set_joints(q)
            for name in names:
                # PyBullet keeps link frames in single precision (5e-8 m seen on tool0).
                np.testing.assert_allclose(poses[name][k], world.link_pose(name), atol=2e-7)
        movers = robot_movers(cell, joints, default_host().create("raycasters", "embree"),
                              link_meshes(cell.robot.urdf_path))
    assert len(movers) == len(names)
    np.testing.assert_allclose(movers[0].poses, cell.part_T_base @ poses[names[0]], atol=1e-12)


def test_known_cad_z_interpolates_the_outline_only_near_its_ends():
    """Points across the whole outline, many within rounding of its ragged polylines: the
    shortcut between their extreme y gives what interpolating every point gives."""
    from twin.laser.integrate import _ray_top, known_cad_z

    surface = load_part(None)
    top = _ray_top(surface)
    rng = np.random.default_rng(5)
    n = 200_000
    x = rng.uniform(top[0, 0, 0] - 1e-3, top[-1, 0, 0] + 1e-3, n)
    lower = np.interp(x, top[:, 0, 0], top[:, 0, 1])
    upper = np.interp(x, top[:, -1, 0], top[:, -1, 1])
    y = rng.uniform(lower - 1e-3, upper + 1e-3)
    edge = rng.random(n) < 0.5  # half of them on a polyline, to the last few ulps
    y[edge] = np.where(rng.random(n) < 0.5, lower, upper)[edge] + rng.integers(-3, 4, n)[edge] \
        * np.spacing(0.125)
    points = np.column_stack([x, y, np.zeros(n)])
    normals = np.tile([0.0, 0.0, 1.0], (n, 1))
    normals[::7] = [1.0, 0.0, 0.0]  # facing sideways: never known
    face_z = rng.uniform(0.0, 0.04, n)
    inside = ((x > top[0, 0, 0]) & (x < top[-1, 0, 0]) & (y > lower) & (y < upper)
              & (normals[:, 2] > 0.1))
    expected = np.where(inside, face_z, np.nan)
    got = known_cad_z(surface, points, normals, face_z)
    assert np.array_equal(got, expected, equal_nan=True)
    assert 0 < np.count_nonzero(np.isnan(got)) < n
