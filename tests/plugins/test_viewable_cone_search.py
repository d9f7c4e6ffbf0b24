"""The viewable-cone planner's fast search gives what the plain greedy search gives, bit for bit:
the vectorised sectors, the slack-free screen, the remembered regions and the blockwise growth."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from twin.geometry import plane2d
from twin.geometry.constraints import met_without_slack, view_constraints
from twin.model import ScannerSpec, Section
from twin.pipeline.attitude import scanner_rotation
from twin_plugins.planners.viewable_cone import ViewableCone, _SectionPlanner, _vanished

SCANNERS = [ScannerSpec("wide", near=0.175, far=0.425, fov_deg=49.2, max_incidence_deg=60.0),
            ScannerSpec("narrow", near=0.1, far=0.3, fov_deg=20.0, max_incidence_deg=35.0)]


def random_section(seed: int, n: int, width: float, bumps: float, lean_deg: float) -> Section:
    """Points along a wavy curve in the plane x = 0.1, normals from the curve, some leaning out
    of the plane by up to lean_deg (beyond the incidence limit, some are unseen)."""
    rng = np.random.default_rng(seed)
    y = np.sort(rng.uniform(-width / 2, width / 2, n))
    z = bumps * np.sin(rng.uniform(5, 40) * y + rng.uniform(0, 6))
    dz = np.gradient(z, y) if n > 1 else np.zeros(1)
    lean = np.radians(rng.uniform(-lean_deg, lean_deg, n))
    inplane = np.column_stack([-dz, np.ones(n)]) / np.hypot(dz, 1)[:, None]
    normals = np.column_stack([np.sin(lean), np.cos(lean)[:, None] * inplane])
    points = np.column_stack([np.full(n, 0.1), y, z])
    return Section(origin=[0.1, 0.0, 0.0], normal=[1.0, 0.0, 0.0], points=points,
                   normals=normals)


def plain_position(sp: _SectionPlanner, group: list[int], region: plane2d.Ring,
                   toward: np.ndarray | None = None, weight: float = 0.0) -> np.ndarray | None:
    """`position` as first written: every candidate through `view_constraints`."""
    if len(region) < 3 or plane2d.area(region) <= 1e-12:
        return None
    axis = sp.axis2[group].sum(axis=0)
    axis /= max(np.linalg.norm(axis), 1e-12)
    target = sp.p2[group].mean(axis=0) + sp.scanner.best * axis
    if toward is not None:
        target = (1 - weight) * target + weight * ((toward - sp.section.origin) @ sp.basis.T)
    polygon = np.array(region)
    centre = polygon.mean(axis=0)
    nearest = plane2d.closest_point(region, target)
    candidates = np.vstack([nearest, 0.5 * (nearest + centre), centre,
                            centre + 0.9 * (polygon - centre)])
    order = np.argsort(np.linalg.norm(candidates - target, axis=1), kind="stable")
    sec = sp.section
    R = scanner_rotation(sec.normal, sec.normals[group])
    positions = sec.origin + candidates[order] @ sp.basis
    ok = view_constraints(sp.scanner, positions, R, sec.points[group], sec.normals[group])["ok"]
    feasible = np.flatnonzero(ok.all(axis=1))
    return positions[feasible[0]] if len(feasible) else None


def plain_greedy(sp: _SectionPlanner) -> tuple[list[tuple[list[int], np.ndarray]], list[int]]:
    """The search as first written: every trial through `plain_position`, one at a time."""
    groups, group, region, pos, unseen = [], [], None, None, []
    for i, own in enumerate(sp.regions):
        if own is None:
            unseen.append(i)
            continue
        if group:
            trial = plane2d.intersect(region, own)
            trial_pos = plain_position(sp, [*group, i], trial)
            if trial_pos is not None:
                group, region, pos = [*group, i], trial, trial_pos
                continue
            groups.append((group, pos))
        single = plain_position(sp, [i], own)
        if single is None:
            unseen.append(i)
            group, region, pos = [], None, None
        else:
            group, region, pos = [i], own, single
    if group:
        groups.append((group, pos))
    return groups, unseen


SECTIONS = dict(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 90),
                width=st.floats(0.01, 0.8), bumps=st.floats(0.0, 0.05),
                lean_deg=st.sampled_from([0.0, 30.0, 70.0]), scanner=st.sampled_from(SCANNERS),
                cone_angle=st.sampled_from(["incidence", "fov", "tighter"]))


@settings(max_examples=150, deadline=None)
@given(**SECTIONS)
def test_grow_is_the_plain_greedy_search(seed, n, width, bumps, lean_deg, scanner, cone_angle):
    section = random_section(seed, n, width, bumps, lean_deg)
    planner = ViewableCone(cone_angle=cone_angle)
    fast = _SectionPlanner(section, scanner, planner, planner.arc_steps)
    groups = fast.grow()
    want, unseen = plain_greedy(_SectionPlanner(section, scanner, planner, planner.arc_steps))
    assert fast.unseen == unseen
    assert [g for g, _ in groups] == [g for g, _ in want]
    for (_, got), (_, expected) in zip(groups, want, strict=True):
        assert got.tobytes() == expected.tobytes()


@settings(max_examples=100, deadline=None)
@given(**SECTIONS)
def test_screen_passes_only_trials_position_accepts(seed, n, width, bumps, lean_deg, scanner,
                                                    cone_angle):
    section = random_section(seed, n, width, bumps, lean_deg)
    planner = ViewableCone(cone_angle=cone_angle)
    sp = _SectionPlanner(section, scanner, planner, planner.arc_steps)
    members = [i for i, own in enumerate(sp.regions) if own is not None]
    regions = []
    for k in range(1, len(members) + 1):
        region = sp.region(members[:k])
        if _vanished(region):
            break
        regions.append(region)
    if not regions:
        return
    passed = sp.screen(members[:len(regions)], regions)
    for k in np.flatnonzero(passed).tolist():
        assert sp.position(members[:k + 1], regions[k]) is not None


@settings(max_examples=100, deadline=None)
@given(**SECTIONS, weight=st.floats(0.0, 1.0), lift=st.floats(0.0, 0.5))
def test_position_is_the_plain_one(seed, n, width, bumps, lean_deg, scanner, cone_angle, weight,
                                   lift):
    """On whole runs and halves of them, with and without a point to move towards."""
    section = random_section(seed, n, width, bumps, lean_deg)
    planner = ViewableCone(cone_angle=cone_angle)
    sp = _SectionPlanner(section, scanner, planner, planner.arc_steps)
    members = [i for i, own in enumerate(sp.regions) if own is not None]
    toward = section.points.mean(axis=0) + np.array([0.0, 0.05, lift])
    for group in (members[:1], members[:3], members[:len(members) // 2],
                  members[len(members) // 2:]):
        if not group:
            continue
        region = sp.region(group)
        for args in ((), (toward, weight)):
            got, want = sp.position(group, region, *args), plain_position(sp, group, region,
                                                                          *args)
            assert (got is None) == (want is None)
            if got is not None:
                assert got.tobytes() == want.tobytes()


@settings(max_examples=100, deadline=None)
@given(**SECTIONS)
def test_remembered_regions_are_the_intersections_in_order(seed, n, width, bumps, lean_deg,
                                                           scanner, cone_angle):
    section = random_section(seed, n, width, bumps, lean_deg)
    planner = ViewableCone(cone_angle=cone_angle)
    sp = _SectionPlanner(section, scanner, planner, planner.arc_steps)
    members = [i for i, own in enumerate(sp.regions) if own is not None]
    for group in (members, members[len(members) // 2:], members[:len(members) // 3]):
        if not group:
            continue
        region = sp.regions[group[0]]
        for i in group[1:]:
            region = plane2d.intersect(region, sp.regions[i]) if region else region
        assert sp.region(group) == region
        assert sp.region(group) == region  # asked again, from memory


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 40), arc_steps=st.integers(2, 12), radius=st.floats(0.01, 2.0),
       seed=st.integers(0, 2**32 - 1))
def test_sector_polygons_are_linspace_sectors(n, arc_steps, radius, seed):
    rng = np.random.default_rng(seed)
    apexes = rng.normal(size=(n, 2))
    directions = rng.uniform(-np.pi, np.pi, n)
    half = rng.uniform(0.0, 1.5, n)
    half[rng.random(n) < 0.2] = 0.0
    half[rng.random(n) < 0.1] = 1e-310  # a step that underflows to zero
    got = plane2d.sector_polygons(apexes, directions, half, radius, arc_steps)
    assert got.shape == (n, arc_steps + 2, 2)
    for i in range(n):
        angles = directions[i] + np.linspace(-half[i], half[i], arc_steps + 1)
        arc = apexes[i] + radius * np.column_stack([np.cos(angles), np.sin(angles)])
        assert got[i].tobytes() == np.vstack([apexes[i], arc]).tobytes()


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scanner=st.sampled_from(SCANNERS),
       shrink=st.floats(0.0, 1.0))
def test_met_without_slack_implies_view_constraints(seed, scanner, shrink):
    """Poses near every limit: where the screen passes a pair, the exact check passes it too,
    and the screen does pass most pairs well inside the limits."""
    rng = np.random.default_rng(seed)
    m, n = 6, 40
    points = rng.normal(scale=0.1, size=(n, 3))
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    direction = rng.normal(size=(m, n, 3))
    direction /= np.linalg.norm(direction, axis=2, keepdims=True)
    dist = rng.uniform(0.5 * scanner.near, 1.2 * scanner.far, (m, 1, 1))
    positions = (points + dist * direction)[:, 0]  # m poses, each at its own distance
    z = rng.normal(size=(m, 3))
    z = z / np.linalg.norm(z, axis=1, keepdims=True)
    x = np.cross(z, rng.normal(size=3))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    rotations = np.stack([x, np.cross(z, x), z], axis=2)
    for k in range(m):
        exact = view_constraints(scanner, positions[k], rotations[k], points, normals)["ok"]
        fast = met_without_slack(scanner, positions[k], rotations[k][:, 2], points, normals)
        assert not (fast & ~exact).any()
    # from the fan's bisector at the best distance, with gentle normals, nearly all pass
    best = points[0] - scanner.best * z[0]
    facing = -z[0] + shrink * 0.1 * normals
    facing /= np.linalg.norm(facing, axis=1, keepdims=True)
    fast = met_without_slack(scanner, best, z[0], points[:1], facing[:1])
    assert fast.all()


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(1, 8))
def test_padded_polygons_keep_means_and_insides(seed, count):
    rng = np.random.default_rng(seed)
    rings = []
    for _ in range(count):
        k = int(rng.integers(3, 14))
        angles = np.sort(rng.uniform(0, 2 * np.pi, k))
        ring = (rng.normal(size=2) + rng.uniform(0.01, 1) * np.column_stack(
            [np.cos(angles), np.sin(angles)])).tolist()
        if rng.random() < 0.3:  # clipping can repeat a vertex
            ring.insert(1, list(ring[0]))
        rings.append(ring)
    padded, counts = plane2d.pad_polygons(rings)
    assert counts.tolist() == [len(r) for r in rings]
    means = plane2d.vertex_means(padded, counts)
    targets = rng.normal(size=(count, 2))
    targets[::2] = means[::2]  # a convex ring's vertex mean lies inside it
    inside = plane2d.contains_strictly(padded, targets, 1e-15)
    for ring, mean, target, strictly in zip(rings, means, targets, inside, strict=True):
        assert np.allclose(mean, np.mean(ring, axis=0), rtol=0, atol=1e-12)
        nearest = plane2d.closest_point(ring, target)
        if strictly:
            assert nearest.tobytes() == target.tobytes()
    assert inside[::2].all()
