"""A standard follower's two arms in the task scene: what the follower env needs of them (joint state, grippers,
tcp sites, which geoms are whose, the pads) and the step from the 16-D action to actuator targets through the
mink IK (cdpr_gym.follower.ik).

Action per arm: [x, y, z, roll, pitch, yaw, gripper, 8th] as the seed's, the tcp site's pose (the project's
gripper-site convention: identity points straight down), gripper 0 = closed .. 1 = open, the 8th value the
model's `redundancy` ('elbow': the 7-DoF arm's null-space elbow; 'unused': nothing, named so in the action).
The arms' joint targets live in MjData.ctrl (the IK starts there each step), so a restored sim state restores
the controller.
"""

from __future__ import annotations

import mujoco
import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.follower.ik import BimanualIK, IKResult
from cdpr_gym.follower.models import MODELS, ArmModel

__all__ = ["FOLLOWERS", "StandardArms"]

#: every follower the env takes: the seed's own arms and the standard models
FOLLOWERS = ("seed", *MODELS)
HOME_ITERATIONS = 60  # IK steps that bring the arms from their posture to the home pose at reset


class StandardArms:
    """Both arms of a standard model in a composed scene (cdpr_gym.follower.compose.compose_scene)."""

    def __init__(self, model: mujoco.MjModel, arm: ArmModel, control_dt: float):
        self.arm = arm
        self.ik = BimanualIK(arm, control_dt)
        m = model
        n = len(arm.joints)
        self.n = n
        jid = [[m.joint(f"{s}/{j}").id for j in arm.joints] for s in SIDES]
        self.qadr = np.array([[m.jnt_qposadr[j] for j in row] for row in jid])
        self.dofadr = np.array([[m.jnt_dofadr[j] for j in row] for row in jid])
        self.lower = m.jnt_range[np.array(jid), 0].copy()
        self.upper = m.jnt_range[np.array(jid), 1].copy()

        def actuator_of(joint: str) -> int:
            j = m.joint(joint).id
            for a in range(m.nu):
                if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a, 0] == j:
                    return a
            raise ValueError(f"follower: {arm.name!r} has no actuator on joint {joint!r}")

        self.act_arm = np.array([[actuator_of(f"{s}/{j}") for j in arm.joints] for s in SIDES])
        self.act_grip = np.array([[actuator_of(f"{s}/{g[0]}") for g in arm.grip] for s in SIDES])
        self.grip_qadr = np.array([[m.jnt_qposadr[m.joint(f"{s}/{g[0]}").id] for g in arm.grip] for s in SIDES])
        self.grip_closed = np.array([g[1] for g in arm.grip])
        self.grip_open = np.array([g[2] for g in arm.grip])
        self.sites = [m.site(f"{s}/tcp").id for s in SIDES]
        self.redundancy = arm.redundancy
        self._home_q: np.ndarray | None = None

    # ----------------------------------------------------------------- what the env reads
    def side_of_body(self, model: mujoco.MjModel) -> np.ndarray:
        """Per body: 0 left arm, 1 right arm, -1 neither."""
        out = np.full(model.nbody, -1)
        for b in range(model.nbody):
            for k, s in enumerate(SIDES):
                if model.body(b).name.startswith(f"{s}/"):
                    out[b] = k
        return out

    def pad_geoms(self, model: mujoco.MjModel) -> dict[int, tuple[int, str]]:
        """geom id → (arm, 'a' | 'b') for every collision geom of each finger's bodies."""
        pads = {}
        for k, s in enumerate(SIDES):
            for finger, bodies in zip(("a", "b"), self.arm.pads, strict=True):
                ids = {model.body(f"{s}/{b}").id for b in bodies}
                for g in range(model.ngeom):
                    if model.geom_bodyid[g] in ids and (model.geom_contype[g] or model.geom_conaffinity[g]):
                        pads[g] = (k, finger)
        return pads

    def gripper_opening(self, data: mujoco.MjData) -> np.ndarray:
        """Per arm the gripper's opening 0 = closed .. 1 = open, from its first actuated joint."""
        q = data.qpos[self.grip_qadr[:, 0]]
        return (q - self.grip_closed[0]) / (self.grip_open[0] - self.grip_closed[0])

    def joint_names(self) -> list[str]:
        """Agent-state names of the arms' joints and grippers (left then right)."""
        return [f"{s}_{n}" for s in SIDES for n in (*self.arm.joints, "gripper")]

    # ----------------------------------------------------------------- control
    def home_joints(self, home: np.ndarray) -> np.ndarray:
        """Joint angles (2, n) rad at the 16-D home action (IK from the posture; computed once)."""
        if self._home_q is None:
            q = np.concatenate([self.arm.posture, self.arm.posture])
            for _ in range(HOME_ITERATIONS):
                q = self.ik.solve(q, home).q.ravel()
            self._home_q = q.reshape(2, self.n)
        return self._home_q.copy()

    def set_joints(self, data: mujoco.MjData, q: np.ndarray, gripper: float) -> None:
        """Place both arms at joint angles (2, n) at rest, with matching actuator targets."""
        for k in range(2):
            data.qpos[self.qadr[k]] = q[k]
            data.qvel[self.dofadr[k]] = 0.0
            data.ctrl[self.act_arm[k]] = q[k]
            grip = self.grip_closed + gripper * (self.grip_open - self.grip_closed)
            data.qpos[self.grip_qadr[k]] = grip
            data.ctrl[self.act_grip[k]] = grip

    def command(self, data: mujoco.MjData, action: np.ndarray) -> IKResult:
        """Write the arms' joint and gripper targets for the 16-D action into data.ctrl; the IK's step result."""
        q0 = data.ctrl[self.act_arm.ravel()]
        res = self.ik.solve(q0, action)
        for k in range(2):
            data.ctrl[self.act_arm[k]] = res.q[k]
            g = min(max(float(action[8 * k + 6]), 0.0), 1.0)
            data.ctrl[self.act_grip[k]] = self.grip_closed + g * (self.grip_open - self.grip_closed)
        return res
