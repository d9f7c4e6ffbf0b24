"""The laser stage of `twin simulate`: emulate the scan along the trajectory, evaluate it, write
DIR/cloud.ply, DIR/coverage.png, DIR/deviation.png and return the report's additions.

Scene. The static scene is the part (body 0, re-tessellated finely for parametric parts so the
ray hits sit on the CAD surface within ~1 um) and the table (body 1), in the part frame. Only
hits on the part become points. With `robot_occlusion`, every robot link with collision geometry
(the scanner housing included) is a moving occluder, posed at each laser frame from the
trajectory's joints. Frames whose joints have no IK solution capture nothing: the robot cannot
be there.

Frames. Laser profiles every 1/profile_rate along the trajectory, while the sample is a scan
sample (or always, with `laser_during="all"`), the laser pose interpolated (slerp) between
trajectory samples and the joints linearly.

Wall-clock figures go to the returned timings (for timings.json), never into the report, so the
same plan and seed give the same report and the same cloud.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache
from itertools import pairwise
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..evaluate.coverage import (
    DEFAULT_MIN_NORMAL_Z,
    DEFAULT_RADIUS,
    Coverage,
    coverage_map,
    coverage_of,
    scanned_surface,
)
from ..evaluate.deviation import FITS, CmmLines, deviation, deviation_map
from ..evaluate.maps import draw_map, prepare_matplotlib
from ..evaluate.sides import sides_of_coverage
from ..parallel import Ahead, fork_ahead
from .causes import region_causes
from .cloud import write_ply
from .emulate import Mover, emulate_detailed, frames_at, profile_times
from .options import DURING
from .raycast import Scene, SceneBody, SceneRayCaster
from .scanner_model import ScannerOptics
from .tracker import Tracker, targets_on, track, tracking_report

if TYPE_CHECKING:
    import trimesh

    from ..model import Plan, ScannerSpec
    from ..parts.mesh import MeshArrays
    from ..parts.surface import Surface
    from ..robot.cell import Cell
    from ..robot.motion import Trajectory
    from ..sim.world import World

PART_BODY, TABLE_BODY = 0, 1
# Regions the summary names, largest first (report.json lists more).
SUMMARY_REGIONS = 5
MAP_FILES = {"coverage_map": "coverage.png", "deviation_map": "deviation.png"}
# Ray-casting mesh of a parametric part: within ~1 um of the CAD surface (a 500 x 250 mm part
# becomes ~2e5 triangles, seconds to build, fractions of a microsecond per ray).
MESH_TOLERANCE = 1e-6
# Metres beyond a polyline's extreme y that no linear interpolation between its vertices reaches
# by rounding (that is ~1e-16 of its coordinates).
OUTLINE_SLACK = 1e-9


@dataclass(frozen=True)
class LaserOptions:
    """How the laser stage runs (command-line options map onto these).

    raycaster : registered ray caster name ("embree", "pybullet").
    seed : noise seed; None: the plan's seed.
    coverage_radius : m. deviation_fit : "nearest" or "mean" (twin.evaluate.deviation).
    cmm : the CMM lines. robot_occlusion : robot links and housing hide rays.
    laser_during : "scan" (laser on along scan strokes) or "all".
    tracker : True for the default C-Track-like tracker, a Tracker, or False; only a scanner
        that declares itself tracked is checked.
    profile_rate_hz, points_per_profile : emulate at this density instead of the scanner's
        (None: the scanner's own). A sparser emulation is much cheaper on long trajectories;
        raise the coverage radius to the profile spacing with it.
    """

    raycaster: str = "embree"
    seed: int | None = None
    coverage_radius: float = DEFAULT_RADIUS
    deviation_fit: str = "nearest"
    cmm: CmmLines = field(default_factory=CmmLines)
    robot_occlusion: bool = True
    laser_during: str = "scan"
    tracker: bool | Tracker = True
    maps: bool = True
    profile_rate_hz: float | None = None
    points_per_profile: int | None = None

    def __post_init__(self) -> None:
        if self.laser_during not in DURING:
            raise InputError(f"laser_during must be one of {', '.join(DURING)}",
                             stage="laser")
        if self.deviation_fit not in FITS:
            raise InputError(f"deviation fit must be one of {', '.join(FITS)}", stage="laser")
        if self.profile_rate_hz is not None and not self.profile_rate_hz > 0:
            raise InputError(f"profile rate must be > 0 Hz, got {self.profile_rate_hz}",
                             stage="laser")
        if self.points_per_profile is not None and self.points_per_profile < 2:
            raise InputError(f"points per profile must be at least 2, got "
                             f"{self.points_per_profile}", stage="laser")

    def emulated_scanner(self, scanner: ScannerSpec) -> ScannerSpec:
        """The scanner at the emulation density these options ask for."""
        changes = {k: v for k, v in (("profile_rate_hz", self.profile_rate_hz),
                                     ("points_per_profile", self.points_per_profile))
                   if v is not None}
        return dataclasses.replace(scanner, **changes) if changes else scanner


# ~7 GB of cloud at the most; the default plan casts 2.9e6, the per-point-cone baseline at the
# scanner's full density 3.7e7.
MAX_RAYS = 1e8


@dataclass(frozen=True, eq=False)
class LaserOutcome:
    """report : additions to report.json; timings : wall-clock figures for timings.json.
    painting : the maps' painter while its maps are still being drawn (`scan_and_evaluate`
        with `defer_maps`); None once `finished` has them in report["laser"]["files"]."""

    report: dict[str, Any]
    timings: dict[str, float]
    painting: Ahead | None = None

    def finished(self) -> LaserOutcome:
        """This outcome with the deferred maps drawn and named (timings: the wait for them,
        `laser_maps_waited_s`); itself where none are pending."""
        if self.painting is None:
            return self
        waited = time.perf_counter()
        drawn = {path.name for path in self.painting.results()}
        laser = self.report["laser"]
        files = {**laser["files"],
                 **{key: name for key, name in MAP_FILES.items() if name in drawn}}
        return LaserOutcome({**self.report, "laser": {**laser, "files": files}},
                            {**self.timings, "laser_maps_waited_s": time.perf_counter() - waited})


@lru_cache(maxsize=2)
def _ray_top(surface: Surface) -> np.ndarray | None:
    """(mu, mv, 3) float, m: the top grid of a parametric part's ray-casting mesh (None for a
    mesh part). Cached: the ray mesh and the CAD heights both read it, in one simulate."""
    from ..parts.bspline import BSplineSurface

    if not isinstance(surface, BSplineSurface):
        return None
    return surface.grid_partials(*surface.mesh_params(tolerance=MESH_TOLERANCE))[0]


def ray_mesh(surface: Surface) -> trimesh.Trimesh | MeshArrays:
    """The part's mesh for ray casting, part frame, m: its `vertices` and `faces`, read only
    (parametric parts re-tessellated to MESH_TOLERANCE; a mesh part is its own geometry)."""
    top = _ray_top(surface)
    if top is None:
        return surface.mesh_arrays()
    import trimesh

    from ..parts.bspline import plate_from_grid

    return trimesh.Trimesh(*plate_from_grid(top, top[..., 2].min() - 0.01), process=False)


def known_cad_z(surface: Surface, points: np.ndarray, normals: np.ndarray,
                face_z: np.ndarray) -> np.ndarray:
    """The ray mesh's Z under each captured point (n, 3), m, where the emulator's `face_z` (n,)
    gives it, NaN elsewhere (for a vertical cast).

    A parametric part's ray mesh is a height field over its top grid (rows at fixed x, y
    increasing along the columns) with vertical walls: over the grid's outline a vertical ray
    meets the top only, and the plane of the face the laser hit is that top under the point up
    to the noise's sideways step (tens of micrometres) times the turn to a neighbouring face,
    nanometres. Faces facing +Z (normals z > DEFAULT_MIN_NORMAL_Z) only; points off the
    outline, and every point of a mesh part (which may overhang itself), are cast.
    """
    top = _ray_top(surface)
    if top is None:
        return np.full(len(points), np.nan)
    x, y = points[:, 0], points[:, 1]
    lower, upper = top[:, 0, 1], top[:, -1, 1]
    # The outline: straight at the first and last rows, the grid's polylines at the columns'
    # ends; strictly inside, a point on it is cast.
    use = (x > top[0, 0, 0]) & (x < top[-1, 0, 0]) & (normals[:, 2] > DEFAULT_MIN_NORMAL_Z)
    # Between the polylines' extreme y (widened past interp's rounding) a point is inside
    # whatever its x: only the few nearer the ragged ends are interpolated.
    edge = np.flatnonzero(use & ((y <= lower.max() + OUTLINE_SLACK)
                                 | (y >= upper.min() - OUTLINE_SLACK)))
    xe, ye = x[edge], y[edge]
    use[edge] = ((ye > np.interp(xe, top[:, 0, 0], lower))
                 & (ye < np.interp(xe, top[:, -1, 0], upper)))
    return np.where(use, face_z, np.nan)


def link_meshes(urdf_path: str | Path) -> dict[str, trimesh.Trimesh]:
    """Collision geometry of every robot link that has some, each in its link frame."""
    import trimesh
    import yourdfpy

    urdf = yourdfpy.URDF.load(str(urdf_path), build_scene_graph=False, load_meshes=False,
                              build_collision_scene_graph=False, load_collision_meshes=False)
    meshes = {}
    for link in urdf.robot.links:
        parts = []
        for col in link.collisions:
            g = col.geometry
            if g.box is not None:
                mesh = trimesh.creation.box(g.box.size)
            elif g.cylinder is not None:
                mesh = trimesh.creation.cylinder(g.cylinder.radius, g.cylinder.length,
                                                 sections=24)
            elif g.sphere is not None:
                mesh = trimesh.creation.icosphere(2, g.sphere.radius)
            else:
                continue  # mesh files: none in the built-in robots' collision geometry
            if col.origin is not None:
                mesh.apply_transform(col.origin)
            parts.append(mesh)
        if parts:
            # Stacked by hand: trimesh.util.concatenate (visuals, caches) takes three times longer.
            offsets = np.cumsum([0] + [len(m.vertices) for m in parts[:-1]])
            meshes[link.name] = trimesh.Trimesh(
                np.concatenate([m.vertices for m in parts]),
                np.concatenate([m.faces + o for m, o in zip(parts, offsets, strict=True)]),
                process=False)
    return meshes


def laser_frames(trajectory: Trajectory, rate_hz: float, during: str = "scan"
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Profile times (m,), laser frames (m, 4, 4) in the part frame and joints (m, 6) (NaN where
    a neighbouring sample has no IK solution), (m, 7) with a track's position last."""
    t = np.asarray(trajectory.t)
    active = np.asarray(trajectory.kind) == "scan" if during == "scan" else None
    times = profile_times(t, rate_hz, active)
    frames = frames_at(t, trajectory.tcp, times)
    q = np.asarray(trajectory.q, dtype=float)
    if trajectory.track is not None:
        q = np.column_stack([q, trajectory.track])
    joints = np.column_stack([np.interp(times, t, q[:, j]) for j in range(q.shape[1])])
    bad = np.interp(times, t, np.isnan(q).any(axis=1).astype(float)) > 0
    joints[bad] = np.nan
    return times, frames, joints


def _static_scene(surface: Surface, cell: Cell) -> Scene:
    import trimesh

    table = trimesh.creation.box(np.asarray(cell.table_size))
    part_T_table = cell.part_T_base @ np.asarray(cell.base_T_table)
    table.apply_transform(part_T_table)
    bodies = [SceneBody.from_mesh(PART_BODY, ray_mesh(surface), "part"),
              SceneBody.from_mesh(TABLE_BODY, table, "table")]
    # A cell file's obstacles hide the part as the table does (bodies 2, 3, ...).
    for k, obstacle in enumerate(cell.obstacles):
        mesh = (trimesh.creation.box(np.asarray(obstacle.size)) if obstacle.size is not None
                else trimesh.Trimesh(obstacle.vertices, obstacle.faces, process=False))
        mesh.apply_transform(cell.part_T_base @ np.asarray(obstacle.base_T))
        bodies.append(SceneBody.from_mesh(TABLE_BODY + 1 + k, mesh, obstacle.name))
    return Scene.of(bodies)


def _static_caster(caster: SceneRayCaster, surface: Surface, cell: Cell) -> SceneRayCaster:
    """`caster` bound to the static scene, its acceleration structure built where the caster
    may be shared by threads (then it may be built in one)."""
    bound = caster.with_scene(_static_scene(surface, cell))
    if bound.thread_safe:
        bound.backend  # noqa: B018
    return bound


@dataclass(frozen=True, eq=False)
class StaticPrep:
    """What the laser stage needs of the part and the cell whatever the trajectory.

    caster : the ray caster, unbound. scanned_part, static, links : futures (threads) of the
        scanned surface for coverage (`scanned_surface`), the caster bound to the static scene
        (`_static_caster`) and the robot's link meshes (`link_meshes`).
    painter : the maps' painter (None without maps), a child getting ready beside them
        (`fork_ahead`: inside `spread_over` only; otherwise the maps are drawn here).
    """

    caster: SceneRayCaster
    scanned_part: Future
    static: Future
    links: Future
    painter: Ahead | None


def coverage_faces(surface: Surface) -> tuple[trimesh.Trimesh, float]:
    """The mesh whose faces coverage is of, and the least normal Z of a face that counts."""
    # Coverage is of the faces the plan was made for: a mesh part's scanned faces (those facing
    # its planning frame's +Z within 75 deg, twin.parts.mesh), else the faces facing +Z. The
    # whole mesh's faces above 0.1 would count a tipped solid's side wall, which no plan scans.
    scanned = getattr(surface, "scanned", None)
    return ((scanned, -1.0) if scanned is not None
            else (surface.to_mesh(), DEFAULT_MIN_NORMAL_Z))


def map_painter(options: LaserOptions) -> Ahead | None:
    """The maps' painter: a child forked now (`fork_ahead`) that imports matplotlib at once;
    None where no maps are drawn. Fork it before threads start (and, to overlap its imports with
    this process's own, as early as the command allows)."""
    return fork_ahead(prepare_matplotlib) if options.maps else None


def prepare_static(surface: Surface, cell: Cell, options: LaserOptions,
                   painter: Ahead | None = None) -> StaticPrep:
    """Start the trajectory-independent preparation (see `StaticPrep`): begun before
    `simulate`, it runs beside the robot twin's work. The threads gain little (measured: no
    clear difference against running them here first); the painter, a process of its own,
    takes its imports off this one.

    painter : a `map_painter` forked earlier; None: forked here (where the options ask for
        maps)."""
    from ..registry import default_host

    caster = default_host().create("raycasters", options.raycaster)
    if not isinstance(caster, SceneRayCaster):
        raise InputError(f"ray caster '{options.raycaster}' does not take a scene "
                         "(twin.laser.raycast.SceneRayCaster)", stage="laser")
    mesh, min_normal_z = coverage_faces(surface)
    mesh.face_normals, mesh.triangles  # noqa: B018 - trimesh's caches filled before threads read
    if painter is None:
        painter = map_painter(options)  # before the threads
    pool = ThreadPoolExecutor(3)
    try:
        return StaticPrep(caster, pool.submit(scanned_surface, mesh, options.coverage_radius,
                                              min_normal_z),
                          pool.submit(_static_caster, caster, surface, cell),
                          pool.submit(link_meshes, cell.robot.urdf_path), painter)
    finally:
        pool.shutdown(wait=False)  # the futures finish; nothing else is submitted


def robot_movers(cell: Cell, joints: np.ndarray, caster: SceneRayCaster,
                 meshes: dict[str, trimesh.Trimesh]) -> list[Mover]:
    """Each robot link with collision geometry (`link_meshes`, from the same URDF as the
    chain) as a moving occluder, posed per frame by the robot's own kinematics (and a track's
    position, joints' 7th column)."""
    from ..robot.links import link_poses, load_chain

    poses = link_poses(load_chain(str(cell.robot.urdf_path)), joints[:, :6], list(meshes))
    part_T_base = cell.part_T_base
    if cell.track is not None:
        part_T_base = part_T_base @ cell.track.shift(joints[:, 6])
    return [Mover(caster.with_scene(Scene.of([SceneBody.from_mesh(0, meshes[name], name)])),
                  part_T_base @ poses[name]) for name in meshes]


def _cover(scanned_part: Future, points: np.ndarray, painter: Ahead | None, out: Path
           ) -> Coverage:
    """The coverage of `points`, its map handed to `painter` at once (in a child, it is drawn
    while the deviation is measured)."""
    cov = coverage_of(scanned_part.result(), points)
    if painter is not None:
        painter.submit(draw_map, coverage_map(cov), out / MAP_FILES["coverage_map"])
    return cov


def scan_and_evaluate(plan: Plan, surface: Surface, cell: Cell, trajectory: Trajectory,
                      out_dir: str | Path, options: LaserOptions | None = None,
                      world: World | None = None, prepared: StaticPrep | None = None,
                      defer_maps: bool = False) -> LaserOutcome:
    """Emulate the scan of `plan` along `trajectory`, evaluate it and write the files.

    world : the open PyBullet world of the cell, which says the trajectory's joints are its
        robot's: the robot's links then occlude (posed by its kinematics); without it they do
        not.
    prepared : `prepare_static(surface, cell, options)`, started earlier; None: started here.
    defer_maps : return while the painter (its child reaped by the caller, who forked it)
        still draws: the caller writes its own files meanwhile and then takes the maps with
        `LaserOutcome.finished` (without a child, they are drawn there).
    """
    options = options or LaserOptions()
    out = Path(out_dir)
    started = time.perf_counter()
    # The coverage's split of the part and the static scene's acceleration structure are made
    # in threads of their own while the frames and the robot's links are prepared here.
    prep = prepared or prepare_static(surface, cell, options)
    caster, scanned_part = prep.caster, prep.scanned_part
    # Threads beside the main one: coverage (a KD-tree) and the PLY file beside the deviation
    # and the tracker (ray casts). All release the GIL for most of their time.
    painter = prep.painter
    defer_maps = defer_maps and painter is not None
    with (contextlib.nullcontext() if defer_maps or painter is None else painter,
          ThreadPoolExecutor(2) as pool):
        scanner = options.emulated_scanner(plan.scanner)
        optics = ScannerOptics.from_spec(scanner)
        times, frames, joints = laser_frames(trajectory, scanner.profile_rate_hz,
                                             options.laser_during)
        reachable = ~np.isnan(joints).any(axis=1)
        times, frames, joints = times[reachable], frames[reachable], joints[reachable]
        movers = (robot_movers(cell, joints, caster, prep.links.result())
                  if options.robot_occlusion and world is not None and len(frames) else [])
        seed = plan.seed if options.seed is None else options.seed
        rng = np.random.default_rng(seed)
        scene_caster = prep.static.result()
        emulated = time.perf_counter()
        result = emulate_detailed(frames, optics, scene_caster, rng, movers=movers,
                                  targets=[PART_BODY])
        cloud = result.cloud
        scanned = time.perf_counter()
        covering = pool.submit(_cover, scanned_part, cloud.points, painter, out)
        written = pool.submit(write_ply, out / "cloud.ply", cloud, unit=surface.unit)
        # Only the deviation draws from `rng` from here on.
        dev = deviation(cloud.points, surface, scene_caster, rng, lines=options.cmm,
                        fit=options.deviation_fit, body=PART_BODY,
                        cad_z=known_cad_z(surface, cloud.points, cloud.normals, result.face_z),
                        normals=cloud.normals if plan.sides else None)
        painting = (pool.submit(lambda: painter.submit(draw_map, deviation_map(dev, cloud.points),
                                                       out / MAP_FILES["deviation_map"]))
                    if painter is not None and len(cloud) else None)
        tracking = None
        if options.tracker is not False and plan.scanner.tracked and len(frames):
            if isinstance(options.tracker, Tracker):
                tracker = options.tracker
            elif cell.base_T_tracker is not None:  # where the cell file stands it
                targets, normals = targets_on(plan.scanner.mount)
                tracker = Tracker(base_T_tracker=cell.base_T_tracker, targets=targets,
                                  target_normals=normals, source="cell file")
            else:
                tracker = Tracker.default_for(np.asarray(cell.base_T_part),
                                              np.asarray(surface.bounds),
                                              mount=plan.scanner.mount)
            seen = track(tracker, cell.part_T_base @ tracker.base_T_tracker, frames,
                         scene_caster, movers)
            tracking = {**tracker.to_dict(), **tracking_report(seen, times, frames)}
        cov = covering.result()
        covered = cov.to_report()
        if plan.sides:  # a closed part's sides, each with its coverage by this cloud
            covered.update(sides_of_coverage(plan, surface, scanned_part.result(), cov.covered))
        causes = region_causes(covered["uncovered_regions"], frames, optics, scene_caster,
                               surface.normals_at, PART_BODY, TABLE_BODY)
        for region, cause in zip(covered["uncovered_regions"], causes, strict=True):
            region["cause"] = cause
        files = {"cloud": written.result().name}
        if painting is not None:
            painting.result()
        evaluated = time.perf_counter()
        if painter is not None and not defer_maps:
            drawn = {path.name for path in painter.results()}
            files.update({key: name for key, name in MAP_FILES.items() if name in drawn})
    report: dict[str, Any] = {
        "points_captured": len(cloud),
        **covered,
        **dev.to_report(),
        "laser": {"raycaster": options.raycaster, "seed": seed, "frames": len(frames),
                  "frames_unreachable": int(np.count_nonzero(~reachable)),
                  "profile_rate_hz": scanner.profile_rate_hz,
                  "points_per_profile": scanner.points_per_profile,
                  "rays_cast": result.rays, "rays_lost": result.lost,
                  "robot_occlusion": bool(movers), "moving_bodies": len(movers),
                  "error_model": {"sigma0_mm": optics.error.sigma0 * 1e3,
                                  "distance_gain": optics.error.distance_gain,
                                  "incidence_power": optics.error.incidence_power},
                  "cloud_unit": surface.unit, "files": files},
    }
    if tracking is not None:
        report["tracker"] = tracking
    done = time.perf_counter()
    scan_time = len(frames) / scanner.profile_rate_hz
    timings = {"laser_setup_s": emulated - started, "laser_emulation_s": scanned - emulated,
               "laser_evaluation_s": evaluated - scanned,  # the maps' pixels included
               # Waiting for the painter, or drawing here without one (deferred: nothing,
               # the wait is laser_maps_waited_s, after the caller's own files).
               "laser_maps_s": done - evaluated,
               "laser_scan_time_s": scan_time,
               "laser_emulation_over_scan_time": (scanned - emulated) / max(scan_time, 1e-9)}
    return LaserOutcome(report=report, timings=timings,
                        painting=painter if defer_maps else None)


def show_scan(world: World, plan: Plan, cell: Cell, trajectory: Trajectory,
              out_dir: str | Path, options: LaserOptions | None = None) -> None:
    """Replay the scan in the GUI world with the laser fan and each profile's captured points
    (read back from DIR/cloud.ply, so what is shown is what was written)."""
    from ..sim.rays import play_scan
    from .cloud import read_ply

    options = options or LaserOptions()
    _, frames, joints = laser_frames(trajectory, plan.scanner.profile_rate_hz,
                                     options.laser_during)
    keep = ~np.isnan(joints).any(axis=1)
    frames, joints = frames[keep], joints[keep]
    cloud, _ = read_ply(Path(out_dir) / "cloud.ply")
    base = np.asarray(cell.base_T_part) @ frames
    optics = ScannerOptics.from_spec(plan.scanner)
    ends = optics.fan[[0, -1]] * plan.scanner.far  # (2, 3) in the laser frame
    fan_ends = np.einsum("mij,kj->mki", base[:, :3, :3], ends) + base[:, None, :3, 3]
    points = cloud.points @ np.asarray(cell.base_T_part)[:3, :3].T + cell.base_T_part[:3, 3]
    order = np.argsort(cloud.frame, kind="stable")
    cuts = np.searchsorted(cloud.frame[order], np.arange(len(frames) + 1))
    profiles = [points[order[a:b]] for a, b in pairwise(cuts)]
    play_scan(world, joints, base, fan_ends, profiles, plan.scanner.profile_rate_hz)


def check_ray_budget(plan: Plan, options: LaserOptions) -> None:
    """Refuse, before anything runs, an emulation whose rays alone would not fit in memory:
    the cloud keeps up to ~70 bytes a ray (points, normals, incidence, frame)."""
    from ..robot.motion import strokes_time

    scanner = options.emulated_scanner(plan.scanner)
    rays = strokes_time(plan) * scanner.profile_rate_hz * scanner.points_per_profile
    if rays > MAX_RAYS:
        raise InputError(f"the laser would cast {rays:.3g} rays over the plan's strokes, more "
                         f"than the {MAX_RAYS:.0e} it can hold; emulate sparser with "
                         "--profile-rate-hz or --points-per-profile", stage="laser")


def laser_hook(plan: Plan, surface: Surface, cell: Cell, out_dir: str | Path,
               options: LaserOptions | None = None, painter: Ahead | None = None
               ) -> Callable[[World, Trajectory], LaserOutcome]:
    """The `emulate_scan` hook of `twin.pipeline.simulate.simulate`: runs `scan_and_evaluate`
    while the world is open, so the robot's links occlude; in a GUI world it then replays the
    scan with the laser line moving with the scanner (`show_scan`). The trajectory-independent
    preparation (`prepare_static`) starts here, so it runs while the robot twin works.

    painter : a `map_painter` the caller forked earlier and reaps: the maps are then left to it
        while the hook returns (the outcome's `finished` takes them)."""

    options = options or LaserOptions()
    check_ray_budget(plan, options)
    prepared = prepare_static(surface, cell, options, painter)

    def hook(world: World, trajectory: Trajectory) -> LaserOutcome:
        outcome = scan_and_evaluate(plan, surface, cell, trajectory, out_dir, options, world,
                                    prepared, defer_maps=painter is not None)
        if world.gui:
            show_scan(world, plan, cell, trajectory, out_dir, options)
        return outcome

    return hook


def summary(report: dict[str, Any]) -> str:
    """One or two lines for the terminal from the laser's report entries."""
    if "points_captured" not in report:
        return ""
    lines = [f"laser: {report['points_captured']} points, coverage "
             f"{100 * report['coverage_fraction']:.2f} % "
             f"({report['uncovered_regions_total']} uncovered regions); deviation at the CMM "
             f"lines max {report['max_deviation_mm']} mm, std {report['std_deviation_mm']} mm"]
    for k, hole in enumerate(report["uncovered_regions"][:SUMMARY_REGIONS]):
        lines.append(f"uncovered region {k + 1}: {hole['area_mm2']} mm^2 around "
                     f"{hole['centroid_mm']} mm (part frame; see coverage.png), cause: "
                     f"{hole.get('cause', 'unknown')}")
    lost = report.get("laser", {}).get("rays_lost", {})
    if any(hole.get("cause") in ("table", "cell body") for hole in report["uncovered_regions"]):
        lines.append(f"laser: {lost.get('cell_body', 0)} rays met the table or another cell "
                     "body before the part")
    if "tracker" in report:
        lines.append(f"tracker: scanner tracked {100 * report['tracker']['tracked_fraction']:.1f}"
                     f" % of the scan time ({report['tracker']['lost_events_total']} losses)")
    return "\n".join(lines)
