"""The object shift moves what an arm acts on while it rests, and the arm's targets with it: a reach onto a shifted
object, a carry onto a shifted zone; never the robot's own state, an object once it moved, or what no arm is after."""

from __future__ import annotations

import numpy as np
import pytest

from policies.scene_shift import ObjectShift
from recorder.dataset import ACTION, ENV_STATE, STATE

SIDES = ("left", "right")
OBJ, ZONE = (0.10, 0.20, 0.02), (0.10, -0.10)
HOME = {"left": (0.30, 0.30), "right": (-0.30, -0.30)}


def _names(objects, zones):
    env = [f"{o}_{c}" for o in objects for c in ("x", "y", "z")]
    env += [f"{z}_{c}" for z in zones for c in ("x", "y")]
    env += [f"{o}_rel_{s}_{c}" for o in objects for s in SIDES for c in ("x", "y", "z")]
    env += [f"{z}_rel_{s}_{c}" for z in zones for s in SIDES for c in ("x", "y")]
    state = [f"{s}_{c}" for s in SIDES for c in ("x", "y", "z")]
    action = [f"{s}_{c}" for s in SIDES for c in ("x", "y", "z", "gripper", "rail")]
    return {ENV_STATE: env, STATE: state, ACTION: action}


def _episode(objects=("cube",), zones=("zone",), n=40):
    """One 40-frame episode: the left arm reaches the cube (frames 0-9), closes on it (10), lifts it from frame 15,
    carries it to the zone (20-29) and lets go (30); the right arm waits at home, open."""
    names = _names(objects, zones)
    col = {k: {nm: i for i, nm in enumerate(v)} for k, v in names.items()}
    env = np.zeros((n, len(names[ENV_STATE])), np.float32)
    st = np.zeros((n, len(names[STATE])), np.float32)
    act = np.zeros((n, len(names[ACTION])), np.float32)
    for f in range(n):
        if f < 10:
            grip = np.array(HOME["left"]) + (np.array(OBJ[:2]) - HOME["left"]) * f / 10
            target, closed = OBJ[:2], False
        elif f < 20:
            grip, target, closed = np.array(OBJ[:2]), OBJ[:2], True
        elif f < 30:
            grip = np.array(OBJ[:2]) + (np.array(ZONE) - OBJ[:2]) * (f - 20) / 10
            target, closed = ZONE, True
        else:
            grip, target, closed = np.array(ZONE), ZONE, False
        obj = np.array(OBJ) if f < 15 else np.array([*grip, 0.05])
        for k, o in enumerate(objects):
            p = obj + np.array([0.0, 0.08 * k, 0.0])  # a second object rides along, 8 cm over
            for c, v in zip("xyz", p, strict=True):
                env[f, col[ENV_STATE][f"{o}_{c}"]] = v
        for z in zones:
            env[f, col[ENV_STATE][f"{z}_x"]], env[f, col[ENV_STATE][f"{z}_y"]] = ZONE
        for s, g, t, cl in (("left", grip, target, closed), ("right", HOME["right"], HOME["right"], False)):
            st[f, col[STATE][f"{s}_x"]], st[f, col[STATE][f"{s}_y"]] = g
            act[f, col[ACTION][f"{s}_x"]], act[f, col[ACTION][f"{s}_y"]] = t
            act[f, col[ACTION][f"{s}_rail"]] = t[1]
            act[f, col[ACTION][f"{s}_gripper"]] = 0.0 if cl else 1.0
    columns = {"episode_index": np.zeros(n, np.int64), ENV_STATE: env, STATE: st, ACTION: act}
    return names, col, columns


def _apply(shift, columns, frame, offsets, chunk=1):
    env = columns[ENV_STATE][[frame]].copy()
    rows = np.array([[min(frame + i, len(columns[ACTION]) - 1) for i in range(chunk)]])
    act = columns[ACTION][rows].copy()
    shift.apply(np.array([frame]), rows, env, act, np.asarray(offsets, np.float32)[None])
    return env[0] - columns[ENV_STATE][frame], act[0] - columns[ACTION][rows[0]]


@pytest.fixture
def episode():
    names, col, columns = _episode()
    return ObjectShift(names, columns, ("cube",), ("zone",), SIDES, ("x", "y"), 0.04, 1), col, columns


def test_a_reach_follows_the_resting_object_and_the_robot_state_never_moves(episode):
    shift, col, columns = episode
    state = columns[STATE].copy()
    d_env, d_act = _apply(shift, columns, 5, [[0.03, -0.02], [0.01, 0.01]])
    e, a = col[ENV_STATE], col[ACTION]
    for name, v in [("cube_x", 0.03), ("cube_y", -0.02), ("cube_rel_left_x", 0.03), ("cube_rel_right_y", -0.02),
                    ("zone_x", 0.01), ("zone_rel_left_y", 0.01)]:
        assert d_env[e[name]] == pytest.approx(v), name
    assert d_env[e["cube_z"]] == 0.0
    # the left arm's target is the cube: it moves fully (its carriage along y too); the right arm is after nothing
    assert d_act[0, a["left_x"]] == pytest.approx(0.03) and d_act[0, a["left_y"]] == pytest.approx(-0.02)
    assert d_act[0, a["left_rail"]] == pytest.approx(-0.02)
    assert not d_act[0, [a[f"right_{c}"] for c in ("x", "y", "rail")]].any()
    assert d_act[0, a["left_gripper"]] == 0.0 and d_act[0, a["left_z"]] == 0.0
    np.testing.assert_array_equal(columns[STATE], state)


def test_a_moved_object_stays_and_a_carry_follows_the_zone_until_released(episode):
    shift, col, columns = episode
    e, a = col[ENV_STATE], col[ACTION]
    d_env, d_act = _apply(shift, columns, 25, [[0.03, -0.02], [0.01, 0.02]])
    assert d_env[e["cube_x"]] == 0.0 and d_env[e["cube_rel_left_x"]] == 0.0  # picked up: where it is
    assert d_env[e["zone_y"]] == pytest.approx(0.02)
    assert d_act[0, a["left_x"]] == pytest.approx(0.01) and d_act[0, a["left_y"]] == pytest.approx(0.02)
    # one chunk after the release the zone no longer moves, nor does the arm's target
    d_env, d_act = _apply(shift, columns, 36, [[0.03, -0.02], [0.01, 0.02]])
    assert not d_env.any() and not d_act.any()


def test_a_target_between_near_and_far_follows_in_part():
    names, col, columns = _episode()
    a = col[ACTION]
    columns[ACTION][3, a["left_x"]] = OBJ[0] + 0.09  # halfway between NEAR (6 cm) and FAR (12 cm) from the cube
    columns[ACTION][4, a["left_x"]] = OBJ[0] + 0.15  # beyond FAR
    shift = ObjectShift(names, columns, ("cube",), ("zone",), SIDES, ("x", "y"), 0.04, 1)
    assert shift.weight[3, 0] == pytest.approx(0.5) and shift.weight[4, 0] == 0.0
    _, d_act = _apply(shift, columns, 3, [[0.02, 0.04], [0.0, 0.0]], chunk=2)  # rows 3 and 4 of the chunk
    assert d_act[0, a["left_x"]] == pytest.approx(0.01) and d_act[0, a["left_y"]] == pytest.approx(0.02)
    assert not d_act[1].any()


def test_objects_declared_one_piece_share_their_offset():
    names, col, columns = _episode(objects=("barrel", "cap"), zones=())
    shift = ObjectShift(names, columns, ("barrel", "cap"), (), SIDES, ("x", "y"), 0.04, 1, (("barrel", "cap"),))
    d_env, _ = _apply(shift, columns, 5, [[0.03, -0.02], [-0.01, 0.04]])
    e = col[ENV_STATE]
    assert d_env[e["cap_x"]] == pytest.approx(0.03) and d_env[e["cap_y"]] == pytest.approx(-0.02)
    assert d_env[e["barrel_x"]] == pytest.approx(0.03)
