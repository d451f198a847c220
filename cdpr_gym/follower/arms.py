"""Task-space control of the follower: damped-least-squares differential IK per arm and the pan-tilt head aim.

The controller keeps no state of its own: the last joint targets live in `MjData.ctrl`, so a restored
MuJoCo state (qpos, qvel, ctrl, ...) restores the controller too.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy.linalg import lapack

from cdpr_gym.core.kinematics import rotation_xyz
from cdpr_gym.follower.rotations import rotation_error

_posv = lapack.get_lapack_funcs("posv", dtype=np.float64)

ARM_JOINTS = ("j1", "j2", "j3", "j4", "j5", "j6")
FINGER_OPEN = 0.04  # finger joint travel (m) at gripper command 1 (each finger)


def _move_toward(current: float, target: float, max_step: float) -> float:
    """`current` moved toward `target` by at most `max_step`."""
    return current + min(max(target - current, -max_step), max_step)


class ArmController:
    """DLS differential IK for one 8-DoF arm: rail carriage set directly, 6R arm solved for the 6-D pose.

    `command_arms([...])` maps each arm's 8-D target [x, y, z, roll, pitch, yaw, gripper, rail] (m, rad, 0..1, m)
    to joint position targets written into `data.ctrl`, respecting joint limits and joint-speed limits.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        side: str,
        control_dt: float,
        max_joint_speed: float = 2.5,
        max_rail_speed: float = 0.5,
        damping: float = 0.02,
        rot_weight: float = 0.3,
        iterations: int = 3,
    ):
        self.model = model
        self.side = side
        p = f"{side}_"
        jid = [model.joint(p + j).id for j in ARM_JOINTS]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jid])
        self.dofadr = np.array([model.jnt_dofadr[j] for j in jid])
        self.lower = model.jnt_range[jid, 0].copy()
        self.upper = model.jnt_range[jid, 1].copy()
        rail = model.joint(p + "rail").id
        self.rail_qadr = int(model.jnt_qposadr[rail])
        self.rail_range = model.jnt_range[rail].copy()
        self.finger_qadr = np.array([model.jnt_qposadr[model.joint(p + f).id] for f in ("finger_a", "finger_b")])
        self.act_arm = np.array([model.actuator(p + j).id for j in ARM_JOINTS])
        self.act_rail = model.actuator(p + "rail").id
        self.act_fingers = np.array([model.actuator(p + f).id for f in ("finger_a", "finger_b")])
        self.site = model.site(p + "gripper").id
        self.control_dt = control_dt
        self.max_joint_step = max_joint_speed * control_dt
        self.max_rail_step = max_rail_speed * control_dt
        self.rot_weight = rot_weight
        self.iterations = iterations
        self.posture = np.clip(np.array([0.0, 0.3, 0.9, 0.0, 0.4, 0.0]), self.lower, self.upper)
        self._damp = np.eye(6) * damping**2
        self._eye = np.eye(6)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    def pose_error(self, scratch: mujoco.MjData, pos: np.ndarray, mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position error (m) and rotation-vector error (rad) of the gripper site in `scratch` vs a target."""
        cur_p = scratch.site_xpos[self.site]
        cur_r = scratch.site_xmat[self.site].reshape(3, 3)
        return pos - cur_p, rotation_error(mat, cur_r)

    def set_kinematics(self, scratch: mujoco.MjData, q: np.ndarray, rail: float) -> None:
        """Write this arm's joint angles (rad) and rail (m) into `scratch.qpos` (kinematics computed by the caller)."""
        scratch.qpos[self.rail_qadr] = rail
        scratch.qpos[self.qadr] = q

    def dls_step(
        self, scratch: mujoco.MjData, q: np.ndarray, pos: np.ndarray, mat: np.ndarray
    ) -> tuple[np.ndarray, float, bool]:
        """One DLS step from the kinematics in `scratch` (computed at `q`, incl. mj_comPos): the new joint angles
        (rad, within limits), the position error (m) before the step, and whether the pose was already reached."""
        ep, er = self.pose_error(scratch, pos, mat)
        err_norm = math.sqrt(float(ep @ ep))
        if err_norm < 2e-4 and float(er @ er) < 4e-6:  # |er| < 2e-3 rad
            return q, err_norm, True
        mujoco.mj_jacSite(self.model, scratch, self._jacp, self._jacr, self.site)
        jac = np.vstack([self._jacp[:, self.dofadr], self.rot_weight * self._jacr[:, self.dofadr]])
        err = np.concatenate([ep, self.rot_weight * er])
        _, sol, info = _posv(jac @ jac.T + self._damp, np.column_stack([err, jac]))  # SPD: Cholesky solve
        if info != 0:
            return q, err_norm, False
        dq = jac.T @ sol[:, 0]
        null = self._eye - jac.T @ sol[:, 1:]
        dq += null @ (0.05 * (self.posture - q))
        q_new = q + np.minimum(np.maximum(dq, -0.3), 0.3)
        return np.minimum(np.maximum(q_new, self.lower), self.upper), err_norm, False

    def solve(
        self, scratch: mujoco.MjData, q: np.ndarray, rail: float, pos: np.ndarray, mat: np.ndarray, iterations: int
    ) -> tuple[np.ndarray, float]:
        """Joint angles (rad) after up to `iterations` DLS steps from `q` toward the pose; and the remaining
        position error (m). Uses `scratch` (an MjData of the same model) for kinematics only."""
        qs, errs = _dls_solve([self], scratch, [q], [rail], [pos], [mat], iterations)
        return qs[0], float(errs[0])

    def rail_command(self, data: mujoco.MjData, target: float) -> float:
        """Next rail target (m): toward `target` within travel, rate-limited."""
        rail = min(max(float(target), self.rail_range[0]), self.rail_range[1])
        return _move_toward(float(data.ctrl[self.act_rail]), rail, self.max_rail_step)

    def apply(self, data: mujoco.MjData, q0: np.ndarray, q: np.ndarray, rail: float, gripper: float) -> None:
        """Write the rail, joint (rate-limited from `q0`) and finger targets into `data.ctrl`."""
        data.ctrl[self.act_rail] = rail
        data.ctrl[self.act_arm] = q0 + np.clip(q - q0, -self.max_joint_step, self.max_joint_step)
        data.ctrl[self.act_fingers] = FINGER_OPEN * min(max(float(gripper), 0.0), 1.0)

    def joint_state(self, data: mujoco.MjData) -> np.ndarray:
        """Arm state, 8-D: [rail (m), j1..j6 (rad), gripper opening 0 = closed .. 1 = open]."""
        grip = float(np.mean(data.qpos[self.finger_qadr])) / FINGER_OPEN
        return np.concatenate([[data.qpos[self.rail_qadr]], data.qpos[self.qadr], [grip]])

    def set_joints(self, data: mujoco.MjData, rail: float, q: np.ndarray, gripper: float) -> None:
        """Place the arm at a joint configuration at rest, with matching actuator targets."""
        data.qpos[self.rail_qadr] = rail
        data.qpos[self.qadr] = q
        data.qpos[self.finger_qadr] = FINGER_OPEN * gripper
        data.ctrl[self.act_rail] = rail
        data.ctrl[self.act_arm] = q
        data.ctrl[self.act_fingers] = FINGER_OPEN * gripper


def _dls_solve(
    arms: list[ArmController], scratch: mujoco.MjData, qs: list, rails: list, positions: list, mats: list,
    iterations: int,
) -> tuple[list, np.ndarray]:
    """Up to `iterations` DLS steps for each arm from its joint angles `qs` (rad) toward its gripper pose, all
    arms sharing one kinematics pass of `scratch` per step; (joint angles, position errors (m) before the last
    step). An arm stops once its pose is reached."""
    model = arms[0].model
    errs = np.full(len(arms), np.inf)
    active = list(range(len(arms)))
    for _ in range(iterations):
        for k in active:
            arms[k].set_kinematics(scratch, qs[k], rails[k])
        mujoco.mj_kinematics(model, scratch)
        mujoco.mj_comPos(model, scratch)
        still = []
        for k in active:
            qs[k], errs[k], done = arms[k].dls_step(scratch, qs[k], positions[k], mats[k])
            if not done:
                still.append(k)
        active = still
        if not active:
            break
    return qs, errs


def command_arms(
    arms: list[ArmController], data: mujoco.MjData, scratch: mujoco.MjData, targets: np.ndarray
) -> np.ndarray:
    """Write joint targets for each arm's 8-D target (`targets` = arm 0's 8 ‖ arm 1's 8 ...) into `data.ctrl`,
    all arms sharing one kinematics pass per DLS iteration; returns each arm's IK position error (m)."""
    goals = [targets[8 * k : 8 * k + 8] for k in range(len(arms))]
    rails = [arm.rail_command(data, g[7]) for arm, g in zip(arms, goals, strict=True)]
    q0 = [data.ctrl[arm.act_arm].copy() for arm in arms]
    mats = [rotation_xyz(g[3:6]) for g in goals]
    qs, errs = _dls_solve(arms, scratch, list(q0), rails, [g[:3] for g in goals], mats,
                          max(arm.iterations for arm in arms))
    for k, arm in enumerate(arms):
        arm.apply(data, q0[k], qs[k], rails[k], goals[k][6])
    return errs


class HeadController:
    """Pan-tilt head: aims the `head` camera at a world point (rate-limited), or holds commanded angles (rad)."""

    def __init__(self, model: mujoco.MjModel, control_dt: float, max_speed: float = 1.5):
        self.model = model
        self.act_pan = model.actuator("head_pan").id
        self.act_tilt = model.actuator("head_tilt").id
        self.qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in ("head_pan", "head_tilt")])
        self.pan_range = model.actuator_ctrlrange[self.act_pan].copy()
        self.tilt_range = model.actuator_ctrlrange[self.act_tilt].copy()
        scratch = mujoco.MjData(model)
        mujoco.mj_kinematics(model, scratch)
        self.origin = scratch.xpos[model.body("head_tilt").id].copy()
        self.max_step = max_speed * control_dt

    def aim_angles(self, point: np.ndarray) -> tuple[float, float]:
        """Pan and tilt (rad) that point the camera at a world point (m); tilt > 0 looks down."""
        d = np.asarray(point) - self.origin
        pan = float(np.arctan2(d[1], d[0]))
        tilt = float(np.arctan2(-d[2], np.hypot(d[0], d[1])))
        return pan, tilt

    def command(self, data: mujoco.MjData, pan: float, tilt: float) -> None:
        """Move the pan/tilt targets toward the given angles (rad), rate-limited and clipped to range."""
        pan = float(np.clip(pan, *self.pan_range))
        tilt = float(np.clip(tilt, *self.tilt_range))
        data.ctrl[self.act_pan] = _move_toward(float(data.ctrl[self.act_pan]), pan, self.max_step)
        data.ctrl[self.act_tilt] = _move_toward(float(data.ctrl[self.act_tilt]), tilt, self.max_step)

    def set_angles(self, data: mujoco.MjData, pan: float, tilt: float) -> None:
        """Place the head at given angles at rest, with matching actuator targets."""
        pan = float(np.clip(pan, *self.pan_range))
        tilt = float(np.clip(tilt, *self.tilt_range))
        data.qpos[self.qadr] = (pan, tilt)
        data.ctrl[self.act_pan] = pan
        data.ctrl[self.act_tilt] = tilt

    def joint_state(self, data: mujoco.MjData) -> np.ndarray:
        """Head state [pan, tilt] (rad)."""
        return data.qpos[self.qadr].copy()
