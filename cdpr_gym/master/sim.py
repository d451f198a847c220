"""SimMaster: the dual CDPR master simulated in MuJoCo, behind the MasterDevice protocol.

Per hand: an aluminium frame, 8 spatial tendons (cables) from frame anchor sites to platform sites, each pulled
by a tension-only winch actuator (ctrl = cable tension, N, in [0, f_max]); a free platform carrying a gimbal
(roll, pitch, yaw hinges about the control point = platform origin, then trigger and rotation joints) with
current-mode (backdrivable) or position-mode motors. Spool encoders quantise the cable length change at
`encoder_counts` per spool revolution. Physics at 1 kHz. Units SI, angles rad, MuJoCo quaternions w,x,y,z.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco
import numpy as np

from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.kinematics import cable_lengths, euler_from_rotation, rotation_xyz
from cdpr_gym.master.device import GIMBAL_JOINTS, PEDAL_BUTTONS, HandCommand, HandReading

__all__ = ["SimMaster", "GimbalSpec", "SIDES", "HAND_AXES", "GIMBAL_MASS", "build_mjcf"]

SIDES = ("left", "right")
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


def _mat_to_quat(R: np.ndarray) -> np.ndarray:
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
        raise ValueError(f"{g.name}.mass: {g.mass} kg must exceed the gimbal's {GIMBAL_MASS} kg")
    com = "0 0 0"
    plat_com = _f(g.com * g.mass / m_plat)
    half = np.abs(g.attachments).max(axis=0)
    i_plat = m_plat / 3 * float((half**2).sum())
    quat = _f(_mat_to_quat(rotation_xyz(g.home_pose[3:6])))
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
        # The operator's hand (master.operator.Operator): a spring-damper per axis from the handle's control point
        # to the hand mocap (Cartesian: position and rotation in the hand frame) and on the two finger joints.
        # force = ctrl − k·length − d·velocity; inert (k = d = ctrl = 0) until an Operator holds the handle.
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


class _Hand:
    """Index bookkeeping for one hand inside the shared model."""

    def __init__(self, model: mujoco.MjModel, side: str, m: int) -> None:
        name = mujoco.mj_name2id
        self.platform = name(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_platform")
        self.handle = name(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_handle")
        self.mocap = model.body_mocapid[name(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_hand")]
        free = name(model, mujoco.mjtObj.mjOBJ_JOINT, f"{side}_platform_free")
        self.free_qpos = model.jnt_qposadr[free]
        self.free_dof = model.jnt_dofadr[free]
        self.tendons = np.array([name(model, mujoco.mjtObj.mjOBJ_TENDON, f"{side}_cable{i}") for i in range(m)])
        self.winches = np.array([name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{side}_winch{i}") for i in range(m)])
        joints = [name(model, mujoco.mjtObj.mjOBJ_JOINT, f"{side}_{j}") for j in GIMBAL_JOINTS]
        self.gimbal_qpos = model.jnt_qposadr[joints]
        self.gimbal_dof = model.jnt_dofadr[joints]
        self.motors = np.array([name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{side}_{j}_motor") for j in GIMBAL_JOINTS])
        self.hand_actuators = np.array([name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{side}_hand_{a}")
                                        for a in HAND_AXES])


class SimMaster:
    """The simulated dual CDPR master (MasterDevice). Both hands in one MuJoCo model, physics at `timestep` s.

    geometries: (left, right) CdprGeometry the controller uses (nominal); default CdprGeometry.default(side).
    anchor_error: m, each true anchor coordinate differs from the nominal one by U(−e, e) (calibration error).
    encoder_noise: std of additive spool-encoder noise, counts. buttons: per-hand button sources with
    `poll(t) -> dict` (cdpr_gym.master.inputs), default all released. cable_damping N·s/m, cable_friction N
    (Coulomb) and spool_armature kg: the geared winch's residual viscous and dry friction and reflected rotor
    inertia per cable. seed: for anchor error and noise.
    Hooks in `pre_step` (callables(master)) run at the start of every `step()` call, i.e. once per control
    period (the operator model uses one).
    """

    def __init__(
        self,
        geometries: tuple[CdprGeometry, CdprGeometry] | None = None,
        anchor_error: float = 0.0,
        encoder_noise: float = 0.0,
        buttons: tuple | None = None,
        gimbal: GimbalSpec | None = None,
        cable_damping: float = 0.3,
        spool_armature: float = 0.02,
        cable_friction: float = 0.3,
        timestep: float = 1e-3,
        seed: int | None = None,
    ) -> None:
        if geometries is None:
            geometries = (CdprGeometry.default("left"), CdprGeometry.default("right"))
        if len(geometries) != 2:
            raise ValueError(f"geometries: expected (left, right), got {len(geometries)} items")
        self.geometry = dict(zip(SIDES, geometries, strict=False))
        self.gimbal_spec = gimbal or GimbalSpec()
        self._gimbal_range = np.array(self.gimbal_spec.ranges, dtype=float).T  # (2, 5) rad: lower, upper
        self.anchor_error = float(anchor_error)
        self.encoder_noise = float(encoder_noise)
        self._rng = np.random.default_rng(seed)
        self.true_anchors = {
            s: g.anchors + self._rng.uniform(-self.anchor_error, self.anchor_error, g.anchors.shape)
            for s, g in self.geometry.items()
        }
        #: the geometry the physics really has (true anchors); the controller sees `geometry`.
        self.true_geometry = {s: g.replace(anchors=self.true_anchors[s]) for s, g in self.geometry.items()}
        self.xml = build_mjcf(self.geometry, self.true_anchors, self.gimbal_spec, cable_damping, spool_armature,
                              cable_friction, timestep)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._hands = {s: _Hand(self.model, s, g.m) for s, g in self.geometry.items()}
        hands = [self._hands[s] for s in SIDES]
        m_left = self.geometry["left"].m
        self._cuts = {"left": slice(0, m_left), "right": slice(m_left, m_left + self.geometry["right"].m)}
        self._tendons = np.concatenate([h.tendons for h in hands])  # both hands' encoders, read in one pass
        self._gimbal_qpos = np.concatenate([h.gimbal_qpos for h in hands])
        self._m_per_count = np.concatenate([np.full(self.geometry[s].m, self.geometry[s].encoder_resolution)
                                            for s in SIDES])
        self._counts_per_m = 1.0 / self._m_per_count
        self.buttons = dict(zip(SIDES, buttons, strict=False)) if buttons is not None else {s: None for s in SIDES}
        self.pre_step: list[Callable[[SimMaster], None]] = []
        self._gimbal_mode = {s: "current" for s in SIDES}
        self.reset()

    # --------------------------------------------------------------- state
    @property
    def time(self) -> float:
        """Simulation time, s."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics step, s."""
        return float(self.model.opt.timestep)

    def reset(self, gimbal: dict[str, np.ndarray] | None = None) -> None:
        """Platforms at home at rest, gimbal joints at `gimbal[side]` (5,) rad (default 0), cables at f_min,
        encoders zeroed here (the calibration pose)."""
        mujoco.mj_resetData(self.model, self.data)
        for s, h in self._hands.items():
            g = self.geometry[s]
            self.data.qpos[h.free_qpos : h.free_qpos + 3] = g.home_pose[:3]
            self.data.qpos[h.free_qpos + 3 : h.free_qpos + 7] = _mat_to_quat(rotation_xyz(g.home_pose[3:6]))
            if gimbal is not None and s in gimbal:
                self.data.qpos[h.gimbal_qpos] = gimbal[s]
            self.data.ctrl[h.winches] = g.f_min
            self.data.mocap_pos[h.mocap] = g.home_pose[:3]
            self.set_gimbal_mode(s, "current")
        mujoco.mj_forward(self.model, self.data)
        self._l_cal_both = self.data.ten_length[self._tendons].copy()
        #: nominal cable lengths at the calibration pose (what a home calibration gives the core as l0), m.
        self.l0 = {s: cable_lengths(g, g.home_pose) for s, g in self.geometry.items()}

    # -------------------------------------------------------------- device
    def _encoders(self) -> tuple[np.ndarray, np.ndarray]:
        """Both hands' multi-turn spool counts since calibration (2m,) int, with optional noise, and gimbal readings
        (10,) rad quantised at the gimbal encoders' counts per rev; left then right, in one pass."""
        counts = (self.data.ten_length[self._tendons] - self._l_cal_both) * self._counts_per_m
        if self.encoder_noise > 0:
            counts = counts + self._rng.normal(0.0, self.encoder_noise, counts.shape)
        res = 2 * np.pi / self.gimbal_spec.encoder_counts
        return np.rint(counts).astype(np.int64), np.rint(self.data.qpos[self._gimbal_qpos] / res) * res

    def read(self) -> tuple[HandReading, HandReading]:
        """(left, right) readings at the current sim time."""
        t = self.time
        counts, gimbal = self._encoders()
        delta_l = counts * self._m_per_count
        out = []
        for k, s in enumerate(SIDES):
            src = self.buttons[s]
            state = dict.fromkeys(PEDAL_BUTTONS, False)
            if src is not None:
                state.update(src.poll(t))
            cut = self._cuts[s]
            out.append(HandReading(t, delta_l[cut], counts[cut], gimbal[5 * k : 5 * k + 5], state))
        return out[0], out[1]

    def set_gimbal_mode(self, side: str, mode: str) -> None:
        """'current' (ctrl = motor current, A) or 'position' (ctrl = joint goal, rad, PD kp/kv)."""
        if mode not in ("current", "position"):
            raise ValueError(f"gimbal_mode: expected 'current' or 'position', got {mode!r}")
        sp, ids = self.gimbal_spec, self._hands[side].motors
        self.model.actuator_gainprm[ids, 0] = sp.torque_constant if mode == "current" else sp.kp
        self.model.actuator_biasprm[ids, :3] = 0.0 if mode == "current" else (0.0, -sp.kp, -sp.kv)
        self.model.actuator_biastype[ids] = (
            mujoco.mjtBias.mjBIAS_NONE if mode == "current" else mujoco.mjtBias.mjBIAS_AFFINE
        )
        self._gimbal_mode[side] = mode

    def write(self, left: HandCommand, right: HandCommand) -> None:
        """Cable tensions (N, clipped to [f_min, f_max]) and gimbal commands for both hands."""
        for s, cmd in zip(SIDES, (left, right), strict=False):
            g, h = self.geometry[s], self._hands[s]
            f = np.asarray(cmd.tensions, dtype=float)
            if f.shape != (g.m,):
                raise ValueError(f"{s}.tensions: expected shape ({g.m},), got {f.shape}")
            self.data.ctrl[h.winches] = np.minimum(np.fmax(f, g.f_min), g.f_max)  # fmax: NaN, −inf → f_min
            if cmd.gimbal_mode != self._gimbal_mode[s]:
                self.set_gimbal_mode(s, cmd.gimbal_mode)
            if cmd.gimbal_mode == "position":
                goal = np.zeros(5) if cmd.gimbal_goal is None else np.asarray(cmd.gimbal_goal, dtype=float)
                lo, hi = self._gimbal_range
                self.data.ctrl[h.motors] = np.clip(goal, lo, hi)
            else:
                if cmd.gimbal_current is None:
                    self.data.ctrl[h.motors] = 0.0
                else:
                    lim = self.gimbal_spec.current_limit
                    cur = np.asarray(cmd.gimbal_current, dtype=float)
                    clipped = np.minimum(np.maximum(cur, -lim), lim)
                    self.data.ctrl[h.motors] = np.where(cur == cur, clipped, 0.0)  # NaN → 0 A

    def close(self) -> None:
        """Safe state: cables at f_min, gimbal motors off."""
        for s, h in self._hands.items():
            self.data.ctrl[h.winches] = self.geometry[s].f_min
            self.set_gimbal_mode(s, "current")
            self.data.ctrl[h.motors] = 0.0

    # ------------------------------------------------------------- physics
    def step(self, n: int = 1) -> None:
        """Advance the physics n steps (a control period); `pre_step` hooks run once before them, and the inputs
        they set (the operator's hand target) hold over the n steps."""
        m, d = self.model, self.data
        if n > 0:
            for hook in self.pre_step:
                hook(self)
            mujoco.mj_step(m, d, n)
        # keep derived quantities (tendon lengths, body poses) consistent with the new state
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        mujoco.mj_comVel(m, d)

    def render(self, camera: str = "overview", width: int = 640, height: int = 480) -> np.ndarray:
        """RGB image (height, width, 3) uint8 of the master from a named camera (headless with MUJOCO_GL=egl)."""
        if getattr(self, "_renderer", None) is None or self._renderer.width != width or self._renderer.height != height:
            self._renderer = mujoco.Renderer(self.model, height, width)
        self._renderer.update_scene(self.data, camera=camera)
        return self._renderer.render()

    # --------------------------------------------------------------- truth
    def true_pose(self, side: str) -> np.ndarray:
        """The platform's true pose [x, y, z, rx, ry, rz] (m, rad, XYZ Euler) in the world frame."""
        h = self._hands[side]
        R = self.data.xmat[h.platform].reshape(3, 3)
        return np.concatenate([self.data.xpos[h.platform], euler_from_rotation(R)])

    def true_gimbal(self, side: str) -> np.ndarray:
        """True gimbal joint angles (5,) rad."""
        return self.data.qpos[self._hands[side].gimbal_qpos].copy()

    def true_lengths(self, side: str) -> np.ndarray:
        """True cable lengths (m,) m."""
        return self.data.ten_length[self._hands[side].tendons].copy()

    def cable_tensions(self, side: str) -> np.ndarray:
        """Tensions the winches apply now (m,) N (≥ 0 by construction)."""
        return self.data.actuator_force[self._hands[side].winches].copy()

    def handle_pose(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """Handle (gimbal control point) world position (3,) m and rotation matrix (3, 3)."""
        h = self._hands[side]
        return self.data.xpos[h.handle].copy(), self.data.xmat[h.handle].reshape(3, 3).copy()

    def hand(self, side: str) -> _Hand:
        """Model indices of one hand (bodies, dofs, tendons, actuators)."""
        return self._hands[side]
