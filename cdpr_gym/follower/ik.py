"""Differential IK of a standard follower's two arms with mink: one QP per control step for both arms at once.

Each hand's 6-D pose target (the tcp site) is a mink FrameTask; a light PostureTask keeps the arms near their home
posture in the null space (on a 7-DoF arm its elbow entry is the action's 8th value: cdpr_gym.follower.models
`redundancy`); the limits are the joint ranges (ConfigurationLimit), joint speeds (VelocityLimit) and a minimum
distance between the two arms' distal links (CollisionAvoidanceLimit). The QP runs on the IK model of
cdpr_gym.follower.compose (the arms alone), from the joint targets of the last step (kept in MjData.ctrl by the
caller, so a restored sim state restores the IK too).

Speed: each hand's target is approached at most MAX_TCP_SPEED (a far jump of the target is a 1 m/s move).

Reach: a target that would put the arm's wrist (the tcp pose's wrist point) farther from its shoulder than upper
arm and forearm reach is moved by the wrist's overshoot (the nearest position the arm reaches in that
orientation); that arm counts as halted, like a hand at the master's virtual wall, and `reach_offset` (m, reached
minus asked) tells the master which way to push the operator's hand back (cdpr_gym.teleop.runner).
"""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.core.kinematics import rotation_xyz
from cdpr_gym.follower.compose import compose_ik_model
from cdpr_gym.follower.models import ArmModel

__all__ = ["BimanualIK", "IKResult", "ArmCollisionLimit"]

MAX_JOINT_SPEED = 3.0  # rad/s, every arm joint (below each model's rated speed at the wrist, as the seed's 2.5)
MAX_TCP_SPEED = 1.0  # m/s: a hand target farther than this per step is approached at this speed (the experts move
# at <= 0.35 m/s, the sim operator's hand at <= 0.6 m/s; a far jump of the target is no jump of the arm)
POSITION_COST = 1.0  # FrameTask position cost; the orientation's is the model's (0.3 as the seed's DLS weighs it)
ELBOW_COST = 0.3  # the redundant joint's posture cost on a 7-DoF arm (the action's 8th value sets its target)
ELBOW_GAIN = 4.0  # rad of elbow target per unit of the action's 8th value (±0.15 → ±0.6 rad)
ARM_CLEARANCE = 0.03  # minimum distance (m) between the two arms' distal geoms
COLLISION_DETECTION = 0.12  # distance (m) below which a geom pair enters the QP
REACH_MARGIN = 0.95  # fraction of the stretched-out reach a target may lie at
CREEP = 0.001  # m per IK step the linearised arm distance must gain beyond its bound (see ArmCollisionLimit)
HALT_ERROR = 0.01  # IK position error (m) after the step above which an arm counts as halted


class ArmCollisionLimit(mink.CollisionAvoidanceLimit):
    """mink's collision avoidance with its bound in the QP's own unit. mink 1.3's solve_ik solves for the
    displacement Δq = v·dt (G Δq ≤ h), and its velocity and configuration limits give h as displacements, but
    CollisionAvoidanceLimit gives gain·(d − d_min)/dt, a velocity: 1/dt too loose (at dt = 10 ms the arms closed
    2.4 cm in one step where 0.7 cm was allowed, and met). Scaled by dt here: per step the distance above d_min
    shrinks by at most the gain's fraction, less CREEP: the linearised distance misses the closest points'
    sliding (without it two grippers pushed together crept ~1 mm per step through d_min)."""

    def compute_qp_inequalities(self, configuration, dt):
        c = super().compute_qp_inequalities(configuration, dt)
        return mink.Constraint(G=c.G, h=c.h * dt - CREEP)  # inf rows (pairs out of range) stay inf


@dataclass(frozen=True)
class IKResult:
    """One step: joint targets (2, n) rad, position error after the step (2,) m, halted (2,), reach_offset (2, 3)
    m (the clamped target minus the asked one; zeros when in reach)."""

    q: np.ndarray
    error: np.ndarray
    halted: np.ndarray
    reach_offset: np.ndarray


class BimanualIK:
    """mink differential IK of `model`'s two arms (q = left joints ‖ right joints) stepped every `dt` s."""

    def __init__(self, model: ArmModel, dt: float, iterations: int = 1):
        self.arm = model
        self.dt = float(dt)
        self.iterations = int(iterations)
        self.model = compose_ik_model(model)
        m = self.model
        self.n = len(model.joints)
        self.configuration = mink.Configuration(m)
        self.sites = [m.site(f"{s}/tcp").id for s in SIDES]
        self.tasks = [mink.FrameTask(f"{s}/tcp", "site", position_cost=POSITION_COST,
                                     orientation_cost=model.orientation_cost, lm_damping=1e-3) for s in SIDES]
        self.posture_q = np.concatenate([model.posture, model.posture])
        cost = np.full(m.nv, model.posture_cost)  # the null-space pull toward the home posture
        self.elbow = None
        if model.redundancy == "elbow":
            self.elbow = np.array([2, self.n + 2])  # the 7-DoF arm's third joint: the elbow's swivel
            cost[self.elbow] = ELBOW_COST
        self.posture = mink.PostureTask(m, cost=cost)
        joints = [f"{s}/{j}" for s in SIDES for j in model.joints]
        left = [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith("left/")]
        right = [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith("right/")]
        self.limits = [
            mink.ConfigurationLimit(m),
            mink.VelocityLimit(m, {j: MAX_JOINT_SPEED for j in joints}),
            ArmCollisionLimit(m, geom_pairs=[(left, right)], minimum_distance_from_collisions=ARM_CLEARANCE,
                              collision_detection_distance=COLLISION_DETECTION),
        ]
        self.lower, self.upper = m.jnt_range[:, 0].copy(), m.jnt_range[:, 1].copy()
        self.shoulders, self.reach, self.wrist = self._reach_spheres()

    def _reach_spheres(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per arm the shoulder joint's anchor (m, world), the wrist's reach radius (m: shoulder → elbow → wrist
        stretched out, times REACH_MARGIN) and the wrist joint's anchor in the tcp frame (m)."""
        m = self.model
        d = mujoco.MjData(m)
        d.qpos[:] = self.posture_q
        mujoco.mj_kinematics(m, d)
        centres, radii, wrists = [], [], []
        for k, s in enumerate(SIDES):
            pts = [d.xanchor[m.joint(f"{s}/{j}").id] for j in self.arm.reach]
            centres.append(pts[0].copy())
            radii.append(REACH_MARGIN * sum(np.linalg.norm(b - a) for a, b in zip(pts, pts[1:], strict=False)))
            tcp_rot = d.site_xmat[self.sites[k]].reshape(3, 3)
            wrists.append(tcp_rot.T @ (pts[-1] - d.site_xpos[self.sites[k]]))
        return np.array(centres), np.array(radii), np.array(wrists)

    def clamp(self, pos: np.ndarray, k: int, rot: np.ndarray | None = None) -> np.ndarray:
        """The nearest tcp position to `pos` (m) that arm k reaches with the tcp at orientation `rot` (3×3;
        default pointing down): the wrist, where that tcp pose puts it, moved onto the shoulder's reach sphere."""
        rot = np.eye(3) if rot is None else rot
        wrist = pos + rot @ self.wrist[k]
        r = wrist - self.shoulders[k]
        dist = float(np.linalg.norm(r))
        if dist <= self.reach[k]:
            return pos
        return pos + r * (self.reach[k] / dist - 1.0)

    def solve(self, q0: np.ndarray, targets: np.ndarray) -> IKResult:
        """Joint targets from the last ones `q0` (2n,) rad for the 16-D action `targets` (per arm x, y, z, roll,
        pitch, yaw, gripper, 8th value)."""
        cfg = self.configuration
        q = np.clip(np.asarray(q0, dtype=float), self.lower, self.upper)
        cfg.update(q)
        goals, offsets = [], np.zeros((2, 3))
        max_step = MAX_TCP_SPEED * self.dt
        for k in range(2):
            g = targets[8 * k : 8 * k + 8]
            asked = np.asarray(g[:3], dtype=float)
            rot = rotation_xyz(g[3:6])
            pos = self.clamp(asked, k, rot)
            offsets[k] = pos - asked
            goals.append(pos)
            here = cfg.data.site_xpos[self.sites[k]]
            step = pos - here
            dist = float(np.linalg.norm(step))
            toward = pos if dist <= max_step else here + step * (max_step / dist)
            self.tasks[k].set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rot), toward))
        posture = self.posture_q.copy()
        if self.elbow is not None:
            posture[self.elbow] += ELBOW_GAIN * np.array([targets[7], targets[15]])
        self.posture.set_target(np.clip(posture, self.lower, self.upper))
        tasks = [*self.tasks, self.posture]
        stuck = False
        for _ in range(self.iterations):
            try:
                v = mink.solve_ik(cfg, tasks, self.dt / self.iterations, solver="daqp", damping=1e-4,
                                  limits=self.limits)
            except mink.NoSolutionFound:  # no motion satisfies every limit: hold where the arms are
                stuck = True
                break
            cfg.integrate_inplace(v, self.dt / self.iterations)
        data = cfg.data
        error = np.array([np.linalg.norm(goals[k] - data.site_xpos[self.sites[k]]) for k in range(2)])
        halted = (np.linalg.norm(offsets, axis=1) > 1e-6) | (error > HALT_ERROR) | stuck
        return IKResult(cfg.q.copy().reshape(2, self.n), error, halted, offsets)
