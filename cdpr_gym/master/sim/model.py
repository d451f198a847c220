"""The simulated master's MuJoCo model: MJCF text of both hands' CDPRs, gimbals and operator-hand actuators.

Per hand: an aluminium frame (anchor sites), 8 spatial tendons (cables) from the anchors to the platform's
attachment sites, each pulled by a tension-only winch actuator (ctrl = cable tension, N, in [0, f_max]); a free
platform carrying a balanced 5-joint gimbal (roll, pitch, yaw about the control point, then trigger and rotation)
with motors; the operator's hand as spring-damper actuators to a mocap body. `SimMaster` (cdpr_gym.master.sim)
compiles and runs it. Units SI, angles rad, MuJoCo quaternions w,x,y,z.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.kinematics import rotation_xyz
from cdpr_gym.errors import ConfigError
from cdpr_gym.master.device import GIMBAL_JOINTS

__all__ = ["GimbalSpec", "HAND_AXES", "GIMBAL_MASS", "build_mjcf", "mat_to_quat"]

#: The operator hand's actuated axes per side: handle position and rotation (hand frame), then the finger joints.
HAND_AXES = ("x", "y", "z", "rx", "ry", "rz", "trigger", "rotation")
GIMBAL_MASS = 0.328  # kg, the paper's gimbal (included in geometry.mass)
# Share of the gimbal mass per body: roll ring, pitch ring, yaw ring + handle, trigger lever, rotation knob.
_GIMBAL_SHARE = (0.25, 0.25, 0.35, 0.05, 0.10)


@dataclasses.dataclass(frozen=True)
class GimbalSpec:
    """Gimbal joints and motors. Ranges (5, 2) rad in GIMBAL_JOINTS order; motor torque_constant N·m/A,
    current_limit A, torque limit = their product; position-mode gains kp N·m/rad, kv N·m·s/rad;
    damping N·m·s/rad and armature kg·m² per joint; encoder counts per revolution."""

    ranges: tuple = ((-1.4, 1.4), (-1.4, 1.4), (-2.6, 2.6), (0.0, 0.6), (-3.0, 3.0))
    torque_constant: float = 0.1
    current_limit: float = 1.0
    kp: float = 0.3
    kv: float = 0.01
    damping: float = 2e-3
    armature: float = 2e-5
    encoder_counts: int = 4096


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (4,) w, x, y, z of a rotation matrix (3, 3)."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q


def _f(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.ravel(v))


def _frame_xml(side: str, anchors: np.ndarray) -> list[str]:
    """Aluminium frame: the 12 edges of the anchors' bounding box as thin capsules, plus anchor sites."""
    lo, hi = anchors.min(axis=0) - 0.01, anchors.max(axis=0) + 0.01
    xs, ys, zs = (lo[0], hi[0]), (lo[1], hi[1]), (lo[2], hi[2])
    corners = [(x, y, z) for x in xs for y in ys for z in zs]
    out = []
    k = 0
    for i, a in enumerate(corners):
        for b in corners[i + 1 :]:
            if sum(abs(p - q) > 1e-9 for p, q in zip(a, b, strict=False)) == 1:  # box edge: differs in one coordinate
                out.append(
                    f'<geom name="{side}_frame{k}" type="capsule" size="0.01" fromto="{_f(a)} {_f(b)}" '
                    f'material="alu" contype="0" conaffinity="0" group="1"/>'
                )
                k += 1
    for i, a in enumerate(anchors):
        out.append(f'<site name="{side}_anchor{i}" pos="{_f(a)}" size="0.008" rgba="0.9 0.6 0.1 1"/>')
    return out


def _platform_xml(side: str, g: CdprGeometry, spec: GimbalSpec, hand_pos: np.ndarray) -> list[str]:
    """Free platform at home with attachment sites and the 5-joint gimbal. The gimbal is balanced (each link's
    COM at the control point, so the handle has no gravity torque in any orientation) and the platform body
    carries the COM offset, so the total mass and COM equal geometry.mass and geometry.com at every gimbal
    angle (what the core's gravity compensation assumes)."""
    m_plat = g.mass - GIMBAL_MASS
    if m_plat <= 0:
        raise ConfigError(f"{g.name}.mass: {g.mass} kg must exceed the gimbal's {GIMBAL_MASS} kg")
    com = "0 0 0"
    plat_com = _f(g.com * g.mass / m_plat)
    half = np.abs(g.attachments).max(axis=0)
    i_plat = m_plat / 3 * float((half**2).sum())
    quat = _f(mat_to_quat(rotation_xyz(g.home_pose[3:6])))
    ms = [GIMBAL_MASS * s for s in _GIMBAL_SHARE]
    r = spec.ranges
    jnt = f'damping="{spec.damping:.6g}" armature="{spec.armature:.6g}" limited="true"'

    def inertial(m: float, rad: float) -> str:
        i = max(0.5 * m * rad * rad, 1e-7)
        return f'<inertial pos="{com}" mass="{m:.6g}" diaginertia="{i:.6g} {i:.6g} {i:.6g}"/>'

    out = [
        f'<body name="{side}_platform" pos="{_f(g.home_pose[:3])}" quat="{quat}">',
        f'<freejoint name="{side}_platform_free"/>',
        f'<inertial pos="{plat_com}" mass="{m_plat:.6g}" diaginertia="{_f(i_plat * np.ones(3))}"/>',
        f'<geom type="box" size="{_f(half * 0.9)}" rgba="0.3 0.3 0.35 0.25" contype="0" conaffinity="0" mass="0"/>',
        f'<site name="{side}_control_point" size="0.006" rgba="1 0 0 1"/>',
    ]
    for i, b in enumerate(g.attachments):
        out.append(f'<site name="{side}_attach{i}" pos="{_f(b)}" size="0.005" rgba="0.9 0.6 0.1 1"/>')
    out += [
        f'<body name="{side}_roll_link">{inertial(ms[0], 0.04)}',
        f'<joint name="{side}_roll" type="hinge" axis="1 0 0" range="{r[0][0]} {r[0][1]}" {jnt}/>',
        '<geom type="cylinder" size="0.035 0.004" euler="0 1.5708 0" rgba="0.75 0.75 0.8 1" '
        'contype="0" conaffinity="0" mass="0"/>',
        f'<body name="{side}_pitch_link">{inertial(ms[1], 0.03)}',
        f'<joint name="{side}_pitch" type="hinge" axis="0 1 0" range="{r[1][0]} {r[1][1]}" {jnt}/>',
        '<geom type="cylinder" size="0.028 0.004" euler="1.5708 0 0" rgba="0.75 0.75 0.8 1" '
        'contype="0" conaffinity="0" mass="0"/>',
        f'<body name="{side}_handle">{inertial(ms[2], 0.03)}',
        f'<joint name="{side}_yaw" type="hinge" axis="0 0 1" range="{r[2][0]} {r[2][1]}" {jnt}/>',
        '<geom type="capsule" size="0.012 0.035" pos="0 0 -0.0" rgba="0.15 0.15 0.15 1" '
        'contype="0" conaffinity="0" mass="0"/>',
        f'<site name="{side}_grip" size="0.004"/>',
        f'<body name="{side}_trigger_link">{inertial(ms[3], 0.01)}',
        f'<joint name="{side}_trigger" type="hinge" axis="0 1 0" range="{r[3][0]} {r[3][1]}" {jnt}/>',
        '<geom type="box" size="0.004 0.006 0.015" pos="0.02 0 -0.002" rgba="0.8 0.1 0.1 1" '
        'contype="0" conaffinity="0" mass="0"/>',
        "</body>",
        f'<body name="{side}_rotation_link">{inertial(ms[4], 0.015)}',
        f'<joint name="{side}_rotation" type="hinge" axis="0 0 1" range="{r[4][0]} {r[4][1]}" {jnt}/>',
        '<geom type="cylinder" size="0.015 0.006" pos="0 0 0.04" rgba="0.1 0.4 0.8 1" contype="0" conaffinity="0" '
        'mass="0"/>',
        "</body>",
        "</body></body></body></body>",
        f'<body name="{side}_hand" mocap="true" pos="{_f(hand_pos)}">'
        '<geom type="sphere" size="0.02" rgba="0.95 0.75 0.6 0.5" contype="0" conaffinity="0"/>'
        f'<site name="{side}_hand_ref" size="0.002"/></body>',
    ]
    return out


def build_mjcf(
    geometries: dict[str, CdprGeometry],
    true_anchors: dict[str, np.ndarray],
    spec: GimbalSpec,
    cable_damping: float,
    spool_armature: float,
    cable_friction: float,
    timestep: float,
) -> str:
    """MJCF text of the dual master (both hands in one model)."""
    world, tendons, actuators = [], [], []
    for side, g in geometries.items():
        world += _frame_xml(side, true_anchors[side])
        world += _platform_xml(side, g, spec, g.home_pose[:3])
        for i in range(g.m):
            tendons.append(
                f'<spatial name="{side}_cable{i}" width="0.0012" rgba="0.95 0.95 0.9 1" '
                f'damping="{cable_damping:.6g}" armature="{spool_armature:.6g}" frictionloss="{cable_friction:.6g}">'
                f'<site site="{side}_anchor{i}"/><site site="{side}_attach{i}"/></spatial>'
            )
            # gear -1: a positive ctrl (tension, N) shortens the cable, i.e. the winch can only pull.
            actuators.append(
                f'<general name="{side}_winch{i}" tendon="{side}_cable{i}" gear="-1" ctrllimited="true" '
                f'ctrlrange="0 {g.f_max:.6g}" forcelimited="true" forcerange="0 {g.f_max:.6g}"/>'
            )
        tau = spec.torque_constant * spec.current_limit
        for j in GIMBAL_JOINTS:
            actuators.append(
                f'<general name="{side}_{j}_motor" joint="{side}_{j}" ctrllimited="false" '
                f'gainprm="{spec.torque_constant:.6g}" forcelimited="true" forcerange="{-tau:.6g} {tau:.6g}"/>'
            )
        # The operator's hand (cdpr_gym.master.sim.hand.VirtualHand): a spring-damper per axis from the handle's
        # control point
        # to the hand mocap (Cartesian: position and rotation in the hand frame) and on the two finger joints.
        # force = ctrl − k·length − d·velocity; inert (k = d = ctrl = 0) until a VirtualHand holds the handle.
        for name, gear in zip(HAND_AXES[:6], np.eye(6), strict=True):
            actuators.append(
                f'<general name="{side}_hand_{name}" site="{side}_grip" refsite="{side}_hand_ref" gear="{_f(gear)}" '
                'ctrllimited="false" biastype="affine" biasprm="0 0 0"/>'
            )
        for j in HAND_AXES[6:]:
            actuators.append(f'<general name="{side}_hand_{j}" joint="{side}_{j}" ctrllimited="false" '
                             'biastype="affine" biasprm="0 0 0"/>')
    return "\n".join(
        [
            '<mujoco model="dual_cdpr_master">',
            '<compiler angle="radian" autolimits="true"/>',
            f'<option timestep="{timestep:.6g}" gravity="0 0 -9.81" integrator="implicitfast">',
            '<flag contact="disable"/></option>',
            '<visual><global offwidth="1280" offheight="960"/></visual>',
            '<asset><material name="alu" rgba="0.72 0.74 0.78 1" specular="0.6" shininess="0.6"/>'
            '<texture name="grid" type="2d" builtin="checker" rgb1=".2 .22 .25" rgb2=".25 .27 .3" width="256" '
            'height="256"/><material name="floor" texture="grid" texrepeat="8 8"/></asset>',
            "<worldbody>",
            '<light pos="0 -1.5 2.5" dir="0 0.5 -1" diffuse="0.8 0.8 0.8"/>',
            '<geom name="floor" type="plane" size="2 2 0.01" pos="0 0 -0.02" material="floor" contype="0" '
            'conaffinity="0"/>',
            '<camera name="overview" pos="0 -2.2 1.3" xyaxes="1 0 0 0 0.45 0.9"/>',
            *world,
            "</worldbody>",
            "<tendon>",
            *tendons,
            "</tendon>",
            "<actuator>",
            *actuators,
            "</actuator>",
            "</mujoco>",
        ]
    )
