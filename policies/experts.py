"""Scripted experts for the follower tasks, using privileged object state.

Each expert outputs the desired 16-D follower target (left 8 ‖ right 8: [x, y, z, roll, pitch, yaw, gripper,
rail], m / rad / 0..1 / m) at every control step. The target moves between waypoints at bounded speed
(translation ≤ 0.35 m/s, angles ≤ 1 rad/s, gripper ≤ 3 /s, rail ≤ 0.15 m/s) so a human-like operator hand
driving the master could follow it, and a demonstration through the master leaves a learned policy slack
within the task's step limit (at 0.25 m/s and 2 /s, pick_place through the master took 82 % of its 400 steps on
average, 96 % at worst, and a policy a little slower than its teacher timed out).

    expert = make_expert("pick_place"); expert.reset(seed)
    obs, _ = env.reset(seed=seed)
    action = expert.act(env)          # or expert.act(obs) when obs has "environment_state"
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.envs.follower_env import HOME_POS, FollowerEnv
from cdpr_gym.envs.tasks import TASKS, TubeSorting
from cdpr_gym.follower.layout import IDENTITY
from cdpr_gym.registration import task_name

RAIL_CENTRE = MappingProxyType({"left": 0.30, "right": -0.30})  # rail centre y (m) of each arm's carriage
RAIL_LIMIT = 0.15  # carriage travel either side of the rail centre (m)
GRIPPER_OPEN, GRIPPER_CLOSED = 1.0, 0.0


@dataclass
class Phase:
    """Per-arm 8-D goals (None = keep the current target) and the steps to wait once both are reached."""

    left: np.ndarray | None
    right: np.ndarray | None
    hold: int = 0


def goal(pos, yaw: float, gripper: float, rail: float) -> np.ndarray:
    """8-D arm goal pointing straight down: [x, y, z, 0, 0, yaw, gripper, rail]."""
    return np.array([pos[0], pos[1], pos[2], 0.0, 0.0, yaw, gripper, rail])


def rail_for(side: str, y: float) -> float:
    """Carriage position (m) that brings an arm's base level with a world y (m), within travel."""
    return float(np.clip(y - RAIL_CENTRE[side], -RAIL_LIMIT, RAIL_LIMIT))


def wrap_quarter(yaw: float) -> float:
    """Angle (rad) equivalent to `yaw` modulo pi/2, in [-pi/4, pi/4] (a box grasped across its faces)."""
    return float((yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4)


def quat_yaw(quat) -> float:
    """Yaw (rad) about world z of a quaternion (w, x, y, z)."""
    w, x, y, z = quat
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


class ScriptedExpert:
    """Waypoint expert: plans phases from the object poses at the first `act()` after `reset()`, then moves
    its target toward each phase's goals at bounded speed. With `independent_arms` False both arms advance phase
    by phase together (each waits for the other at every phase end: a handover needs it); True, each arm walks
    its own goals (phases where it has a goal) at its own pace, so an arm's motion depends only on its own
    object and progress, never on the other arm's timing.

    Per episode (from the reset seed) each arm draws a speed factor and extra hold steps (human-like pace
    variation), so demonstrations do not share one rhythm a policy could key on."""

    task = ""
    independent_arms = False
    extra_hold = 3  # up to this many extra steps per hold, drawn per arm and episode

    def __init__(
        self,
        control_dt: float = 0.02,
        max_speed: float = 0.35,
        max_angular_speed: float = 1.0,
        max_gripper_speed: float = 3.0,
        max_rail_speed: float = 0.15,
    ):
        self.control_dt = control_dt
        self.max_speed = max_speed
        self.max_angular_speed = max_angular_speed
        self.max_gripper_speed = max_gripper_speed
        self.max_rail_speed = max_rail_speed
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Forget the plan; `seed` draws the small per-episode variations (carry height, speed factor)."""
        self.rng = np.random.default_rng(seed)
        self.speed_factor = float(self.rng.uniform(0.85, 1.0))
        self.carry_lift = float(self.rng.uniform(-0.01, 0.01))
        if self.independent_arms:  # each arm its own pace: speed factor and extra hold steps
            self.arm_speed = self.rng.uniform(0.85, 1.0, len(SIDES))
            self.arm_extra_hold = self.rng.integers(0, self.extra_hold + 1, len(SIDES))
        else:
            self.arm_speed = np.full(len(SIDES), self.speed_factor)
            self.arm_extra_hold = np.zeros(len(SIDES), dtype=int)
        self._phases: list[Phase] | None = None
        self._rail = True  # the follower has rails (the seed's); False from the first act() on a standard follower
        self.layout = IDENTITY  # the env's table layout (cdpr_gym.follower.layout), from the first act()
        self._index = [0] * len(SIDES)  # per arm when independent, else both entries equal
        self._hold = [0] * len(SIDES)
        self._target = np.concatenate([goal(HOME_POS[s], 0.0, GRIPPER_OPEN, 0.0) for s in SIDES])

    @property
    def done(self) -> bool:
        """Whether every phase has been completed (by both arms)."""
        return self._phases is not None and min(self._index) >= len(self._phases)

    def act(self, obs_or_env) -> np.ndarray:
        """Desired 16-D follower target (float32) for this control step."""
        if self._phases is None:
            env = getattr(obs_or_env, "unwrapped", obs_or_env)
            if isinstance(env, FollowerEnv):
                self.layout = env.layout
            self._phases = self.plan(self._scene(obs_or_env))
            if isinstance(env, FollowerEnv) and env.standard is not None:  # a standard follower: no rail
                self._rail = False
                self._target[:] = env.home_target()
        if self.independent_arms:
            for k in range(len(SIDES)):
                self._step_arms((k,))
        else:
            self._step_arms(range(len(SIDES)))
        if not self._rail:  # the 8th value drives no rail: held at 0 (a 7-DoF arm's elbow at its home posture)
            out = self._target.astype(np.float32)
            out[[7, 15]] = 0.0
            return out
        return self._target.astype(np.float32)

    def _step_arms(self, arms) -> None:
        """Advance the given arms (sharing the first one's phase index) toward their goals; next phase once all
        have reached theirs and held."""
        i = self._index[arms[0]]
        while i < len(self._phases) and all(self._goal(i, k) is None for k in arms):
            i += 1  # an independent arm skips the phases it has no goal in
        if i >= len(self._phases):
            for k in arms:
                self._index[k] = i
            return
        reached = True
        for k in arms:
            g = self._goal(i, k)
            if g is not None:
                self._target[8 * k : 8 * k + 8] = self._advance(self._target[8 * k : 8 * k + 8], g, k)
                reached &= bool(np.allclose(self._target[8 * k : 8 * k + 8], g, atol=1e-9))
        hold = self._phases[i].hold + (int(self.arm_extra_hold[arms[0]]) if self._phases[i].hold else 0)
        if reached and self._hold[arms[0]] >= hold:
            i, h = i + 1, 0
        else:
            h = self._hold[arms[0]] + int(reached)
        for k in arms:
            self._index[k], self._hold[k] = i, h

    def _goal(self, i: int, k: int) -> np.ndarray | None:
        phase = self._phases[i]
        return phase.left if k == 0 else phase.right

    def _advance(self, cur: np.ndarray, g: np.ndarray, arm: int = 0) -> np.ndarray:
        dt = self.control_dt * float(self.arm_speed[arm])
        d = g - cur
        step = np.zeros(8)
        dist = np.linalg.norm(d[:3])
        step[:3] = d[:3] if dist <= self.max_speed * dt else d[:3] * (self.max_speed * dt / dist)
        step[3:6] = np.clip(d[3:6], -self.max_angular_speed * dt, self.max_angular_speed * dt)
        step[6] = np.clip(d[6], -self.max_gripper_speed * dt, self.max_gripper_speed * dt)
        step[7] = np.clip(d[7], -self.max_rail_speed * dt, self.max_rail_speed * dt)
        out = cur + step
        out[np.abs(g - out) < 1e-12] = g[np.abs(g - out) < 1e-12]
        return out

    def _scene(self, obs_or_env) -> dict[str, np.ndarray]:
        """Object poses (name → [x, y, z, qw, qx, qy, qz]) and zone centres (name → [x, y]) from an env or obs."""
        env = getattr(obs_or_env, "unwrapped", obs_or_env)
        if isinstance(env, FollowerEnv):
            if env.task_def.name != self.task:
                raise ValueError(f"env: expert for {self.task!r} got an env of task {env.task_def.name!r}")
            vec = env.environment_state()
        elif isinstance(obs_or_env, dict) and "environment_state" in obs_or_env:
            vec = np.asarray(obs_or_env["environment_state"], dtype=float)
        else:
            raise ValueError("obs_or_env: pass the env or an observation with 'environment_state' (obs_type='state')")
        task = TASKS[self.task]
        n = len(task.environment_state_names())
        if vec.shape != (n,):
            raise ValueError(f"environment_state: expected {n} values for {self.task!r}, got shape {vec.shape}")
        return task.read_state(vec)

    def plan(self, scene: dict[str, np.ndarray]) -> list[Phase]:
        """Phases for this episode from the initial object poses."""
        raise NotImplementedError


class PickPlaceExpert(ScriptedExpert):
    """Each arm on its own: pick the cube on its side top-down, carry it to its zone, set it down, let go."""

    task = "pick_place"
    independent_arms = True
    grasp_z = 0.028  # gripper-site height at grasp (m): pads 5 mm above the table
    place_z = 0.032  # site height when letting go (m): cube a few mm above the table
    carry_z = 0.12  # transport height (m)

    def plan(self, scene):
        per_arm = []
        for side in SIDES:
            cube = scene[f"cube_{side}"]
            zone = scene[f"zone_{side}"]
            yaw = wrap_quarter(quat_yaw(cube[3:7]))
            r_pick, r_place = rail_for(side, cube[1]), rail_for(side, zone[1])
            carry = self.layout.height(self.carry_z + self.carry_lift)  # free-space heights scale, grasps do not
            per_arm.append(
                [
                    goal((cube[0], cube[1], carry), yaw, GRIPPER_OPEN, r_pick),
                    goal((cube[0], cube[1], self.grasp_z), yaw, GRIPPER_OPEN, r_pick),
                    goal((cube[0], cube[1], self.grasp_z), yaw, GRIPPER_CLOSED, r_pick),
                    goal((cube[0], cube[1], carry), yaw, GRIPPER_CLOSED, r_pick),
                    goal((zone[0], zone[1], carry), yaw, GRIPPER_CLOSED, r_place),
                    goal((zone[0], zone[1], self.place_z), yaw, GRIPPER_CLOSED, r_place),
                    goal((zone[0], zone[1], self.place_z), yaw, GRIPPER_OPEN, r_place),
                    goal((zone[0], zone[1], carry + self.layout.height(0.04)), yaw, GRIPPER_OPEN, r_place),
                ]
            )
        holds = [0, 5, 10, 0, 0, 5, 8, 0]
        return [Phase(left, right, h) for left, right, h in zip(*per_arm, holds, strict=True)]


class TubeSortingExpert(ScriptedExpert):
    """Each arm sorts the two tubes on its side into its half of the rack, in the row of the tube's colour: the
    inner tube into the inner column first, so the carried tube never passes over a placed one; fingers close
    along x so neighbouring tubes stay clear."""

    task = "tube_sorting"
    independent_arms = True
    grasp_dz = 0.03  # gripper site above the tube centre at grasp (m)
    carry_z = 0.18  # transport height of the gripper site (m): tube bottom clears the rack walls
    release_open = 0.6  # gripper opening when letting go in the slot (fingertips stay above the walls)

    def plan(self, scene):
        t = TubeSorting
        yaw = np.pi / 2
        per_arm = []
        for side, sign in zip(SIDES, (1.0, -1.0), strict=True):
            tubes = sorted((o for o in t.objects if np.sign(scene[o][1]) == sign), key=lambda o: abs(scene[o][1]))
            columns = [c for c in t.columns if np.sign(c) == sign]
            columns.sort(key=abs)
            goals = []
            carry = self.carry_z + self.carry_lift
            for tube, col in zip(tubes, columns, strict=True):
                p = scene[tube][:3]
                grasp_z = p[2] + self.grasp_dz
                slot = (t.rows[t.label(tube)], col)
                place_z = t.floor + t.half_height + self.grasp_dz + 0.004
                r_pick, r_place = rail_for(side, p[1]), rail_for(side, col)
                goals += [
                    goal((p[0], p[1], carry), yaw, GRIPPER_OPEN, r_pick),
                    goal((p[0], p[1], grasp_z), yaw, GRIPPER_OPEN, r_pick),
                    goal((p[0], p[1], grasp_z), yaw, GRIPPER_CLOSED, r_pick),
                    goal((p[0], p[1], carry), yaw, GRIPPER_CLOSED, r_pick),
                    goal((*slot, carry), yaw, GRIPPER_CLOSED, r_place),
                    goal((*slot, place_z), yaw, GRIPPER_CLOSED, r_place),
                    goal((*slot, place_z), yaw, self.release_open, r_place),
                    goal((*slot, carry), yaw, GRIPPER_OPEN, r_place),
                ]
            per_arm.append(goals)
        holds = [0, 5, 10, 0, 0, 8, 8, 0] * (len(per_arm[0]) // 8)
        return [Phase(left, right, h) for left, right, h in zip(*per_arm, holds, strict=True)]


class HandoverExpert(ScriptedExpert):
    """Right arm picks the bar near its right end and brings it level along y to the transfer point; the left
    arm grasps the left end from above, the right lets go and backs off, the left places the bar on the zone."""

    task = "handover"
    offset = 0.05  # grasp points along the bar from its centre (m)
    grasp_dz = 0.013  # gripper site above the bar centre at grasp (m)
    transfer = (0.10, 0.0, 0.20)  # bar centre at the handover (m)

    def plan(self, scene):
        bar = scene["bar"]
        theta = quat_yaw(bar[3:7])
        axis = np.array([-np.sin(theta), np.cos(theta)])  # bar long axis in the table plane
        centre = bar[:2]
        pick = centre - self.offset * axis
        yaw_r = theta + np.pi / 2
        tx, ty, tz = self.transfer
        tz += self.carry_lift
        grasp_z = bar[2] + self.grasp_dz
        r_at = (tx, ty - self.offset, tz + self.grasp_dz)
        l_at = (tx, ty + self.offset, tz + self.grasp_dz)
        zone = scene["zone_bar"]
        l_place = (zone[0], zone[1] + self.offset)
        place_z = 0.015 + self.grasp_dz + 0.004
        rr_pick, rr_at = rail_for("right", pick[1]), rail_for("right", r_at[1])
        rl_at, rl_place = rail_for("left", l_at[1]), rail_for("left", l_place[1])
        left_home = goal(HOME_POS["left"], 0.0, GRIPPER_OPEN, 0.0)
        right_away = goal((0.0, -0.30, 0.26), np.pi / 2, GRIPPER_OPEN, 0.0)
        above = 0.10
        return [
            Phase(left_home, goal((*pick, 0.12), yaw_r, GRIPPER_OPEN, rr_pick)),
            Phase(None, goal((*pick, grasp_z), yaw_r, GRIPPER_OPEN, rr_pick), 5),
            Phase(None, goal((*pick, grasp_z), yaw_r, GRIPPER_CLOSED, rr_pick), 10),
            Phase(None, goal((*pick, tz), yaw_r, GRIPPER_CLOSED, rr_pick)),
            Phase(
                goal((l_at[0], l_at[1], l_at[2] + above), np.pi / 2, GRIPPER_OPEN, rl_at),
                goal(r_at, np.pi / 2, GRIPPER_CLOSED, rr_at),
                5,
            ),
            Phase(goal(l_at, np.pi / 2, GRIPPER_OPEN, rl_at), None, 5),
            Phase(goal(l_at, np.pi / 2, GRIPPER_CLOSED, rl_at), None, 10),
            Phase(None, goal(r_at, np.pi / 2, GRIPPER_OPEN, rr_at), 5),
            Phase(None, goal((r_at[0], r_at[1] - 0.04, r_at[2] + above), np.pi / 2, GRIPPER_OPEN, rr_at)),
            Phase(goal((*l_place, l_at[2]), np.pi / 2, GRIPPER_CLOSED, rl_place), right_away),
            Phase(goal((*l_place, place_z), np.pi / 2, GRIPPER_CLOSED, rl_place), None, 5),
            Phase(goal((*l_place, place_z), np.pi / 2, GRIPPER_OPEN, rl_place), None, 8),
            Phase(goal((*l_place, 0.16), np.pi / 2, GRIPPER_OPEN, rl_place), None),
        ]


def half_turn(yaw: float) -> float:
    """Angle (rad) equivalent to `yaw` modulo pi, in [-pi/2, pi/2) (a parallel gripper across a round part)."""
    return float((yaw + np.pi / 2) % np.pi - np.pi / 2)


class PenUncapExpert(ScriptedExpert):
    """Each end of the pen to the arm nearer it (from the pen's yaw: the left arm takes the end with the larger
    y), both arms in step: over the grasp points, down, close across the pen, lift it level together, then pull
    apart along the pen's axis, each arm `pull` outward, until the cap comes off."""

    task = "pen_uncap"
    barrel_grasp = -0.012  # barrel grasp point from the barrel centre along the pen axis (m): the free barrel's middle
    grasp_z = 0.027  # gripper-site height at grasp (m): pads 2 mm above the table, across the pen's middle
    above_z = 0.10  # approach height over the grasp points (m)
    lift_z = 0.10  # site height the pen is lifted to (m)
    pull = 0.025  # each arm's outward travel along the pen axis (m): 5 cm apart in all

    def plan(self, scene):
        barrel, cap = scene["pen_barrel"], scene["pen_cap"]
        theta = quat_yaw(barrel[3:7])
        axis = np.array([np.cos(theta), np.sin(theta)])  # pen axis in the table plane, toward the cap
        at = {"pen_barrel": barrel[:2] + self.barrel_grasp * axis, "pen_cap": cap[:2]}
        out = {"pen_barrel": -axis, "pen_cap": axis}  # each part's pull direction
        cap_side = "left" if at["pen_cap"][1] > at["pen_barrel"][1] else "right"
        part = {cap_side: "pen_cap", ("right" if cap_side == "left" else "left"): "pen_barrel"}
        yaw = half_turn(theta)  # fingers close across the pen axis
        lift = self.lift_z + self.carry_lift
        per_arm = []
        for side in SIDES:
            p, d = at[part[side]], out[part[side]]
            rail = rail_for(side, p[1])
            pulled = p + self.pull * d
            per_arm.append(
                [
                    goal((*p, self.above_z), yaw, GRIPPER_OPEN, rail),
                    goal((*p, self.grasp_z), yaw, GRIPPER_OPEN, rail),
                    goal((*p, self.grasp_z), yaw, GRIPPER_CLOSED, rail),
                    goal((*p, lift), yaw, GRIPPER_CLOSED, rail),
                    goal((*pulled, lift), yaw, GRIPPER_CLOSED, rail),
                ]
            )
        holds = [0, 5, 10, 3, 20]
        return [Phase(left, right, h) for left, right, h in zip(*per_arm, holds, strict=True)]


EXPERTS: Mapping[str, type[ScriptedExpert]] = MappingProxyType(
    {e.task: e for e in (PickPlaceExpert, TubeSortingExpert, HandoverExpert, PenUncapExpert)}
)


def make_expert(task: str, **kwargs) -> ScriptedExpert:
    """Scripted expert for a task short name or env id."""
    return EXPERTS[task_name(task)](**kwargs)


def run_direct(task: str, episodes: int, seed: int = 0, progress=None, follower: str = "seed") -> list[bool]:
    """Run the expert with its targets fed straight to the env; per-episode success (seeds seed .. seed+N-1)."""
    import gymnasium as gym

    from cdpr_gym.registration import resolve_task

    env = gym.make(resolve_task(task), obs_type="state", follower=follower)
    expert = make_expert(task, control_dt=env.unwrapped.control_dt)
    results = []
    try:
        for ep in range(episodes):
            expert.reset(seed + ep)
            env.reset(seed=seed + ep)
            success = False
            while True:
                _, _, terminated, truncated, info = env.step(expert.act(env))
                if terminated or truncated:
                    success = bool(info["is_success"])
                    break
            results.append(success)
            if progress is not None:
                progress(ep, success)
    finally:
        env.close()
    return results
