"""The virtual operator hand holding each gimbal handle of the SimMaster.

The hand pulls the handle toward a commanded hand target with a spring-damper (force at the control point,
torque on the handle: the master model's Cartesian hand actuators toward the hand mocap), and the fingers drive
the trigger and rotation joints with joint spring-dampers. The cable forces are felt as the reaction:
`felt_force` = −(force the hand applies to the handle), N. The target comes from a hand-target source
(`sample(t) -> (x8, v8)`, cdpr_gym.teleop.targets).
"""

from __future__ import annotations

import mujoco
import numpy as np

from cdpr_gym.core.kinematics import euler_from_rotation
from cdpr_gym.master.sim.device import SimMaster

__all__ = ["hand_target_at", "HoldTarget", "VirtualHand"]


def hand_target_at(master: SimMaster, side: str) -> np.ndarray:
    """The hand target (8,) that matches where the handle and finger joints are now."""
    pos, R = master.handle_pose(side)
    q = master.true_gimbal(side)
    return np.concatenate([pos, euler_from_rotation(R), q[3:5]])


class HoldTarget:
    """A fixed hand target (8,)."""

    def __init__(self, target: np.ndarray) -> None:
        self.target = np.asarray(target, dtype=float).copy()

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return self.target, np.zeros(8)


class VirtualHand:
    """The virtual hand on one side's handle of a SimMaster: spring-dampers from the handle to the hand target.

    kp N/m, kd N·s/m: hand translational stiffness/damping; kr N·m/rad, dr N·m·s/rad: wrist; finger_kp
    N·m/rad, finger_kd N·m·s/rad: trigger and rotation joints. source: a target source (default: hold the
    handle where it is). The springs are the master model's hand actuators (MuJoCo integrates their damping
    implicitly; the gains go into the model at construction); a pre-step hook moves the hand (mocap) to the
    target and feeds its velocity forward, so the damping acts on the velocity error. `force`/`torque`: what the
    hand applied in the last step (N, N·m, world).
    """

    def __init__(
        self,
        master: SimMaster,
        side: str,
        source=None,
        kp: float = 300.0,
        kd: float = 20.0,
        kr: float = 0.3,
        dr: float = 0.006,
        finger_kp: float = 0.05,
        finger_kd: float = 1e-3,
    ) -> None:
        self.master, self.side = master, side
        self.kp, self.kd, self.kr, self.dr = kp, kd, kr, dr
        self.finger_kp, self.finger_kd = finger_kp, finger_kd
        self.source = source if source is not None else HoldTarget(hand_target_at(master, side))
        h = master.hand(side)
        self._mocap = h.mocap
        self._acts = h.hand_actuators
        self._ctrl = np.zeros(8)
        self._quat = np.empty(4)
        self._mat = np.empty(9)
        self.target = self.source.sample(master.time)[0].copy()
        self._hold(np.array([kp] * 3 + [kr] * 3 + [finger_kp] * 2), np.array([kd] * 3 + [dr] * 3 + [finger_kd] * 2))
        master.pre_step.append(self.apply)

    def _hold(self, stiffness: np.ndarray, damping: np.ndarray) -> None:
        bias = self.master.model.actuator_biasprm[self._acts]
        bias[:, 1], bias[:, 2] = -stiffness, -damping
        self.master.model.actuator_biasprm[self._acts] = bias

    def _world(self, local: np.ndarray) -> np.ndarray:
        """A hand-frame vector (3,) in world axes (the hand frame is the mocap's, i.e. the target's)."""
        mujoco.mju_quat2Mat(self._mat, self.master.data.mocap_quat[self._mocap])
        return self._mat.reshape(3, 3) @ local

    @property
    def force(self) -> np.ndarray:
        """Force the hand applied to the handle in the last step, N, world."""
        return self._world(self.master.data.actuator_force[self._acts][0:3])

    @property
    def torque(self) -> np.ndarray:
        """Torque the hand applied to the handle in the last step, N·m, world."""
        return self._world(self.master.data.actuator_force[self._acts][3:6])

    @property
    def felt_force(self) -> np.ndarray:
        """Force the handle pushes on the hand, N (the haptic feedback the operator feels)."""
        return -self.force

    def detach(self) -> None:
        """Stop applying hand forces (the operator lets go)."""
        if self.apply in self.master.pre_step:
            self.master.pre_step.remove(self.apply)
        self._hold(np.zeros(8), np.zeros(8))
        self.master.data.ctrl[self._acts] = 0.0

    def apply(self, master: SimMaster) -> None:
        """Move the hand to the current target (a SimMaster pre-step hook): mocap pose, and the feed-forward
        terms ctrl = d·v_target (hand frame) and, on the finger joints, k·x + d·v."""
        d = master.data
        x, v = self.source.sample(d.time)
        self.target = x
        quat, mat, ctrl = self._quat, self._mat, self._ctrl
        mujoco.mju_euler2Quat(quat, x[3:6], "xyz")  # R = Rx·Ry·Rz, as kinematics.rotation_xyz
        mujoco.mju_quat2Mat(mat, quat)
        d.mocap_pos[self._mocap] = x[:3]
        d.mocap_quat[self._mocap] = quat
        ctrl[0:3] = self.kd * (v[:3] @ mat.reshape(3, 3))  # Rᵀ·v: the target velocity in the hand frame
        ctrl[6:8] = self.finger_kp * x[6:8] + self.finger_kd * v[6:8]
        d.ctrl[self._acts] = ctrl
