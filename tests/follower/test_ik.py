"""The standard followers' mink IK: the reach clamp is the nearest reachable point, the two arms keep their
clearance when both are sent to one point, joint and speed limits hold."""

import mujoco
import numpy as np
import pytest

from cdpr_gym.follower.ik import ARM_CLEARANCE, MAX_JOINT_SPEED, BimanualIK
from cdpr_gym.follower.models import MODELS

DT = 0.02


def home_action(ik):
    return np.concatenate([[*ik.arm.home[:2], ik.arm.home[2], 0, 0, 0, 1, 0],
                           [ik.arm.home[0], -ik.arm.home[1], ik.arm.home[2], 0, 0, 0, 1, 0]])


def test_the_reach_clamp_is_the_nearest_point_of_the_reach_sphere():
    ik = BimanualIK(MODELS["ur5e"], DT)
    inside = ik.shoulders[0] - ik.wrist[0] + np.array([0.1, 0.0, 0.1])  # the wrist 14 cm from the shoulder
    np.testing.assert_array_equal(ik.clamp(inside, 0), inside)
    far = ik.shoulders[0] - ik.wrist[0] + np.array([3.0, 0.0, 4.0])
    got = ik.clamp(far, 0)
    wrist = got + ik.wrist[0] - ik.shoulders[0]  # pointing down, the wrist sits at tcp + wrist offset
    assert np.linalg.norm(wrist) == pytest.approx(ik.reach[0])
    np.testing.assert_allclose(wrist / ik.reach[0], [0.6, 0.0, 0.8])


@pytest.mark.parametrize("follower", ["aloha", "panda"])
def test_both_arms_sent_to_one_point_keep_their_clearance_within_joint_and_speed_limits(follower):
    ik = BimanualIK(MODELS[follower], DT)
    q = np.concatenate([ik.arm.posture, ik.arm.posture])
    for _ in range(40):
        q = ik.solve(q, home_action(ik)).q.ravel()
    meet = home_action(ik)
    meet[[0, 1, 2]] = meet[[8, 9, 10]] = (0.05, 0.0, 0.15)  # the same point for both hands, between the arms
    m, d = ik.model, mujoco.MjData(ik.model)
    left = [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith("left/")]
    right = [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith("right/")]
    closest = np.inf
    for _ in range(60):
        res = ik.solve(q, meet)
        new = res.q.ravel()
        assert np.all(np.abs(new - q) <= MAX_JOINT_SPEED * DT + 1e-6)
        assert np.all(new >= ik.lower - 1e-6) and np.all(new <= ik.upper + 1e-6)
        q = new
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        closest = min(closest, min(mujoco.mj_geomDistance(m, d, a, b, 0.5, None) for a in left for b in right))
    assert closest > 0.5 * ARM_CLEARANCE  # mink's limit keeps them apart (a margin for its linearisation)
    tcp = [d.site_xpos[s] for s in ik.sites]
    assert np.linalg.norm(tcp[0] - tcp[1]) > 0.02  # neither hand got to the shared point
