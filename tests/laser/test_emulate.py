"""The laser emulation: constraints, occlusion, the error model and determinism."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from laser.laser_scenes import PART, down_frames, make_caster, plate, scanner_spec, scene_of, wall

from twin.laser.emulate import Mover, emulate, emulate_detailed, frames_at, profile_times
from twin.laser.raycast import Scene, SceneBody
from twin.laser.scanner_model import ScannerOptics


def test_flat_plate_points_lie_on_the_plate(host, caster_name):
    spec = scanner_spec()
    caster = make_caster(host, caster_name, scene_of(part=plate()))
    cloud = emulate(down_frames(np.linspace(0.12, 0.28, 5)), spec, caster,
                    np.random.default_rng(0))
    assert len(cloud) == 5 * spec.points_per_profile  # the fan's 0.22 m fits on the plate
    np.testing.assert_allclose(cloud.points[:, 2], 0.0, atol=1e-6)
    np.testing.assert_allclose(cloud.normals, np.tile([0, 0, 1.0], (len(cloud), 1)), atol=1e-6)
    fan_half = np.radians(spec.fov_deg) / 2
    assert cloud.incidence.max() == pytest.approx(fan_half, abs=1e-3)
    np.testing.assert_array_equal(np.bincount(cloud.frame), [spec.points_per_profile] * 5)


def test_range_and_incidence_limits(host):
    caster = make_caster(host, "embree", scene_of(part=plate()))
    rng = np.random.default_rng(0)
    too_far = emulate_detailed(down_frames([0.2], height=0.5), scanner_spec(), caster, rng)
    assert len(too_far.cloud) == 0 and too_far.lost["range"] == 200
    # A bisector 60 deg off the normal: the fan spans 40-80 deg incidence, the limit is 70,
    # and the rays beyond 70 deg stay within range up to 74.6 deg.
    tilted = emulate_detailed(down_frames([0.0], height=0.12, tilt_deg=60), scanner_spec(),
                              caster, rng)
    assert 0 < len(tilted.cloud) < 200 and tilted.lost["incidence"] > 0
    assert tilted.cloud.incidence.max() <= np.radians(70) + 1e-9


def test_wall_hides_the_region_behind_it_from_the_laser(host, caster_name):
    """Laser from x = 0.1 tilted towards +x: the plate just behind the wall (x > 0.31) is in its
    shadow; without the wall the same frames see it."""
    spec = scanner_spec(far=0.6, cameras=2)
    frames = down_frames([0.1], height=0.25, tilt_deg=35)
    rng = np.random.default_rng(0)
    with_wall = emulate(frames, spec, make_caster(host, caster_name,
                                                  scene_of(part=plate(), wall=wall())), rng)
    open_plate = emulate(frames, spec, make_caster(host, caster_name, scene_of(part=plate())),
                         rng)
    # Shadow of the wall top (0.31, 0.1) seen from the laser at (0.1, 0.25): ends at x = 0.525,
    # beyond the plate, so nothing of the plate past the wall is lit.
    behind = lambda c: (c.points[:, 0] > 0.311) & (c.points[:, 2] < 1e-6)  # noqa: E731
    assert behind(open_plate).sum() > 10
    assert behind(with_wall).sum() == 0
    assert np.any(np.abs(with_wall.points[:, 0] - 0.30) < 1e-6)  # the wall's lit face


def test_wall_hides_points_from_one_camera(host):
    """The laser at x = 0.25 reaches over the 80 mm wall onto the plate behind it (x > 0.332);
    the first camera (scanner +X, world -x here: x = 0.13) would look at those points through
    the wall (up to x = 0.376), the second (x = 0.37) sees them."""
    frames = down_frames([0.25], height=0.3)
    scene = scene_of(part=plate(), wall=wall(x0=0.30, height=0.08))
    caster = make_caster(host, "embree", scene)
    rng = np.random.default_rng(0)
    one = emulate_detailed(frames, scanner_spec(cameras=1), caster, rng)
    two = emulate_detailed(frames, scanner_spec(cameras=2), caster, rng)
    band = lambda c: (c.points[:, 0] > 0.335) & (c.points[:, 0] < 0.358)  # noqa: E731
    assert one.lost["camera"] > 0 and band(one.cloud).sum() == 0
    assert band(two.cloud).sum() > 5 and two.lost["camera"] < one.lost["camera"]


def test_a_moving_body_occludes(host):
    """A plate carried through the fan at one frame removes that frame's points only."""
    spec = scanner_spec()
    frames = down_frames(np.full(3, 0.2))
    blocker = trimesh.creation.box([0.5, 0.05, 0.005])
    mover_caster = make_caster(host, "embree", Scene.of([SceneBody.from_mesh(9, blocker)]))
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, :3, 3] = [[0.2, 0.1, 5.0], [0.2, 0.1, 0.15], [0.2, 0.1, 5.0]]
    caster = make_caster(host, "embree", scene_of(part=plate()))
    result = emulate_detailed(frames, spec, caster, np.random.default_rng(0),
                              movers=[Mover(mover_caster, poses)])
    np.testing.assert_array_equal(np.bincount(result.cloud.frame, minlength=3),
                                  [spec.points_per_profile, 0, spec.points_per_profile])
    assert result.lost["laser_blocked"] == spec.points_per_profile


def test_a_moving_body_hides_points_from_the_camera_only(host):
    """A small box just below the camera, outside the laser fan, at the middle one of three
    frames (each its own chunk): the laser reaches the plate, but the camera loses the points
    whose sight lines pass through the box (the region a moving body is tested against reaches
    the camera, not only the fan)."""
    spec = scanner_spec()
    frames = down_frames(np.full(3, 0.2), height=0.3)  # scanner X is world -x: camera x = 0.08
    blocker = trimesh.creation.box([0.006, 0.01, 0.006])
    mover_caster = make_caster(host, "embree", Scene.of([SceneBody.from_mesh(9, blocker)]))
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, :3, 3] = [[0.082, 0.1, 5.0], [0.082, 0.1, 0.27], [0.082, 0.1, 5.0]]
    caster = make_caster(host, "embree", scene_of(part=plate()))
    free = emulate_detailed(frames, spec, caster, np.random.default_rng(0))
    hidden = emulate_detailed(frames, spec, caster, np.random.default_rng(0),
                              movers=[Mover(mover_caster, poses)],
                              chunk_rays=spec.points_per_profile)
    assert free.lost["camera"] == 0 and hidden.lost["laser_blocked"] == 0
    per_frame = np.bincount(hidden.cloud.frame, minlength=3)
    assert per_frame[0] == per_frame[2] == spec.points_per_profile
    assert 0 < hidden.lost["camera"] == spec.points_per_profile - per_frame[1]
    middle = hidden.cloud.points[hidden.cloud.frame == 1]
    assert middle[:, 0].min() > free.cloud.points[:, 0].min() + 0.01


@pytest.mark.parametrize(("height", "tilt"), [(0.30, 0.0), (0.20, 25.0), (0.42, 10.0)])
def test_noise_follows_the_error_model(host, height, tilt):
    """Residuals along the ray, divided by the documented sigma(d, theta), are unit normal."""
    spec = scanner_spec(noise_sigma=20e-6, points_per_profile=400)
    optics = ScannerOptics.from_spec(spec)
    frames = down_frames(np.linspace(0.15, 0.25, 60), height=height, tilt_deg=tilt)
    caster = make_caster(host, "embree", scene_of(part=plate()))
    cloud = emulate(frames, optics, caster, np.random.default_rng(1))
    origin = frames[cloud.frame, :3, 3]
    ray = cloud.points - origin
    measured = np.linalg.norm(ray, axis=1)
    direction = ray / measured[:, None]
    true = -origin[:, 2] / direction[:, 2]  # the plate is z = 0
    residual = measured - true
    sigma = optics.error.sigma(true, cloud.incidence)
    z = residual / sigma
    n = len(z)
    assert n > 10_000
    assert abs(z.mean()) < 4 / np.sqrt(n)
    assert z.std() == pytest.approx(1.0, abs=4 * np.sqrt(0.5 / n))
    if height == 0.42:  # near the far end the distance term has roughly doubled sigma
        assert np.median(sigma) > 1.6 * spec.noise_sigma


def test_error_model_values():
    optics = ScannerOptics.from_spec(scanner_spec(noise_sigma=20e-6))
    err, spec = optics.error, optics.spec
    assert err.sigma(np.array([spec.best]), np.array([0.0]))[0] == pytest.approx(20e-6)
    assert err.sigma(np.array([spec.far]), np.array([0.0]))[0] == pytest.approx(40e-6)
    assert err.sigma(np.array([spec.near]), np.array([0.0]))[0] == pytest.approx(40e-6)
    assert err.sigma(np.array([spec.best]), np.array([np.pi / 3]))[0] == pytest.approx(40e-6)


def test_same_seed_same_cloud(host, caster_name):
    spec = scanner_spec(noise_sigma=20e-6)
    caster = make_caster(host, caster_name, scene_of(part=plate(), wall=wall()))
    frames = down_frames(np.linspace(0.05, 0.35, 40), tilt_deg=15)
    a = emulate(frames, spec, caster, np.random.default_rng(7))
    b = emulate(frames, spec, caster, np.random.default_rng(7), chunk_rays=1000)
    c = emulate(frames, spec, caster, np.random.default_rng(8))
    for key in ("points", "normals", "incidence", "frame"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert not np.array_equal(a.points, c.points)


def test_profile_times_and_frames():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    times = profile_times(t, 2.0)
    np.testing.assert_allclose(times, np.arange(7) * 0.5)
    on = profile_times(t, 2.0, active=np.array([True, False, True, True]))
    np.testing.assert_allclose(on, [0.0, 0.5, 2.0, 2.5, 3.0])
    # Half-way between identity and 90 deg about z: 45 deg about z, position in the middle.
    q90 = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]
    tcp = np.array([[0, 0, 0, 1, 0, 0, 0], [2, 0, 0, *q90]], dtype=float)
    T = frames_at(np.array([0.0, 1.0]), tcp, np.array([0.5]))[0]
    np.testing.assert_allclose(T[:3, 3], [1, 0, 0], atol=1e-12)
    c = np.cos(np.pi / 4)
    np.testing.assert_allclose(T[:3, :3], [[c, -c, 0], [c, c, 0], [0, 0, 1]], atol=1e-12)


def test_emulate_targets_only(host):
    frames = down_frames([0.3], height=0.3)
    caster = make_caster(host, "embree", scene_of(part=plate(), wall=wall(x0=0.28)))
    cloud = emulate(frames, scanner_spec(cameras=2), caster, np.random.default_rng(0),
                    targets=[PART])
    assert len(cloud) > 0 and np.all(np.abs(cloud.points[:, 2]) < 1e-6)


def test_batches_and_workers_do_not_change_the_emulation(host):
    """The cloud's arrays are filled batch by batch at their offsets: any batch size, one
    worker or two, gives the same points, normals, face heights, ray counts and losses."""
    spec = scanner_spec(noise_sigma=20e-6)
    caster = make_caster(host, "embree", scene_of(part=plate(), wall=wall()))
    frames = down_frames(np.linspace(0.05, 0.35, 41), tilt_deg=15)
    runs = [emulate_detailed(frames, spec, caster, np.random.default_rng(3), chunk_rays=rays,
                             workers=workers, targets=[PART])
            for rays, workers in ((1 << 15, 2), (700, 1), (1900, 2), (10**7, 1))]
    for run in runs[1:]:
        for key in ("points", "normals", "incidence", "frame"):
            np.testing.assert_array_equal(getattr(run.cloud, key), getattr(runs[0].cloud, key))
        np.testing.assert_array_equal(run.face_z, runs[0].face_z)
        assert (run.rays, run.lost) == (runs[0].rays, runs[0].lost)
    # the wall hides points from the cameras: the per-batch camera path counts them
    assert runs[0].lost["camera"] > 0 and runs[0].lost["miss"] > 0
    # On the plate a point's face height is the plate's (zero, to single-precision casting),
    # whatever the noise moved the point by.
    np.testing.assert_allclose(runs[0].face_z, 0.0, atol=1e-6)
    assert np.abs(runs[0].cloud.points[:, 2]).max() > 1e-5
    assert not runs[0].cloud.points.flags.writeable and runs[0].cloud.points.base is None


def test_no_frames_and_no_hits_give_empty_clouds(host):
    caster = make_caster(host, "embree", scene_of(part=plate()))
    spec = scanner_spec()
    none = emulate_detailed(np.zeros((0, 4, 4)), spec, caster, np.random.default_rng(0))
    away = emulate_detailed(down_frames([5.0, 6.0]), spec, caster, np.random.default_rng(0))
    for run in (none, away):
        assert run.cloud.points.shape == (0, 3) and run.cloud.normals.shape == (0, 3)
        assert len(run.cloud.frame) == len(run.face_z) == 0
    assert away.lost["miss"] == away.rays == 2 * spec.points_per_profile
