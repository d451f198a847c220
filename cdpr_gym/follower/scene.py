"""Loading of the follower scenes (MJCF under assets/) and the hash that identifies a compiled model."""

from __future__ import annotations

import hashlib
from pathlib import Path

import mujoco

ASSETS = Path(__file__).resolve().parent / "assets"
SCENES = ("pick_place", "tube_sorting", "handover", "pen_uncap")


def load_scene(name: str) -> tuple[mujoco.MjModel, str]:
    """Compiled model of the scene `name` (one of SCENES) and its full MJCF text (includes resolved)."""
    if name not in SCENES:
        raise ValueError(f"scene: unknown scene {name!r}; choose from {', '.join(SCENES)}")
    spec = mujoco.MjSpec.from_file(str(ASSETS / f"{name}.xml"))
    model = spec.compile()
    return model, spec.to_xml()


def xml_hash(xml: str) -> str:
    """sha256 (hex) of a model's MJCF text."""
    return hashlib.sha256(xml.encode()).hexdigest()
