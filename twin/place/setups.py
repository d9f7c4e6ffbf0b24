"""Several set-ups: a plan that no single seat pose serves, split into regions, each flown from
its own seat pose (or turntable angle), the clouds merged in the part frame
(docs/placement.md, "Set-ups").

The plan's scan strokes are cut at their viewpoints into *units* (the stretch from one
viewpoint to the next). A unit is served by a seat pose when every laser pose along it (every
SAMPLE_SPACING) has an IK solution in one branch, within the joint limits and away from the
wrist singularity (twin.place.search.solve). Set-ups are chosen by a greedy set cover over the
candidate seat poses: each time the pose that serves the most stroke length not yet served
(ties: the larger joint margin), until every unit is served (`auto`) or `count` set-ups are
chosen. With a fixed count larger than needed, each further set-up takes over the units it
serves with clearly more joint margin than their holder. The chosen poses are refined around
(half steps, REFINE_PASSES) on their own units at the fine spacing.

Each set-up flies its units as strokes (consecutive units held in one common IK branch), and
at a border inside a stroke it also flies OVERLAP_UNITS of its neighbour's units where it
reaches them, so that neighbouring clouds overlap for registration. Everything here is the
part frame's plan, cut: positions, attitudes and speeds are the plan's.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..errors import InputError
from ..model import Plan, Segment
from ..robot import opw
from ..robot.cell import format_pose, parse_pose
from ..robot.motion import polyline_knots, polyline_pose, pose_matrices
from . import MAX_SETUPS
from .search import (
    FINALISTS,
    GRID_STEPS,
    REFINE_PASSES,
    SAMPLE_SPACING,
    Candidate,
    around,
    fly_turns,
    keep_out_radius,
    seat_grid,
    seat_poses,
    solve,
    why_not,
)

if TYPE_CHECKING:
    from ..robot.axes import AxisSpec, Track
    from ..robot.cell import Seat
    from ..robot.robots import RobotModel

AUTO = "auto"
# Covers tried at most, each without the poses of the set-ups that did not fly cleanly before.
COVER_ATTEMPTS = 3
# The turntable's angles searched first (then refined to a quarter of it).
TURNTABLE_STEP_DEG = 5.0
# Pass 1 samples each unit at its ends only (the grid has thousands of poses); the chosen
# poses are refined and checked every SAMPLE_SPACING.
COARSE_SPACING = 0.05
OVERLAP_UNITS = 1
# A further set-up of a fixed count takes over a unit only for this much more joint margin.
TAKE_OVER_MARGIN = 0.02
# Holding a unit at this much less joint margin than its best holder is worth one change of
# set-up along a stroke (one stroke more to fly).
MARGIN_PER_CHANGE = 0.3
# The exact cover by three set-ups tries the triples of this many candidates (those serving the
# most units), and every cover search stops after MAX_COVERS covers found.
EXACT_TOP = 120
MAX_COVERS = 20_000


@dataclass(frozen=True, eq=False)
class Units:
    """The plan's scan strokes cut into stretches of at most UNIT_LENGTH.

    stroke : (u,) int, the unit's stroke (index among the plan's scan strokes); rank : (u,) int,
        its place along the stroke (0, 1, ...).
    start, end : (u,) float, where it begins and ends along the stroke (arc length, m; a stroke
        of one viewpoint is one unit at 0).
    length : (u,) float, m, its weight in the cover (a lone viewpoint's: SAMPLE_SPACING).
    poses : (n, 4, 4) laser poses along the units, part frame; unit u's from starts[u] on.
    """

    stroke: np.ndarray
    rank: np.ndarray
    start: np.ndarray
    end: np.ndarray
    length: np.ndarray
    poses: np.ndarray
    starts: np.ndarray

    def __len__(self) -> int:
        return len(self.stroke)

    def subset(self, index: Sequence[int]) -> Units:
        """The units `index` (with their poses), in that order."""
        index = np.asarray(index, dtype=int)
        ends = np.r_[self.starts[1:], len(self.poses)]
        pieces = [self.poses[self.starts[u]:ends[u]] for u in index]
        sizes = np.array([len(p) for p in pieces], dtype=int)
        return Units(self.stroke[index], self.rank[index], self.start[index], self.end[index],
                     self.length[index], np.concatenate([self.poses[:0], *pieces]),
                     np.r_[0, np.cumsum(sizes)[:-1]].astype(int))


# Units are at most this long: a set-up's region may end anywhere along a stroke, not only at
# the plan's viewpoints (which the adaptive sampler spaces up to half a metre apart on a flat).
UNIT_LENGTH = 0.05


def _stroke_vertices(plan: Plan, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (m, 3), attitudes (m, 4) and arc lengths (m,) of scan stroke k's viewpoints."""
    seg = plan.scan_segments[k]
    pos = np.array([plan.viewpoints[v].position for v in seg.viewpoints])
    quat = np.array([plan.viewpoints[v].quaternion_wxyz for v in seg.viewpoints])
    return pos, quat, polyline_knots(pos)


def units_of(plan: Plan, spacing: float = SAMPLE_SPACING) -> Units:
    """The units of `plan`'s scan strokes, sampled every `spacing` (both ends included)."""
    stroke, rank, start, end, poses, starts = [], [], [], [], [], []
    count = 0
    for k in range(len(plan.scan_segments)):
        pos, quat, knots = _stroke_vertices(plan, k)
        cuts = [0.0]
        for a, b in itertools.pairwise(knots):
            cuts += list(np.linspace(a, b, max(math.ceil((b - a) / UNIT_LENGTH), 1) + 1)[1:])
        for i in range(max(len(cuts) - 1, 1)):
            lo, hi = (cuts[i], cuts[i + 1]) if len(cuts) > 1 else (0.0, 0.0)
            s = np.linspace(lo, hi, max(math.ceil((hi - lo) / spacing), 1) + 1)
            p, q = polyline_pose(s, knots, pos, quat)
            stroke.append(k)
            rank.append(i)
            start.append(lo)
            end.append(hi)
            starts.append(count)
            poses.append(pose_matrices(p, q))
            count += len(s)
    start_a, end_a = np.array(start), np.array(end)
    return Units(np.array(stroke, dtype=int), np.array(rank, dtype=int), start_a, end_a,
                 np.maximum(end_a - start_a, SAMPLE_SPACING), np.concatenate(poses),
                 np.array(starts, dtype=int))


@dataclass(frozen=True, eq=False)
class Reach:
    """How c seat poses serve u units.

    served : (c, u) bool, every pose along the unit reachable in one branch.
    margin : (c, u) float, that branch's smallest joint margin along it (the best such branch;
        -inf where not served).
    branches : (c, u) int, bit b set when branch b serves the unit (b >= opw.N_BRANCHES: the
        scanner turned 180 deg about its fan bisector).
    """

    served: np.ndarray
    margin: np.ndarray
    branches: np.ndarray


def reach_units(robot: RobotModel, seat: Seat, candidates: np.ndarray, units: Units, *,
                turn: bool = True, track: Track | None = None) -> Reach:
    """The reach of seat poses `candidates` (c, 4, 4) over `units` (with a linear track's base
    moved under each pose, twin.place.search.solve)."""
    c, u = len(candidates), len(units)
    served = np.zeros((c, u), dtype=bool)
    margin = np.full((c, u), -np.inf)
    branches = np.zeros((c, u), dtype=np.int64)
    for a, ok, m in solve(robot, seat, candidates, units.poses, turn=turn, track=track):
        b = slice(a, a + len(ok))
        whole = np.logical_and.reduceat(ok, units.starts, axis=1)  # (b, u, B)
        least = np.where(whole, np.minimum.reduceat(m, units.starts, axis=1), -np.inf)
        served[b] = whole.any(axis=2)
        margin[b] = least.max(axis=2)
        branches[b] = (whole * (1 << np.arange(ok.shape[2], dtype=np.int64))).sum(axis=2)
    return Reach(served, margin, branches)


def exact_cover(served: np.ndarray, margin: np.ndarray, k: int) -> list[int] | None:
    """k candidates (rows of `served` (c, u)) that serve every unit together, or None; of
    those found, the ones whose every unit has the largest joint margin at its best holder
    (summed). k = 2 tries every pair; k = 3 every triple of the EXACT_TOP candidates serving
    the most units."""
    c = len(served)
    if k == 1:
        full = np.flatnonzero(served.all(axis=1))
        return [int(full[np.argmax(np.where(served, margin, 0.0).sum(axis=1)[full])])] \
            if len(full) else None
    if k > 3:
        return None
    pool = np.arange(c) if k == 2 else np.argsort(-served.sum(axis=1), kind="stable")[:EXACT_TOP]
    bits = np.packbits(served[pool], axis=1)
    full = np.packbits(np.ones(served.shape[1], dtype=bool))
    found: list[tuple[int, ...]] = []
    for i in range(len(pool)):
        rest = bits[i + 1:] | bits[i]
        if k == 2:
            js = np.flatnonzero((rest == full).all(axis=1)) + i + 1
            found += [(i, int(j)) for j in js]
            continue
        for j in range(i + 1, len(pool)):
            ls = np.flatnonzero(((bits[j + 1:] | rest[j - i - 1]) == full).all(axis=1)) + j + 1
            found += [(i, j, int(m)) for m in ls]
        if len(found) > MAX_COVERS:
            break
    if not found:
        return None
    combos = pool[np.array(found[:MAX_COVERS])]  # (f, k)
    best = np.where(served[combos], margin[combos], -np.inf).max(axis=1)  # (f, u)
    pick = np.lexsort((-best.sum(axis=1), -best.min(axis=1)))[0]
    return [int(v) for v in combos[pick]]


def cover(reach: Reach, weight: np.ndarray, stroke: np.ndarray, count: int | None
          ) -> tuple[list[int], np.ndarray]:
    """The set-ups (module docstring): the candidates chosen, in order, and the set-up holding
    each unit (u,) int, -1 where none serves it. Up to three set-ups, the greedy's count is
    bettered where it can be by an exact cover of fewer, and of as many by one with more joint
    margin."""
    chosen, held = _greedy(reach, weight, count)
    need = len(chosen) if (held >= 0).all() else len(chosen) + 1
    for k in range(1, min(need, count or need) + 1):
        if count is not None and k != count:
            continue
        exact = exact_cover(reach.served, reach.margin, k)
        if exact is not None:
            exact.sort(key=lambda c: -float(reach.served[c] @ weight))
            chosen, held = _greedy(reach, weight, count, exact)
            break
    return chosen, holders(reach.served[chosen], reach.margin[chosen], stroke)


def holders(served: np.ndarray, margin: np.ndarray, stroke: np.ndarray) -> np.ndarray:
    """The set-up (rows of served, margin (s, u)) holding each unit (u,), -1 where none serves
    it. Along each stroke (`stroke` (u,), units in order) the holders are those of least cost
    (dynamic programming): a change of set-up costs one (another stroke to fly), holding a
    unit at MARGIN_PER_CHANGE less joint margin than its best holder costs one too."""
    n = len(served)
    m = np.where(served, margin, -np.inf)
    best = m.max(axis=0, initial=-np.inf)
    none = ~served.any(axis=0)
    # Row n: "no set-up", the only state (and a free one) where none serves the unit.
    gap = np.where(served, best - np.where(served, m, 0.0), np.inf) / MARGIN_PER_CHANGE
    cost = np.vstack([gap,
                      np.where(none, 0.0, np.inf)[None]])
    change = 1.0 - np.eye(n + 1)
    held = np.full(served.shape[1], -1)
    for k in np.unique(stroke):
        index = np.flatnonzero(stroke == k)
        acc, back = cost[:, index[0]], []
        for u in index[1:]:
            total = acc[:, None] + change
            back.append(np.argmin(total, axis=0))
            acc = total.min(axis=0) + cost[:, u]
        state = int(np.argmin(acc))
        for j in range(len(index) - 1, -1, -1):
            held[index[j]] = state if state < n else -1
            if j:
                state = int(back[j - 1][state])
    return held


def _greedy(reach: Reach, weight: np.ndarray, count: int | None,
            order: Sequence[int] = ()) -> tuple[list[int], np.ndarray]:
    """Greedy set cover, taking the candidates `order` first."""
    served, margin = reach.served, reach.margin
    held = np.full(served.shape[1], -1)
    holder_margin = np.full(served.shape[1], -np.inf)
    chosen: list[int] = []
    for pick in order:
        take = (held < 0) & served[pick]
        held[take] = len(chosen)
        holder_margin[take] = margin[pick, take]
        chosen.append(int(pick))
    while len(chosen) < (count or MAX_SETUPS):
        free = held < 0
        if free.any():
            gain = served[:, free] @ weight[free]
            least = np.where(served[:, free], margin[:, free], np.inf).min(axis=1)
            pick = int(np.lexsort((-least, -gain))[0])
            if gain[pick] <= 0:
                break
            take = free & served[pick]
        elif count is not None:
            better = served & (margin > holder_margin + TAKE_OVER_MARGIN)
            gain = better @ weight
            pick = int(np.argmax(gain))
            if gain[pick] <= 0:
                break
            take = better[pick]
        else:
            break
        held[take] = len(chosen)
        holder_margin[take] = margin[pick, take]
        chosen.append(pick)
    return chosen, held


@dataclass(frozen=True)
class Piece:
    """A stretch of a scan stroke flown in one set-up: from `start` to `end` along stroke
    `stroke` (arc length, m; index among the plan's scan strokes), with the scanner turned
    180 deg about its fan bisector when `turned`."""

    stroke: int
    start: float
    end: float
    turned: bool = False

    def vertices(self, plan: Plan) -> list[tuple[int, float]]:
        """The stretch's vertices: (the plan's viewpoint, its arc length) where one of the
        stroke's viewpoints is a vertex, else (-1, arc length) for a cut between them."""
        seg = plan.scan_segments[self.stroke]
        knots = _stroke_vertices(plan, self.stroke)[2]
        # place.json keeps micrometres: an end that far from a viewpoint is that viewpoint
        # (a second vertex beside it would be a leg of nothing the motion stops at).
        tol = 1e-5
        inner = [(v, float(s)) for v, s in zip(seg.viewpoints, knots, strict=True)
                 if self.start - tol <= s <= self.end + tol]
        out = inner
        if not inner or inner[0][1] > self.start + tol:
            out = [(-1, min(max(self.start, 0.0), float(knots[-1]))), *out]
        if out[-1][1] < self.end - tol:
            out = [*out, (-1, min(self.end, float(knots[-1])))]
        return out

    @staticmethod
    def from_dict(item: dict[str, Any]) -> Piece:
        """The piece a place.json entry (`to_dict`) records."""
        return Piece(int(item["stroke"]), float(item["from_mm"]) * 1e-3,
                     float(item["to_mm"]) * 1e-3, bool(item["turned"]))

    def recorded(self, plan: Plan) -> Piece:
        """The piece as place.json records it (to the micrometre), which is what a set-up read
        back from it flies: the search flies that one, so that its figures are the flight's
        (a stroke's first IK branch can hang on the last bit of a cut's position)."""
        return Piece.from_dict(self.to_dict(plan))

    def to_dict(self, plan: Plan) -> dict[str, Any]:
        vps = [v for v, _ in self.vertices(plan) if v >= 0]
        side = self.side_name(plan)
        return {"stroke": self.stroke, "from_mm": round(self.start * 1e3, 3),
                "to_mm": round(self.end * 1e3, 3), "viewpoints": vps, "turned": self.turned,
                **({"side_name": side} if side else {})}

    def side_name(self, plan: Plan) -> str | None:
        """The name of the side of a closed part the stroke scans (None without sides)."""
        if not plan.sides:
            return None
        return plan.sides[plan.side_of_segment(plan.scan_segments[self.stroke])].name

    def label(self, plan: Plan) -> str:
        """"stroke K (its side) FROM..TO mm", as summaries name a stretch."""
        side = self.side_name(plan)
        return (f"stroke {self.stroke}" + (f" ({side})" if side else "")
                + f" {self.start * 1e3:.0f}..{self.end * 1e3:.0f} mm")


def pieces_of(units: Units, mine: np.ndarray, branches: np.ndarray) -> tuple[Piece, ...]:
    """The strokes a set-up flies: its units `mine` (u,) bool, in stroke order, cut where no
    branch serves all of a run (`branches` (u,) bit masks at its pose)."""
    out: list[Piece] = []
    flat = (1 << opw.N_BRANCHES) - 1
    run: list[int] = []
    common = 0

    def close() -> None:
        if run:
            out.append(Piece(int(units.stroke[run[0]]), float(units.start[run[0]]),
                             float(units.end[run[-1]]), turned=not common & flat))

    for u in range(len(units)):
        joined = (run and units.stroke[u] == units.stroke[run[-1]]
                  and units.rank[u] == units.rank[run[-1]] + 1
                  and common & branches[u])
        if mine[u] and joined:
            run.append(u)
            common &= branches[u]
            continue
        close()
        run, common = ([u], int(branches[u])) if mine[u] else ([], 0)
    close()
    return tuple(out)


def widened(units: Units, held: np.ndarray, served: np.ndarray, s: int,
            extra: int = OVERLAP_UNITS) -> np.ndarray:
    """Set-up `s`'s units: those it holds, and `extra` units more on each side of a border
    with another set-up inside a stroke, where it serves them (the overlap between clouds)."""
    mine = held == s
    same = units.stroke[1:] == units.stroke[:-1]  # unit u and u + 1 share a stroke
    for _ in range(extra):
        grow = mine.copy()
        grow[1:] |= mine[:-1] & same
        grow[:-1] |= mine[1:] & same
        mine = grow & (served | mine)
    return mine


def subplan(plan: Plan, pieces: Sequence[Piece]) -> tuple[Plan, tuple[int, ...], tuple[int, ...]]:
    """The plan of one set-up: its pieces as scan strokes in order, joined by transits, its
    viewpoints alone (renumbered; a cut between the plan's viewpoints is a viewpoint of its
    own, interpolated along the stroke and covering no points). Returns the plan, the plan's
    index of each of its viewpoints (-1 for a cut) and its turned strokes (indices among its
    scan strokes)."""
    from ..model import Viewpoint

    scans = plan.scan_segments
    viewpoints: list[Viewpoint] = []
    order: list[int] = []
    path: list[Segment] = []
    for p in pieces:
        pos, quat, knots = _stroke_vertices(plan, p.stroke)
        ids = []
        for v, s in p.vertices(plan):
            if v >= 0 and v in order:
                ids.append(order.index(v))
                continue
            if v >= 0:
                viewpoints.append(plan.viewpoints[v])
            else:
                at, q = polyline_pose(np.array([s]), knots, pos, quat)
                leg = min(int(np.searchsorted(knots, s, side="right")) - 1, len(knots) - 1)
                section = plan.viewpoints[scans[p.stroke].viewpoints[max(leg, 0)]].section
                viewpoints.append(Viewpoint(section, at[0], q[0] / np.linalg.norm(q[0]), ()))
            order.append(v)
            ids.append(len(viewpoints) - 1)
        if path:
            path.append(Segment("transit", (path[-1].viewpoints[-1], ids[0])))
        path.append(Segment("scan", tuple(ids), scans[p.stroke].speed))
    sub = replace(plan, viewpoints=tuple(viewpoints), path=tuple(path))
    return sub, tuple(order), tuple(k for k, p in enumerate(pieces) if p.turned)


class Space(Protocol):
    """Where the set-ups' seat poses may be: a grid of parameters, their poses, and a finer
    grid around some of them."""

    steps: np.ndarray
    centre: bool  # whether a pose may be turned about axis 1 (a free table, not a turntable)

    def grid(self) -> np.ndarray: ...

    def poses(self, grid: np.ndarray) -> np.ndarray: ...

    def around(self, top: np.ndarray, steps: np.ndarray) -> np.ndarray: ...

    def describe(self, grid_row: np.ndarray) -> dict[str, Any]: ...


@dataclass(frozen=True, eq=False)
class FreeSeats:
    """The seat anywhere in front of the robot (twin.place.search's grid)."""

    robot: RobotModel
    seat: Seat
    steps: np.ndarray = field(default_factory=lambda: GRID_STEPS.copy())
    centre: bool = True

    def grid(self) -> np.ndarray:
        return seat_grid(self.robot, self.seat)[0]

    def poses(self, grid: np.ndarray) -> np.ndarray:
        return seat_poses(grid)

    def around(self, top: np.ndarray, steps: np.ndarray) -> np.ndarray:
        return around(top, steps, self.seat, keep_out_radius(self.robot))

    def describe(self, grid_row: np.ndarray) -> dict[str, Any]:
        return {}


@dataclass(frozen=True, eq=False)
class TurntableAngles:
    """The part on a turntable (a cell file's rotary axis carrying the part): a set-up is an
    angle of the turntable within its travel, every TURNTABLE_STEP_DEG.

    base_T_seat0 : (4, 4), the part's seat at turntable position 0, robot base frame.
    base_T_cell : (4, 4), the cell frame in the robot base frame.
    """

    axis: AxisSpec
    base_T_seat0: np.ndarray
    base_T_cell: np.ndarray
    steps: np.ndarray = field(default_factory=lambda: np.array([TURNTABLE_STEP_DEG]))
    centre: bool = False  # the robot stands beside the turntable: no turn about axis 1

    def grid(self) -> np.ndarray:
        lo, hi = np.degrees([self.axis.lower, self.axis.upper])
        return np.arange(lo, hi + 1e-9, TURNTABLE_STEP_DEG)[:, None]

    def poses(self, grid: np.ndarray) -> np.ndarray:
        motion = self.axis.motion(np.radians(np.asarray(grid, dtype=float)[:, 0]))
        return (self.base_T_cell @ motion @ np.linalg.inv(self.base_T_cell)
                @ self.base_T_seat0)

    def around(self, top: np.ndarray, steps: np.ndarray) -> np.ndarray:
        lo, hi = np.degrees([self.axis.lower, self.axis.upper])
        near = (np.asarray(top, dtype=float)[:, :1] + np.array([-1.0, 0.0, 1.0]) * steps[0])
        return np.unique(np.clip(near.reshape(-1, 1), lo, hi), axis=0)

    def describe(self, grid_row: np.ndarray) -> dict[str, Any]:
        return {"turntable_deg": round(float(grid_row[0]), 3)}


@dataclass(frozen=True, eq=False)
class Setup:
    """One set-up: the seat pose flown (4, 4), its pieces, the flight (its Candidate: figures
    and the twin's report), and the grid row it was found at (`space.describe` says more)."""

    pose: np.ndarray
    pieces: tuple[Piece, ...]
    flown: Candidate
    row: np.ndarray

    def to_dict(self, plan: Plan, space: Space) -> dict[str, Any]:
        sub = subplan(plan, self.pieces)[0]
        out = {"part_pose": format_pose(self.pose), **space.describe(self.row),
               "strokes": [p.to_dict(plan) for p in self.pieces],
               "n_viewpoints": len(sub.viewpoints),
               "stroke_length_mm": round(1e3 * stroke_length(sub), 1)}
        flown = self.flown.to_dict()
        flown.pop("part_pose")
        flown.pop("turned_strokes")
        return {**out, **flown}


def stroke_length(plan: Plan) -> float:
    """The scan strokes' length, m."""
    return float(sum(_stroke_vertices(plan, k)[2][-1] for k in range(len(plan.scan_segments))))


@dataclass(frozen=True, eq=False)
class SetupPlacement:
    """What the set-up search found: the set-ups in order, the stretches of strokes no seat
    pose searched serves (`unserved`, as Pieces), how many were asked (None: auto)."""

    setups: tuple[Setup, ...]
    unserved: tuple[Piece, ...]
    asked: int | None
    evaluated: int
    plan: Plan
    space: Space
    why_not: list[str]
    track: Track | None = None
    turns: tuple[dict[str, Any], ...] | None = None  # a turntable's, checked (twin.pipeline.turns)

    @property
    def served(self) -> bool:
        return not self.unserved and all(s.flown.flown_ok for s in self.setups)

    def to_dict(self) -> dict[str, Any]:
        return {"schema": "twin.place/1", "served": self.served,
                "setups_asked": AUTO if self.asked is None else self.asked,
                "n_setups": len(self.setups),
                "setups": [s.to_dict(self.plan, self.space) for s in self.setups],
                "unserved": [p.to_dict(self.plan) for p in self.unserved],
                "plan": plan_identity(self.plan),
                "candidates_evaluated": self.evaluated, "why_not": self.why_not,
                **({"track": self.track.to_dict()} if self.track is not None else {}),
                **({"turntable_turns": list(self.turns)} if self.turns is not None else {})}


def plan_identity(plan: Plan) -> dict[str, Any]:
    """What place.json records of the plan, so that its set-ups are flown with that plan only."""
    return {"part": plan.part.name, "sha256": plan.part.sha256,
            "scan_strokes": [len(s.viewpoints) for s in plan.scan_segments]}


def search_setups(plan: Plan, robot: RobotModel, seat: Seat, space: Space, *,
                  fly: Callable[[Plan, np.ndarray], dict[str, Any]],
                  count: int | None = None, turn: bool = True,
                  azimuths: Sequence[float] = (0.0,), finalists: int = FINALISTS,
                  progress: Callable[[str], None] | None = None,
                  track: Track | None = None,
                  turns: Callable[[SetupPlacement], list[dict[str, Any]]] | None = None
                  ) -> SetupPlacement:
    """The fewest set-ups (count None) or exactly `count` serving `plan` (module docstring).

    fly : (a set-up's plan as flown, seat pose (4, 4)) -> the twin's report of it flown there.
    finalists : seat poses flown per set-up at most, until one flies cleanly.
    track : a linear track under the robot: every pose is scored with the base moved under it
        (as twin.place.search.search does), and no set-up is turned about axis 1.
    turns : a turntable's turns between the set-ups found, checked for collisions
        (twin.place.auto.placement_turns): a set-up whose turn collides (the turn to it, or
        the last one back home from it) is covered again without its angle, as a set-up that
        does not fly cleanly is.
    """
    if not plan.scan_segments:
        raise InputError("the plan has no scan strokes to place", stage="place")
    say = progress or (lambda _text: None)
    coarse, fine = units_of(plan, COARSE_SPACING), units_of(plan, SAMPLE_SPACING)
    grid = space.grid()
    say(f"set-ups: {len(fine)} stretches of {len(plan.scan_segments)} strokes over "
        f"{len(grid)} seat poses")

    def reach_of(candidates: np.ndarray, units: Units) -> Reach:
        return reach_units(robot, seat, candidates, units, turn=turn, track=track)

    if track is not None:
        space, azimuths = replace(space, centre=False), ()
    reach = reach_of(space.poses(grid), coarse)
    evaluated = len(grid)
    banned = np.zeros(len(grid), dtype=bool)
    best: SetupPlacement | None = None
    for _ in range(COVER_ATTEMPTS):
        # A cover whose set-ups do not all fly cleanly is tried again without their poses
        # (and their grid neighbours): the twin knows the transits and the bodies, IK does not.
        masked = Reach(reach.served & ~banned[:, None], reach.margin, reach.branches)
        placement, failed, n = _attempt(plan, robot, seat, space, grid, masked, coarse, fine,
                                        fly, count, reach_of, azimuths, finalists, say)
        evaluated += n
        if turns is not None and placement.setups:
            placement = replace(placement, turns=tuple(turns(placement)))
            failed += [s.row for s in colliding_turns(placement)]
        if best is None or _badness(placement) < _badness(best):
            best = placement
        if not failed or _badness(best)[0] == 0:
            break
        for row in failed:
            banned |= np.abs((grid - row) / space.steps).max(axis=1) <= 1.0
    # every cover's poses were searched, whichever is kept
    return replace(best, why_not=setup_why_not(best), track=track, evaluated=evaluated)


def colliding_turns(placement: SetupPlacement) -> list[Setup]:
    """The set-ups a colliding turn of the turntable leads to (the last turn, back home, leads
    from the last set-up)."""
    setups = placement.setups
    return [setups[min(t["turn"], len(setups) - 1)] for t in placement.turns or ()
            if not t["clear"]]


def _badness(placement: SetupPlacement) -> tuple[int, int]:
    """Set-ups not flown cleanly, stretches unserved and colliding turns, then the set-ups."""
    bad = (sum(not s.flown.flown_ok for s in placement.setups) + len(placement.unserved)
           + sum(not t["clear"] for t in placement.turns or ()))
    return bad, len(placement.setups)


def _attempt(plan: Plan, robot: RobotModel, seat: Seat, space: Space, grid: np.ndarray,
             reach: Reach, coarse: Units, fine: Units,
             fly: Callable[[Plan, np.ndarray], dict[str, Any]], count: int | None,
             reach_of: Callable[[np.ndarray, Units], Reach], azimuths: Sequence[float],
             finalists: int, say: Callable[[str], None]
             ) -> tuple[SetupPlacement, list[np.ndarray], int]:
    """One cover, refined and flown: the placement, the grid rows whose set-ups did not fly
    cleanly, and the poses evaluated."""
    chosen, held = cover(reach, coarse.length, coarse.stroke, count)
    evaluated = 0
    rows = []
    for s, c in enumerate(chosen):
        say(f"set-ups: refining set-up {s + 1} of {len(chosen)}")
        row, n = _refine(space, grid[c], fine.subset(np.flatnonzero(held == s)), reach_of)
        rows.append(row)
        evaluated += n
    rows_a = np.array(rows).reshape(-1, grid.shape[1])
    final = reach_of(space.poses(rows_a), fine)
    # Checked at the fine spacing, each unit held again (the refined poses' margins differ).
    held = holders(final.served, final.margin, fine.stroke)
    setups: list[Setup] = []
    failed: list[np.ndarray] = []
    for s in range(len(rows)):
        # The refined pose first, then other poses of the grid that serve the set-up's units,
        # the largest joint margin first, until one flies cleanly.
        alone = held == s
        others = np.flatnonzero(reach.served[:, alone].all(axis=1)) if alone.any() else []
        others = sorted(others, key=lambda c: -reach.margin[c, alone].min())
        tries = [rows_a[s], *(grid[c] for c in others
                              if np.abs((grid[c] - rows_a[s]) / space.steps).max() > 1)]
        flights: list[Setup] = []
        for n, row in enumerate(tries[:finalists]):
            here = final if n == 0 else reach_of(space.poses(row[None]), fine)
            i = s if n == 0 else 0
            mine = widened(fine, held, here.served[i], s)
            if not mine.any() or not here.served[i, alone].all():
                continue
            pieces = tuple(p.recorded(plan) for p in pieces_of(fine, mine, here.branches[i]))
            sub, _, turned = subplan(plan, pieces)
            figures = (float(here.served[i, mine].mean()), 1.0,
                       float(here.margin[i, mine].min()))
            flown = fly_turns(sub, robot, seat, space.poses(row[None])[0], figures, turned,
                              fly, centre=space.centre, azimuths=azimuths,
                              say=lambda words, s=s, n=n: say(
                                  f"set-ups: flying set-up {s + 1} (pose {n + 1}) in the "
                                  f"twin{words}"))
            flights.append(Setup(flown[-1].pose, pieces, flown[-1], row))
            if flights[-1].flown.flown_ok:
                break
        if flights:  # the clean one, else the refined pose's
            setups.append(flights[-1] if flights[-1].flown.flown_ok else flights[0])
            if not setups[-1].flown.flown_ok:
                failed.append(grid[chosen[s]])
    unserved = pieces_of(fine, held < 0, np.full(len(fine), (1 << 2 * opw.N_BRANCHES) - 1))
    if isinstance(space, TurntableAngles):  # its angles in order: the least turning
        setups.sort(key=lambda setup: tuple(setup.row))
    return (SetupPlacement(tuple(setups), unserved, count, evaluated, plan, space, []), failed,
            evaluated)


def _refine(space: Space, start: np.ndarray, units: Units,
            reach_of: Callable[[np.ndarray, Units], Reach]) -> tuple[np.ndarray, int]:
    """The grid row near `start` that serves the most of `units` (then with the largest joint
    margin), halving the steps REFINE_PASSES times; and the poses evaluated."""
    best, steps, evaluated = np.asarray(start, dtype=float), space.steps.copy(), 0
    if not len(units):
        return best, 0
    for _ in range(REFINE_PASSES):
        steps = steps / 2
        local = np.unique(np.vstack([best[None], space.around(best[None], steps)]), axis=0)
        r = reach_of(space.poses(local), units)
        gain = r.served @ units.length
        least = np.where(r.served, r.margin, np.inf).min(axis=1)
        best = local[int(np.lexsort((-least, -np.round(gain, 9)))[0])]
        evaluated += len(local)
    return best, evaluated


def setup_why_not(placement: SetupPlacement) -> list[str]:
    """What keeps the set-ups from serving the plan, one phrase per cause."""
    out = []
    if placement.unserved:
        where = [p.label(placement.plan) for p in placement.unserved]
        out.append("served by no seat pose searched"
                   + (f" within {placement.asked} set-up(s)" if placement.asked else "")
                   + f": {'; '.join(where[:6])}{' ...' if len(where) > 6 else ''}")
    for k, s in enumerate(placement.setups):
        if not s.flown.flown_ok:
            out += [f"set-up {k + 1}: {w}" for w in why_not(s.flown)]
    return out


def summary(placement: SetupPlacement) -> str:
    """What `twin place --setups` prints: a line per set-up, then what fails."""
    n = len(placement.setups)
    head = (f"set-ups: {n} ({'the fewest found' if placement.asked is None else 'asked'}; "
            f"{placement.evaluated} seat poses searched"
            + (f", the robot on track {placement.track.spec.name}" if placement.track else "")
            + ")")
    lines = [head]
    for k, s in enumerate(placement.setups):
        r = s.flown.report or {}
        strokes = ", ".join(f"{p.stroke} {p.start * 1e3:.0f}..{p.end * 1e3:.0f} mm"
                            for p in s.pieces)
        lines.append(f"set-up {k + 1}: --part-pose={format_pose(s.pose)}"
                     + "".join(f" {key} {value}" for key, value
                               in placement.space.describe(s.row).items())
                     + f"; strokes {strokes}; joint margin {s.flown.joint_margin:.2f}"
                     + (f"; in the twin {r['reachable_fraction']:.1%} of its viewpoints "
                        f"reachable and clear, cycle {r['cycle_time_s']:.2f} s" if r else ""))
    if not placement.served:
        lines.append("the set-ups do not serve the plan: " + "; ".join(placement.why_not))
    return "\n".join(lines)


def setups_from_file(data: dict[str, Any], plan: Plan, source: str
                     ) -> list[tuple[np.ndarray, tuple[Piece, ...], dict[str, Any]]]:
    """The set-ups (seat pose (4, 4), pieces, the turntable's angle where there is one)
    recorded in a place.json (`twin place --setups`), checked against `plan`."""
    if not isinstance(data, dict) or not isinstance(data.get("setups"), list) \
            or not data["setups"]:
        raise InputError(f"{source} records no set-ups (write it with twin place --setups)",
                         stage="place")
    if data.get("plan") != plan_identity(plan):
        raise InputError(f"{source} was written for another plan (part or strokes differ); "
                         "run twin place --setups on this plan", stage="place")
    out = []
    scans = plan.scan_segments
    for k, item in enumerate(data["setups"]):
        try:
            pose = parse_pose(item["part_pose"])
            pieces = tuple(Piece.from_dict(p) for p in item["strokes"])
        except (KeyError, TypeError, ValueError, IndexError, InputError) as exc:
            raise InputError(f"{source}: set-up {k + 1} is malformed ({exc})",
                             stage="place") from None
        for p in pieces:
            ok = 0 <= p.stroke < len(scans)
            total = _stroke_vertices(plan, p.stroke)[2][-1] if ok else 0.0
            if not (ok and 0 <= p.start <= p.end <= total + 1e-6):
                raise InputError(f"{source}: set-up {k + 1} names stroke {p.stroke} from "
                                 f"{p.start * 1e3:g} to {p.end * 1e3:g} mm, which the plan "
                                 "does not have", stage="place")
        out.append((pose, pieces, {key: item[key] for key in item
                                   if key.startswith("turntable")}))
    return out

