"""One consistent inverse kinematic solution along a sequence of poses (a scan stroke).

A robot that changes configuration (shoulder, elbow or wrist flip) in the middle of a stroke
swings its arm through a large motion while the scanner should glide, so one branch is held for
the whole sequence. Among the branches, the one feasible at the most poses wins; ties go to the
widest configuration margin in whole degrees (`sequence_margin`: joints 1, 4 and 6 away from the
quadrant boundaries of ABB's confdata, which a controller checking configurations (ConfL \\On)
may stop at, and joint 5 away from the wrist singularity), then to the least joint motion (the
sum over steps of the slowest joint's time, |dq_j| / v_max_j, from `q_start` when given).
Joints are unwrapped along the sequence and each joint is shifted by the multiple of 2 pi that
keeps most samples within its limits, so joints 4 and 6 (more than a turn of travel) never
unwind by a full turn between neighbouring samples.

A pose fails, with a reason, when the held branch does not exist there ("out of reach"),
leaves the joint limits ("joint limit") or has |q5| below the wrist margin ("singularity"). When
no branch at all is feasible at a pose, the reason is the pose's own: out of reach when no
branch exists, otherwise joint limit, otherwise singularity.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..errors import InputError
from ..model import frozen_array
from .opw import LIMIT_TOL, N_BRANCHES, TWO_PI, inverse
from .robots import RobotModel

DEFAULT_WRIST_MARGIN = math.radians(5.0)
OUT_OF_REACH = "out of reach"
JOINT_LIMIT = "joint limit"
SINGULARITY = "singularity"


def _fill_gaps(seq: np.ndarray, exists: np.ndarray) -> np.ndarray:
    """seq : (n, b, 6) with NaN rows -> NaN rows replaced by the nearest earlier (else later)
    row of the same branch (exists : (n, b))."""
    idx = np.where(exists, np.arange(len(seq))[:, None], -1)
    idx = np.maximum.accumulate(idx, axis=0)
    first = np.argmax(exists, axis=0)
    idx = np.where(idx < 0, first[None, :], idx)
    return seq[idx, np.arange(seq.shape[1])[None, :]]


def _unwrap(seq: np.ndarray) -> np.ndarray:
    """np.unwrap(seq, axis=0), the same arithmetic, computed only at the steps of pi or more
    (they are few; elsewhere np.unwrap's correction is 0)."""
    d = np.diff(seq, axis=0)
    jumps = np.abs(d) >= np.pi
    if not jumps.any():
        return seq
    dd = d[jumps]
    ddmod = np.mod(dd + np.pi, TWO_PI) - np.pi
    ddmod[(ddmod == -np.pi) & (dd > 0)] = np.pi
    correct = np.zeros_like(d)
    correct[jumps] = ddmod - dd
    out = seq.copy()
    out[1:] = seq[1:] + np.cumsum(correct, axis=0)
    return out


# The shifts by 2 pi k that _shifts weighs.
SHIFTS = (-2, -1, 0, 1, 2)


def _shifts(robot: RobotModel, unwrapped: np.ndarray, low: np.ndarray, high: np.ndarray,
            exists: np.ndarray, q_start: np.ndarray | None) -> np.ndarray:
    """The shift 2 pi k (k in SHIFTS) of each joint of each branch, (b, 6), that puts the most
    of its samples within the limits; ties go to the shift closest to q_start (else to 0),
    then to the first k. unwrapped : (n, b, 6), its least and largest values per column low,
    high : (b, 6), exists : (n, b).

    A column whose whole range lies within (or beyond) the limits counts all (or none) of its
    samples; only those straddling a limit are counted sample by sample. (Rounding is
    monotonic: min(u + c) is min(u) + c.)"""
    lo, hi = robot.lower - LIMIT_TOL, robot.upper + LIMIT_TOL
    anchor = unwrapped[np.argmax(exists, axis=0), np.arange(unwrapped.shape[1])]  # (b, 6)
    target = np.zeros(6) if q_start is None else q_start
    present = exists.sum(axis=0)[:, None]  # (b, 1)
    best_score = np.full(anchor.shape, -np.inf)
    best_shift = np.zeros(anchor.shape)
    for k in SHIFTS:
        c = TWO_PI * k
        whole = (low + c >= lo) & (high + c <= hi)
        count = np.where(whole, present, 0)
        for b, j in zip(*np.nonzero((high + c >= lo) & (low + c <= hi) & ~whole), strict=True):
            col = unwrapped[:, b, j] + c
            count[b, j] = np.count_nonzero((col >= lo[j]) & (col <= hi[j]) & exists[:, b])
        # Closeness only breaks ties of the count.
        score = count - np.abs((anchor + c) - target) / (10.0 * TWO_PI)
        better = score > best_score
        best_score = np.where(better, score, best_score)
        best_shift = np.where(better, c, best_shift)
    return best_shift


def _onto_limits(robot: RobotModel, q: np.ndarray, joints: slice | int = slice(None)
                 ) -> np.ndarray:
    """q (..., joints) shifted: values within LIMIT_TOL outside a limit are put on it."""
    clipped = np.clip(q, robot.lower[joints], robot.upper[joints])
    return np.where(np.abs(q - clipped) <= LIMIT_TOL, clipped, q)


QUADRANT = 0.5 * math.pi
MARGIN_JOINTS = (0, 3, 5)  # q1, q4, q6: the joints of confdata's cf1, cf4, cf6


def configuration_margin(q: np.ndarray) -> np.ndarray:
    """q : (n, 6) rad -> (n, 4) rad: the distance of q1, q4 and q6 to the nearest quadrant
    boundary (a multiple of 90 deg, where cf1, cf4, cf6 change) and |q5| (the wrist singularity)."""
    q = np.asarray(q, dtype=float)
    quadrant = np.abs(np.remainder(q[:, MARGIN_JOINTS] + 0.5 * QUADRANT, QUADRANT)
                      - 0.5 * QUADRANT)
    return np.column_stack([quadrant, np.abs(q[:, 4])])


def sequence_margin(q: np.ndarray) -> np.ndarray:
    """q : (n, 6) rad along a sequence (NaN rows skipped) -> (4,) rad: the smallest
    configuration_margin of q1, q4, q6, q5 along it, 0 for a joint that changes quadrant."""
    q = np.asarray(q, dtype=float)
    q = q[np.isfinite(q).all(axis=1)]
    if len(q) == 0:
        return np.zeros(4)
    margin = configuration_margin(q).min(axis=0)
    quadrants = np.floor(q[:, MARGIN_JOINTS] / QUADRANT)
    margin[:3][np.ptp(quadrants, axis=0) > 0] = 0.0
    return margin


def _motion_cost(robot: RobotModel, q: np.ndarray, valid: np.ndarray,
                 q_start: np.ndarray | None) -> float:
    rows = q[valid]
    if q_start is not None and len(rows):
        rows = np.vstack([q_start, rows])
    if len(rows) < 2:
        return 0.0
    return float(np.sum(np.max(np.abs(np.diff(rows, axis=0)) / robot.max_velocity, axis=1)))


def choose_branch(robot: RobotModel, solutions: np.ndarray, q_start: np.ndarray | None = None,
                  wrist_margin: float = DEFAULT_WRIST_MARGIN
                  ) -> tuple[np.ndarray, tuple[str, ...]]:
    """Hold one IK branch along a sequence of poses: -> (q, reasons).

    q : (n, 6) float, rad; NaN rows where the pose is impossible in the held branch.
    reasons : per pose, "" when feasible, else OUT_OF_REACH, JOINT_LIMIT or SINGULARITY.

    solutions : (n, 8, 6) float from `twin.robot.opw.inverse`; pass `within_limits=False` ones
        (as `solve_sequence` does) so that a joint-limit failure is told apart from a pose out
        of reach, and so that joints can take any in-limit representative.
    q_start : (6,) float, the configuration the sequence starts from (e.g. the end of the
        previous stroke), or None.
    wrist_margin : rad, smallest |q5| accepted (the wrist singularity is at q5 = 0).
    """
    q, reasons = held_branch(robot, solutions, q_start, wrist_margin)
    return q, tuple(reasons.tolist())


def held_branch(robot: RobotModel, solutions: np.ndarray, q_start: np.ndarray | None = None,
                wrist_margin: float = DEFAULT_WRIST_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """choose_branch with the reasons as an (n,) object array of str."""
    sol = np.asarray(solutions, dtype=float)
    if sol.ndim != 3 or sol.shape[1:] != (N_BRANCHES, 6):
        raise InputError(f"solutions must have shape (n, 8, 6), got {sol.shape}", stage="robot")
    if not wrist_margin >= 0:
        raise InputError("wrist_margin must be >= 0 rad", stage="robot")
    start = None if q_start is None else np.array(frozen_array(q_start, (6,), "q_start"))
    n = len(sol)
    if n == 0:
        return np.full((0, 6), np.nan), np.full(0, "", dtype=object)
    exists = np.all(np.isfinite(sol), axis=2)  # (n, 8)
    # Only the branches that exist somewhere are unwrapped and weighed: the others are never
    # valid (a held branch's solve has one).
    live = np.flatnonzero(exists.any(axis=0))
    here = exists[:, live]
    unwrapped = _unwrap(sol[:, live] if here.all() else _fill_gaps(sol[:, live], here))
    low, high = unwrapped.min(axis=0), unwrapped.max(axis=0)  # (live, 6)
    shift = _shifts(robot, unwrapped, low, high, here, start)
    # Columns within the limits as they are need no sample by sample look; the others are
    # shifted, put onto the limits within LIMIT_TOL, and tested.
    inside = (low + shift >= robot.lower) & (high + shift <= robot.upper)
    q5 = unwrapped[:, :, 4] + shift[:, 4]
    within_live = np.ones(here.shape, dtype=bool)
    for b, j in zip(*np.nonzero(~inside), strict=True):
        col = _onto_limits(robot, unwrapped[:, b, j] + shift[b, j], j)
        within_live[:, b] &= (col >= robot.lower[j]) & (col <= robot.upper[j])
        if j == 4:
            q5[:, b] = col
    within = np.zeros((n, N_BRANCHES), dtype=bool)
    valid = np.zeros((n, N_BRANCHES), dtype=bool)
    within[:, live] = within_live
    valid[:, live] = here & within_live & (np.abs(q5) >= wrist_margin)

    def seq(b: int) -> np.ndarray:
        """Branch b's joints along the sequence, (n, 6), NaN rows where it does not exist."""
        i = int(np.flatnonzero(live == b)[0])
        return np.where(here[:, i, None], _onto_limits(robot, unwrapped[:, i] + shift[i]),
                        np.nan)

    best, q_best = _best_branch(robot, seq, valid, start)
    reasons = np.full(n, "", dtype=object)
    ok = valid[:, best] if best >= 0 else np.zeros(n, dtype=bool)
    # A pose that fails takes the held branch's reason where some branch is feasible there,
    # else its own (any branch's).
    held = ~ok & valid.any(axis=1) if best >= 0 else np.zeros(n, dtype=bool)
    has = np.where(held, exists[:, best], exists.any(axis=1))
    inl = np.where(held, exists[:, best] & within[:, best], (exists & within).any(axis=1))
    reasons[~ok & ~has] = OUT_OF_REACH
    reasons[~ok & has & ~inl] = JOINT_LIMIT
    reasons[~ok & has & inl] = SINGULARITY
    q = np.full((n, 6), np.nan)
    if best >= 0:
        q[ok] = q_best[ok]
    return q, reasons


def _best_branch(robot: RobotModel, seq: Callable[[int], np.ndarray], valid: np.ndarray,
                 start: np.ndarray | None) -> tuple[int, np.ndarray | None]:
    """The branch feasible at the most poses; ties to the widest configuration margin in whole
    degrees, then to the least joint motion, then to the lowest index; -1 when none is
    feasible anywhere. -> the branch and its joints (seq(branch), None for -1)."""
    counts = valid.sum(axis=0)
    if counts.max() == 0:
        return -1, None
    costs, joints = [], {}
    for b in np.flatnonzero(counts == counts.max()):  # the later keys matter only among these
        b = int(b)
        joints[b] = seq(b)
        costs.append((-math.floor(math.degrees(sequence_margin(joints[b][valid[:, b]]).min())),
                      _motion_cost(robot, joints[b], valid[:, b], start), b))
    best = min(costs)[2]
    return best, joints[best]


def solve_sequence(robot: RobotModel, tool0_poses: np.ndarray,
                   q_start: np.ndarray | None = None,
                   wrist_margin: float = DEFAULT_WRIST_MARGIN
                   ) -> tuple[np.ndarray, tuple[str, ...]]:
    """IK along tool0_poses (n, 4, 4) in the base frame, one branch held (see choose_branch)."""
    return choose_branch(robot, inverse(robot, tool0_poses, within_limits=False), q_start,
                         wrist_margin)
