"""Search the seat pose of a part so that the robot flies its plan (docs/placement.md,
"Placement").

Three passes:

1. A grid over the seat's distance in front of the robot, its yaw and the table height. At
   every candidate the analytic IK (twin.robot.opw, vectorised over candidates and poses)
   solves the laser poses along every stroke, sampled every `spacing`; a stroke counts the
   samples of its best IK branch (within the joint limits, away from the wrist singularity), so
   a placement is scored by the share of stroke samples reachable without a branch change
   (`reach`), then by the smallest normalised distance to a joint limit along them
   (`joint_margin`, 0 at a limit, 0.5 at mid-range). Candidates whose table would stand in the
   robot's base are dropped.
2. Around the best candidates, the grid is refined (half steps, twice).
3. The finalists are flown in the twin (twin.pipeline.simulate: every trajectory sample, the
   transits, collisions with the margin); a finalist flown cleanly beats one that is not, then
   the shorter cycle (by more than CYCLE_TIE), then the larger joint margin.

Only the seat's distance in front of the robot (y = 0) is searched: turning a whole layout about
axis 1 changes q1 alone, which has +-170 deg of travel, so the robot's front stands for every
direction until the cell holds other bodies.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..robot import opw
from ..robot.branch import DEFAULT_WRIST_MARGIN
from ..robot.cell import TABLE_BORDER, Seat, format_pose, parse_pose
from ..robot.motion import polyline_knots, polyline_pose, pose_matrices

if TYPE_CHECKING:
    from ..model import Plan
    from ..robot.axes import Track
    from ..robot.robots import RobotModel

# Grid of pass 1. Yaw in 15 deg steps covers the sweep's direction to within 7.5 deg; the table
# height spans what an IRB1200-sized arm works over (its shoulder is 0.4 m above the base).
# Each refinement halves the steps around the REFINE_TOP best: 6 mm, 1.9 deg and 12 mm last.
YAW_STEP_DEG = 15.0
RADIAL_STEP = 0.05
HEIGHT_RANGE = (-0.20, 0.30)
HEIGHT_STEP = 0.10
REFINE_PASSES = 3
REFINE_TOP = 6
# Stroke samples every 10 mm: the IK branch's feasible region is smooth at that scale (a
# joint limit or the wrist singularity cannot be crossed and recrossed within it).
SAMPLE_SPACING = 0.01
# Candidates solved in one vectorised batch: (batch x samples x 8 x 6) floats stay ~100 MB.
BATCH_POSES = 250_000
FINALISTS = 3
# Cycle times this close (relative) are a tie, decided by the joint margin.
CYCLE_TIE = 0.005
# The table keeps this far from the robot base's footprint (the same as the twin's default
# clearance margin), so that a candidate is not dropped later for the table alone.
BASE_CLEARANCE = 0.005


@dataclass(frozen=True, eq=False)
class Candidate:
    """A seat pose and its figures.

    pose : (4, 4) float, the seat frame in the robot base frame.
    reach : share of stroke samples reachable in their stroke's best IK branch.
    viewpoint_reach : share of viewpoints with some IK solution.
    joint_margin : smallest normalised distance to a joint limit along the strokes.
    report : the twin's report (twin.report/1) for a finalist, else None.
    turned : the scan strokes (indices among the plan's strokes) flown with the scanner turned
        180 deg about its fan bisector.
    """

    pose: np.ndarray
    reach: float
    viewpoint_reach: float
    joint_margin: float
    report: dict[str, Any] | None = None
    turned: tuple[int, ...] = ()

    @property
    def flown_ok(self) -> bool:
        return bool(self.report and self.report["ok"])

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"part_pose": format_pose(self.pose),
                               "reach_fraction": round(self.reach, 6),
                               "viewpoint_reach_fraction": round(self.viewpoint_reach, 6),
                               "joint_margin": round(self.joint_margin, 6),
                               "turned_strokes": list(self.turned)}
        if self.report is not None:
            r = self.report
            out.update(flown_ok=r["ok"], reachable_fraction=r["reachable_fraction"],
                       sample_reachable_fraction=round(r["sample_reachable_fraction"], 6),
                       cycle_time_s=r["cycle_time_s"], collisions=len(r["collisions"]),
                       unreachable=len(r["unreachable"]))
        return out


@dataclass(frozen=True, eq=False)
class ReachMap:
    """Share of viewpoints reachable with the seat at each point of the floor grid.

    x, y : (nx,), (ny,) float, the seat's position in the robot base frame, m.
    share : (nx, ny) float in [0, 1]; yaw_deg, z : the seat's yaw and height over the grid.
    """

    x: np.ndarray
    y: np.ndarray
    share: np.ndarray
    yaw_deg: float
    z: float


@dataclass(frozen=True, eq=False)
class Placement:
    """What the search found: the best candidate, the other finalists, and what the reach map
    is drawn for (robot, seat, plan: the map itself only where it is written)."""

    best: Candidate
    runners_up: tuple[Candidate, ...]
    evaluated: int
    robot: RobotModel
    seat: Seat
    plan: Plan
    why_not: list[str] = field(default_factory=list)
    track: Track | None = None

    @property
    def served(self) -> bool:
        return self.best.flown_ok

    @functools.cached_property
    def reach_map(self) -> ReachMap:
        """The reach map at the best pose's yaw and height (seconds of IK: a command that
        writes no place.json never asks for it)."""
        return reach_map(self.robot, self.seat, self.plan, self.best.pose, track=self.track)

    def to_dict(self) -> dict[str, Any]:
        return {"schema": "twin.place/1", "served": self.served,
                "part_pose": format_pose(self.best.pose), "best": self.best.to_dict(),
                "runners_up": [c.to_dict() for c in self.runners_up],
                "candidates_evaluated": self.evaluated, "why_not": self.why_not,
                "reach_map": {"yaw_deg": self.reach_map.yaw_deg,
                              "z_mm": round(self.reach_map.z * 1e3, 3),
                              "best_share": float(self.reach_map.share.max())}}


def stroke_poses(plan: Plan, spacing: float = SAMPLE_SPACING
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Laser poses along every scan stroke of `plan`, part frame.

    Returns poses (n, 4, 4), the stroke of each (n,) int (0, 1, ... in path order, contiguous),
    and whether each is one of the plan's viewpoints (n,) bool.
    """
    poses, stroke, is_vp = [], [], []
    for k, seg in enumerate(plan.scan_segments):
        pos = np.array([plan.viewpoints[v].position for v in seg.viewpoints])
        quat = np.array([plan.viewpoints[v].quaternion_wxyz for v in seg.viewpoints])
        knots = polyline_knots(pos)
        between = np.linspace(0.0, knots[-1], max(math.ceil(knots[-1] / spacing), 1) + 1)
        s = np.union1d(between, knots)
        p, q = polyline_pose(s, knots, pos, quat)
        poses.append(pose_matrices(p, q))
        stroke.append(np.full(len(s), k))
        is_vp.append(np.isin(s, knots))
    return np.concatenate(poses), np.concatenate(stroke), np.concatenate(is_vp)


def base_radius(robot: RobotModel) -> float:
    """The robot base's footprint radius about axis 1, m: the furthest corner of the collision
    boxes and cylinders of the URDF's root link."""
    root = ET.parse(robot.urdf_path).getroot()
    children = {j.find("child").get("link") for j in root.iter("joint")}
    link = next(lk for lk in root.iter("link") if lk.get("name") not in children)
    radius = 0.0
    for col in link.iter("collision"):
        origin = col.find("origin")
        xyz = [float(v) for v in (origin.get("xyz", "0 0 0").split() if origin is not None
                                  else "0 0 0".split())]
        geometry = col.find("geometry")
        box, cyl = geometry.find("box"), geometry.find("cylinder")
        if box is not None:
            sx, sy, _ = (float(v) for v in box.get("size").split())
            r = math.hypot(sx / 2, sy / 2)
        elif cyl is not None:
            r = float(cyl.get("radius"))
        else:
            continue
        radius = max(radius, math.hypot(xyz[0], xyz[1]) + r)
    return radius


def _table_clear(poses: np.ndarray, seat: Seat, keep_out: float) -> np.ndarray:
    """poses : (c, 4, 4) seat poses -> (c,) bool: the table's footprint (the seat's footprint
    with the cell's border) keeps `keep_out` from the robot's axis 1."""
    lo, hi = seat.footprint[0] - TABLE_BORDER, seat.footprint[1] + TABLE_BORDER
    # The base axis in each seat frame, then its distance to the footprint rectangle.
    R, t = poses[:, :3, :3], poses[:, :3, 3]
    axis = -np.einsum("cji,cj->ci", R, t)[:, :2]
    gap = axis - np.clip(axis, lo, hi)
    return np.hypot(gap[:, 0], gap[:, 1]) >= keep_out


# The scanner turned 180 deg about its fan bisector draws the same line (docs/placement.md,
# "Pose freedom"): a stroke may be flown so where that reaches further or keeps further from a
# joint limit. It must gain this much joint margin (or reach more samples) to be chosen, so a
# plan is not flown turned for nothing.
FLIP = np.diag([-1.0, -1.0, 1.0, 1.0])
FLIP_PREFERENCE = 0.02


@dataclass(frozen=True, eq=False)
class Scores:
    """Reach figures of c seat poses (see Candidate); flipped : (c, strokes) bool, the strokes
    whose best branch has the scanner turned 180 deg about its fan bisector."""

    reach: np.ndarray
    viewpoint_reach: np.ndarray
    joint_margin: np.ndarray
    flipped: np.ndarray

    def _each(self) -> tuple[np.ndarray, ...]:
        return tuple(getattr(self, f.name) for f in dataclasses.fields(self))

    def rows(self, index: Sequence[int]) -> Scores:
        """The scores of candidates `index`, in that order."""
        return Scores(*(a[list(index)] for a in self._each()))

    def then(self, other: Scores) -> Scores:
        """These candidates' scores followed by `other`'s."""
        return Scores(*(np.concatenate([a, b]) for a, b in zip(self._each(), other._each(),
                                                                strict=True)))


def solve(robot: RobotModel, seat: Seat, candidates: np.ndarray, poses: np.ndarray, *,
          turn: bool = True, wrist_margin: float = DEFAULT_WRIST_MARGIN,
          track: Track | None = None) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """The analytic IK of laser poses (n, 4, 4) (part frame) at seat poses `candidates`
    (c, 4, 4), in batches of candidates: yields (the batch's first candidate, ok (b, n, B)
    bool: branch within the joint limits and away from the wrist singularity, margin (b, n, B):
    the normalised distance to the nearest joint limit, inf where not ok). B = opw.N_BRANCHES,
    twice that with `turn` (the branches of the pose turned about the fan bisector last).
    track : a linear track under the robot: each pose is solved with the base moved under it
    (the laser at the arm's front, along-track offset 0, the base within the travel)."""
    in_seat = np.linalg.inv(seat.part_T_seat) @ poses
    if turn:
        in_seat = np.stack([in_seat, in_seat @ FLIP], axis=1).reshape(-1, 4, 4)
    per_pose = 2 * opw.N_BRANCHES if turn else opw.N_BRANCHES
    span = robot.upper - robot.lower
    batch = max(1, BATCH_POSES // len(in_seat))
    for a in range(0, len(candidates), batch):
        C = candidates[a:a + batch]
        T = (C[:, None] @ in_seat[None]).reshape(-1, 4, 4)
        if track is not None:
            T = np.linalg.inv(track.shift(np.clip(track.along(T), track.lower,
                                                  track.upper))) @ T
        T = opw.laser_to_tool0(robot, T)
        q = opw.inverse(robot, T).reshape(len(C), len(poses), per_pose, 6)
        ok = np.isfinite(q).all(axis=3) & (np.abs(q[..., 4]) >= wrist_margin)
        margin = np.where(ok, np.min(np.minimum(q - robot.lower, robot.upper - q) / span,
                                     axis=3, initial=np.inf), np.inf)
        yield a, ok, margin


def score(robot: RobotModel, seat: Seat, candidates: np.ndarray, poses: np.ndarray,
          stroke: np.ndarray, is_vp: np.ndarray, *, turn: bool = True,
          wrist_margin: float = DEFAULT_WRIST_MARGIN, track: Track | None = None) -> Scores:
    """Reach figures of seat poses.

    candidates : (c, 4, 4) seat poses in the base frame; poses : (n, 4, 4) laser poses in the
    part frame (`stroke_poses`) with their stroke (n,) and viewpoint flag (n,).
    turn : whether a stroke may be flown with the scanner turned about its fan bisector.
    track : a linear track under the robot (`solve`).
    """
    starts = np.flatnonzero(np.r_[True, stroke[1:] != stroke[:-1]])
    out = np.zeros((3, len(candidates)))
    flipped = np.zeros((len(candidates), len(starts)), dtype=bool)
    for a, ok, margin in solve(robot, seat, candidates, poses, turn=turn,
                               wrist_margin=wrist_margin, track=track):
        b = slice(a, a + len(ok))
        count = np.add.reduceat(ok, starts, axis=1)  # (c, strokes, branches)
        least = np.minimum.reduceat(margin, starts, axis=1)
        # The best branch of a stroke: the most samples, then the largest margin (< 1).
        key = count + np.where(np.isfinite(least), least, 0.0)
        key[..., opw.N_BRANCHES:] -= FLIP_PREFERENCE
        pick = np.argmax(key, axis=2)[..., None]
        best_count = np.take_along_axis(count, pick, axis=2)[..., 0]
        best_margin = np.take_along_axis(least, pick, axis=2)[..., 0]
        whole = best_count == np.diff(np.r_[starts, len(poses)])
        out[0, b] = best_count.sum(axis=1) / len(poses)
        out[1, b] = ok[:, is_vp].any(axis=2).mean(axis=1)
        out[2, b] = np.where(whole.all(axis=1),
                             np.where(np.isfinite(best_margin), best_margin, 0.0).min(axis=1),
                             0.0)
        flipped[b] = pick[..., 0] >= opw.N_BRANCHES
    return Scores(out[0], out[1], out[2], flipped)


def turned_strokes(plan: Plan, strokes: Sequence[int]) -> Plan:
    """`plan` with the viewpoints of scan strokes `strokes` (indices among the plan's scan
    strokes) turned 180 deg about their fan bisector: the attitude flown."""
    from dataclasses import replace

    from ..geometry.quaternion import matrix_to_quaternion, quaternion_to_matrix

    scans = plan.scan_segments
    chosen = {v for k in strokes for v in scans[k].viewpoints}
    viewpoints = tuple(
        replace(v, quaternion_wxyz=matrix_to_quaternion(
            quaternion_to_matrix(v.quaternion_wxyz) @ FLIP[:3, :3])) if i in chosen else v
        for i, v in enumerate(plan.viewpoints))
    return replace(plan, viewpoints=viewpoints)


def seat_poses(grid: np.ndarray) -> np.ndarray:
    """grid : (c, 3) float, the seat's distance in front of the robot (m), yaw (deg) and height
    (m) -> (c, 4, 4) seat poses in the base frame."""
    grid = np.asarray(grid, dtype=float).reshape(-1, 3)
    yaw = np.radians(grid[:, 1])
    T = np.tile(np.eye(4), (len(grid), 1, 1))
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = (np.cos(yaw), -np.sin(yaw), np.sin(yaw),
                                                      np.cos(yaw))
    T[:, 0, 3], T[:, 2, 3] = grid[:, 0], grid[:, 2]
    return T


GRID_STEPS = np.array([RADIAL_STEP, YAW_STEP_DEG, HEIGHT_STEP])


def keep_out_radius(robot: RobotModel) -> float:
    """How far from axis 1 a seat's table must keep (m): the base's footprint and clearance."""
    return base_radius(robot) + BASE_CLEARANCE


def seat_grid(robot: RobotModel, seat: Seat) -> tuple[np.ndarray, float]:
    """Pass 1's grid (c, 3) of the seat's distance in front of the robot (m), yaw (deg) and
    height (m) at GRID_STEPS, the tables standing in the robot's base dropped, and the
    keep-out radius about axis 1 (m) that dropped them."""
    keep_out = keep_out_radius(robot)
    reach_r = robot.reach + robot.opw.a1 + robot.opw.c4 + 0.3
    radius = np.arange(keep_out, reach_r, GRID_STEPS[0])
    yaw = np.arange(-180.0, 180.0, GRID_STEPS[1])
    heights = np.arange(HEIGHT_RANGE[0], HEIGHT_RANGE[1] + 1e-9, GRID_STEPS[2])
    grid = np.array(np.meshgrid(radius, yaw, heights, indexing="ij")).reshape(3, -1).T
    return grid[_table_clear(seat_poses(grid), seat, keep_out)], keep_out


def around(top: np.ndarray, steps: np.ndarray, seat: Seat, keep_out: float) -> np.ndarray:
    """The grid points (k, 3) within one of `steps` of each of `top` (t, 3) along every axis,
    each once, the tables standing in the robot's base dropped."""
    offsets = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1],
                                   indexing="ij")).reshape(3, -1).T * steps
    local = np.unique(np.round((top[:, None, :] + offsets[None]).reshape(-1, 3), 9), axis=0)
    return local[_table_clear(seat_poses(local), seat, keep_out)]


def _order(sc: Scores) -> np.ndarray:
    """Indices best first: reach, then joint margin."""
    return np.lexsort((-sc.joint_margin, -np.round(sc.reach, 9)))


def search(plan: Plan, robot: RobotModel, seat: Seat, *,
           fly: Callable[[Plan, np.ndarray], dict[str, Any]], default: np.ndarray | None = None,
           turn: bool = True, finalists: int = FINALISTS,
           azimuths: Sequence[float] = (0.0,),
           progress: Callable[[str], None] | None = None,
           track: Track | None = None) -> Placement:
    """The best seat pose for flying `plan` with `robot` (module docstring).

    fly : (the plan as flown, seat pose (4, 4)) -> the twin's report of it flown there.
    default : (4, 4) a seat pose flown among the finalists (the robot's verified placement).
    turn : whether strokes may be flown with the scanner turned 180 deg about its bisector.
    azimuths : deg, turns of a finalist's whole layout about axis 1 tried in order until one
        flies cleanly (more than the robot's front where the cell has standing bodies).
    progress : called with a short description as each pass starts.
    track : a linear track under the robot: the seats are scored with the base moved under each
        pose (`solve`), and no finalist is turned about axis 1 (the track does not turn).
    """
    if not plan.scan_segments:
        raise InputError("the plan has no scan strokes to place", stage="place")
    say = progress or (lambda _text: None)
    poses, stroke, is_vp = stroke_poses(plan)
    say(f"placement: {len(poses)} laser poses along {stroke.max() + 1} strokes")
    grid, keep_out = seat_grid(robot, seat)
    steps = GRID_STEPS
    say(f"placement: pass 1, {len(grid)} seat poses")
    # Pass 1 on the viewpoints alone (a quarter of the stroke samples on the default plan):
    # it only has to find the regions worth refining.
    vp = np.flatnonzero(is_vp)
    sc = score(robot, seat, seat_poses(grid), poses[vp], stroke[vp], is_vp[vp], turn=turn,
               track=track)
    evaluated = len(grid)
    top = grid[_order(sc)[:REFINE_TOP]]
    grid = np.empty((0, 3))
    for k in range(REFINE_PASSES):
        steps = steps / 2
        local = around(top, steps, seat, keep_out)
        say(f"placement: refinement {k + 1}, {len(local)} seat poses")
        grid = np.unique(np.vstack([grid, local]), axis=0)
        sc = score(robot, seat, seat_poses(grid), poses, stroke, is_vp, turn=turn, track=track)
        evaluated += len(local)
        top = grid[_order(sc)[:REFINE_TOP]]
    chosen: list[int] = []
    for i in _order(sc):
        if all(np.abs(grid[i] - grid[j]) @ [1 / 0.05, 1 / 10.0, 1 / 0.05] > 1.0 for j in chosen):
            chosen.append(int(i))
        if len(chosen) == finalists:
            break
    C = seat_poses(grid[chosen])
    sc = sc.rows(chosen)
    if default is not None and _table_clear(default[None], seat, keep_out)[0]:
        # The robot's verified placement competes too: the search never does worse than it.
        d = score(robot, seat, default[None], poses, stroke, is_vp, turn=turn, track=track)
        C = np.concatenate([C, default[None]])
        sc = sc.then(d)
    flown = []
    for n in range(len(C)):
        flipped = tuple(int(k) for k in np.flatnonzero(sc.flipped[n]))
        # A found pose is first flown turned to keep q1 inside one quadrant (the robot's
        # verified default is flown as it is, as the baseline).
        flown += fly_turns(plan, robot, seat, C[n], (float(sc.reach[n]),
                                                     float(sc.viewpoint_reach[n]),
                                                     float(sc.joint_margin[n])),
                           flipped, fly, centre=n < len(chosen) and track is None,
                           azimuths=azimuths if track is None else (),
                           say=lambda turn, n=n: say(f"placement: flying finalist {n + 1} of "
                                                     f"{len(C)} in the twin{turn}"))
    best = _pick(flown)
    runners = tuple(c for c in flown if c is not best)
    return Placement(best, runners, evaluated, robot, seat, plan,
                     [] if best.flown_ok else why_not(best), track)


def fly_turns(plan: Plan, robot: RobotModel, seat: Seat, pose: np.ndarray,
              figures: tuple[float, float, float], turned: tuple[int, ...],
              fly: Callable[[Plan, np.ndarray], dict[str, Any]], *, centre: bool,
              azimuths: Sequence[float], say: Callable[[str], None]) -> list[Candidate]:
    """Fly `plan` with the seat at `pose` (strokes `turned` turned about the fan bisector),
    first turned about axis 1 to centre q1 in a quadrant (with `centre`), then turned by each
    of `azimuths` (deg) until a flight is clean. figures : (reach, viewpoint reach, joint
    margin) of the pose. say : called with ", turned X deg about axis 1" (or "") per flight.
    Returns the candidates flown, the clean one (if any) last."""
    first = 0.0
    if centre:
        poses, stroke, _ = stroke_poses(plan)
        first = q1_centring_deg(robot, seat, pose, turned_poses(poses, stroke, turned))
    flown = []
    for azimuth in dict.fromkeys((first, *azimuths)):
        say(f", turned {azimuth:g} deg about axis 1" if azimuth else "")
        # The arm's reach and joint margins are the same turned about axis 1 (q1 alone
        # changes); only the cell's standing bodies tell the turned layouts apart.
        T = recorded_pose(_about_axis_1(azimuth) @ pose)
        flown.append(Candidate(T, *figures, fly(turned_strokes(plan, turned), T), turned))
        if flown[-1].flown_ok:
            break
    return flown


def recorded_pose(T: np.ndarray) -> np.ndarray:
    """The seat pose (4, 4) as place.json and the printed --part-pose record it (format_pose's
    digits): a flight's figures are those of the pose a later command reads back and flies."""
    return parse_pose(format_pose(T))


def turned_poses(poses: np.ndarray, stroke: np.ndarray, turned: Sequence[int]) -> np.ndarray:
    """Stroke sample poses (n, 4, 4) with the strokes `turned` flown turned about the bisector."""
    out = np.array(poses)
    sel = np.isin(stroke, list(turned))
    out[sel] = out[sel] @ FLIP
    return out


def q1_centring_deg(robot: RobotModel, seat: Seat, pose: np.ndarray, poses: np.ndarray,
                    wrist_margin: float = DEFAULT_WRIST_MARGIN) -> float:
    """The turn about axis 1 (deg, -45..45) that centres the stroke samples' q1 in a quadrant.

    Turning the whole layout about axis 1 adds the same angle to q1 and changes nothing else,
    so it can keep q1 off the quadrant boundaries (multiples of 90 deg), where the controller's
    configuration (ABB cf1) flips along a stroke. 0 when q1 spans a quadrant or more anyway, or
    when the turn would take it past a joint limit.
    """
    T = opw.laser_to_tool0(robot, pose @ np.linalg.inv(seat.part_T_seat) @ poses)
    q = opw.inverse(robot, T)
    ok = np.isfinite(q).all(axis=2) & (np.abs(q[..., 4]) >= wrist_margin)
    if not ok.any():
        return 0.0
    q1 = np.degrees(q[:, int(np.argmax(ok.sum(axis=0))), 0])
    q1 = q1[np.isfinite(q1)]
    lo, hi = float(q1.min()), float(q1.max())
    if hi - lo >= 90.0:
        return 0.0
    turn = ((45.0 - 0.5 * (lo + hi)) + 45.0) % 90.0 - 45.0
    limit_lo, limit_hi = np.degrees(robot.lower[0]), np.degrees(robot.upper[0])
    return round(turn, 3) if limit_lo < lo + turn and hi + turn < limit_hi else 0.0


def _about_axis_1(deg: float) -> np.ndarray:
    """(4, 4) a turn of the whole layout about the robot's axis 1 (base Z)."""
    a = math.radians(deg)
    T = np.eye(4)
    T[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return T


def _pick(flown: list[Candidate]) -> Candidate:
    """The finalist flown best: clean before not, fewer bad poses, then the shortest cycle;
    cycles within CYCLE_TIE of the shortest are decided by the larger joint margin."""
    def bad(c: Candidate) -> tuple[bool, int]:
        r = c.report or {}
        return (not c.flown_ok, len(r.get("unreachable", [])) + len(r.get("collisions", [])))

    first = min(bad(c) for c in flown)
    pool = [c for c in flown if bad(c) == first]
    shortest = min((c.report or {}).get("cycle_time_s", math.inf) for c in pool)
    close = [c for c in pool
             if (c.report or {}).get("cycle_time_s", math.inf) <= shortest * (1 + CYCLE_TIE)]
    return max(close, key=lambda c: (c.joint_margin, c.reach))


def why_not(c: Candidate) -> list[str]:
    """What keeps the best placement found from serving the plan, one phrase per cause."""
    from ..pipeline.simulate import problems

    if c.report is None:
        return ["not flown"]
    found = list(problems(c.report).values())
    kinds: dict[str, list[str]] = {}
    for u in c.report["unreachable"]:
        where = f"viewpoint {u['viewpoint']}" if "viewpoint" in u else f"segment {u['segment']}"
        kinds.setdefault(u["reason"], []).append(where)
    found += [f"{reason}: {', '.join(w[:6])}{' ...' if len(w) > 6 else ''}"
              for reason, w in sorted(kinds.items())]
    return found


def reach_map(robot: RobotModel, seat: Seat, plan: Plan, pose: np.ndarray,
              step: float = 0.04, track: Track | None = None) -> ReachMap:
    """Share of viewpoints reachable (some IK branch) with the seat moved over the floor, at
    the yaw and height of `pose` (with a track's base moved under each, `solve`)."""
    vps = pose_matrices(np.array([v.position for v in plan.viewpoints]),
                        np.array([v.quaternion_wxyz for v in plan.viewpoints]))
    extent = robot.reach + robot.opw.a1 + robot.opw.c4 + 0.3
    xs = np.arange(-extent, extent + 1e-9, step)
    ys = xs.copy()
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    C = np.tile(np.asarray(pose, dtype=float), (gx.size, 1, 1))
    C[:, 0, 3], C[:, 1, 3] = gx.ravel(), gy.ravel()
    flags = np.ones(len(vps), dtype=bool)
    share = score(robot, seat, C, vps, np.zeros(len(vps), dtype=int), flags,
                  track=track).viewpoint_reach
    yaw = math.degrees(math.atan2(pose[1, 0], pose[0, 0]))
    return ReachMap(xs, ys, share.reshape(gx.shape), round(yaw, 6), float(pose[2, 3]))

