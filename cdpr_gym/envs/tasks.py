"""Task definitions of the follower envs: scene, object layout randomisation, staged reward and strict success.

A task reads and writes the simulation only through the env surface `TaskEnv` (which FollowerEnv provides:
`object_pos`, `touching`, `grasping`, ...). Any memory a task needs across steps lives in `MjData.userdata`, so it
is part of the
saved simulation state. `Task.instruction` is the task's one text, carried by every recorded frame and given
to language-conditioned policies.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Protocol

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.follower.layout import IDENTITY


class TaskEnv(Protocol):
    """What a task sees of its env (cdpr_gym.envs.follower_env.FollowerEnv): the simulation state `data` (MjData;
    a task's memory in `data.userdata`) and the scene helpers, positions m, velocities m/s, yaw rad (world)."""

    data: object

    def set_object(self, name: str, pos: Sequence[float], yaw: float) -> None:
        """Place a free object at a position with a yaw about world z, at rest."""

    def set_zone(self, name: str, xy: Sequence[float]) -> None:
        """Move a target zone to (x, y) on the table."""

    def object_pos(self, name: str) -> np.ndarray:
        """Object position (3,)."""

    def object_axis(self, name: str) -> np.ndarray:
        """World direction (3,) of the object's local z axis."""

    def object_vel(self, name: str) -> np.ndarray:
        """Object linear velocity (3,)."""

    def zone_pos(self, name: str) -> np.ndarray:
        """Target zone centre (x, y)."""

    def touching(self, side: str, obj: str) -> bool:
        """Whether any geom of the `side` arm touches the object."""

    def grasping(self, side: str, obj: str) -> bool:
        """Whether both finger pads of the `side` gripper touch the object."""

    def touched_by_any(self, obj: str) -> bool:
        """Whether either arm touches the object."""

    def part_joint(self, name: str) -> float:
        """The position of a part on its own joint (a pen's cap on its slide), m or rad."""


class Task:
    """Base task: `scene` names the MJCF under follower/assets, `objects` the free bodies reported in the
    environment state (pose x, y, z, qw, qx, qy, qz), `zones` the target zones (x, y), `instruction` the
    task in one sentence (the dataset's task text)."""

    name = ""
    scene = ""
    instruction = ""
    max_episode_steps = 0
    objects: tuple[str, ...] = ()
    zones: tuple[str, ...] = ()
    # progress is scored per unit (an arm, an object): stage k of a unit means it has done phases[:k]
    units: tuple[str, ...] = ()
    phases: tuple[str, ...] = ("reach", "grasp", "lift", "place")
    # world axes along which the task may be translated: everything it depends on (objects, zones) is in the
    # environment state and nothing fixed in the scene or in its experts' plans matters; with shift_per_side each
    # arm's part (its gripper, carriage, and the objects and zones named after its side) may move on its own
    shift_axes: tuple[str, ...] = ()
    shift_per_side = False
    # objects that are one piece while they rest (a pen's barrel and its cap): an object shift moves them alike
    shift_together: tuple[tuple[str, ...], ...] = ()
    # objects of one kind told apart only by a label (tube_sorting's tubes, by colour): the environment state
    # reports them as a detector would, not by name: `kind`0, `kind`1, ... in the order of their world y at the
    # episode start (left to right; kept in MjData.userdata), each with a 0/1 flag per label. "" = by name
    kind = ""
    labels: tuple[str, ...] = ()

    @staticmethod
    def label(obj: str) -> str:
        """The label of one of the kind's objects."""
        raise NotImplementedError

    @classmethod
    def state_objects(cls) -> list[str]:
        """The objects as the environment state names them: by name, or the kind's in their reported order."""
        return [f"{cls.kind}{k}" for k in range(len(cls.objects))] if cls.kind else list(cls.objects)

    @classmethod
    def environment_state_names(cls) -> list[str]:
        """Names of the env's environment state: object poses and zone centres, then each seen from each gripper
        site (object minus gripper position, zone minus gripper xy: what reach, grasp and place depend on), then
        a kind's label flags."""
        objects = cls.state_objects()
        return (
            [f"{o}_{c}" for o in objects for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
            + [f"{z}_{c}" for z in cls.zones for c in ("x", "y")]
            + [f"{o}_rel_{s}_{c}" for o in objects for s in SIDES for c in ("x", "y", "z")]
            + [f"{z}_rel_{s}_{c}" for z in cls.zones for s in SIDES for c in ("x", "y")]
            + [f"{o}_{lab}" for o in objects for lab in cls.labels]
        )

    def keep_order(self, env: TaskEnv) -> None:
        """At the episode start: remember a kind's objects in the order of their world y, left (+y) first."""
        if self.kind:
            y = np.array([env.object_pos(o)[1] for o in self.objects])
            env.data.userdata[: len(self.objects)] = np.argsort(-y, kind="stable")

    def state_order(self, env: TaskEnv) -> list[str]:
        """The objects (their names) in the order the environment state reports them."""
        if not self.kind:
            return list(self.objects)
        return [self.objects[int(i)] for i in env.data.userdata[: len(self.objects)]]

    def label_flags(self, order: Sequence[str]) -> np.ndarray:
        """The label flags of objects in `order` (object-major, one 0/1 per label)."""
        return np.array([float(self.label(o) == lab) for o in order for lab in self.labels])

    @classmethod
    def read_state(cls, state: np.ndarray) -> dict[str, np.ndarray]:
        """Object poses (name → [x, y, z, qw, qx, qy, qz]) and zone centres (name → [x, y]) from an environment
        state. A kind's objects of one label are interchangeable: those reported with a label take its names in
        name order."""
        n = len(cls.objects)
        names = list(cls.objects)
        if cls.kind and cls.labels:  # (a kind without labels: all alike, any name for any place)
            flags = np.asarray(state[len(state) - n * len(cls.labels):]).reshape(n, len(cls.labels))
            left = {lab: [o for o in cls.objects if cls.label(o) == lab] for lab in cls.labels}
            reported = [cls.labels[int(np.argmax(f))] for f in flags]
            if any(reported.count(lab) != len(left[lab]) for lab in cls.labels):
                raise ValueError(f"environment_state: label flags {flags.tolist()} do not match {cls.name}'s "
                                 f"objects {list(cls.objects)}")
            names = [left[lab].pop(0) for lab in reported]
        scene = {o: np.asarray(state[7 * i : 7 * i + 7]) for i, o in enumerate(names)}
        scene.update({z: np.asarray(state[7 * n + 2 * i : 7 * n + 2 * i + 2]) for i, z in enumerate(cls.zones)})
        return scene

    def reset(self, env: TaskEnv, rng: np.random.Generator) -> None:
        """Place objects and zones for a new episode."""
        raise NotImplementedError

    def stages(self, env: TaskEnv) -> list[int]:
        """Stage (0 .. len(phases)) of each unit in `units` for the current simulation state."""
        raise NotImplementedError

    def evaluate(self, env: TaskEnv) -> tuple[float, bool, list[int]]:
        """Staged reward in [0, 1], strict success and the units' stages for the current simulation state."""
        stages = self.stages(env)
        top = len(self.phases)
        return sum(stages) / (top * len(stages)), all(s == top for s in stages), stages

    def failed_phase(self, best: Sequence[int]) -> str | None:
        """The phase an episode failed in, from each unit's highest stage: the lowest unit's next phase (None if
        every unit finished)."""
        low = min(best)
        return None if low >= len(self.phases) else self.phases[low]


class PickPlace(Task):
    """Each arm picks the cube on its side and places it on the zone of the same colour, then lets go."""

    name = "pick_place"
    scene = "pick_place"
    instruction = (
        "Pick up the red cube with the left arm and the green cube with the right arm, and put each cube on the zone "
        "of its colour."
    )
    max_episode_steps = 400
    objects = ("cube_left", "cube_right")
    zones = ("zone_left", "zone_right")
    units = SIDES  # each arm with its own cube
    shift_axes = ("x", "y")
    shift_per_side = True  # each arm picks and places its own cube
    half = 0.02  # cube half size (m)
    tolerance = 0.03  # cube centre to zone centre, xy (m)

    def reset(self, env: TaskEnv, rng: np.random.Generator) -> None:
        layout = getattr(env, "layout", IDENTITY)  # a short-reach follower's scaled table (follower.layout)
        for side, sign in zip(SIDES, (1.0, -1.0), strict=True):
            cube = layout.xy(rng.uniform(-0.02, 0.16), sign * rng.uniform(0.12, 0.24))
            zone = layout.xy(rng.uniform(-0.02, 0.16), sign * rng.uniform(0.36, 0.46))
            env.set_object(f"cube_{side}", (*cube, self.half), rng.uniform(-np.pi / 4, np.pi / 4))
            env.set_zone(f"zone_{side}", zone)

    def placed(self, env: TaskEnv, side: str) -> bool:
        """Cube of `side` resting on its zone, within tolerance, still and touched by no gripper."""
        cube = f"cube_{side}"
        pos = env.object_pos(cube)
        return (
            np.linalg.norm(pos[:2] - env.zone_pos(f"zone_{side}")) < self.tolerance
            and pos[2] < self.half + 0.006
            and np.linalg.norm(env.object_vel(cube)) < 0.05
            and not env.touched_by_any(cube)
        )

    def stages(self, env: TaskEnv) -> list[int]:
        stages = []
        for side in SIDES:
            cube = f"cube_{side}"
            if self.placed(env, side):
                stages.append(4)
            elif env.grasping(side, cube):
                stages.append(3 if env.object_pos(cube)[2] > self.half + 0.015 else 2)
            else:
                stages.append(1 if env.touching(side, cube) else 0)
        return stages


class TubeSorting(Task):
    """Four tubes (two red, two blue) go into the rack row of their colour; red row nearer the arms."""

    name = "tube_sorting"
    scene = "tube_sorting"
    instruction = (
        "Stand each tube upright in the rack, the red tubes in the row nearer the arms and the blue tubes behind."
    )
    max_episode_steps = 700
    objects = ("tube_red_0", "tube_red_1", "tube_blue_0", "tube_blue_1")
    units = objects
    shift_axes = ("x", "y")  # the tubes stand on the open table; the rack is fixed (no zone, never shifted)
    # the two tubes of a colour are alike: which tube to take next is where each stands, not its name (reported
    # by name, a policy's grasps landed between two tubes: 2/50 on unseen seeds)
    kind = "tube"
    labels = ("red", "blue")
    half_height = 0.06  # tube half length (m)
    rack_x = 0.15  # rack centre x (m)
    rows = MappingProxyType({"red": 0.115, "blue": 0.185})  # slot row centre x (m) by colour
    columns = (0.105, 0.035, -0.035, -0.105)  # slot column centre y (m), left to right
    wall_height = 0.05  # rack wall height (m)
    floor = 0.002  # rack floor top (m)
    tolerance = 0.03  # tube axis to slot centre, xy (m)

    @staticmethod
    def label(tube: str) -> str:
        """A tube's colour, from its name."""
        return tube.split("_")[1]

    def reset(self, env: TaskEnv, rng: np.random.Generator) -> None:
        spots = [(0.16, 1.0), (0.27, 1.0), (0.16, -1.0), (0.27, -1.0)]  # |y| (m), side sign
        order = rng.permutation(len(self.objects))
        for tube, k in zip(self.objects, order, strict=True):
            y, sign = spots[k]
            pos = (rng.uniform(-0.04, 0.04), sign * (y + rng.uniform(-0.02, 0.02)), self.half_height)
            env.set_object(tube, pos, rng.uniform(-np.pi, np.pi))

    def in_slot(self, env: TaskEnv, tube: str) -> bool:
        """Tube standing in a slot of its colour's row, down on the rack floor, released."""
        pos = env.object_pos(tube)
        row = self.rows[self.label(tube)]
        in_column = min(abs(pos[1] - c) for c in self.columns) < self.tolerance
        upright = env.object_axis(tube)[2] > 0.85
        return (
            abs(pos[0] - row) < self.tolerance
            and in_column
            and pos[2] < self.floor + self.half_height + 0.01
            and upright
            and not env.touched_by_any(tube)
        )

    def stages(self, env: TaskEnv) -> list[int]:
        stages = []
        for tube in self.objects:
            if self.in_slot(env, tube):
                stages.append(4)
            elif any(env.grasping(s, tube) for s in SIDES):
                lifted = env.object_pos(tube)[2] - self.half_height > self.wall_height
                stages.append(3 if lifted else 2)
            else:
                stages.append(1 if env.touched_by_any(tube) else 0)
        return stages


class Handover(Task):
    """The right arm picks the bar and hands it to the left arm, which places it on the zone and lets go.

    Progress is kept in `MjData.userdata[0]` (highest stage reached): 1 right touched, 2 right lifted it,
    3 both hold it in the air, 4 left holds it alone in the air (handed over), 5 placed.
    """

    name = "handover"
    scene = "handover"
    instruction = (
        "Pick up the yellow bar with the right arm, hand it over to the left arm and lay it on the yellow zone."
    )
    max_episode_steps = 650
    objects = ("bar",)
    zones = ("zone_bar",)
    units = ("bar",)
    phases = ("reach", "lift", "handover", "release", "place")
    half_height = 0.015  # bar half thickness (m)
    tolerance = (0.03, 0.05)  # bar centre to zone centre, x and y (m)

    def reset(self, env: TaskEnv, rng: np.random.Generator) -> None:
        bar = (rng.uniform(0.0, 0.14), rng.uniform(-0.32, -0.22), self.half_height)
        env.set_object("bar", bar, rng.uniform(-0.3, 0.3))
        env.set_zone("zone_bar", (rng.uniform(0.0, 0.14), rng.uniform(0.24, 0.34)))

    def placed(self, env: TaskEnv) -> bool:
        """Bar lying on the zone within tolerance, still and touched by no gripper."""
        pos = env.object_pos("bar")
        d = np.abs(pos[:2] - env.zone_pos("zone_bar"))
        return (
            d[0] < self.tolerance[0]
            and d[1] < self.tolerance[1]
            and pos[2] < self.half_height + 0.006
            and np.linalg.norm(env.object_vel("bar")) < 0.05
            and not env.touched_by_any("bar")
        )

    def evaluate(self, env: TaskEnv) -> tuple[float, bool, list[int]]:
        best = int(env.data.userdata[0])
        in_air = env.object_pos("bar")[2] > self.half_height + 0.03
        right, left = env.grasping("right", "bar"), env.grasping("left", "bar")
        stage = 0
        if best >= 4 and self.placed(env):
            stage = 5
        elif best >= 3 and left and in_air and not env.touching("right", "bar"):
            stage = 4
        elif best >= 2 and left and right and in_air:
            stage = 3
        elif right and in_air:
            stage = 2
        elif env.touching("right", "bar"):
            stage = 1
        best = max(best, stage)
        env.data.userdata[0] = best
        return best / 5.0, stage == 5, [best]


class PenUncap(Task):
    """Both arms take the pen lying across the table, one by the barrel and the other by the cap (each end by the
    arm nearer to it), lift it and pull the cap off along the pen's axis: the coordinated bimanual task, both arms
    acting on one object at once.

    The pen's cap is a part on a slide joint along the barrel's axis (its travel, `FollowerEnv.part_joint`), held
    on by the joint's friction. Stages of the one unit, the pen: 1 each part touched by a different arm, 2 each
    part grasped by a different arm, 3 held so with the barrel lifted and the cap drawn `pulled` off, 4 the cap
    `off` off the barrel with the barrel lifted (success).
    """

    name = "pen_uncap"
    scene = "pen_uncap"
    instruction = (
        "Pick up the pen with both arms, one holding the blue barrel and the other the red cap, and pull the cap off."
    )
    max_episode_steps = 300
    objects = ("pen_barrel", "pen_cap")
    units = ("pen",)
    phases = ("reach", "grasp", "pull", "separate")
    shift_axes = ("x", "y")  # the pen anywhere within reach: everything the task depends on moves with it
    shift_together = (("pen_barrel", "pen_cap"),)  # the cap sits on the barrel until pulled
    radius = 0.009  # barrel radius (m): its centre's height resting on the table
    cap_offset = 0.064  # cap centre from the barrel centre along the pen axis with the cap on (m)
    centre_offset = 0.015  # pen midpoint from the barrel centre along the axis (m)
    lifted = 0.03  # barrel centre above its resting height that counts as lifted off the table (m)
    pulled = 0.01  # cap travel that counts as pulling under way (m)
    off = 0.03  # cap travel that counts as off the barrel (m)
    spread = np.pi / 3  # the pen axis within this of world y (rad), the cap toward either arm

    def reset(self, env: TaskEnv, rng: np.random.Generator) -> None:
        yaw = np.pi / 2 + rng.uniform(-self.spread, self.spread) + (np.pi if rng.random() < 0.5 else 0.0)
        yaw = float((yaw + np.pi) % (2 * np.pi) - np.pi)
        centre = np.array([rng.uniform(0.0, 0.12), rng.uniform(-0.04, 0.04)])
        origin = centre - self.centre_offset * np.array([np.cos(yaw), np.sin(yaw)])
        env.set_object("pen_barrel", (*origin, self.radius + 0.0005), yaw)  # resting on the cap, 0.5 mm wider

    def is_lifted(self, env: TaskEnv) -> bool:
        """Barrel centre at least `lifted` above its resting height."""
        return env.object_pos("pen_barrel")[2] >= self.radius + self.lifted

    @staticmethod
    def held_apart(env: TaskEnv, contact) -> bool:
        """Whether one arm has the barrel and the other the cap by `contact` (env.touching or env.grasping)."""
        return any(contact(a, "pen_barrel") and contact(b, "pen_cap") for a, b in (SIDES, SIDES[::-1]))

    def stages(self, env: TaskEnv) -> list[int]:
        travel = env.part_joint("pen_cap")
        lifted = self.is_lifted(env)
        if travel >= self.off and lifted:
            return [4]
        if self.held_apart(env, env.grasping):
            return [3 if lifted and travel >= self.pulled else 2]
        return [1 if self.held_apart(env, env.touching) else 0]


TASKS: Mapping[str, type[Task]] = MappingProxyType(
    {t.name: t for t in (PickPlace, TubeSorting, Handover, PenUncap)}
)
