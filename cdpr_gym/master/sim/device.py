"""SimMaster: the dual CDPR master simulated in MuJoCo, behind the MasterDevice protocol (a SimulatedDevice).

The runtime: compiles the model of cdpr_gym.master.sim.model, reads the spool encoders (quantised cable length
changes at `encoder_counts` per spool revolution) and gimbal encoders, writes cable tensions and gimbal motor
commands, steps the physics at 1 kHz, and exposes the true poses for tests. Units SI, angles rad, MuJoCo
quaternions w,x,y,z.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable

import mujoco
import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.core.errors_model import ErrorModel, pulley_path_lengths, spool_angles, unstretched_lengths
from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.kinematics import cable_lengths, euler_from_rotation, rotation_xyz
from cdpr_gym.core.statics import check_home_statics
from cdpr_gym.errors import ValidationError
from cdpr_gym.master.device import GIMBAL_JOINTS, PEDAL_BUTTONS, HandCommand, HandReading
from cdpr_gym.master.sim.model import HAND_AXES, GimbalSpec, build_mjcf, mat_to_quat

__all__ = ["SimMaster", "cycle_substeps"]


def cycle_substeps(loop_rate: float, timestep: float = 1e-3) -> int:
    """Physics steps per core cycle for a core loop rate (Hz) at the physics `timestep` (s); the rate must divide
    the physics rate (1 kHz: 1000, 500, 250, 200, 100, … Hz), so the sim stays in exact lockstep."""
    n = 1.0 / (loop_rate * timestep) if math.isfinite(loop_rate) and loop_rate > 0 else math.nan
    if not (n >= 1.0 - 1e-9 and abs(n - round(n)) < 1e-6):
        raise ValidationError(f"loop rate: must divide the physics rate {1.0 / timestep:g} Hz (e.g. 500, 200, 100), "
                              f"got {loop_rate} Hz")
    return round(n)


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
        self.attach_sites = np.array([name(model, mujoco.mjtObj.mjOBJ_SITE, f"{side}_attach{i}") for i in range(m)])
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
    errors: the real device's error sources (cdpr_gym.core.errors_model.ErrorModel, e.g. ErrorModel.paper()): true
    anchors, spool radii and winding, cable stretch, outlet pulleys in what the encoders read, the tracker's noise
    in `tracked_position`; the physics keeps straight cables between the true outlets (the pulley moves the exit
    point by under its radius). anchor_error is its shorthand (give one of the two).
    encoder_noise: std of additive spool-encoder noise, counts. buttons: per-hand button sources with
    `poll(t) -> dict` (cdpr_gym.inputs), default all released. cable_damping N·s/m, cable_friction N
    (Coulomb) and spool_armature kg: the geared winch's residual viscous and dry friction and reflected rotor
    inertia per cable. seed: for anchor error and noise.
    loop_latency: s from the encoder reading to the applied cable tension (a real master's bus, driver and
    motor delay): the tensions a `write()` gives take effect that many physics steps later (rounded to the
    timestep), through a deterministic delay line, so the sim stays exact and reproducible.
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
        loop_latency: float = 0.0,
        errors: ErrorModel | None = None,
    ) -> None:
        if not (math.isfinite(loop_latency) and loop_latency >= 0):
            raise ValidationError(f"loop latency: must be a finite number of seconds >= 0, got {loop_latency}")
        #: reading → applied tension delay, physics steps
        self.latency_steps = round(loop_latency / timestep)
        if geometries is None:
            geometries = (CdprGeometry.default("left"), CdprGeometry.default("right"))
        if len(geometries) != 2:
            raise ValueError(f"geometries: expected (left, right), got {len(geometries)} items")
        self.geometry = {side: check_home_statics(g) for side, g in zip(SIDES, geometries, strict=False)}
        self.gimbal_spec = gimbal or GimbalSpec()
        self._gimbal_range = np.array(self.gimbal_spec.ranges, dtype=float).T  # (2, 5) rad: lower, upper
        if errors is not None and anchor_error:
            raise ValueError("SimMaster: give anchor_error or errors (ErrorModel.anchor_error), not both")
        self.errors = errors if errors is not None else ErrorModel(anchor_error=float(anchor_error))
        self.anchor_error = self.errors.anchor_error
        self.encoder_noise = float(encoder_noise)
        self._rng = np.random.default_rng(seed)
        #: each hand's drawn device (true anchors, spool radii, pulley feed directions)
        self.device_errors = {s: self.errors.draw(g, self._rng) for s, g in self.geometry.items()}
        self.true_anchors = {s: d.anchors for s, d in self.device_errors.items()}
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
        self._steps = 0  # physics steps since reset (the delay line's clock)
        self._pending: collections.deque = collections.deque()  # (due step, winch ids, tensions)
        for s, h in self._hands.items():
            g = self.geometry[s]
            self.data.qpos[h.free_qpos : h.free_qpos + 3] = g.home_pose[:3]
            self.data.qpos[h.free_qpos + 3 : h.free_qpos + 7] = mat_to_quat(rotation_xyz(g.home_pose[3:6]))
            if gimbal is not None and s in gimbal:
                self.data.qpos[h.gimbal_qpos] = gimbal[s]
            self.data.ctrl[h.winches] = g.f_min
            self.data.mocap_pos[h.mocap] = g.home_pose[:3]
            self.set_gimbal_mode(s, "current")
        mujoco.mj_forward(self.model, self.data)
        self._l_cal_both = self.data.ten_length[self._tendons].copy()
        self._u_cal = {s: self._unstretched(s) for s in SIDES} if self.errors.active else None
        #: nominal cable lengths at the calibration pose (what a home calibration gives the core as l0), m.
        self.l0 = {s: cable_lengths(g, g.home_pose) for s, g in self.geometry.items()}

    # -------------------------------------------------------------- device
    def _unstretched(self, side: str) -> np.ndarray:
        """One hand's unstretched cable lengths (m,) m along the true path (outlet pulleys, stretch under the
        winch tensions): what the spools have paid out, up to a constant."""
        h, dev, g = self._hands[side], self.device_errors[side], self.geometry[side]
        home = g.home_pose[:3] + g.attachments @ rotation_xyz(g.home_pose[3:6]).T
        path = pulley_path_lengths(dev.anchors, dev.feed, self.errors.pulley_radius, home,
                                   self.data.site_xpos[h.attach_sites])
        if not math.isfinite(self.errors.cable_ea):
            return path
        return unstretched_lengths(path, self.data.actuator_force[h.winches], self.errors.cable_ea)

    def _spool_counts(self) -> np.ndarray:
        """Both hands' spool rotations since calibration (2m,) in encoder counts (not rounded), through the error
        model: the true payout turned by each spool's true radius and winding."""
        if self._u_cal is None:
            return (self.data.ten_length[self._tendons] - self._l_cal_both) * self._counts_per_m
        out = []
        for s in SIDES:
            dev, g = self.device_errors[s], self.geometry[s]
            angle = spool_angles(self._unstretched(s) - self._u_cal[s], dev.spool_radii, dev.layer_pitch)
            out.append(angle * (g.encoder_counts / (2 * np.pi)))
        return np.concatenate(out)

    def _encoders(self) -> tuple[np.ndarray, np.ndarray]:
        """Both hands' multi-turn spool counts since calibration (2m,) (whole counts unless the error model turns
        quantisation off), with optional noise, and gimbal readings (10,) rad quantised at the gimbal encoders'
        counts per rev; left then right, in one pass."""
        counts = self._spool_counts()
        if self.encoder_noise > 0:
            counts = counts + self._rng.normal(0.0, self.encoder_noise, counts.shape)
        res = 2 * np.pi / self.gimbal_spec.encoder_counts
        gimbal = np.rint(self.data.qpos[self._gimbal_qpos] / res) * res
        return (np.rint(counts) if self.errors.quantise else counts), gimbal

    def read(self) -> tuple[HandReading, HandReading]:
        """(left, right) readings at the current sim time."""
        t = self.time
        counts, gimbal = self._encoders()
        delta_l = counts * self._m_per_count
        counts = np.rint(counts).astype(np.int64)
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
            f = np.minimum(np.fmax(f, g.f_min), g.f_max)  # fmax: NaN, −inf → f_min
            if self.latency_steps:
                self._pending.append((self._steps + self.latency_steps, h.winches, f))
            else:
                self.data.ctrl[h.winches] = f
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
        self._pending.clear()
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
            end = self._steps + n
            while self._steps < end:  # the delay line: apply each tension write at its due step
                q = self._pending
                while q and q[0][0] <= self._steps:
                    _, ids, f = q.popleft()
                    d.ctrl[ids] = f
                k = min(end, q[0][0]) - self._steps if q else end - self._steps
                mujoco.mj_step(m, d, k)
                self._steps += k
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
    def set_pose(self, side: str, pose: np.ndarray) -> None:
        """Place one hand's platform at pose (6,) [x, y, z, rx, ry, rz] (m, rad, XYZ Euler) at rest (a static
        measurement pose; the operator's hand mocap moves with it)."""
        h = self._hands[side]
        pose = np.asarray(pose, dtype=float)
        self.data.qpos[h.free_qpos : h.free_qpos + 3] = pose[:3]
        self.data.qpos[h.free_qpos + 3 : h.free_qpos + 7] = mat_to_quat(rotation_xyz(pose[3:6]))
        self.data.qvel[h.free_dof : h.free_dof + 6] = 0.0
        self.data.mocap_pos[h.mocap] = pose[:3]
        mujoco.mj_forward(self.model, self.data)

    def tracked_position(self, side: str) -> np.ndarray:
        """The handle's position (3,) m as a motion-capture system measures it: true plus the error model's
        tracker noise (N(0, σ/√3) per axis, σ the 3-D RMS)."""
        pos = self.data.xpos[self._hands[side].handle].copy()
        sigma = self.errors.tracker_noise / math.sqrt(3.0)
        return pos + self._rng.normal(0.0, sigma, 3) if sigma > 0 else pos

    def true_pose(self, side: str) -> np.ndarray:
        """The platform's true pose [x, y, z, rx, ry, rz] (m, rad, XYZ Euler) in the world frame."""
        h = self._hands[side]
        R = self.data.xmat[h.platform].reshape(3, 3)
        return np.concatenate([self.data.xpos[h.platform], euler_from_rotation(R)])

    def tilt(self, side: str) -> float:
        """The platform's rotation angle from the zero orientation, rad (its tilt, any axis)."""
        R = self.data.xmat[self._hands[side].platform]
        return math.acos(min(1.0, max(-1.0, 0.5 * (R[0] + R[4] + R[8] - 1.0))))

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
