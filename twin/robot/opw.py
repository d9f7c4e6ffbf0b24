"""Forward and analytic inverse kinematics of ortho-parallel arms with a spherical wrist.

The geometry is that of Brandstötter, Angerer and Hofbaur, "An analytical solution of the inverse
kinematics problem of industrial serial manipulators with an ortho-parallel basis and a spherical
wrist" (Austrian Robotics Workshop 2014): axis 1 vertical, axes 2 and 3 parallel to each other and
perpendicular to axis 1, axes 4-6 crossing in the wrist centre. The equations here are derived
afresh in ABB's joint convention (the solver's angles): a robot's own joint angles q map onto
them as `robot.joint_signs * q + robot.solver_shift` (the offsets and signs of
twin.robot.robots; the identity for ABB's arms), and the generated URDFs' link frames are the
solver's:

    base -> link_1: Tz(c1) Rz(q1)          link_3 -> link_4: Tz(-a2) Rx(q4)
    link_1 -> link_2: T(a1, b, 0) Ry(q2)   link_4 -> link_5: Tx(c3) Ry(q5)
    link_2 -> link_3: Tz(c2) Ry(q3)        link_5 -> link_6: Tx(c4) Rx(q6);  tool0 = link_6 Ry(pi/2)

Position. The wrist centre C = p_tool0 - c4 z_tool0 lies in the arm plane, at lateral offset b
from axis 1. In that plane, with angles measured from the vertical towards the arm's front,
the lower arm is c2 e(q2) and the forearm (elbow to C) is k e(q2 + g), e(t) = (sin t, cos t),
k = hypot(c3, a2) and g = q3 + psi + pi/2 with psi = atan2(a2, c3). The law of cosines fixes
cos g, the direction of the shoulder-to-C vector then fixes q2.

Orientation. R_link3 = Rz(q1) Ry(q2 + q3) and R_link3^T R_flange = Rx(q4) Ry(q5) Rx(q6), an
X-Y-X Euler decomposition: cos q5 = M00, and for each sign of sin q5 one (q4, q6) pair.

Branches: index = 4 * shoulder + 2 * elbow + wrist, where shoulder = 1 when the wrist centre is
behind axis 1, elbow = 1 when it is behind the lower arm, wrist = 1 when the solver's q5 < 0.
This is ABB's cfx numbering (see `confdata`), so `branch == cfx` for every solution of an ABB
arm.
"""

from __future__ import annotations

import numpy as np

from .robots import RobotModel

TWO_PI = 2.0 * np.pi
N_BRANCHES = 8
# Round-off must not push a configuration taken at a joint limit out of it, rad.
LIMIT_TOL = 1e-9
# Ry(pi/2): flange -> tool0, as in ROS-Industrial's URDFs.
FLANGE_R_TOOL0 = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def _rot(axis: int, angle: np.ndarray) -> np.ndarray:
    """angle : (n,) float -> (n, 3, 3) rotations about the x (0), y (1) or z (2) axis."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros((*angle.shape, 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def to_solver(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """q : (..., 6) the robot's joint angles -> (..., 6) the solver's (ABB convention), rad."""
    return robot.joint_signs * np.asarray(q, dtype=float) + robot.solver_shift


def from_solver(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """q : (..., 6) the solver's joint angles in (-pi, pi] -> (..., 6) the robot's, rad, in
    (-pi, pi]."""
    # Joints the map leaves alone keep their bits: wrapping again would round them.
    moved = (robot.joint_signs != 1.0) | (robot.solver_shift != 0.0)
    if not moved.any():  # ABB's arms: the identity
        return q
    q = robot.joint_signs * (q - robot.solver_shift)
    return np.where(moved, _wrap(q), q)


def _arm(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q : (n, 6) solver angles -> wrist centres (n, 3) and link_3 rotations (n, 3, 3), base
    frame."""
    p = robot.opw
    R1 = _rot(2, q[:, 0])
    R3 = R1 @ _rot(1, q[:, 1] + q[:, 2])
    R2 = R1 @ _rot(1, q[:, 1])
    centre = (np.array([0.0, 0.0, p.c1]) + R1 @ np.array([p.a1, p.b, 0.0])
              + R2 @ np.array([0.0, 0.0, p.c2]) + R3 @ np.array([p.c3, 0.0, -p.a2]))
    return centre, R3


def forward(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """q : (n, 6) joint angles, rad -> (n, 4, 4) tool0 poses in the robot base frame."""
    q = to_solver(robot, np.atleast_2d(np.asarray(q, dtype=float)))
    centre, R3 = _arm(robot, q)
    R5 = R3 @ _rot(0, q[:, 3]) @ _rot(1, q[:, 4])
    T = np.zeros((len(q), 4, 4))
    T[:, :3, :3] = R5 @ _rot(0, q[:, 5]) @ FLANGE_R_TOOL0
    T[:, :3, 3] = centre + robot.opw.c4 * R5[:, :, 0]
    T[:, 3, 3] = 1.0
    return T


def laser_to_tool0(robot: RobotModel, poses: np.ndarray) -> np.ndarray:
    """poses : (n, 4, 4) laser-frame targets -> (n, 4, 4) tool0 targets (same base frame)."""
    return np.asarray(poses, dtype=float) @ np.linalg.inv(robot.flange_T_laser)


def tool0_to_laser(robot: RobotModel, poses: np.ndarray) -> np.ndarray:
    """poses : (n, 4, 4) tool0 poses -> (n, 4, 4) laser-frame poses."""
    return np.asarray(poses, dtype=float) @ robot.flange_T_laser


def _radial(robot: RobotModel, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """centre : (n, 3) wrist centres -> the radial coordinate of each in the arm plane in front
    of axis 1 (n,) (NaN nearer axis 1 than the lateral offset b) and its azimuth (n,)."""
    b = robot.opw.b
    rho2 = centre[:, 0] ** 2 + centre[:, 1] ** 2
    r_front = np.sqrt(np.maximum(rho2 - b ** 2, 0.0))
    return (np.where(rho2 >= b ** 2, r_front, np.nan),
            np.arctan2(centre[:, 1], centre[:, 0]))


def shoulder_q1(robot: RobotModel, poses: np.ndarray) -> np.ndarray:
    """poses : (n, 4, 4) tool0 poses -> (n, 2) the robot's joint 1 (rad, (-pi, pi]) of every
    branch with the wrist centre in front of axis 1 (column 0) and behind it (column 1), as
    `inverse` gives it: joint 1 depends on the wrist centre and the shoulder only."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    centre = poses[:, :3, 3] - robot.opw.c4 * poses[:, :3, 2]
    r_front, azimuth = _radial(robot, centre)
    q = np.zeros((len(poses), 2, 6))
    for shoulder, r in enumerate((r_front, -r_front)):
        q[:, shoulder, 0] = _wrap(azimuth - np.arctan2(robot.opw.b, r))
    return from_solver(robot, q)[:, :, 0]


def _shoulder_elbow(robot: RobotModel, centre: np.ndarray, arms: range | list[int]
                    ) -> dict[int, np.ndarray]:
    """centre : (n, 3) wrist centres -> {arm: (n, 3) (q1, q2, q3)} for each arm index in `arms`
    (2 * shoulder + elbow).

    NaN rows where the wrist centre is out of the arm's reach.
    """
    p = robot.opw
    r_front, azimuth = _radial(robot, centre)
    h = centre[:, 2] - p.c1
    k = np.hypot(p.c3, p.a2)
    psi = np.arctan2(p.a2, p.c3)
    out: dict[int, np.ndarray] = {}
    for shoulder in sorted({a >> 1 for a in arms}):
        r = r_front if shoulder == 0 else -r_front
        q1 = azimuth - np.arctan2(p.b, r)
        dx = r - p.a1
        s2 = dx ** 2 + h ** 2
        cos_g = (s2 - p.c2 ** 2 - k ** 2) / (2.0 * p.c2 * k)
        # Round-off may push a just-reachable pose past +-1; anything beyond is out of reach.
        cos_g = np.where(np.abs(cos_g) <= 1.0 + 1e-12, np.clip(cos_g, -1.0, 1.0), np.nan)
        beta = np.arctan2(dx, h)
        for elbow in (0, 1):
            if 2 * shoulder + elbow not in arms:
                continue
            g = np.arccos(cos_g) if elbow == 0 else -np.arccos(cos_g)
            # sin g > 0: wrist centre in front of the lower arm
            q2 = beta - np.arctan2(k * np.sin(g), p.c2 + k * np.cos(g))
            q3 = g - psi - 0.5 * np.pi
            arm = np.column_stack([q1, q2, q3])
            arm[np.isnan(arm).any(axis=1)] = np.nan  # a branch that does not exist: NaN row
            out[2 * shoulder + elbow] = _wrap(arm)
    return out


def _wrap(angles: np.ndarray) -> np.ndarray:
    """Angles mapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - angles, TWO_PI)


def _wrist(arm: np.ndarray, R_flange: np.ndarray, signs: tuple[int, ...]
           ) -> dict[int, np.ndarray]:
    """arm : (m, 3) (q1, q2, q3), R_flange : (m, 3, 3) -> {wrist: (m, 3) (q4, q5, q6)} for
    q5 >= 0 (wrist 0) and q5 <= 0 (wrist 1), those in `signs`.

    M = R_link3^T R_flange with R_link3 = Rz(q1) Ry(q2 + q3), written out entry by entry (the
    seven entries used): no 3 x 3 products of stacked matrices."""
    c1, s1 = np.cos(arm[:, 0]), np.sin(arm[:, 0])
    theta = arm[:, 1] + arm[:, 2]
    ct, st = np.cos(theta), np.sin(theta)
    F = R_flange
    # Row j of Rz(q1)^T R_flange's first two rows: u = c1 F0j + s1 F1j, M1j = c1 F1j - s1 F0j;
    # then Ry(theta)^T: M0j = ct u - st F2j, M2j = st u + ct F2j.
    u0 = c1 * F[:, 0, 0] + s1 * F[:, 1, 0]
    u1 = c1 * F[:, 0, 1] + s1 * F[:, 1, 1]
    u2 = c1 * F[:, 0, 2] + s1 * F[:, 1, 2]
    m00 = ct * u0 - st * F[:, 2, 0]
    m10 = c1 * F[:, 1, 0] - s1 * F[:, 0, 0]
    m20 = st * u0 + ct * F[:, 2, 0]
    m01 = ct * u1 - st * F[:, 2, 1]
    m02 = ct * u2 - st * F[:, 2, 2]
    m11 = c1 * F[:, 1, 1] - s1 * F[:, 0, 1]
    m21 = st * u1 + ct * F[:, 2, 1]
    s5 = np.hypot(m10, m20)
    q5 = np.arctan2(s5, m00)
    q4 = np.arctan2(m10, -m20)
    q6 = np.arctan2(m01, m02)
    # Wrist singularity (q5 = 0): only q4 + q6 is defined; put it all on q6.
    singular = s5 < 1e-12
    if singular.any():
        q4 = np.where(singular, 0.0, q4)
        q6 = np.where(singular, np.arctan2(m21, m11), q6)
    out: dict[int, np.ndarray] = {}
    if 0 in signs:
        out[0] = _wrap(np.column_stack([q4, q5, q6]))
    if 1 in signs:
        flipped = np.column_stack([q4 + np.pi, -q5, q6 + np.pi])
        flipped[singular] = np.column_stack([q4, q5, q6])[singular]
        out[1] = _wrap(flipped)
    return out


def inverse(robot: RobotModel, poses: np.ndarray, within_limits: bool = True,
            branch: int | None = None) -> np.ndarray:
    """All inverse kinematic solutions of tool0 poses.

    poses : (n, 4, 4) tool0 poses in the base frame -> (n, 8, 6) joint angles, rad, indexed by
    branch (= ABB cfx, see the module docstring); a branch that does not exist is a NaN row.

    within_limits : when True, each angle is the in-limit representative q + 2 pi k closest to 0
    (joints 4 and 6 have more than a turn of travel, joint 3 reaches past -pi), and a branch with
    any joint outside its limits is a NaN row. When False, angles are in (-pi, pi] unfiltered.
    branch : solve this branch only (the others NaN rows), as a sequence held in one branch
    needs.
    """
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    n = len(poses)
    # R_tool0 FLANGE_R_TOOL0^T, column by column (FLANGE_R_TOOL0 only permutes and negates).
    R_flange = np.stack([poses[:, :3, 2], poses[:, :3, 1], -poses[:, :3, 0]], axis=2)
    centre = poses[:, :3, 3] - robot.opw.c4 * poses[:, :3, 2]
    wanted = range(N_BRANCHES) if branch is None else [int(branch)]
    arms = _shoulder_elbow(robot, centre, sorted({b >> 1 for b in wanted}))
    q = np.full((n, N_BRANCHES, 6), np.nan)
    for a, arm in arms.items():
        ok = np.flatnonzero(np.isfinite(arm[:, 0]))
        signs = tuple(w for w in (0, 1) if 2 * a + w in wanted)
        wrists = _wrist(arm[ok], R_flange[ok], signs)
        for w, wrist in wrists.items():
            q[ok, 2 * a + w, :3] = arm[ok]
            q[ok, 2 * a + w, 3:] = wrist
    q = from_solver(robot, q)
    return in_limits(robot, q) if within_limits else q


def in_limits(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """q : (..., 6) -> (..., 6): per joint the in-limit q + 2 pi k closest to 0; rows with any
    joint that has no in-limit representative become NaN. Values within LIMIT_TOL outside a
    limit count as inside and are clipped onto it."""
    lo, hi = robot.lower - LIMIT_TOL, robot.upper + LIMIT_TOL
    near = _wrap(q)  # the representative closest to 0; the next closest is a turn towards 0
    other = near - TWO_PI * np.sign(near)
    best = np.where((near >= lo) & (near <= hi), near,
                    np.where((other >= lo) & (other <= hi), other, np.nan))
    best = np.clip(best, robot.lower, robot.upper)
    return np.where(np.all(np.isfinite(best), axis=-1, keepdims=True), best, np.nan)


def confdata(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """ABB confdata of joint configurations: q : (n, 6) rad -> (n, 4) int [cf1, cf4, cf6, cfx].

    cf1, cf4, cf6: the quadrant of joints 1, 4, 6, floor(q / 90 deg) (ABB RAPID reference,
    data type confdata: quadrant 0 is 0..90 deg, -1 is 0..-90 deg). cfx, for ABB 6-axis robots
    that use it: 4 if the wrist centre is behind axis 1 (negative x in link_1's frame), + 2 if it
    is behind the lower arm (on the back side of the axis-2-to-axis-3 line, front being link_1's
    +x side when the lower arm is vertical), + 1 if q5 < 0. (That table of eight configurations
    is recalled from ABB's RAPID reference manual, confdata, "cfx"; it was not at hand to quote.)
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    p = robot.opw
    quadrant = np.floor(q[:, [0, 3, 5]] / (0.5 * np.pi)).astype(int)
    q = to_solver(robot, q)
    psi = np.arctan2(p.a2, p.c3)
    k = np.hypot(p.c3, p.a2)
    g = q[:, 2] + psi + 0.5 * np.pi
    r = p.a1 + p.c2 * np.sin(q[:, 1]) + k * np.sin(q[:, 1] + g)
    cfx = 4 * (r < 0) + 2 * (np.sin(g) < 0) + (q[:, 4] < 0)
    return np.column_stack([quadrant, cfx]).astype(int)
