"""Time-parameterise a plan into a joint trajectory with Ruckig (no PyBullet here).

The twin times the motion the robot program asks for (plugins/exporters/rapid.py writes the
program from the same `MotionSettings`), so its cycle time and its joint loads are the
controller's, not an idealisation of them.

Scan strokes (MoveL through the stroke's viewpoints with the settings' zone, stop points at the
ends). The laser frame's path is the polyline through the viewpoint positions, with the attitude
turning at a constant rate along each leg (the geodesic between consecutive viewpoint attitudes),
and every corner blended within the zone: from `pzone_tcp` before a viewpoint to as far after it,
position and attitude rate are mixed by a quintic smoothstep (`pzone_ori` for the attitude), each
zone cut to half the shorter neighbouring leg as RAPID does. The blend passes through the
viewpoint itself and is C2 in position and attitude, so joint jerk stays bounded at a finite path
speed. The speed along the path s is then planned under the joint limits: at every point of a
fine path grid the cruise speed that keeps |q'| ṡ, |q''| ṡ² and |q'''| ṡ³ within a share
(`CRUISE_SHARE`) of the joint velocity, acceleration and jerk limits, capped by the scan speed;
the path is cut into intervals of one speed cap each (caps rounded down to steps of
`CAP_STEP`), and a 1-DoF Ruckig move joins the interval ends, jerk-limited in s, so the stroke
slows only where a corner or the wrist needs it and keeps the scan speed elsewhere. The sampled
trajectory is checked against the joint limits by finite differences; where a joint is over,
the caps around that place are lowered (and the path acceleration and jerk halved where the
speed was changing there) and the stroke is planned again.

Transits: 6-DoF joint-space Ruckig moves, rest to rest, under the robot's joint velocity,
acceleration and jerk limits, slowed uniformly in time where the laser frame would pass the
program's transit speed (MoveJ's TCP speed). Ruckig's community edition has no intermediate
waypoints, so a transit through several viewpoints stops at each (the program's via points of a
transit are stop points too).

Configuration margin: where joints 1, 4 or 6 change quadrant along a stroke of several
viewpoints, the tilts TILTS_DEG of the scanner about its laser line are tried (its X axis,
pivoting about the fan's point at the best stand-off, so the line on the surface stays where it
was and only the incidence along the travel changes), each constant along the stroke, kept only
if every covered point stays within the scanner's incidence and depth of field and no reachable
sample is lost (a tilt is not solved where it cannot keep joint 1's quadrant: the plain stroke
reaches every pose, and joint 1 of either shoulder, which the wrist centre alone decides,
crosses a quadrant boundary along the tilted stroke). A tilt that keeps every quadrant along the
stroke (confdata constant: the program can run it with ConfL \\On) is recorded in
`Trajectory.tilt_fixes`, and flown only where the settings allow it (`margin_tilt`): it moves
where the profiles land, and on the
default part placed by `twin place` it cost 0.09 % of coverage (docs/robots.md, "Configuration
margin"). Tilting about the travel axis and the scanner's 180-degree turn about its bisector
were measured too and change no quadrant. `Trajectory.tilts` records the tilts flown;
`flown_viewpoints` gives the viewpoint poses as flown, which the exporters write.

Home, approach and retract: the program starts and ends at the robot's home joint position
(`RobotModel.home`). From there a joint move goes to the approach point, `approach` back from
where the path starts along the laser frame's -Z (the fan bisector, away from the part), in the
first stroke's configuration, and a joint move from there to the path's start; at the end, a
joint move to the retract point, `approach` back from where the path ends, and one home. Where
such a point is out of reach (the arm stretched at the path's end) a shorter share of `approach`
is taken (RETREATS, down to none: the move from home goes straight to the path). The first
stroke's IK branch is chosen with the move from home counted, as every later stroke's is with
the move from the stroke before. These
pieces are transits (laser off) of their own segment numbers, APPROACH and RETRACT
(`len(plan.path)` and one more), timed apart from the cycle (`approach_time_s`,
`retract_time_s`); their targets are in `Trajectory.targets`, which the exporters write.

A scan segment of a single viewpoint becomes a short stroke (`lone_stroke` long) along the
scanner's travel axis, centred on the viewpoint, so the laser is on there.

Sampling: every piece starts at rest on the uniform grid t_k = k·dt; its last sample is the
first grid point at or after its end, where it is at rest at its exact end state.

Where a pose has no IK solution the sample's joints are NaN and its `reason` says why; a transit
that would start or end at such a pose is not planned (zero duration) and listed in
`unplanned_transits`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from ruckig import InputParameter, Result, Ruckig
from ruckig import Trajectory as RuckigTrajectory

from ..errors import InputError, SimulationError
from ..geometry.quaternion import matrix_to_quaternion, quaternion_to_matrix
from ..model import Plan, Segment
from . import opw
from .branch import DEFAULT_WRIST_MARGIN, held_branch, sequence_margin
from .robots import RobotModel

if TYPE_CHECKING:
    from .axes import Track

SCAN = "scan"
TRANSIT = "transit"

# RAPID's predefined zonedata (ABB RAPID reference manual, data type zonedata): name ->
# (pzone_tcp, pzone_ori), m. "fine" is a stop point.
ZONES: dict[str, tuple[float, float]] = {
    "fine": (0.0, 0.0), "z0": (0.0003, 0.0003), "z1": (0.001, 0.001), "z5": (0.005, 0.008),
    "z10": (0.010, 0.015), "z15": (0.015, 0.023), "z20": (0.020, 0.030),
    "z30": (0.030, 0.045), "z40": (0.040, 0.060), "z50": (0.050, 0.075),
    "z60": (0.060, 0.090), "z80": (0.080, 0.120), "z100": (0.100, 0.150),
    "z150": (0.150, 0.225), "z200": (0.200, 0.300)}
# RAPID's fastest predefined speeddata, v7000.
MAX_TRANSIT_SPEED = 7.0
# Share of each joint limit the cruise terms (q' ṡ, q'' ṡ², q''' ṡ³) may take; the rest is left
# to the terms of the path acceleration and jerk (q' s̈, 3 q'' ṡ s̈, q' s⃛).
CRUISE_SHARE = 0.7
# Share of each joint acceleration / jerk limit the path's own acceleration / jerk may take.
RAMP_SHARE = 0.2
# Speed caps are rounded down to powers of this factor of the scan speed: few Ruckig pieces.
CAP_STEP = 0.99
# Path grid of the speed caps, m: fine against the shortest zone blend of interest (z1, 2 mm).
PATH_STEP = 0.0002
# Re-plans of a stroke found over a joint limit by the finite-difference check.
REPAIRS = 8
# The slowest a stroke is planned, as a share of its scan speed, and the least share of its
# path acceleration and jerk the re-plans leave: a pose that needs less (at the edge of the
# reach, beside a singularity) is reported over its joint limits instead of crawled through
# (a 2 x 1 m part half out of reach took 23456 s and 5.9 M samples without).
SLOWEST = 0.1
# Finite differences of an exact-limit Ruckig profile land on the limit to rounding.
LIMIT_TOLERANCE = 1e-6
# Tilts of a stroke about the scanner's laser line tried for its configuration margin, degrees,
# in order of preference; and the path step of the IK that compares them, m.
TILTS_DEG = (0.0, 5.0, -5.0, 10.0, -10.0)
TILT_STEP = 0.005


@dataclass(frozen=True)
class MotionSettings:
    """How the plan is timed and sampled, and what the robot program says: one object for both.

    dt : sampling step of the trajectory, s. 4 ms is a robot controller's interpolation period
        order (ABB IRC5 runs 4 ms) and resolves a 0.05 m/s scan to 0.2 mm steps.
    scan_zone : RAPID predefined zonedata (ZONES) of the via viewpoints of a stroke. z5 turns a
        corner over up to 10 mm (16 mm for the attitude, both cut to half the shorter leg; the
        default plan's legs are 16 mm). On the default plan its cycle is z10's and shorter
        than z1's (21.51, 21.53, 22.24 s, measured), with the laser frame within 0.12 mm of
        the polyline (0.7 mm on the per-point-cone plan's zigzags).
    transit_speed : laser frame (TCP) speed of transits, m/s: the program's vTransit.
    scan_acceleration, scan_jerk : caps on the path acceleration and jerk of strokes, m/s²,
        m/s³. ABB publishes none for the IRB1200's TCP; these give ~0.1 s ramps to a 0.05 m/s
        scan speed, gentle for the scanner.
    margin_tilt : fly a stroke tilted about the laser line where that keeps its configuration
        (module doc, Trajectory.tilt_fixes); off by default, as it moves the scan lines.
    lone_stroke : length of the stroke that scans a scan segment of one viewpoint, m. 10 mm
        at 0.05 m/s: 0.34 s, 34 profiles of a 100 Hz scanner, 3.3 mm of it at the scan speed
        about the viewpoint, the rest the ramps (measured).
    wrist_margin : smallest |q5| (rad) the branch choice accepts; q5 = 0 is the wrist singularity.
    home : fly from the robot's home position to the approach point and the path, and from the
        path's end by the retract point back home (module doc); False: the path alone.
    approach : distance of the approach and retract points from the path's ends, back along
        the laser frame's -Z, m. 100 mm: clear of the part at the scanner's stand-off, short
        enough to stay in the stroke's configuration.
    """

    dt: float = 0.004
    scan_zone: str = "z5"
    transit_speed: float = 0.5
    scan_acceleration: float = 1.0
    scan_jerk: float = 10.0
    lone_stroke: float = 0.01
    wrist_margin: float = DEFAULT_WRIST_MARGIN
    home: bool = True
    approach: float = 0.1
    margin_tilt: bool = False

    def __post_init__(self) -> None:
        if not (self.dt > 0 and self.scan_acceleration > 0 and self.scan_jerk > 0
                and self.lone_stroke > 0 and self.approach > 0):
            raise InputError("dt, scan_acceleration, scan_jerk, lone_stroke and approach must "
                             "be > 0", stage="motion")
        if self.scan_zone not in ZONES:
            raise InputError(f"zone '{self.scan_zone}' is not a predefined RAPID zonedata (one "
                             f"of {', '.join(ZONES)})", stage="motion")
        if not 0 < self.transit_speed <= MAX_TRANSIT_SPEED:
            raise InputError(f"transit_speed must lie in (0, {MAX_TRANSIT_SPEED:g}] m/s (v7000, "
                             f"RAPID's fastest predefined speeddata), got {self.transit_speed}",
                             stage="motion")


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A sampled robot trajectory for a plan.

    t : (n,) float, time, s, on the uniform grid k·dt.
    q : (n, 6) float, joint angles, rad; NaN rows where the pose has no IK solution.
    tcp : (n, 7) float, laser frame in the PART frame: position (m) and quaternion wxyz (signs
        kept continuous along the trajectory).
    segment : (n,) int, index into plan.path of the segment each sample belongs to.
    kind : (n,) str, "scan" (laser on) or "transit".
    reason : (n,) str, "" where the pose is reachable, else why not (from the branch choice).
    viewpoint_q : (m, 6) float, the configuration chosen at every viewpoint (NaN: none).
    viewpoint_reason : (m,) str, as `reason`, for the viewpoints.
    settings : what the trajectory was timed with (and what the program must say).
    unplanned_transits : plan.path indices of transits skipped for an unreachable end (APPROACH
        or RETRACT's number where that move could not be planned).
    track, viewpoint_track : (n,), (m,) float, the linear track's position (m) at every sample
        and viewpoint, or None without a track (twin.robot.axes.Track).
    approach_time_s, retract_time_s : the moves from home to the path and back, s (not in the
        cycle time).
    targets : {"home", "approach", "retract"} -> (6,) joints, rad, the targets of those moves
        as flown (empty when the settings fly no home moves, or they could not be planned);
        with a track, (7,): the joints and the track's position, m.
    retreats : {"approach", "retract"} -> how far back from the path's end that point is, m
        (the settings' `approach`, or less where that is out of reach; 0: none).
    tilts : {plan.path index of a stroke: its tilt about the laser line, rad}, the strokes flown
        tilted for their configuration margin (module doc).
    tilt_fixes : {plan.path index: tilt, rad} of the strokes whose quadrant changes that tilt
        removes (flown so only with `margin_tilt`).
    """

    t: np.ndarray
    q: np.ndarray
    tcp: np.ndarray
    segment: np.ndarray
    kind: np.ndarray
    reason: np.ndarray
    viewpoint_q: np.ndarray
    viewpoint_reason: np.ndarray
    scan_time_s: float
    transit_time_s: float
    settings: MotionSettings
    unplanned_transits: tuple[int, ...] = field(default=())
    track: np.ndarray | None = None
    viewpoint_track: np.ndarray | None = None
    approach_time_s: float = 0.0
    retract_time_s: float = 0.0
    targets: Mapping[str, np.ndarray] = field(default_factory=dict)
    retreats: Mapping[str, float] = field(default_factory=dict)
    tilts: Mapping[int, float] = field(default_factory=dict)
    tilt_fixes: Mapping[int, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("t", "q", "tcp", "segment", "kind", "reason", "viewpoint_q",
                     "viewpoint_reason", "track", "viewpoint_track"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _readonly(getattr(self, name)))
        object.__setattr__(self, "targets", {k: _readonly(v) for k, v in self.targets.items()})

    @property
    def dt(self) -> float:
        return self.settings.dt

    @property
    def cycle_time_s(self) -> float:
        """The path's time, first stroke to last, s: scan and transits."""
        return self.scan_time_s + self.transit_time_s

    @property
    def program_time_s(self) -> float:
        """Home to home, s: the cycle with the approach and retract moves."""
        return self.cycle_time_s + self.approach_time_s + self.retract_time_s

    @property
    def reachable(self) -> np.ndarray:
        """(n,) bool: the sample has a joint solution."""
        return self.reason == ""


# --- geometry of a stroke -----------------------------------------------------------------------

def pose_matrices(positions: np.ndarray, quaternions_wxyz: np.ndarray) -> np.ndarray:
    """positions : (n, 3), quaternions_wxyz : (n, 4) -> (n, 4, 4) homogeneous transforms."""
    T = np.tile(np.eye(4), (len(positions), 1, 1))
    T[:, :3, :3] = quaternion_to_matrix(quaternions_wxyz)
    T[:, :3, 3] = positions
    return T


def continuous_signs(q: np.ndarray) -> np.ndarray:
    """q : (n, 4) quaternions -> (n, 4), signs flipped into each predecessor's hemisphere."""
    q = np.asarray(q, dtype=float)
    if len(q) < 2:
        return q.copy()
    flips = np.sign(np.einsum("ij,ij->i", q[1:], q[:-1]))
    flips[flips == 0] = 1.0
    return q * np.concatenate([[1.0], np.cumprod(flips)])[:, None]


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of wxyz quaternions: a, b : (n, 4) -> (n, 4)."""
    aw, av, bw, bv = a[:, 0], a[:, 1:], b[:, 0], b[:, 1:]
    return np.column_stack([aw * bw - np.einsum("ij,ij->i", av, bv),
                            aw[:, None] * bv + bw[:, None] * av + np.cross(av, bv)])


def _qexp(v: np.ndarray) -> np.ndarray:
    """Rotation vectors v : (n, 3), rad -> unit quaternions wxyz (n, 4)."""
    angle = np.linalg.norm(v, axis=1)
    # sin(a/2)/a tends to 1/2; its series keeps small rotations exact.
    k = np.where(angle > 1e-8, np.sin(0.5 * angle) / np.where(angle > 1e-8, angle, 1.0),
                 0.5 - angle ** 2 / 48.0)
    return np.column_stack([np.cos(0.5 * angle), k[:, None] * v])


def _qlog(q: np.ndarray) -> np.ndarray:
    """Unit quaternions wxyz (n, 4) with w >= 0 -> rotation vectors (n, 3), rad."""
    s = np.linalg.norm(q[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 0])
    k = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return k[:, None] * q[:, 1:]


def polyline_knots(positions: np.ndarray) -> np.ndarray:
    """positions : (m, 3) -> (m,) cumulative path length at each vertex, m."""
    legs = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(legs)])


def stroke_vertices(plan: Plan, seg: Segment, lone_stroke: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The vertices a scan segment's stroke passes: positions (m, 3), attitudes wxyz (m, 4) with
    continuous signs, and the vertex of each of the segment's viewpoints (k,) int.

    A lone viewpoint gets a vertex lone_stroke / 2 before and after it along its travel axis
    (the scanner's Y), in the same attitude.
    """
    vps = [plan.viewpoints[v] for v in seg.viewpoints]
    positions = np.array([v.position for v in vps])
    quats = continuous_signs(np.array([v.quaternion_wxyz for v in vps]))
    if len(vps) > 1:
        return positions, quats, np.arange(len(vps))
    travel = quaternion_to_matrix(quats)[0, :, 1]
    offsets = np.array([-0.5, 0.0, 0.5])[:, None] * lone_stroke * travel
    return positions + offsets, np.repeat(quats, 3, axis=0), np.array([1])


def _pivot(angle: float, standoff: float) -> np.ndarray:
    """(4, 4) in the scanner frame: a turn by angle (rad) about the X axis through the point at
    `standoff` (m) along Z."""
    c, s = math.cos(angle), math.sin(angle)
    turn = np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])
    to, back = np.eye(4), np.eye(4)
    to[2, 3], back[2, 3] = standoff, -standoff
    return to @ turn @ back


def tilted(positions: np.ndarray, quaternions_wxyz: np.ndarray, angle: float,
           standoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Scanner poses (n, 3), (n, 4) tilted by angle (rad) about their laser lines at the
    stand-off (m): -> positions (n, 3), quaternions wxyz (n, 4) with continuous signs."""
    if angle == 0.0:
        return positions, quaternions_wxyz
    T = pose_matrices(positions, quaternions_wxyz) @ _pivot(angle, standoff)
    return T[:, :3, 3], continuous_signs(matrix_to_quaternion(T[:, :3, :3]))


def flown_viewpoints(plan: Plan, trajectory: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """The viewpoints' poses as the twin flew them: the plan's, tilted where their stroke was
    (Trajectory.tilts) -> positions (m, 3), quaternions wxyz (m, 4)."""
    positions = np.array([v.position for v in plan.viewpoints], dtype=float)
    quats = np.array([v.quaternion_wxyz for v in plan.viewpoints], dtype=float)
    for k, angle in trajectory.tilts.items():
        vps = list(plan.path[k].viewpoints)
        positions[vps], quats[vps] = tilted(positions[vps], quats[vps], angle,
                                            plan.scanner.best)
    return positions, quats


def _tilt_keeps_the_view(plan: Plan, seg: Segment, angle: float) -> bool:
    """Every point the stroke's viewpoints cover stays within the scanner's incidence and depth
    of field with the stroke tilted by angle (the fan sweeps along the stroke, so the field of
    view across the travel is the fan's, unchanged)."""
    from ..geometry.constraints import view_constraints

    vps = [plan.viewpoints[i] for i in seg.viewpoints]
    positions, quats = tilted(np.array([v.position for v in vps]),
                              np.array([v.quaternion_wxyz for v in vps]), angle,
                              plan.scanner.best)
    for v, position, rotation in zip(vps, positions, quaternion_to_matrix(quats), strict=True):
        section = plan.sections[v.section]
        covers = list(v.covers)
        checks = view_constraints(plan.scanner, position, rotation, section.points[covers],
                                  section.normals[covers])
        if not np.all(checks["incidence"] & checks["depth"]):
            return False
    return True


def stroke_tilt(plan: Plan, index: int, robot: RobotModel, base_T_part: np.ndarray,
                settings: MotionSettings, branch: int | None = None) -> float:
    """The tilt (rad, of TILTS_DEG) that keeps the stroke's configuration: 0 unless a tilt keeps
    q1, q4, q6 in one quadrant each along the whole stroke where 0 does not, reaching as many
    samples; among those, the widest configuration margin in whole degrees, then the smallest
    tilt. IK every TILT_STEP along the blended stroke."""
    seg = plan.path[index]
    if len(seg.viewpoints) < 2:
        return 0.0
    positions, quats, _ = stroke_vertices(plan, seg, settings.lone_stroke)
    knots = polyline_knots(positions)
    grid = np.linspace(0.0, knots[-1], max(2, math.ceil(knots[-1] / TILT_STEP) + 1))
    candidates = []
    for rank, degrees in enumerate(TILTS_DEG):
        angle = math.radians(degrees)
        pos, quat = blended_pose(grid, knots, *tilted(positions, quats, angle, plan.scanner.best),
                                 ZONES[settings.scan_zone])
        poses = base_T_part @ pose_matrices(pos, quat)
        if angle and candidates[0][0][0] == len(grid) and _q1_turns(robot, poses):
            # The plain stroke reaches every pose, so a tilt must too, in one branch; and in
            # either shoulder joint 1 (a function of the wrist centre) changes quadrant: this
            # tilt cannot keep the quadrants, and is not solved.
            continue
        q, reasons = solve_laser_poses(robot, poses, None, settings.wrist_margin, branch)
        margin = sequence_margin(q)
        steady = bool(np.all(margin[:3] > 0))
        if steady and not angle:  # the plan's attitude keeps its quadrants: no tilt
            return 0.0
        reach = int(np.sum(reasons == ""))
        candidates.append(((reach, steady, math.floor(math.degrees(margin.min())), -rank),
                           angle))
    plain_reach = candidates[0][0][0]
    # The view is checked for the best candidates only (a tilt rarely needs a second).
    for (reach, steady, _, _), angle in sorted(candidates, reverse=True):
        if not steady or reach < plain_reach:
            break
        if _tilt_keeps_the_view(plan, seg, angle):
            return angle
    return 0.0


def _q1_turns(robot: RobotModel, base_T_laser: np.ndarray) -> bool:
    """Joint 1 changes quadrant along the laser poses (n, 4, 4) in both shoulders (or has no
    value somewhere), clear of rounding: over the sequence unwrapped as the branch choice
    unwraps it, a quadrant boundary lies more than a nanoradian inside its range."""
    q1 = np.unwrap(opw.shoulder_q1(robot, opw.laser_to_tool0(robot, base_T_laser)), axis=0)
    if not np.isfinite(q1).all():
        return True
    quarter = 0.5 * math.pi
    low = np.floor((q1.min(axis=0) + 1e-9) / quarter)
    high = np.floor((q1.max(axis=0) - 1e-9) / quarter)
    return bool(np.all(high > low))


def strokes_time(plan: Plan) -> float:
    """The plan's scan strokes at their scan speeds, s, without ramps, slow-downs or transits:
    a lower bound on the scan time, known before any motion is planned."""
    return sum(float(polyline_knots(np.array([plan.viewpoints[v].position
                                              for v in seg.viewpoints]))[-1]) / seg.speed
               for seg in plan.scan_segments)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """Quintic 0 -> 1 on [0, 1] with zero first and second derivatives at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return x ** 3 * (10.0 - 15.0 * x + 6.0 * x ** 2)


def _blend(s: np.ndarray, knots: np.ndarray, radius: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each path length s (n,) lies: reference vertex k (n,), s - knots[k] (n,) and the
    weight w (n,) of the leg after k (1 outside a blend, where k is the leg's start)."""
    m = len(knots)
    legs = np.diff(knots)
    i = np.clip(np.searchsorted(knots, s, side="right") - 1, 0, m - 2)
    r = np.zeros(m)
    r[1:-1] = np.minimum(radius, 0.5 * np.minimum(legs[:-1], legs[1:]))
    near = np.where(s - knots[i] > knots[i + 1] - s, i + 1, i)
    sigma = s - knots[near]
    inside = np.abs(sigma) < r[near]
    w = np.where(inside, _smoothstep((sigma + r[near]) / np.where(inside, 2.0 * r[near], 1.0)),
                 1.0)
    k = np.where(inside, near, i)
    return k, s - knots[k], w


def blended_pose(s: np.ndarray, knots: np.ndarray, positions: np.ndarray,
                 quaternions_wxyz: np.ndarray, zone: tuple[float, float]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Pose at path length s along a viewpoint polyline with its corners blended (module doc).

    s : (n,) float, knots : (m,) cumulative lengths, positions : (m, 3), quaternions_wxyz :
    (m, 4) with continuous signs, zone : (pzone_tcp, pzone_ori), m -> positions (n, 3),
    quaternions wxyz (n, 4). A zero zone gives the polyline with attitudes slerped leg by leg.
    """
    s = np.asarray(s, dtype=float)
    if len(knots) == 1:
        return np.repeat(positions, len(s), axis=0), np.repeat(quaternions_wxyz, len(s), axis=0)
    length = _leg_lengths(knots)
    conj = quaternions_wxyz[:-1] * np.array([1.0, -1.0, -1.0, -1.0])
    # Per leg: attitude rate (m - 1, 3) rad/m in the vertex frames. Continuous signs put each
    # turn's w >= 0: the shorter way round, as a slerp.
    rate = _qlog(_qmul(conj, quaternions_wxyz[1:])) / length
    k, turned = _mix(s, knots, rate, zone[1])
    return (blended_position(s, knots, positions, zone[0]),
            _qmul(quaternions_wxyz[k], _qexp(turned)))


def _leg_lengths(knots: np.ndarray) -> np.ndarray:
    """(m - 1, 1) the legs' lengths, 1 for a leg of none (its direction and turn are 0)."""
    legs = np.diff(knots)
    return np.where(legs > 0, legs, 1.0)[:, None]


def _mix(s: np.ndarray, knots: np.ndarray, per_leg: np.ndarray, radius: float
         ) -> tuple[np.ndarray, np.ndarray]:
    """A rate per leg (m - 1, 3) integrated along s (n,) from the reference vertex, blended
    within `radius` of each corner -> reference vertex (n,), offset from it (n, 3)."""
    k, sigma, w = _blend(s, knots, radius)
    before, after = per_leg[np.maximum(k - 1, 0)], per_leg[np.minimum(k, len(per_leg) - 1)]
    return k, sigma[:, None] * ((1.0 - w)[:, None] * before + w[:, None] * after)


def blended_position(s: np.ndarray, knots: np.ndarray, positions: np.ndarray,
                     radius: float) -> np.ndarray:
    """The position part of blended_pose, pzone_tcp = radius: -> (n, 3)."""
    s = np.asarray(s, dtype=float)
    if len(knots) == 1:
        return np.repeat(positions, len(s), axis=0)
    along = np.diff(positions, axis=0) / _leg_lengths(knots)  # (m - 1, 3) directions
    k, offset = _mix(s, knots, along, radius)
    return positions[k] + offset


def polyline_pose(s: np.ndarray, knots: np.ndarray, positions: np.ndarray,
                  quaternions_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose at path length s (n,) along the polyline itself, corners unblended (the stroke
    with a fine zone), attitudes slerped leg by leg -> positions (n, 3), quaternions (n, 4)."""
    return blended_pose(s, knots, positions, continuous_signs(quaternions_wxyz), ZONES["fine"])


# --- Ruckig -------------------------------------------------------------------------------------

def _ruckig(start: np.ndarray, target: np.ndarray, v_max: np.ndarray, a_max: np.ndarray,
            j_max: np.ndarray, v_start: np.ndarray | None = None,
            v_target: np.ndarray | None = None) -> RuckigTrajectory:
    """Time-optimal Ruckig move between states at zero acceleration; all arrays (d,)."""
    dofs = len(start)
    otg = Ruckig(dofs)
    inp = InputParameter(dofs)
    inp.current_position = [float(x) for x in start]
    inp.target_position = [float(x) for x in target]
    if v_start is not None:
        inp.current_velocity = [float(x) for x in v_start]
        inp.target_velocity = [float(x) for x in v_target]
        # A path speed never reverses.
        inp.min_velocity = [0.0] * dofs
    inp.max_velocity = [float(x) for x in v_max]
    inp.max_acceleration = [float(x) for x in a_max]
    inp.max_jerk = [float(x) for x in j_max]
    traj = RuckigTrajectory(dofs)
    result = otg.calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise SimulationError(f"Ruckig could not time a move ({result})", stage="motion")
    return traj


def _at(traj: RuckigTrajectory, times: np.ndarray) -> np.ndarray:
    """Positions (k, d) of a Ruckig trajectory at times (k,), held at the end after it."""
    end = traj.duration
    return np.array([traj.at_time(min(float(t), end))[0] for t in times], dtype=float)


def _grid(duration: float, dt: float) -> np.ndarray:
    """0, dt, ... up to the first grid point at or after duration (rounding kept out)."""
    return np.arange(math.ceil(duration / dt - 1e-9) + 1) * dt


def _reachable_speed(v0: float, distance: float, cap: float, a: float, j: float) -> float:
    """Highest speed in [v0, cap] a jerk-limited speed-up from v0 (at rest acceleration)
    reaches within distance. Such a speed change is point-symmetric about its middle, so its
    length is the mean speed times its time: (2 v0 + dv) sqrt(dv / j) while dv <= a² / j, else
    (v0 + dv / 2)(dv / a + a / j)."""
    # Short: x = sqrt(dv) solves x³ + 2 v0 x - distance sqrt(j) = 0 (one real root, Cardano).
    p, q = 2.0 * v0, -distance * math.sqrt(j)
    root = math.sqrt(q * q / 4.0 + p ** 3 / 27.0)
    x = math.cbrt(-q / 2.0 + root) + math.cbrt(-q / 2.0 - root)
    dv = x * x
    if dv > a * a / j:
        # Long: dv² / (2a) + (v0 / a + a / (2j)) dv + v0 a / j - distance = 0.
        b, c = v0 / a + a / (2.0 * j), v0 * a / j - distance
        dv = (-b + math.sqrt(b * b - 2.0 * c / a)) * a
    # A hair short of the bound, so Ruckig is never asked for a marginally impossible move.
    return min(cap, v0 + 0.999 * max(dv, 0.0))


def speed_profile(breaks: np.ndarray, caps: np.ndarray, a: float, j: float,
                  dt: float) -> np.ndarray:
    """Path length at t = 0, dt, ..., rest to rest, speed within caps[i] on [breaks[i],
    breaks[i + 1]], path acceleration within a and jerk within j.

    breaks : (N + 1,) increasing from 0 to the length, m; caps : (N,) m/s -> (k + 1,) m.
    """
    n = len(caps)
    if n == 0 or breaks[-1] <= 0:
        return np.zeros(1)
    lengths = np.diff(breaks)
    ends = np.concatenate([[0.0], np.minimum(caps[:-1], caps[1:]), [0.0]])
    # Forward then backward: each interval must be able to change speed between its ends.
    for i in range(n):
        ends[i + 1] = min(ends[i + 1], _reachable_speed(ends[i], lengths[i], caps[i], a, j))
    for i in reversed(range(n)):
        ends[i] = min(ends[i], _reachable_speed(ends[i + 1], lengths[i], caps[i], a, j))
    pieces = [_ruckig(np.zeros(1), lengths[i:i + 1], caps[i:i + 1], np.array([a]),
                      np.array([j]), ends[i:i + 1], ends[i + 1:i + 2]) for i in range(n)]
    starts = np.concatenate([[0.0], np.cumsum([p.duration for p in pieces])])
    t = _grid(starts[-1], dt)
    which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, n - 1)
    s = np.empty(len(t))
    for i in np.unique(which):
        sel = which == i
        s[sel] = breaks[i] + _at(pieces[i], t[sel] - starts[i])[:, 0]
    s[-1] = breaks[-1]
    return np.clip(s, 0.0, breaks[-1])


def cap_intervals(s: np.ndarray, cap: np.ndarray, speed: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Speed caps at path grid points s (n,) -> interval breaks (N + 1,) and caps (N,): caps
    rounded down to speed · CAP_STEP^k, each grid point's interval reaching halfway to its
    neighbours and taking the lowest cap of the point and its neighbours."""
    ratio = np.clip(np.nan_to_num(cap / speed, nan=1.0), 1e-6, 1.0)
    level = np.ceil(np.log(ratio) / math.log(CAP_STEP) - 1e-9).astype(int)
    level = np.maximum.reduce([level, np.r_[level[:1], level[:-1]], np.r_[level[1:], level[-1:]]])
    change = np.flatnonzero(np.diff(level)) + 1
    mids = 0.5 * (s[change - 1] + s[change])
    breaks = np.concatenate([[s[0]], mids, [s[-1]]])
    return breaks, speed * CAP_STEP ** level[np.r_[0, change]]


def transit_samples(q_from: np.ndarray, q_to: np.ndarray, robot: RobotModel,
                    settings: MotionSettings, track: Track | None = None) -> np.ndarray:
    """Joint-space move under the robot's limits, no faster at the laser frame than the
    transit speed. q_from, q_to : (6,) -> (k + 1, 6) rad. With a `track`, the states are
    (7,): the joints and the track's position (m), moved together in one Ruckig move under the
    track's limits too (the laser frame's speed then in the base frame at track position 0)."""
    limits = [robot.max_velocity, robot.max_acceleration, robot.max_jerk]
    if track is not None:
        limits = [np.r_[lim, extra] for lim, extra in zip(limits, track.limits, strict=True)]
    move = _ruckig(q_from, q_to, *limits)
    # The laser frame's top speed, measured finer than dt so that no grid reads it faster.
    fine = _at(move, _grid(move.duration, settings.dt / 8))
    xyz = opw.tool0_to_laser(robot, opw.forward(robot, fine[:, :6]))[:, :3, 3]
    if track is not None:
        xyz = xyz + fine[:, 6:7] * track.direction
    top = np.linalg.norm(np.diff(xyz, axis=0), axis=1).max(initial=0.0) / (settings.dt / 8)
    # Slowing the whole move in time by f scales speeds by f, accelerations by f², jerks by f³:
    # still within the joint limits.
    f = min(1.0, settings.transit_speed / top) if top > 0 else 1.0
    q = _at(move, _grid(move.duration / f, settings.dt) * f)
    q[-1] = q_to
    return q


# --- kinematics ---------------------------------------------------------------------------------

def solve_laser_poses(robot: RobotModel, base_T_laser: np.ndarray, q_start: np.ndarray | None,
                      wrist_margin: float, branch: int | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """IK along a sequence of laser poses in one configuration.

    base_T_laser : (n, 4, 4), q_start : (6,) or None -> q (n, 6) with NaN rows, reasons (n,) str.
    branch : hold this IK branch (ABB cfx, see twin.robot.opw) instead of the best one.
    """
    solutions = opw.inverse(robot, opw.laser_to_tool0(robot, base_T_laser), within_limits=False,
                            branch=branch)
    return held_branch(robot, solutions, q_start, wrist_margin)


def feasible_branches(robot: RobotModel, base_T_laser: np.ndarray,
                      wrist_margin: float) -> list[int]:
    """The IK branches feasible (within limits, away from the wrist singularity) at as many of
    the poses base_T_laser (n, 4, 4) as any branch is."""
    solutions = opw.inverse(robot, opw.laser_to_tool0(robot, base_T_laser))
    ok = np.isfinite(solutions).all(axis=2) & (np.abs(solutions[:, :, 4]) >= wrist_margin)
    count = ok.sum(axis=0)
    return [int(b) for b in np.flatnonzero(count == count.max())] if count.max() else []


def laser_poses_in_part(robot: RobotModel, base_T_part: np.ndarray, q: np.ndarray,
                        base_shift: np.ndarray | None = None) -> np.ndarray:
    """q : (n, 6) -> (n, 7) laser position (m) and quaternion wxyz in the part frame.
    base_shift : (n, 4, 4), the base moved by a track (Track.shift), or None."""
    T = opw.tool0_to_laser(robot, opw.forward(robot, q))
    if base_shift is not None:
        T = base_shift @ T
    T = np.linalg.inv(base_T_part) @ T
    return np.column_stack([T[:, :3, 3], matrix_to_quaternion(T[:, :3, :3])])


# --- joint limits -------------------------------------------------------------------------------

LIMIT_KINDS = ("speed", "acceleration", "jerk")


def limit_ratios(q: np.ndarray, dt: float, robot: RobotModel) -> tuple[np.ndarray, ...]:
    """Finite differences of q (n, 6), sampled every dt, over the joint limits: |Δq|/dt over
    the velocity limits (n - 1, 6), |Δ²q|/dt² over the acceleration limits (n - 2, 6), |Δ³q|/dt³
    over the jerk limits (n - 3, 6); NaN where q is. A divided difference is a mean of the
    derivative over its stencil, so these stay within 1 wherever the motion does."""
    limits = (robot.max_velocity, robot.max_acceleration, robot.max_jerk)
    return tuple(np.abs(np.diff(q, n=k + 1, axis=0)) / dt ** (k + 1) / lim
                 for k, lim in enumerate(limits))


def over_limits(q: np.ndarray, dt: float, robot: RobotModel) -> np.ndarray:
    """(n,) float: at each sample of q (n, 6), the largest joint speed, acceleration or jerk
    ratio (limit_ratios) of the differences it takes part in, as a power of speed: a ratio r
    of kind k (1 speed, 2 acceleration, 3 jerk) counts r^(1/k), the factor by which the motion
    there is too fast. Samples before and after q are taken at rest."""
    n = len(q)
    padded = np.concatenate([np.repeat(q[:1], 3, axis=0), q, np.repeat(q[-1:], 3, axis=0)])
    worst = np.zeros(n)
    for k, ratio in enumerate(limit_ratios(padded, dt, robot), start=1):
        row = np.nan_to_num(ratio, nan=0.0).max(axis=1) ** (1.0 / k)
        # Row i of the padded differences spans padded samples i .. i + k, samples i - 3 ...
        for lag in range(k + 1):
            idx = np.arange(len(row)) + lag - 3
            keep = (idx >= 0) & (idx < n)
            np.maximum.at(worst, idx[keep], row[keep])
    return worst


# --- assembling the trajectory ------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class _Piece:
    """A stroke or a move, sampled on k·dt including both its ends."""

    kind: str
    segment: int
    q: np.ndarray  # (k + 1, 6)
    tcp: np.ndarray  # (k + 1, 7)
    reason: np.ndarray  # (k + 1,)
    track: np.ndarray | None = None  # (k + 1,), the track's position, m

    @property
    def state(self) -> np.ndarray:
        """(k + 1, 6) joints, or (k + 1, 7) with the track's position."""
        return self.q if self.track is None else np.column_stack([self.q, self.track])

    @property
    def duration_steps(self) -> int:
        return len(self.q) - 1


Follow = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def _stroke(plan: Plan, index: int, robot: RobotModel, base_T_part: np.ndarray,
            q_start: np.ndarray | None, settings: MotionSettings, branch: int | None,
            follow: Follow | None = None, tilt: float = 0.0
            ) -> tuple[_Piece, np.ndarray, np.ndarray, np.ndarray]:
    """Plan, sample and solve one scan stroke (module doc), tilted by `tilt` (rad) about the
    laser line; also solve its viewpoints exactly, in the same branch.

    follow : with a track, laser poses in the base frame at track position 0 (n, 4, 4) -> the
        poses in the base moved by the track and its positions (n,) (Track.follow).
    -> the piece (with the track's positions), viewpoint q (m, 6), viewpoint reasons (m,),
    viewpoint track positions (m,) (NaN without a track).
    """
    seg = plan.path[index]
    positions, quats, vertex = stroke_vertices(plan, seg, settings.lone_stroke)
    positions, quats = tilted(positions, quats, tilt, plan.scanner.best)
    knots = polyline_knots(positions)
    zone = ZONES[settings.scan_zone]
    speed, dt = float(seg.speed), settings.dt

    def solve(s: np.ndarray, held: int | None) -> tuple[np.ndarray, ...]:
        # The viewpoints join the samples in path order so the branch choice sees one sequence.
        s_all = np.concatenate([s, knots[vertex]])
        order = np.argsort(s_all, kind="stable")
        pos, quat = blended_pose(s_all[order], knots, positions, quats, zone)
        base_T_laser = base_T_part @ pose_matrices(pos, quat)
        along = np.full(len(base_T_laser), np.nan)
        if follow is not None:
            base_T_laser, along = follow(base_T_laser)
        q, reasons = solve_laser_poses(robot, base_T_laser, q_start, settings.wrist_margin,
                                       held)
        back = np.empty_like(order)
        back[order] = np.arange(len(order))
        return q[back], reasons[back], np.column_stack([pos[back], quat[back]]), along[back]

    grid = np.linspace(0.0, knots[-1], max(2, math.ceil(knots[-1] / PATH_STEP) + 1))
    q_grid = solve(grid, branch)[0]
    valid = np.isfinite(q_grid).all(axis=1)
    held = int(opw.confdata(robot, q_grid[valid][:1])[0, 3]) if valid.any() else branch
    q_grid = q_grid[:len(grid)]
    # Derivatives in path length: q' rad/m, q'' rad/m², q''' rad/m³ (NaN where unreachable).
    step = grid[1] - grid[0] if knots[-1] > 0 else 1.0
    d1 = np.gradient(q_grid, step, axis=0)
    d2 = np.gradient(d1, step, axis=0)
    d3 = np.gradient(d2, step, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        per_joint = np.stack([CRUISE_SHARE * robot.max_velocity / np.abs(d1),
                              np.sqrt(CRUISE_SHARE * robot.max_acceleration / np.abs(d2)),
                              np.cbrt(CRUISE_SHARE * robot.max_jerk / np.abs(d3))])
        stretch = _stretch(grid, knots, positions, zone[0])
        # fmin skips NaN: where the pose is unreachable the scan speed stands.
        cap = np.maximum(np.fmin(speed / np.maximum(stretch, 1.0),
                                 np.fmin.reduce(np.fmin.reduce(per_joint, axis=0), axis=1)),
                         SLOWEST * speed)
        steepest = np.nanmax(np.abs(d1), axis=0, initial=0.0)
        a_path = min(settings.scan_acceleration,
                     float(np.min(RAMP_SHARE * robot.max_acceleration / steepest)))
        j_path = min(settings.scan_jerk, float(np.min(RAMP_SHARE * robot.max_jerk / steepest)))
    gentlest = SLOWEST * a_path, SLOWEST * j_path
    window = max(*zone, 0.001)
    for _ in range(REPAIRS + 1):
        s = speed_profile(*cap_intervals(grid, cap, speed), a_path, j_path, dt)
        q, reasons, tcp, along = solve(s, held)
        worst = over_limits(q[:len(s)], dt, robot)
        over = np.flatnonzero(worst > 1.0 + LIMIT_TOLERANCE)
        if len(over) == 0:
            break
        # Slow down around each place that is too fast, below the speed it was flown at; where
        # the path speed was changing there, its own acceleration and jerk are lowered too.
        flown = np.gradient(s, dt)
        if np.any(np.abs(np.gradient(flown, dt)[over]) > 0.5 * a_path):
            a_path, j_path = max(0.5 * a_path, gentlest[0]), max(0.5 * j_path, gentlest[1])
        for k in over:
            near = np.abs(grid - s[k]) <= window
            cap[near] = np.clip(CAP_STEP * flown[k] / worst[k], SLOWEST * speed, cap[near])
    n = len(s)
    piece = _Piece(SCAN, index, q[:n], tcp[:n], reasons[:n],
                   None if follow is None else along[:n])
    return piece, q[n:], reasons[n:], along[n:]


def _stretch(grid: np.ndarray, knots: np.ndarray, positions: np.ndarray,
             radius: float) -> np.ndarray:
    """Laser frame speed over path speed, the most on each side of every grid point (n,), 1
    where that is no more than 1 (which is all the speed caps ask of it).

    A blend's laser frame runs faster than s (the weight's slope adds to the mix of the legs'
    directions: 32 % at a sharp corner between short legs), and the program's speed is the
    laser frame's. Measured on chords of an 8 times finer grid, whose largest misses the peak
    by far less than the grid would; only the cells that reach into a blend, since along a leg
    the laser frame runs at the path speed, and across an unblended corner slower.
    """
    out = np.ones(len(grid))
    m, cells = len(knots), len(grid) - 1
    if m < 3 or cells < 1 or radius <= 0:
        return out
    legs = np.diff(knots)
    r = np.minimum(radius, 0.5 * np.minimum(legs[:-1], legs[1:]))  # the interior corners'
    corners = r > 0
    if not corners.any():
        return out
    step = (grid[-1] - grid[0]) / cells
    lo = np.floor((knots[1:-1][corners] - r[corners] - grid[0]) / step).astype(int) - 1
    hi = np.ceil((knots[1:-1][corners] + r[corners] - grid[0]) / step).astype(int) + 1
    hit = np.zeros(cells + 1, dtype=int)
    np.add.at(hit, np.clip(lo, 0, cells), 1)
    np.add.at(hit, np.clip(hi, 0, cells), -1)
    touched = np.flatnonzero(np.cumsum(hit)[:cells] > 0)  # the cells near a blended corner
    if len(touched) == 0:
        return out
    fine = np.linspace(grid[0], grid[-1], 8 * cells + 1)
    ends = (8 * touched[:, None] + np.arange(9)[None, :]).ravel()
    pos = blended_position(fine[ends], knots, positions, radius).reshape(len(touched), 9, 3)
    chord = (np.linalg.norm(np.diff(pos, axis=1), axis=2)
             / max(fine[1] - fine[0], 1e-300))  # (touched, 8)
    per_cell = np.ones(cells)
    per_cell[touched] = chord.max(axis=1)
    return np.maximum(out, np.maximum(np.r_[per_cell, 0.0], np.r_[0.0, per_cell]))


def _moves(index: int, q_from: np.ndarray, targets: list[np.ndarray], robot: RobotModel,
           base_T_part: np.ndarray, settings: MotionSettings,
           track: Track | None = None) -> list[_Piece]:
    """Rest-to-rest joint moves from q_from through targets, consecutive repeats skipped.
    With a `track`, states are (7,) (_Piece.state) and the track moves with the joints."""
    pieces = []
    current = q_from
    for target in targets:
        if np.allclose(target, current, rtol=0.0, atol=1e-12):
            continue
        state = transit_samples(current, target, robot, settings, track)
        q, along = state[:, :6], None if track is None else state[:, 6]
        shift = None if track is None else track.shift(along)
        pieces.append(_Piece(TRANSIT, index, q,
                             laser_poses_in_part(robot, base_T_part, q, shift),
                             np.full(len(q), "", dtype=object), along))
        current = target
    return pieces


def via_viewpoints(plan: Plan, index: int) -> list[int]:
    """A transit's viewpoints less those its neighbouring strokes end and start at: a stroke
    ends at its last viewpoint, or past a lone one, and the move goes to where it stands."""
    path = plan.path
    vps = list(path[index].viewpoints)
    if index > 0 and path[index - 1].kind == SCAN and path[index - 1].viewpoints[-1] == vps[0]:
        vps = vps[1:]
    if (index + 1 < len(path) and path[index + 1].kind == SCAN and vps
            and path[index + 1].viewpoints[0] == vps[-1]):
        vps = vps[:-1]
    return vps


def plan_motion(plan: Plan, robot: RobotModel, base_T_part: np.ndarray,
                settings: MotionSettings | None = None,
                branches: Mapping[int, int] | None = None, track: Track | None = None,
                offsets: Mapping[int, float] | None = None) -> Trajectory:
    """Time and solve the whole plan. base_T_part : (4, 4), the part placed in the robot base.

    branches : {plan.path index of a stroke: IK branch to hold there}; the other strokes get
        the branch `choose_branch` prefers.
    track, offsets : a linear track under the robot (base_T_part then in the base frame at
        track position 0) and {stroke: the along-track offset of the laser from the base}
        the track follows it at (Track.follow; twin.robot.track chooses them, default 0).
    """
    branches = branches or {}
    settings = settings or MotionSettings()
    base_T_part = np.asarray(base_T_part, dtype=float)
    n_vp = len(plan.viewpoints)
    vp_q = np.full((n_vp, 6), np.nan)
    vp_reason = np.full(n_vp, "not visited", dtype=object)
    vp_track = np.full(n_vp, np.nan)
    offsets = offsets or {}

    strokes: dict[int, _Piece] = {}
    tilts: dict[int, float] = {}
    fixes: dict[int, float] = {}
    # The first stroke's branch is weighed from home, where the program starts: mirrored
    # branches that tie along the stroke alone (to 1e-16) differ by seconds of transit from it.
    q_prev: np.ndarray | None = np.asarray(robot.home, dtype=float) if settings.home else None
    for k, seg in enumerate(plan.path):
        if seg.kind != SCAN:
            continue
        follow = (None if track is None
                  else functools.partial(track.follow, offset=offsets.get(k, 0.0)))
        # With a track the arm's poses depend on where it follows: no tilt is searched there.
        fix = (0.0 if track is not None
               else stroke_tilt(plan, k, robot, base_T_part, settings, branches.get(k)))
        if fix:
            fixes[k] = fix
        tilt = fix if settings.margin_tilt else 0.0
        if tilt:
            tilts[k] = tilt
        piece, q_v, r_v, p_v = _stroke(plan, k, robot, base_T_part, q_prev, settings,
                                       branches.get(k), follow, tilt)
        strokes[k] = piece
        vp_q[list(seg.viewpoints)] = q_v
        vp_reason[list(seg.viewpoints)] = r_v
        vp_track[list(seg.viewpoints)] = p_v
        valid = ~np.isnan(piece.q).any(axis=1)
        if valid.any():
            q_prev = piece.q[np.flatnonzero(valid)[-1]]

    pieces: list[_Piece] = []
    unplanned: list[int] = []
    for k, seg in enumerate(plan.path):
        if seg.kind == SCAN:
            # A stroke that does not start where the robot stands is joined by a joint move
            # (plans normally put a transit segment there).
            if pieces and not np.isnan(pieces[-1].q[-1]).any() \
                    and not np.isnan(strokes[k].q[0]).any():
                pieces += _moves(k, pieces[-1].state[-1], [strokes[k].state[0]], robot,
                                 base_T_part, settings, track)
            pieces.append(strokes[k])
            continue
        nxt = next((j for j in range(k + 1, len(plan.path)) if plan.path[j].kind == SCAN),
                   None)
        vps = via_viewpoints(plan, k)
        targets = [vp_q[v] if track is None else np.r_[vp_q[v], vp_track[v]] for v in vps]
        if nxt is not None:
            targets.append(strokes[nxt].state[0])
        if not targets:
            continue
        start = pieces[-1].state[-1] if pieces else targets[0]
        if np.isnan(start).any() or any(np.isnan(t).any() for t in targets):
            unplanned.append(k)
            continue
        pieces += _moves(k, start, targets, robot, base_T_part, settings, track)

    if not pieces:
        raise InputError("the plan has no scan segment to simulate", stage="motion")
    targets: dict[str, np.ndarray] = {}
    distances: dict[str, float] = {}
    if settings.home:
        pieces, targets = _homed(pieces, len(plan.path), robot, base_T_part, settings,
                                 unplanned, distances, track)
    return dataclasses.replace(
        _assemble(pieces, vp_q, vp_reason, settings, tuple(unplanned), len(plan.path),
                  targets, None if track is None else vp_track), retreats=distances,
        tilts=tilts, tilt_fixes=fixes)


# Shares of `approach` tried, in order, where the approach or retract point is out of reach
# (the arm stretched at the path's end); 0: the joint move goes straight to the path's end.
RETREATS = (1.0, 0.5, 0.25, 0.0)


def _retreat(robot: RobotModel, base_T_part: np.ndarray, tcp: np.ndarray, q_ref: np.ndarray,
             settings: MotionSettings) -> tuple[np.ndarray, float]:
    """The joints (6,) at the laser pose tcp (7,) (part frame) moved back along its own -Z, in
    q_ref's IK branch and nearest q_ref, and that distance, m: `approach`, else the first
    shorter share of it (RETREATS) that branch reaches."""
    branch = int(opw.confdata(robot, q_ref[None])[0, 3])
    poses = []
    for share in RETREATS:
        back = np.eye(4)
        back[2, 3] = -share * settings.approach
        poses.append(base_T_part @ pose_matrices(tcp[None, :3], tcp[None, 3:])[0] @ back)
    # Each pose alone: the branch choice of a sequence would hold one branch across them.
    for share, pose in zip(RETREATS, poses, strict=True):
        q = solve_laser_poses(robot, pose[None], q_ref, settings.wrist_margin, branch)[0][0]
        if np.isfinite(q).all():
            return q, share * settings.approach
    return q_ref, 0.0


def _homed(pieces: list[_Piece], n_path: int, robot: RobotModel, base_T_part: np.ndarray,
           settings: MotionSettings, unplanned: list[int], distances: dict[str, float],
           track: Track | None = None) -> tuple[list[_Piece], dict[str, np.ndarray]]:
    """The pieces with the moves from home to the approach point and the path's start before
    them, and from the path's end by the retract point home after them (module doc); the
    approach and retract distances flown go into `distances`, m. Where the path starts or ends
    at a pose without a solution the home moves are left out and their numbers listed in
    `unplanned`. With a track, states are (7,) (_Piece.state): home is the track's home too, and
    the approach and retract points are flown with the track where the path starts and ends."""
    home = np.asarray(robot.home, dtype=float)
    if not np.all((home >= robot.lower) & (home <= robot.upper)):
        unplanned += [n_path, n_path + 1]
        return pieces, {}
    if track is not None:
        home = np.r_[home, track.spec.home]
    targets = {"home": home}
    before: list[_Piece] = []
    after: list[_Piece] = []
    for key, number, piece, row in (("approach", n_path, pieces[0], 0),
                                    ("retract", n_path + 1, pieces[-1], -1)):
        end = piece.state[row]
        if not np.isfinite(end).all():
            unplanned.append(number)
            continue
        moved = base_T_part if track is None else np.linalg.inv(track.shift(end[6])) @ base_T_part
        q, distances[key] = _retreat(robot, moved, piece.tcp[row], end[:6], settings)
        targets[key] = np.r_[q, end[6:]]
        if key == "approach":
            before = _moves(number, home, [targets[key], end], robot, base_T_part, settings,
                            track)
        else:
            after = _moves(number, end, [targets[key], home], robot, base_T_part, settings,
                           track)
    if len(targets) < 3:  # neither home move is flown: no retreat either
        distances.clear()
        return pieces, {}
    return before + pieces + after, targets


def _assemble(pieces: list[_Piece], vp_q: np.ndarray, vp_reason: np.ndarray,
              settings: MotionSettings, unplanned: tuple[int, ...], n_path: int,
              targets: dict[str, np.ndarray], vp_track: np.ndarray | None = None
              ) -> Trajectory:
    """Concatenate pieces, each one's end being the next one's start (kept once)."""
    keep = [slice(0, p.duration_steps) for p in pieces[:-1]] + [slice(None)]

    def cat(attr: str) -> np.ndarray:
        return np.concatenate([getattr(p, attr)[s] for p, s in zip(pieces, keep, strict=True)])

    n = sum(p.duration_steps for p in pieces) + 1
    lengths = [len(p.q[s]) for p, s in zip(pieces, keep, strict=True)]
    tcp = cat("tcp")
    tcp[:, 3:] = continuous_signs(tcp[:, 3:])

    def steps(which) -> int:
        return sum(p.duration_steps for p in pieces if which(p))

    path_transit = steps(lambda p: p.kind == TRANSIT and p.segment < n_path)
    return Trajectory(
        t=np.arange(n) * settings.dt, q=cat("q"), tcp=tcp,
        segment=np.repeat([p.segment for p in pieces], lengths),
        kind=np.repeat([p.kind for p in pieces], lengths), reason=cat("reason"),
        viewpoint_q=vp_q, viewpoint_reason=vp_reason,
        scan_time_s=steps(lambda p: p.kind == SCAN) * settings.dt,
        transit_time_s=path_transit * settings.dt,
        approach_time_s=steps(lambda p: p.segment == n_path) * settings.dt,
        retract_time_s=steps(lambda p: p.segment == n_path + 1) * settings.dt,
        settings=settings, unplanned_transits=unplanned, targets=targets,
        track=None if vp_track is None else cat("track"), viewpoint_track=vp_track)


def joint_limit_ratios(trajectory: Trajectory, robot: RobotModel) -> dict[str, np.ndarray]:
    """{"speed": (n - 1, 6), "acceleration": (n - 2, 6), "jerk": (n - 3, 6)}: limit_ratios of
    the trajectory (NaN where unknown)."""
    return dict(zip(LIMIT_KINDS, limit_ratios(trajectory.q, trajectory.dt, robot), strict=True))


def laser_speed(trajectory: Trajectory) -> np.ndarray:
    """(n - 1,) speed of the laser frame over each step, m/s."""
    return np.linalg.norm(np.diff(trajectory.tcp[:, :3], axis=0), axis=1) / trajectory.dt


def limit_reasons(trajectory: Trajectory, robot: RobotModel) -> np.ndarray:
    """(n,) str: at every sample, "joint speed", "joint acceleration" or "joint jerk" (the first
    that applies) where a finite difference the sample takes part in is over that limit beyond
    LIMIT_TOLERANCE, else ""."""
    n = len(trajectory.t)
    out = np.full(n, "", dtype=object)
    for order, (kind, ratio) in enumerate(joint_limit_ratios(trajectory, robot).items(),
                                          start=1):
        rows = np.flatnonzero(np.nan_to_num(ratio, nan=0.0).max(axis=1) > 1 + LIMIT_TOLERANCE)
        hit = np.zeros(n, dtype=bool)
        for lag in range(order + 1):
            hit[rows + lag] = True
        out[hit & (out == "")] = f"joint {kind}"
    return out


# The joints of twin.robot.branch.sequence_margin, in its order.
MARGIN_NAMES = ("q1", "q4", "q6", "q5")


def _ratio_keys(name: str, ratio: np.ndarray) -> dict[str, object]:
    per_joint = np.nan_to_num(ratio, nan=0.0).max(axis=0, initial=0.0)
    return {f"max_joint_{name}_ratio": round(float(per_joint.max()), 6),
            f"joint_{name}_ratio": [round(float(x), 6) for x in per_joint]}


def motion_report(plan: Plan, trajectory: Trajectory, robot: RobotModel) -> dict[str, object]:
    """The report's figures of the motion (twin.report/1 keys, mm and degrees)."""
    ratios = joint_limit_ratios(trajectory, robot)
    acc = np.nan_to_num(ratios["acceleration"], nan=0.0)
    on_scan = trajectory.kind[1:-1] == SCAN
    speed = laser_speed(trajectory)
    laser_on = (trajectory.kind[1:] == SCAN) & (trajectory.kind[:-1] == SCAN)
    # The approach and retract moves (segments len(plan.path) and one more) have no scan speed.
    scan_speed = np.array([seg.speed or 0.0 for seg in plan.path] + [0.0, 0.0])[
        trajectory.segment[1:]]
    spacing = speed[laser_on] / plan.scanner.profile_rate_hz * 1e3
    strokes = sorted({int(x) for x in trajectory.segment[trajectory.kind == SCAN]})
    margins, changes = [], []
    for k in strokes:
        margins.append(sequence_margin(
            trajectory.q[(trajectory.segment == k) & (trajectory.kind == SCAN)]))
        crossed = [name for name, m in zip(MARGIN_NAMES[:3], margins[-1][:3], strict=True)
                   if m == 0]
        if crossed:
            changes.append({"segment": k, "joints": crossed,
                            "why": _why_changes(trajectory, k, crossed)})
    margin = np.array(margins) if margins else np.zeros((1, 4))
    worst = np.unravel_index(np.argmin(margin), margin.shape)
    return {
        **{key: value for name in ("speed", "acceleration", "jerk")
           for key, value in _ratio_keys(name, ratios[name]).items()},
        "scan_joint_acceleration_ratio": [round(float(x), 6) for x in
                                          acc[on_scan].max(axis=0, initial=0.0)],
        "scan_samples_over_acceleration": int(np.sum(acc[on_scan].max(axis=1, initial=0.0)
                                                     > 1.0 + LIMIT_TOLERANCE)),
        # What the ratios are of, each figure with where it comes from (the robot model's).
        "joint_limits": {
            "speed_deg_s": [round(math.degrees(x), 6) for x in robot.max_velocity],
            "acceleration_deg_s2": [round(math.degrees(x), 6) for x in robot.max_acceleration],
            "jerk_deg_s3": [round(math.degrees(x), 6) for x in robot.max_jerk],
            "sources": dict(robot.limit_sources), "source": robot.source},
        "motion": {"scan_zone": trajectory.settings.scan_zone,
                   "transit_speed_mm_s": round(trajectory.settings.transit_speed * 1e3, 6),
                   "lone_stroke_mm": round(trajectory.settings.lone_stroke * 1e3, 6)},
        "home": _home_report(plan, trajectory),
        "profile_spacing_mm": {
            "median": round(float(np.median(spacing)), 6) if len(spacing) else 0.0,
            "max": round(float(spacing.max()), 6) if len(spacing) else 0.0},
        "scan_speed_fraction": round(float(np.mean(
            speed[laser_on] >= 0.99 * scan_speed[laser_on])), 6) if laser_on.any() else 0.0,
        "configuration_margin_deg": {
            **{name: round(math.degrees(m), 6) for name, m in
               zip(MARGIN_NAMES, margin.min(axis=0), strict=True)},
            "min": round(math.degrees(margin[worst]), 6),
            "segment": strokes[worst[0]] if strokes else -1, "joint": MARGIN_NAMES[worst[1]]},
        "configuration_changes": changes,
        "configuration_tilts_deg": {
            "flown": {str(k): round(math.degrees(a), 6)
                      for k, a in sorted(trajectory.tilts.items())},
            "would_keep_quadrants": {str(k): round(math.degrees(a), 6)
                                     for k, a in sorted(trajectory.tilt_fixes.items())}},
    }


def _why_changes(trajectory: Trajectory, k: int, crossed: list[str]) -> str:
    """Why stroke k changes the quadrants of the joints `crossed` (report.json
    configuration_changes)."""
    if k in trajectory.tilt_fixes:
        return (f"a tilt of {math.degrees(trajectory.tilt_fixes[k]):g} deg about the laser line "
                "keeps every quadrant; not flown (it moves where the profiles land: "
                "MotionSettings.margin_tilt)")
    why = (f"no tilt within {max(TILTS_DEG):g} deg about the laser line keeps every quadrant "
           "within the incidence and depth of field")
    if "q1" in crossed:
        why += ("; q1 crosses a quadrant boundary where the stroke passes one in front of axis "
                "1 (a tilt hardly moves it), the part's placement can move it off (twin place)")
    return why


def _home_report(plan: Plan, trajectory: Trajectory) -> dict[str, object]:
    """The home, approach and retract moves as flown (report.json `home`)."""
    settings = trajectory.settings
    if not settings.home:
        return {"flown": False}
    return {"flown": bool(trajectory.targets), "approach_mm": round(settings.approach * 1e3, 6),
            "retreats_mm": {k: round(v * 1e3, 6) for k, v in trajectory.retreats.items()},
            "segments": {"approach": len(plan.path), "retract": len(plan.path) + 1},
            "joints_deg": {k: [round(math.degrees(x), 6) for x in v[:6]]
                           for k, v in trajectory.targets.items()},
            **({"track_mm": {k: round(float(v[6]) * 1e3, 6)
                             for k, v in trajectory.targets.items()}}
               if trajectory.track is not None else {}),
            "approach_time_s": round(trajectory.approach_time_s, 6),
            "retract_time_s": round(trajectory.retract_time_s, 6),
            "program_time_s": round(trajectory.program_time_s, 6)}


# Rows of trajectory.csv formatted at once.
CSV_BLOCK = 4096
CSV_HEADER = ("time_s,segment,kind,q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg,x_mm,y_mm,z_mm,"
              "quaternion_wxyz_w,quaternion_wxyz_x,quaternion_wxyz_y,quaternion_wxyz_z")


def trajectory_csv(traj: Trajectory) -> str:
    """One row per sample: time, segment, kind, joints (deg), laser pose in the part frame (mm),
    and with a track its position (mm) last."""
    numbers = np.column_stack([np.degrees(traj.q), traj.tcp[:, :3] * 1e3, traj.tcp[:, 3:]])
    header, fmt = CSV_HEADER, ",".join(["%.6f"] * 6 + ["%.4f"] * 3 + ["%.9f"] * 4)
    if traj.track is not None:
        numbers = np.column_stack([numbers, traj.track * 1e3])
        header, fmt = header + ",track_mm", fmt + ",%.4f"
    # One % over a block of rows, not one per row: the same text, a fraction of the calls.
    row = "%.4f,%d,%s," + fmt + "\n"
    cells = np.empty((len(traj.t), 3 + numbers.shape[1]), dtype=object)
    cells[:, 0], cells[:, 1], cells[:, 2], cells[:, 3:] = traj.t, traj.segment, traj.kind, numbers
    parts = [header + "\n"]
    for start in range(0, len(cells), CSV_BLOCK):
        block = cells[start:start + CSV_BLOCK]
        parts.append((row * len(block)) % tuple(block.ravel().tolist()))
    return "".join(parts)
