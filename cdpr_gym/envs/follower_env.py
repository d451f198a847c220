"""Gymnasium env of the bimanual MuJoCo follower, driven by per-arm 8-D task-space targets.

Action (16, float32) = left 8 ‖ right 8, each [x, y, z, roll, pitch, yaw, gripper, rail]: gripper-site position
in the world frame (m), XYZ Euler angles (rad, R = Rx·Ry·Rz), gripper 0 = closed .. 1 = open, rail carriage
position (m). Out-of-range values are clipped to the action box; wrong shapes and non-finite values raise.

`follower` picks the arms: "seed" (the seed's 8-DoF arms on rails, DLS IK: cdpr_gym.follower.arms) or a standard
model ("aloha", "panda", "ur5e", "so100": cdpr_gym.follower.models, mink IK: cdpr_gym.follower.standard), in the
same task scene (table, objects, head camera). On a standard follower the 8th action value is named after what it
drives: `elbow` (Panda's null-space elbow) or `unused` (the 6-DoF arms, the 5-DoF SO-ARM); the agent state holds
the model's own joints. A target out of an arm's reach moves to the nearest reachable pose and that arm's
`follower_halted` is set (info `reach_offset`: reached minus asked, m), as a master hand at its virtual wall.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from types import MappingProxyType

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from cdpr_gym.config import SIDES
from cdpr_gym.core.kinematics import euler_from_rotation
from cdpr_gym.envs.tasks import TASKS, Task
from cdpr_gym.errors import UnknownNameError, ValidationError
from cdpr_gym.follower.arms import ARM_JOINTS, FINGER_OPEN, ArmController, HeadController, command_arms
from cdpr_gym.follower.compose import mirror
from cdpr_gym.follower.layout import IDENTITY, Layout
from cdpr_gym.follower.models import MODELS
from cdpr_gym.follower.rotations import yaw_to_quat_wxyz
from cdpr_gym.follower.scene import load_scene, xml_hash
from cdpr_gym.timing import StepClock

OBS_TYPES = ("state", "pixels", "pixels_agent_pos")
CAMERAS = ("head", "left_wrist", "right_wrist", "overview")
ACTION_FIELDS = ("x", "y", "z", "roll", "pitch", "yaw", "gripper", "rail")
# per-arm action bounds: reachable position box (m), Euler ranges (rad), gripper 0..1, rail (m)
ARM_ACTION_LOW = np.array([-0.25, -0.65, 0.0, -np.pi, -np.pi / 2, -np.pi, 0.0, -0.15])
ARM_ACTION_HIGH = np.array([0.45, 0.65, 0.6, np.pi, np.pi / 2, np.pi, 1.0, 0.15])
ARM_ACTION_LOW.flags.writeable = ARM_ACTION_HIGH.flags.writeable = False
# home gripper positions (m), pointing down
HOME_POS = MappingProxyType({"left": (0.0, 0.30, 0.22), "right": (0.0, -0.30, 0.22)})
PHYSICS_DT = 0.001  # s
SETTLE_STEPS = 100  # physics steps run at reset so objects come to rest (0.1 s); control steps count from there
HALT_ERROR = 0.01  # IK position error (m) above which an arm counts as halted short of its target


def _has_display() -> bool:
    """Whether an interactive viewer window can open (macOS, or an X11 / Wayland display)."""
    return sys.platform == "darwin" or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_action(action, names: Sequence[str], low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """An action as float64, validated (shape (len(names),), finite; errors name the dimension) and clipped to
    [low, high]."""
    try:
        a = np.asarray(action)
        if a.dtype.kind not in "biuf":  # complex parts, strings, objects are no action
            raise TypeError(f"dtype {a.dtype}")
        a = a.astype(np.float64)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"action: not a real numeric array ({exc})") from None
    if a.shape != (len(names),):
        raise ValidationError(f"action: expected shape ({len(names)},) = {names[0]} .. {names[-1]}, got {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        i = int(bad[0])
        raise ValidationError(f"action[{i}] ({names[i]}): must be finite, got {a[i]}")
    return np.clip(a, low, high)


class FollowerEnv(gym.Env):
    """Bimanual follower env for one task (`pick_place`, `tube_sorting`, `handover` or `pen_uncap`).

    Each step runs whole 1 ms physics steps: control_dt / PHYSICS_DT of them, or, when control_dt is no multiple
    of 1 ms (30 fps), alternately fewer and more (33, 34, 33 ms, ...) so that k steps after reset the sim time
    is exactly round(k · control_dt / PHYSICS_DT) ms past the settled start (`n_substeps`: the next step's count,
    from the sim time, so restored states keep the schedule).

    The head camera auto-tracks the midpoint of the two commanded gripper positions unless `head_tracking` is
    False or `command_head()` holds it. Observation dict keys by `obs_type`: `state` → agent_pos +
    environment_state; `pixels` → pixels; `pixels_agent_pos` → pixels + agent_pos.
    `pixels` is a dict camera name → uint8 (H, W, 3).
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    def __init__(
        self,
        task: str | Task = "pick_place",
        obs_type: str = "pixels_agent_pos",
        render_mode: str | None = None,
        cameras: Sequence[str] = ("head",),
        image_size: tuple[int, int] = (480, 640),
        control_dt: float = 0.02,
        head_tracking: bool = True,
        render_camera: str = "head",
        follower: str = "seed",
    ):
        self.task_def = TASKS[task]() if isinstance(task, str) and task in TASKS else task
        if not isinstance(self.task_def, Task):
            raise UnknownNameError(f"task: unknown task {task!r}; choose from {', '.join(TASKS)}")
        if obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type: {obs_type!r} is not one of {', '.join(OBS_TYPES)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.cameras = tuple(cameras)
        for cam in (*self.cameras, render_camera):
            if cam not in CAMERAS:
                raise UnknownNameError(f"cameras: unknown camera {cam!r}; choose from {', '.join(CAMERAS)}")
        if "pixels" in obs_type and not self.cameras:
            raise ValueError("cameras: obs_type with pixels needs at least one camera")
        if follower != "seed" and follower not in MODELS:
            raise UnknownNameError(f"follower: unknown follower {follower!r}; choose from seed, {', '.join(MODELS)}")
        self.follower = follower
        self.height, self.width = (int(v) for v in image_size)
        if not (16 <= self.height <= 960 and 16 <= self.width <= 1280):
            raise ValueError(f"image_size: (H, W) must lie within 16..960 × 16..1280, got {image_size}")
        try:
            self.clock = StepClock(control_dt, PHYSICS_DT)
        except (TypeError, ValueError):
            raise ValueError(f"control_dt: must be a finite number of s >= the {PHYSICS_DT} s physics step, "
                             f"got {control_dt!r}") from None
        self.obs_type = obs_type
        self.render_mode = render_mode
        self.render_camera = render_camera
        self.control_dt = float(control_dt)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.control_dt)}
        self.head_tracking = head_tracking
        self._head_command = (0.0, 0.0)

        self.standard = None  # the standard follower's arms (cdpr_gym.follower.standard.StandardArms)
        if follower == "seed":
            self.model, self._xml = load_scene(self.task_def.scene)
        else:
            from cdpr_gym.follower.compose import compose_scene

            self.model, self._xml = compose_scene(self.task_def.scene, MODELS[follower])
        self.model.opt.timestep = PHYSICS_DT
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        self.head = HeadController(self.model, self.control_dt)
        self.layout = IDENTITY if follower == "seed" else Layout(MODELS[follower].layout_scale,
                                                                  MODELS[follower].layout_x)
        self.home_pos = HOME_POS if follower == "seed" else MappingProxyType(
            {s: tuple(mirror(MODELS[follower].home, s)) for s in SIDES})
        if follower == "seed":
            self._setup_seed()
        else:
            self._setup_standard()
        # an object is a free body (a free joint named after it) or a part of one, a body on its own joint named
        # after it (a pen's cap on its slide); a part's pose comes from the kinematics of its parent and joint
        m = self.model
        joints = {o: m.joint(o).id for o in self.task_def.objects}
        self._obj_qadr = {o: int(m.jnt_qposadr[j]) for o, j in joints.items()}
        self._obj_dofadr = {o: int(m.jnt_dofadr[j]) for o, j in joints.items()}
        self._obj_body = {o: int(m.jnt_bodyid[j]) for o, j in joints.items()}
        self._parts = frozenset(o for o, j in joints.items() if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE)
        if self.task_def.kind and m.nuserdata < len(joints):
            raise ValueError(f"scene {self.task_def.scene!r}: reports its {self.task_def.kind}s in order, which needs "
                             f"<size nuserdata=\"{len(joints)}\"/> (has {m.nuserdata})")
        self._zone_mocap = {z: self.model.body_mocapid[self.model.body(z).id] for z in self.task_def.zones}

        # agent state: joint readings, then each gripper site's pose in the action's frame and names (a policy
        # compares it with the object poses directly, instead of learning the arm's forward kinematics)
        joints = ([f"{s}_{j}" for s in SIDES for j in ("rail", *ARM_JOINTS, "gripper")] if self.standard is None
                  else self.standard.joint_names())
        self.state_names = joints + ["head_pan", "head_tilt"] + [f"{s}_{f}" for s in SIDES for f in ACTION_FIELDS[:6]]
        self.environment_state_names = self.task_def.environment_state_names()
        eighth = "rail" if self.standard is None else self.standard.redundancy
        self.action_names = [f"{s}_{f}" for s in SIDES for f in (*ACTION_FIELDS[:7], eighth)]
        self._action_low = np.concatenate([ARM_ACTION_LOW, ARM_ACTION_LOW])
        self._action_high = np.concatenate([ARM_ACTION_HIGH, ARM_ACTION_HIGH])
        self.action_space = spaces.Box(
            self._action_low.astype(np.float32), self._action_high.astype(np.float32), dtype=np.float32
        )
        self.observation_space = self._make_observation_space()
        self._renderer: mujoco.Renderer | None = None
        self._viewer = None
        self._warned_headless = False
        self._contacts: dict[str, dict[str, set[int]]] = {}
        self._contact_force = np.zeros(2)
        self._ik_error = np.zeros(2)
        self._halted = np.zeros(2, dtype=bool)
        self._reach_offset = np.zeros((2, 3))
        self._stages = np.zeros(len(self.task_def.units), dtype=np.int64)  # task stage per unit, last step

    # ----------------------------------------------------------------- setup helpers
    def _setup_seed(self) -> None:
        self.arms = [ArmController(self.model, side, self.control_dt) for side in SIDES]
        self._sites = [arm.site for arm in self.arms]
        self._home_q = [
            arm.solve(self._scratch, arm.posture, 0.0, np.array(HOME_POS[arm.side]), np.eye(3), 200)[0]
            for arm in self.arms
        ]
        self._index_geoms()
        # agent state = qpos at these addresses, gripper entries replaced by the mean finger opening
        self._state_qadr = np.concatenate(
            [np.r_[arm.rail_qadr, arm.qadr, arm.finger_qadr[0]] for arm in self.arms] + [self.head.qadr]
        )
        self._gripper_idx = np.array([7, 15])
        self._finger_qadr = np.array([arm.finger_qadr for arm in self.arms])

    def _setup_standard(self) -> None:
        from cdpr_gym.follower.standard import StandardArms

        self.arms = []
        std = self.standard = StandardArms(self.model, MODELS[self.follower], self.control_dt)
        self._sites = std.sites
        self._home_q = std.home_joints(self.home_target().astype(np.float64))
        self._geom_side = std.side_of_body(self.model)[self.model.geom_bodyid]
        self._pads = std.pad_geoms(self.model)
        self._object_geom = {o: self.model.geom(o).id for o in self.task_def.objects}
        n = std.n
        self._state_qadr = np.concatenate([np.r_[std.qadr[k], std.grip_qadr[k, 0]] for k in range(2)]
                                          + [self.head.qadr])
        self._gripper_idx = np.array([n, 2 * n + 1])

    def _index_geoms(self) -> None:
        m = self.model
        side_of_body = np.full(m.nbody, -1)
        for k, side in enumerate(SIDES):
            root = m.body(f"{side}_carriage").id
            for b in range(m.nbody):
                a = b
                while a > 0 and a != root:
                    a = m.body_parentid[a]
                if a == root:
                    side_of_body[b] = k
        self._geom_side = side_of_body[m.geom_bodyid]
        self._pads = {m.geom(f"{s}_pad_{f}").id: (k, f) for k, s in enumerate(SIDES) for f in ("a", "b")}
        self._object_geom = {o: m.geom(o).id for o in self.task_def.objects}

    def _make_observation_space(self) -> spaces.Dict:
        lo, hi = [], []
        for arm in self.arms:
            rail_lo, rail_hi = arm.rail_range
            lo += [rail_lo, *arm.lower, 0.0]
            hi += [rail_hi, *arm.upper, 1.0]
        if self.standard is not None:
            for k in range(2):
                lo += [*self.standard.lower[k], 0.0]
                hi += [*self.standard.upper[k], 1.0]
        lo += [self.head.pan_range[0], self.head.tilt_range[0]]
        hi += [self.head.pan_range[1], self.head.tilt_range[1]]
        lo += [*ARM_ACTION_LOW[:6]] * 2
        hi += [*ARM_ACTION_HIGH[:6]] * 2
        n = (len(lo) - 14) // 2 - 1  # joints per arm before the gripper (rail + 6 on the seed)
        margin = np.array([*[0.1] * n, 0.0] * 2 + [0.1, 0.1] + [0.1] * 12)
        if self.standard is None:
            margin[[0, 8]] = 0.02
        self._state_low = np.array(lo) - margin
        self._state_high = np.array(hi) + margin
        agent = spaces.Box(self._state_low, self._state_high, dtype=np.float64)
        n_env = len(self.environment_state_names)
        env_state = spaces.Box(-np.inf, np.inf, (n_env,), dtype=np.float64)
        img = spaces.Box(0, 255, (self.height, self.width, 3), dtype=np.uint8)
        pixels = spaces.Dict({c: img for c in self.cameras})
        if self.obs_type == "state":
            return spaces.Dict({"agent_pos": agent, "environment_state": env_state})
        if self.obs_type == "pixels":
            return spaces.Dict({"pixels": pixels})
        return spaces.Dict({"pixels": pixels, "agent_pos": agent})

    @property
    def task(self) -> str:
        """The task's instruction (`Task.instruction`), what lerobot's eval calls the task (`env.call("task")`)."""
        return self.task_def.instruction

    @property
    def task_description(self) -> str:
        """The task's instruction, what lerobot's eval prefers as the policy's language input."""
        return self.task_def.instruction

    # ----------------------------------------------------------------- helpers for tasks and experts
    def set_object(self, name: str, pos: Sequence[float], yaw: float) -> None:
        """Place a free object at a position (m) with a yaw (rad) about world z, at rest."""
        self.set_object_pose(name, [*pos, *yaw_to_quat_wxyz(yaw)])

    def set_object_pose(self, name: str, pose: Sequence[float]) -> None:
        """Place an object at a pose [x, y, z, qw, qx, qy, qz] (m; as in the environment state), at rest. A free
        object takes it whole; a part on a slide joint takes the joint position that brings it nearest to `pose`'s
        position along the joint's axis (its parent placed first)."""
        pose = np.asarray(pose, dtype=np.float64)
        a, v = self._obj_qadr[name], self._obj_dofadr[name]
        if name not in self._parts:
            self.data.qpos[a : a + 3] = pose[:3]
            self.data.qpos[a + 3 : a + 7] = pose[3:7]
            self.data.qvel[v : v + 6] = 0.0
            return
        joint = self.model.joint(name).id
        if self.model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_SLIDE:
            raise ValueError(f"set_object_pose: {name!r} is a part on a hinge; only free objects and slide parts "
                             "can be placed")
        self.data.qpos[a] = 0.0
        mujoco.mj_kinematics(self.model, self.data)
        offset = pose[:3] - self.data.xpos[self._obj_body[name]]
        self.data.qpos[a] = float(offset @ self.data.xaxis[joint])
        self.data.qvel[v] = 0.0

    def set_zone(self, name: str, xy: Sequence[float]) -> None:
        """Move a target zone to (x, y) (m) on the table."""
        self.data.mocap_pos[self._zone_mocap[name]] = (xy[0], xy[1], 0.0)

    def object_pos(self, name: str) -> np.ndarray:
        """Object position (m, world)."""
        return self.object_pose(name)[:3]

    def object_quat(self, name: str) -> np.ndarray:
        """Object orientation quaternion (w, x, y, z)."""
        return self.object_pose(name)[3:]

    def object_pose(self, name: str) -> np.ndarray:
        """Object pose [x, y, z, qw, qx, qy, qz] (m) at the current qpos: a free object's from its joint, a
        part's from the kinematics of its parent and its own joint."""
        if name not in self._parts:
            a = self._obj_qadr[name]
            return self.data.qpos[a : a + 7].copy()
        mujoco.mj_kinematics(self.model, self.data)
        b = self._obj_body[name]
        return np.concatenate([self.data.xpos[b], self.data.xquat[b]])

    def part_joint(self, name: str) -> float:
        """Position of a part's own joint (m for a slide, rad for a hinge): a pen cap's travel off its barrel."""
        if name not in self._parts:
            raise ValueError(f"part_joint: {name!r} is a free object, not a part on a joint")
        return float(self.data.qpos[self._obj_qadr[name]])

    def object_axis(self, name: str) -> np.ndarray:
        """World direction of the object's local z axis."""
        w, x, y, z = self.object_quat(name)
        return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])

    def object_vel(self, name: str) -> np.ndarray:
        """Object linear velocity (m/s, world) of its body frame's origin."""
        if name not in self._parts:
            a = self._obj_dofadr[name]
            return self.data.qvel[a : a + 3].copy()
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        vel = np.zeros(6)  # rotational, linear
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, self._obj_body[name], vel, 0)
        return vel[3:]

    def zone_pos(self, name: str) -> np.ndarray:
        """Target zone centre (x, y) (m)."""
        return self.data.mocap_pos[self._zone_mocap[name], :2].copy()

    def touching(self, side: str, obj: str) -> bool:
        """Whether any geom of the `side` arm touches the object."""
        return self._object_geom[obj] in self._contacts[side]["any"]

    def grasping(self, side: str, obj: str) -> bool:
        """Whether both finger pads of the `side` gripper touch the object."""
        g = self._object_geom[obj]
        return g in self._contacts[side]["a"] and g in self._contacts[side]["b"]

    def touched_by_any(self, obj: str) -> bool:
        """Whether either arm touches the object."""
        return any(self.touching(s, obj) for s in SIDES)

    def gripper_pose(self, side: str) -> np.ndarray:
        """Gripper-site pose [x, y, z, roll, pitch, yaw] (m, rad; XYZ Euler) of one arm, as of the last observation."""
        site = self._sites[SIDES.index(side)]
        return np.concatenate([self.data.site_xpos[site], euler_from_rotation(self.data.site_xmat[site].reshape(3, 3))])

    def home_target(self) -> np.ndarray:
        """16-D action that holds both arms at their home pose (gripper open, rails centred)."""
        return np.concatenate([[*self.home_pos[s], 0.0, 0.0, 0.0, 1.0, 0.0] for s in SIDES]).astype(np.float32)

    def command_head(self, pan: float | None, tilt: float | None = None) -> None:
        """Hold the head at pan/tilt (rad); `command_head(None)` returns to auto-tracking the grippers' midpoint."""
        if pan is None:
            self.head_tracking = True
        else:
            self.head_tracking = False
            self._head_command = (float(pan), float(tilt or 0.0))

    # ----------------------------------------------------------------- step timing
    @property
    def elapsed_physics_steps(self) -> int:
        """Physics steps since the end of reset (the settled start, SETTLE_STEPS in), from the sim time."""
        return round(self.data.time / PHYSICS_DT) - SETTLE_STEPS

    @property
    def n_substeps(self) -> int:
        """Physics steps the next step() runs (constant when control_dt is a multiple of PHYSICS_DT, else
        alternating so the sim time stays on round(k · control_dt / PHYSICS_DT) ms after k steps)."""
        return self.clock.next_steps(self.elapsed_physics_steps)

    @property
    def next_step_dt(self) -> float:
        """Sim time the next step() advances, s (n_substeps · PHYSICS_DT): a master runs this long per step."""
        return self.n_substeps * PHYSICS_DT

    # ----------------------------------------------------------------- exact replay
    def get_sim_state(self) -> np.ndarray:
        """Full MuJoCo integration state (time, qpos, qvel, act, ctrl, mocap, userdata, warm start, ...)."""
        sig = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, sig))
        mujoco.mj_getState(self.model, self.data, state, sig)
        return state

    def set_sim_state(self, state: np.ndarray) -> None:
        """Restore a state from `get_sim_state()` (the controller's targets are part of it, in ctrl)."""
        sig = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (mujoco.mj_stateSize(self.model, sig),):
            raise ValueError(f"state: expected shape ({mujoco.mj_stateSize(self.model, sig)},), got {state.shape}")
        mujoco.mj_setState(self.model, self.data, state, sig)
        mujoco.mj_forward(self.model, self.data)
        self._read_contacts()

    def model_hash(self) -> str:
        """sha256 of the compiled model's MJCF text."""
        return xml_hash(self._xml)

    def follower_model(self) -> str:
        """What the follower's arms are, for a dataset's metadata: the model and the package version it came from."""
        if self.standard is None:
            return "seed: the seed's 8-DoF arms on rails (cdpr_gym)"
        arm = self.standard.arm
        return f"{arm.name}: {arm.title}; {arm.distribution} {arm.version}"

    def model_xml(self) -> str:
        """MJCF text of the compiled model (includes resolved)."""
        return self._xml

    # ----------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        if self.standard is None:
            for arm, q in zip(self.arms, self._home_q, strict=True):
                arm.set_joints(d, 0.0, q, 1.0)
        else:
            self.standard.set_joints(d, self._home_q, 1.0)
        mid = np.mean([self.home_pos[s] for s in SIDES], axis=0)
        self.head.set_angles(d, *self.head.aim_angles(mid))
        self.task_def.reset(self, self.np_random)
        self.task_def.keep_order(self)
        mujoco.mj_step(m, d, SETTLE_STEPS)
        self._read_contacts()
        self._ik_error[:] = 0.0
        self._halted[:] = False
        self._reach_offset[:] = 0.0
        self._stages[:] = 0
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info(False)

    def step(self, action):
        a = check_action(action, self.action_names, self._action_low, self._action_high)
        m, d = self.model, self.data
        if self.standard is None:
            self._ik_error[:] = command_arms(self.arms, d, self._scratch, a)
            self._halted[:] = self._ik_error > HALT_ERROR
        else:
            res = self.standard.command(d, a)
            self._ik_error[:], self._halted[:], self._reach_offset[:] = res.error, res.halted, res.reach_offset
        if self.head_tracking:  # aim at the midpoint of the commanded gripper positions
            self.head.command(d, *self.head.aim_angles((a[0:3] + a[8:11]) / 2.0))
        else:
            self.head.command(d, *self._head_command)
        mujoco.mj_step(m, d, self.n_substeps)
        self._read_contacts()
        reward, success, stages = self.task_def.evaluate(self)
        self._stages[:] = stages
        if self.render_mode == "human":
            self.render()
        return self._observation(), float(reward), bool(success), False, self._info(success)

    def _read_contacts(self) -> None:
        """Collect which object geoms each arm touches (any geom / pad a / pad b) and the pad normal forces (N)."""
        m, d = self.model, self.data
        touch = {s: {"any": set(), "a": set(), "b": set()} for s in SIDES}
        self._contact_force[:] = 0.0
        self._contacts = touch
        if d.ncon == 0:
            return
        geoms = d.contact.geom[: d.ncon]
        sides = self._geom_side[geoms]
        wrench = np.zeros(6)
        for i in np.flatnonzero(sides[:, 0] != sides[:, 1]):
            for j in (0, 1):
                s, g, other = sides[i, j], int(geoms[i, j]), int(geoms[i, 1 - j])
                if s < 0:
                    continue
                side = SIDES[s]
                touch[side]["any"].add(other)
                pad = self._pads.get(g)
                if pad is not None:
                    touch[side][pad[1]].add(other)
                    mujoco.mj_contactForce(m, d, int(i), wrench)
                    self._contact_force[s] += abs(wrench[0])

    def _observation(self) -> dict:
        obs = {}
        self._sync_kinematics()  # gripper sites (state, environment state) and cameras at the current qpos
        if self.obs_type != "pixels":
            qpos = self.data.qpos
            state = np.concatenate([qpos[self._state_qadr], *(self.gripper_pose(s) for s in SIDES)])
            if self.standard is None:
                state[self._gripper_idx] = qpos[self._finger_qadr].mean(axis=1) / FINGER_OPEN
            else:
                state[self._gripper_idx] = self.standard.gripper_opening(self.data)
            obs["agent_pos"] = np.minimum(np.maximum(state, self._state_low), self._state_high)
        if self.obs_type == "state":
            obs["environment_state"] = self.environment_state()
        else:
            obs["pixels"] = {c: self._render_camera(c) for c in self.cameras}
        return obs

    def environment_state(self) -> np.ndarray:
        """Object poses (x, y, z m; qw, qx, qy, qz), zone centres (x, y m), then each object's position and each
        zone's xy minus each gripper site's (m), then a kind's label flags, as in `environment_state_names`."""
        order = self.task_def.state_order(self)
        objects = [self.object_pose(o) for o in order]
        zones = [self.data.mocap_pos[i, :2] for i in self._zone_mocap.values()]
        grippers = [self.data.site_xpos[site] for site in self._sites]
        rel = [o[:3] - g for o in objects for g in grippers] + [z - g[:2] for z in zones for g in grippers]
        return np.concatenate([*objects, *zones, *rel, self.task_def.label_flags(order)])


    def _info(self, success: bool) -> dict:
        return {
            "is_success": bool(success),
            "contact_force": self._contact_force.copy(),
            "ik_error": self._ik_error.copy(),
            "follower_halted": self._halted.copy(),
            "reach_offset": self._reach_offset.copy(),
            "stages": self._stages.copy(),
        }

    # ----------------------------------------------------------------- rendering
    def _sync_kinematics(self) -> None:
        """Bring body and camera poses to the current qpos (mj_step leaves them one physics step behind)."""
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def _render_camera(self, camera: str) -> np.ndarray:
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.height, self.width)
        self._renderer.update_scene(self.data, camera=camera)
        return self._renderer.render()

    def render(self):
        if self.render_mode == "rgb_array":
            self._sync_kinematics()
            return self._render_camera(self.render_camera)
        if self.render_mode == "human":
            if self._viewer is None:
                if not _has_display():
                    if not self._warned_headless:
                        gym.logger.warn("render_mode='human' needs a display (DISPLAY unset); not showing a viewer")
                        self._warned_headless = True
                    return None
                import mujoco.viewer

                self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
        return None

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
