"""The robot twin stage: can the robot fly the plan, how long does it take, does it touch anything?

Every pose is checked, not only the viewpoints: the trajectory's samples along strokes and
transits (every dt) and the viewpoints themselves are solved by inverse kinematics and checked
for clearance in the PyBullet world. A pose is unreachable for the first of these reasons:

- "out of reach", "joint limit", "singularity": from the IK branch choice (twin.robot.branch);
- "collision": a robot link, the scanner, the part or the table closer than the margin;
- "joint speed", "joint acceleration", "joint jerk": a finite difference of the trajectory
  (first, second, third) over the robot's joint limit (twin.robot.motion.limit_reasons). The
  motion is planned within them; what is left over is a plan the motion could not bring within.

Where the IK branch a stroke holds collides, the other branches feasible at as many of its
viewpoints are tried, stroke by stroke, and the one with the fewest unreachable or colliding
samples is kept (the branch choice itself knows nothing of the cell's geometry).

The report is deterministic (no wall-clock figures): the same plan and cell give the same file.

Laser emulation hook: `simulate(..., emulate_scan=fn)` calls `fn(world, trajectory)` while the
PyBullet world (robot at its joints, part, table) is still open, and keeps what it returns in
`SimulationResult.scan_output`. The laser stage (twin/laser) plugs in there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..geometry.quaternion import quaternion_to_matrix
from ..model import Plan
from ..robot import opw
from ..robot.cell import format_pose
from ..robot.motion import (
    MotionSettings,
    Trajectory,
    feasible_branches,
    limit_reasons,
    motion_report,
    plan_motion,
    pose_matrices,
)
from ..robot.track import TRAVEL, beyond_travel, choose_offsets, track_reasons, track_report
from .turns import turn_problems

if TYPE_CHECKING:
    from ..parts.surface import Surface
    from ..robot.cell import Cell
    from ..sim.world import Collisions, World

SCHEMA = "twin.report/1"
COLLISION = "collision"
DEFAULT_MARGIN = 0.005
# Each trial of another IK branch replans and re-checks the whole motion (seconds on a long
# plan); a plan with many colliding strokes would otherwise spend minutes here.
BRANCH_TRIALS = 4

ScanHook = Callable[["World", Trajectory], Any]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """What the twin found.

    trajectory : the timed, solved trajectory (twin.robot.motion).
    viewpoint_reason : (m,) str per viewpoint, "" when reachable and clear.
    sample_reason : (n,) str per trajectory sample, "" when reachable, clear and within speed.
    collisions : clearance violations; indices < n are samples, n + i is viewpoint i.
    report : the `twin.report/1` content.
    scan_output : what the laser emulation hook returned (None without one).
    """

    trajectory: Trajectory
    viewpoint_reason: np.ndarray
    sample_reason: np.ndarray
    collisions: Collisions
    report: dict[str, Any]
    scan_output: Any = field(default=None)

    @property
    def ok(self) -> bool:
        return bool(self.report["ok"])


def plan_surface(plan: Plan) -> Surface:
    """The part a plan was made for, loaded again from what the plan records of it."""
    from ..parts.load import load_part

    part = plan.part
    # A plan made levelled scans the faces that face its planning frame's +Z.
    up = quaternion_to_matrix(np.asarray(part.planning_frame_wxyz))[:, 2]
    surface = (load_part(part.name) if part.source == "builtin"
               else load_part(part.source, unit=part.unit, faces=part.faces, up=up))
    if part.sha256 and surface.sha256 != part.sha256:
        raise InputError(f"part {part.name} ({part.source}) is not the geometry the plan was "
                         "made for (its content hash differs); re-run 'twin plan'",
                         stage="simulate")
    return surface


def problems(report: dict[str, Any]) -> dict[str, str]:
    """What a twin.report/1 found wrong, one phrase per kind ("unreachable", "collision",
    "transit", a turntable's "turn"), in that order; empty when the plan flew cleanly. The
    words every command uses for a plan the twin could not fly (the program exporter's
    refusal, a matrix row's reason).
    """
    found = {}
    if report["unreachable"]:
        reasons = sorted({u["reason"] for u in report["unreachable"]})
        found["unreachable"] = (f"{len(report['unreachable'])} unreachable pose(s) or run(s) "
                                f"of samples ({', '.join(reasons)})")
    if report["collisions"]:
        worst = min(report["collisions"], key=lambda e: e["min_clearance_mm"])
        found["collision"] = (f"{len(report['collisions'])} collision run(s) (worst "
                              f"{' / '.join(worst['bodies'])}, clearance "
                              f"{worst['min_clearance_mm']} mm)")
    if report["unplanned_transits"]:
        found["transit"] = f"{len(report['unplanned_transits'])} transit(s) it cannot plan"
    turns = turn_problems(report.get("turntable", {}).get("turns", []))
    if turns:
        found["turn"] = f"{len(turns)} turntable turn(s) collide ({turns[0]})"
    return found


def simulate(plan: Plan, surface: Surface, cell: Cell, *, margin: float = DEFAULT_MARGIN,
             dt: float = 0.004, settings: MotionSettings | None = None, gui: bool = False,
             emulate_scan: ScanHook | None = None) -> SimulationResult:
    """Fly `plan` (part frame) over `surface` placed in `cell`.

    margin : clearance every pair of bodies must keep, m.
    dt : trajectory sampling step, s (ignored when `settings` is given).
    gui : open PyBullet's window, draw the path and play the trajectory in real time.
    emulate_scan : the laser emulation hook, see the module docstring.
    """
    from ..sim.world import World, require_display

    if gui:
        require_display()
    settings = settings or MotionSettings(dt=dt)
    robot = cell.robot
    motion = _motion_of(plan, cell, settings)
    traj = motion()
    with World(cell, surface.mesh_arrays(), gui=gui) as world:
        collisions = _check(world, traj, margin)
        if len(collisions):
            traj, collisions = _other_branches(plan, cell, settings, world, margin, traj,
                                               collisions, motion)
        n = len(traj.t)
        if gui:
            world.draw_path(traj)
            world.mark(collisions.where)
            world.play(traj)
        scan_output = (emulate_scan(world, _within_travel(traj, cell))
                       if emulate_scan is not None else None)
        allowed, layout = world.allowed_pairs, world.layout_collisions
        if gui:
            print("close the PyBullet window to finish")
            world.wait_closed()

    hit = np.zeros(n + len(plan.viewpoints), dtype=bool)
    hit[collisions.sample] = True
    over = limit_reasons(traj, robot)
    if cell.track is not None:
        over = np.where(over == "", track_reasons(traj, cell.track), over)
    sample_reason = _first_reason(traj.reason, hit[:n], over)
    vp_over = np.full(len(plan.viewpoints), "", dtype=object)
    if cell.track is not None:
        vp_over[beyond_travel(traj.viewpoint_track, cell.track)] = TRAVEL
    viewpoint_reason = _first_reason(traj.viewpoint_reason, hit[n:], vp_over)
    report = _report(plan, cell, traj, sample_reason, viewpoint_reason, collisions, margin,
                     allowed)
    if cell.track is not None:
        report["track"] = track_report(plan, traj, cell.track, motion.offsets)
    if layout:  # a cell whose static bodies stand in each other flies nothing cleanly
        report.update(ok=False, collisions=layout + report["collisions"])
    return SimulationResult(traj, viewpoint_reason, sample_reason, collisions, report,
                            scan_output)


def _within_travel(traj: Trajectory, cell: Cell) -> Trajectory:
    """The trajectory the laser captures along: where a track would stand beyond its travel
    the samples hold no joints (NaN), so no profile is taken there (the real axis stops at its
    limit): a coverage figure is never that of a flight the track cannot make."""
    if cell.track is None:
        return traj
    out = beyond_travel(traj.track, cell.track)
    if not out.any():
        return traj
    q = np.array(traj.q, dtype=float)
    q[out] = np.nan
    return replace(traj, q=q)


@dataclass(frozen=True, eq=False)
class _Motion:
    """plan_motion for a plan in a cell, the track's offsets chosen once (twin.robot.track)."""

    plan: Plan
    cell: Cell
    settings: MotionSettings
    offsets: dict[int, float]

    def __call__(self, branches: dict[int, int] | None = None) -> Trajectory:
        return plan_motion(self.plan, self.cell.robot, self.cell.base_T_part, self.settings,
                           branches, self.cell.track, self.offsets)


def _motion_of(plan: Plan, cell: Cell, settings: MotionSettings) -> _Motion:
    offsets = {}
    if cell.track is not None:
        offsets = choose_offsets(plan, cell.robot, cell.base_T_part, cell.track,
                                 settings.wrist_margin)
    return _Motion(plan, cell, settings, offsets)


def _check(world: World, traj: Trajectory, margin: float) -> Collisions:
    """Clearance at every sample, then at every viewpoint (indices n + i)."""
    track = None if traj.track is None else np.r_[traj.track, traj.viewpoint_track]
    return world.check_collisions(np.vstack([traj.q, traj.viewpoint_q]), margin, track)


def _badness(traj: Trajectory, collisions: Collisions) -> int:
    """Samples and viewpoints that are unreachable or collide."""
    bad = np.r_[traj.reason != "", traj.viewpoint_reason != ""]
    bad[collisions.sample] = True
    return int(bad.sum())


def _other_branches(plan: Plan, cell: Cell, settings: MotionSettings, world: World,
                    margin: float, traj: Trajectory, collisions: Collisions, motion: _Motion
                    ) -> tuple[Trajectory, Collisions]:
    """Stroke by stroke, where the held IK branch collides, try the other branches feasible at
    as many of the stroke's viewpoints; keep one with fewer bad samples (greedy). At most
    BRANCH_TRIALS trials in all, worst strokes first."""
    robot, n = cell.robot, len(traj.t)
    hit_vp = collisions.sample[collisions.sample >= n] - n
    strokes = sorted({int(traj.segment[i]) for i in collisions.sample[collisions.sample < n]
                      if traj.kind[i] == "scan"}
                     | {k for k, seg in enumerate(plan.path)
                        if seg.kind == "scan" and set(seg.viewpoints) & set(hit_vp.tolist())})
    fixed: dict[int, int] = {}
    best = _badness(traj, collisions)
    hits_per_stroke = np.bincount(traj.segment[collisions.sample[collisions.sample < n]],
                                  minlength=len(plan.path))
    strokes.sort(key=lambda k: -hits_per_stroke[k])
    trials = 0
    for k in strokes:
        vps = [plan.viewpoints[v] for v in plan.path[k].viewpoints]
        poses = cell.base_T_part @ pose_matrices(np.array([v.position for v in vps]),
                                                 np.array([v.quaternion_wxyz for v in vps]))
        if cell.track is not None:
            poses = cell.track.follow(poses, motion.offsets[k])[0]
        q = traj.viewpoint_q[list(plan.path[k].viewpoints)]
        held = {int(b) for b in opw.confdata(robot, q[np.isfinite(q).all(axis=1)])[:, 3]}
        for branch in feasible_branches(robot, poses, settings.wrist_margin):
            if branch in held:
                continue
            if trials == BRANCH_TRIALS:
                return traj, collisions
            trials += 1
            trial = motion({**fixed, k: branch})
            hits = _check(world, trial, margin)
            if _badness(trial, hits) < best:
                best, traj, collisions = _badness(trial, hits), trial, hits
                fixed[k] = branch
    return traj, collisions


def _first_reason(ik: np.ndarray, collides: np.ndarray, over_limit: np.ndarray) -> np.ndarray:
    """The IK reason where there is one, else collision, else the joint limit, else ""."""
    out = np.array(ik, dtype=object)
    out[(out == "") & collides] = COLLISION
    out[out == ""] = over_limit[out == ""]
    return out


def _mm(v: np.ndarray) -> list[float]:
    return [round(float(x) * 1e3, 3) for x in v]


def _runs(keys: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of equal consecutive keys: -> [(first, last)] index pairs."""
    if len(keys) == 0:
        return []
    breaks = np.flatnonzero(keys[1:] != keys[:-1]) + 1
    starts = np.r_[0, breaks]
    ends = np.r_[breaks - 1, len(keys) - 1]
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _unreachable(plan: Plan, traj: Trajectory, sample_reason: np.ndarray,
                 viewpoint_reason: np.ndarray) -> list[dict[str, Any]]:
    """Each unreachable viewpoint, then each run of unreachable samples (same reason, segment)."""
    out: list[dict[str, Any]] = [
        {"viewpoint": i, "reason": str(r), "position_mm": _mm(plan.viewpoints[i].position)}
        for i, r in enumerate(viewpoint_reason) if r]
    bad = np.flatnonzero(sample_reason != "")
    if len(bad) == 0:
        return out
    # A run breaks at a gap, a change of reason or a change of segment.
    key = np.array([f"{k - i}|{sample_reason[k]}|{traj.segment[k]}" for i, k in enumerate(bad)])
    for a, b in _runs(key):
        first, last = int(bad[a]), int(bad[b])
        out.append({"samples": [first, last], "segment": int(traj.segment[first]),
                    "kind": str(traj.kind[first]), "reason": str(sample_reason[first]),
                    "time_s": [round(float(traj.t[first]), 6), round(float(traj.t[last]), 6)],
                    "position_mm": _mm(traj.tcp[first, :3]),
                    "to_position_mm": _mm(traj.tcp[last, :3])})
    return out


def _collision_events(traj: Trajectory, collisions: Collisions,
                      plan: Plan) -> list[dict[str, Any]]:
    """Collisions grouped by body pair over consecutive samples, the worst clearance of each."""
    n = len(traj.t)
    events: list[dict[str, Any]] = []
    pairs = sorted(set(zip(collisions.body_a, collisions.body_b, strict=True)))
    for a, b in pairs:
        sel = np.flatnonzero((collisions.body_a == a) & (collisions.body_b == b))
        idx = collisions.sample[sel]
        on_traj = idx < n
        for part, index in ((sel[on_traj], idx[on_traj]), (sel[~on_traj], idx[~on_traj])):
            if len(index) == 0:
                continue
            gap_key = index - np.arange(len(index))
            for first, last in _runs(gap_key):
                rows = part[first:last + 1]
                worst = rows[np.argmin(collisions.distance[rows])]
                k = int(collisions.sample[worst])
                event: dict[str, Any] = {
                    "bodies": [str(a), str(b)],
                    "min_clearance_mm": round(float(collisions.distance[worst]) * 1e3, 3),
                    "where_mm": _mm(collisions.where[worst])}
                if k < n:
                    event.update(samples=[int(index[first]), int(index[last])],
                                 time_s=[round(float(traj.t[index[first]]), 6),
                                         round(float(traj.t[index[last]]), 6)],
                                 tcp_mm=_mm(traj.tcp[k, :3]))
                else:
                    event.update(viewpoint=k - n, tcp_mm=_mm(plan.viewpoints[k - n].position))
                events.append(event)
    events.sort(key=lambda e: (e.get("samples", [-1])[0], e.get("viewpoint", -1), e["bodies"]))
    return events


def _report(plan: Plan, cell: Cell, traj: Trajectory, sample_reason: np.ndarray,
            viewpoint_reason: np.ndarray, collisions: Collisions, margin: float,
            allowed: list[tuple[str, str]]) -> dict[str, Any]:
    robot = cell.robot
    n_vp = len(plan.viewpoints)
    vp_ok = int(np.sum(viewpoint_reason == ""))
    unreachable = _unreachable(plan, traj, sample_reason, viewpoint_reason)
    events = _collision_events(traj, collisions, plan)
    ok = not unreachable and not events and not traj.unplanned_transits
    return {
        "schema": SCHEMA,
        "ok": ok,
        "robot": robot.name,
        "part": plan.part.name,
        "part_pose": format_pose(cell.base_T_seat),
        "frames": {"position_mm": "part", "tcp_mm": "part", "where_mm": "robot base"},
        "cell": cell.frames(),
        "margin_mm": round(margin * 1e3, 6),
        "dt_s": traj.dt,
        "n_viewpoints": n_vp,
        "n_samples": len(traj.t),
        "reachable_fraction": vp_ok / n_vp if n_vp else 1.0,
        "sample_reachable_fraction": float(np.mean(sample_reason == "")),
        "cycle_time_s": round(traj.cycle_time_s, 6),
        "scan_time_s": round(traj.scan_time_s, 6),
        "transit_time_s": round(traj.transit_time_s, 6),
        **motion_report(plan, traj, robot),
        "unreachable": unreachable,
        "collisions": events,
        "unplanned_transits": list(traj.unplanned_transits),
        "allowed_pairs": [list(p) for p in allowed],
    }
