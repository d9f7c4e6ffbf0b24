"""Forward kinematics against the URDF (yourdfpy, PyBullet); the analytic IK's properties."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy
from hypothesis import given, settings
from hypothesis import strategies as st

from twin.errors import InputError
from twin.robot import opw
from twin.robot.robots import get_robot, robot_names

ROBOT_NAMES = robot_names()
ROBOTS = {name: get_robot(name) for name in ROBOT_NAMES}


def random_q(robot, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(robot.lower, robot.upper, (n, 6))


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_forward_matches_yourdfpy(name):
    robot = ROBOTS[name]
    urdf = yourdfpy.URDF.load(str(robot.urdf_path), load_meshes=False)
    assert urdf.actuated_joint_names == [f"joint_{i}" for i in range(1, 7)]
    q = random_q(robot, 200, seed=1)
    T = opw.forward(robot, q)
    for qi, Ti in zip(q, T, strict=True):
        urdf.update_cfg(qi)
        np.testing.assert_allclose(urdf.get_transform("tool0", "base_link"), Ti, atol=1e-9)
        np.testing.assert_allclose(urdf.get_transform("laser", "base_link"),
                                   Ti @ robot.flange_T_laser, atol=1e-9)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_forward_matches_pybullet(name):
    import pybullet as pb

    robot = ROBOTS[name]
    client = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(robot.urdf_path), useFixedBase=True, physicsClientId=client)
        links = [pb.getJointInfo(body, i, physicsClientId=client)[12].decode()
                 for i in range(pb.getNumJoints(body, physicsClientId=client))]
        tool0, laser = links.index("tool0"), links.index("laser")
        q = random_q(robot, 100, seed=2)
        T = opw.forward(robot, q)
        for qi, Ti in zip(q, T, strict=True):
            for j in range(6):
                pb.resetJointState(body, j, qi[j], physicsClientId=client)
            for link, want in ((tool0, Ti), (laser, Ti @ robot.flange_T_laser)):
                state = pb.getLinkState(body, link, computeForwardKinematics=True,
                                        physicsClientId=client)
                # PyBullet's wheels compute in single precision (0.433 m comes back as
                # 0.43299999833): 1e-6 m is its floor, not our kinematics'.
                np.testing.assert_allclose(state[4], want[:3, 3], atol=1e-6)
                R = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                np.testing.assert_allclose(R, want[:3, :3], atol=1e-6)
    finally:
        pb.disconnect(client)


def test_zero_pose_is_the_published_geometry():
    T = opw.forward(ROBOTS["irb1200-7-70"], np.zeros((1, 6)))[0]
    np.testing.assert_allclose(T[:3, 3], [0.351 + 0.082, 0.0, 0.3991 + 0.350 + 0.042],
                               atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)  # tool0 z along base x


def _regular(robot, q: np.ndarray) -> bool:
    """Away from the wrist, elbow and shoulder singularities, where q is not unique."""
    p = robot.opw
    q = opw.to_solver(robot, q)
    g = q[2] + np.arctan2(p.a2, p.c3) + 0.5 * np.pi
    centre, _ = opw._arm(robot, q[None])
    return (abs(np.sin(q[4])) > 1e-3 and abs(np.sin(g)) > 1e-3
            and np.hypot(*centre[0, :2]) > 1e-3)


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(ROBOT_NAMES), u=st.lists(st.floats(0.0, 1.0), min_size=6,
                                                   max_size=6))
def test_inverse_reproduces_reachable_poses(name, u):
    robot = ROBOTS[name]
    q = robot.lower + np.array(u) * (robot.upper - robot.lower)
    pose = opw.forward(robot, q[None])
    sols = opw.inverse(robot, pose)[0]
    found = sols[np.all(np.isfinite(sols), axis=1)]
    assert len(found) >= 1
    assert np.all(found >= robot.lower) and np.all(found <= robot.upper)
    back = opw.forward(robot, found)
    np.testing.assert_allclose(back[:, :3, 3], np.broadcast_to(pose[0, :3, 3], (len(found), 3)),
                               atol=1e-9)
    np.testing.assert_allclose(back[:, :3, :3], np.broadcast_to(pose[0, :3, :3],
                                                                (len(found), 3, 3)), atol=1e-9)
    if _regular(robot, q):
        diff = np.abs(opw._wrap(found - q)).max(axis=1)
        assert diff.min() < 1e-6, "the configuration the pose came from is not among the solutions"


@settings(max_examples=100, deadline=None)
@given(name=st.sampled_from(ROBOT_NAMES), u=st.lists(st.floats(0.0, 1.0), min_size=6,
                                                   max_size=6))
def test_branch_index_is_abb_cfx(name, u):
    robot = ROBOTS[name]
    q = robot.lower + np.array(u) * (robot.upper - robot.lower)
    sols = opw.inverse(robot, opw.forward(robot, q[None]), within_limits=False)[0]
    ok = np.all(np.isfinite(sols), axis=1) & (np.abs(sols[:, 4]) > 1e-6)
    np.testing.assert_array_equal(opw.confdata(robot, sols[ok])[:, 3], np.flatnonzero(ok))


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_one_branch_is_that_branch_of_all_and_q1_is_the_shoulders(name):
    robot = ROBOTS[name]
    poses = opw.forward(robot, random_q(robot, 300, seed=4))
    poses[:20, :3, 3] *= 3.0  # out of reach
    every = opw.inverse(robot, poses, within_limits=False)
    for branch in range(opw.N_BRANCHES):
        one = opw.inverse(robot, poses, within_limits=False, branch=branch)
        assert np.isnan(np.delete(one, branch, axis=1)).all()
        np.testing.assert_array_equal(one[:, branch], every[:, branch])
    q1 = opw.shoulder_q1(robot, poses)  # joint 1 of branches 0-3 (front) and 4-7 (back)
    for shoulder in (0, 1):
        branches = every[:, 4 * shoulder:4 * shoulder + 4, 0]
        exists = np.isfinite(branches)
        np.testing.assert_array_equal(np.broadcast_to(q1[:, shoulder:shoulder + 1],
                                                      branches.shape)[exists], branches[exists])


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_out_of_reach_returns_no_solution(name):
    robot = ROBOTS[name]
    poses = opw.forward(robot, random_q(robot, 20, seed=3))
    poses[:, :3, 3] *= 3.0  # every wrist centre now well beyond reach + 0.4 m shoulder height
    poses[:, 2, 3] += 2.0
    sols = opw.inverse(robot, poses, within_limits=False)
    assert np.all(np.isnan(sols))


def test_solutions_use_the_in_limit_turn_closest_to_zero():
    robot = ROBOTS["irb1200-7-70"]
    q = np.array([0.2, 0.3, -3.3, 0.5, 0.7, 4.0])  # joint 3 beyond -pi, joint 6 beyond +pi
    sols = opw.inverse(robot, opw.forward(robot, q[None]))[0]
    expected = q.copy()
    expected[5] -= 2 * np.pi  # -2.28 is the representative closest to 0
    diffs = np.abs(sols - expected).max(axis=1)
    assert np.nanmin(diffs) < 1e-9  # joint 3 stays at -3.3: +2.98 would break its limit


def test_laser_to_tool0_inverts_the_tool():
    robot = ROBOTS["irb1200-7-70"]
    T = opw.forward(robot, random_q(robot, 5, seed=4))
    np.testing.assert_allclose(opw.laser_to_tool0(robot, opw.tool0_to_laser(robot, T)), T,
                               atol=1e-12)


def test_confdata_of_known_configurations():
    robot = ROBOTS["irb1200-7-70"]
    d = np.radians
    q = np.array([
        [0, 0, 0, 0, d(30), 0],                  # home-like, everything in front: cfx 0
        [d(100), 0, 0, d(-100), d(-30), d(200)],  # quadrants 1, -2, 2; q5 < 0: cfx 1
        [d(-10), d(60), d(-150), d(45), d(30), d(-45)],  # forearm folded back
        [0, d(-80), 0, 0, d(30), 0],             # lower arm leaning back: behind axis 1
    ])
    np.testing.assert_array_equal(opw.confdata(robot, q), [
        [0, 0, 0, 0], [1, -2, 2, 1], [-1, 0, -1, 2], [0, 0, 0, 4]])


def test_unknown_robot_is_an_input_error():
    with pytest.raises(InputError, match="irb1200-7-70"):
        get_robot("irb6700")


def test_dynamics_follow_the_ramp_times():
    robot = get_robot("irb1200-7-70").with_dynamics(0.5, 0.2)
    np.testing.assert_allclose(robot.max_acceleration, robot.max_velocity / 0.5)
    np.testing.assert_allclose(robot.max_jerk, robot.max_velocity / 0.5 / 0.2)
    assert "0.5 s" in robot.limit_sources["acceleration"]
    assert robot.reach == pytest.approx(0.350 + np.hypot(0.351, 0.042))
