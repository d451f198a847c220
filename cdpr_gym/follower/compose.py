"""The bimanual scene of a standard follower, composed with MjSpec: the task's own scene (table, objects, zones,
lights, the pan-tilt head and its camera: the same MJCF the seed follower runs) with the seed's two arms and rails
taken out and two copies of a standard arm (cdpr_gym.follower.models) attached at its bases, named `left/…` and
`right/…`. The arms' geoms collide with the table and the objects but not with each other or themselves, as the
seed arm's (the IK keeps the arms apart: cdpr_gym.follower.ik); each arm gets a wrist camera (`left_wrist`,
`right_wrist`) looking past its fingers and a pedestal under its base.

Also the IK model: both arms alone (no objects, actuators, tendons or gripper joints; only the collision geoms of
the distal links, for the arms' collision avoidance), so the IK's q is exactly [left arm joints, right arm joints].
Compiled models are cached per process and handed out as copies.
"""

from __future__ import annotations

import copy
import functools

import mujoco
import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.follower.models import ArmModel
from cdpr_gym.follower.scene import ASSETS

__all__ = ["SEED_ACTUATED", "compose_scene", "compose_ik_model", "mirror"]

#: what the seed's bimanual.xml adds for its arms (bodies, rail geoms), taken out for a standard follower
SEED_BODIES = ("left_carriage", "right_carriage")
SEED_GEOMS = ("left_rail", "right_rail")
SEED_ACTUATED = ("head_pan", "head_tilt")  # the actuators a standard follower keeps
ARM_CONTYPE, ARM_CONAFFINITY = 4, 1  # as the seed arm's pads: touch the table (1) and objects (2 | 4), not arms
WRIST_CAMERA = {"pos": (0.07, 0.0, 0.11), "fovy": 70.0}  # in the tcp frame: behind and beside the fingers


def mirror(point, side: str) -> list[float]:
    """A left-side point (x, y, z) for `side` (the right side mirrors y)."""
    x, y, z = point
    return [float(x), float(y if side == "left" else -y), float(z)]


def _attach(spec: mujoco.MjSpec, model: ArmModel, side: str) -> mujoco.MjsBody:
    """A fresh copy of the arm attached at its base on `side` (prefix `side/`), facing +x."""
    arm, root = model.spec()
    for cam in list(arm.cameras):  # the model's own cameras: replaced by the one wrist camera rule below
        arm.delete(cam)
    arm.visual.map.znear = spec.visual.map.znear  # the scene's clip plane (gym-aloha's 0.1 would warn and lose)
    frame = spec.worldbody.add_frame(pos=mirror(model.base, side))
    body = frame.attach_body(arm.body(root), f"{side}/", "")
    body.pos, body.quat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]  # attach keeps the source body's own placement
    return body


def _wrist_camera(spec: mujoco.MjSpec, side: str) -> None:
    """`<side>_wrist` on the hand, placed from the tcp frame: behind the fingers, looking along the approach."""
    site = spec.site(f"{side}/tcp")
    hand = site.parent
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.array(site.quat, dtype=float))
    rot = rot.reshape(3, 3)
    pos = np.array(site.pos) + rot @ np.array(WRIST_CAMERA["pos"])
    tilt = np.radians(15.0)  # toward the fingers
    cam_x, cam_y = rot[:, 1], rot @ np.array([np.sin(tilt), 0.0, np.cos(tilt)])
    hand.add_camera(name=f"{side}_wrist", pos=pos.tolist(), xyaxes=[*cam_x.tolist(), *cam_y.tolist()],
                    fovy=WRIST_CAMERA["fovy"])


def _pedestal(spec: mujoco.MjSpec, model: ArmModel, side: str) -> None:
    """A post from the floor up to the base (visual only; bases off the table stand on it)."""
    x, y, _ = mirror(model.base, side)
    spec.worldbody.add_geom(name=f"{side}_mount", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.07, 0.07, 0.375],
                            pos=[x, y, -0.375], contype=0, conaffinity=0, group=1, material="dark")


def _arm_geoms(spec: mujoco.MjSpec, side: str):
    return [g for g in spec.geoms if g.parent.name.startswith(f"{side}/")]


@functools.cache
def _compose(scene: str, model: ArmModel) -> tuple[mujoco.MjModel, str]:
    spec = mujoco.MjSpec.from_file(str(ASSETS / f"{scene}.xml"))
    spec.modelname = f"{spec.modelname}_{model.name}"
    for a in list(spec.actuators):
        if a.name not in SEED_ACTUATED:
            spec.delete(a)
    for name in SEED_BODIES:
        spec.delete(spec.body(name))
    for name in SEED_GEOMS:
        spec.delete(spec.geom(name))
    for side in SIDES:
        _attach(spec, model, side)
        _wrist_camera(spec, side)
        _pedestal(spec, model, side)
        for g in _arm_geoms(spec, side):
            if g.contype or g.conaffinity:
                g.contype, g.conaffinity = ARM_CONTYPE, ARM_CONAFFINITY
    compiled = spec.compile()
    return compiled, _portable_xml(spec, model)


def _portable_xml(spec: mujoco.MjSpec, model: ArmModel) -> str:
    """The scene's MJCF with the model package's install folder written as `<distribution>-<version>:` (what the
    model hash covers: the same model on another machine hashes the same)."""
    from cdpr_gym.follower.models import package_dir

    root = str(package_dir(model.module, model.name))
    return spec.to_xml().replace(root, f"{model.distribution}-{model.version}:")


def compose_scene(scene: str, model: ArmModel) -> tuple[mujoco.MjModel, str]:
    """Compiled model of a task scene (one of cdpr_gym.follower.scene.SCENES) with `model`'s two arms, and its
    portable MJCF text; a copy of the process's cached compile."""
    compiled, xml = _compose(scene, model)
    return copy.deepcopy(compiled), xml


@functools.cache
def _compose_ik(model: ArmModel) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.modelname = f"ik_{model.name}"
    spec.compiler.degree = False
    for side in SIDES:
        _attach(spec, model, side)
    for group in (spec.actuators, spec.tendons, spec.equalities, spec.excludes, spec.sensors):
        for el in list(group):
            spec.delete(el)
    arm_joints = {f"{s}/{j}" for s in SIDES for j in model.joints}
    for j in list(spec.joints):
        if j.name not in arm_joints:
            spec.delete(j)
    for g in list(spec.geoms):
        distal = any(part in g.parent.name for part in model.distal)
        if not (distal and (g.contype or g.conaffinity)):
            spec.delete(g)
    used = {g.meshname for g in spec.geoms}
    for mesh in list(spec.meshes):
        if mesh.name not in used:
            spec.delete(mesh)
    return spec.compile()


def compose_ik_model(model: ArmModel) -> mujoco.MjModel:
    """The IK model of `model`'s two arms (q = left joints ‖ right joints); a copy of the process's cached compile."""
    return copy.deepcopy(_compose_ik(model))
