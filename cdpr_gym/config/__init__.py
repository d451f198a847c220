"""Shipped YAML configs (geometries, Dynamixel buses, emulator) and the one YAML loader every config uses."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from cdpr_gym.errors import ConfigError

__all__ = ["SIDES", "load_yaml", "shipped", "geometry_variant"]

SIDES = ("left", "right")  # hand order everywhere: state, action, names


def shipped(name: str) -> Path:
    """Path of a shipped config file, e.g. `shipped("cdpr_left.yaml")`."""
    return Path(str(resources.files("cdpr_gym.config").joinpath(name)))


def geometry_variant(name: str) -> tuple[Path, Path]:
    """The (left, right) YAML paths of a shipped geometry variant cdpr_<side>_NAME.yaml ('default': the
    shipped cdpr_<side>.yaml); a ConfigError naming it if there is none."""
    paths = tuple(shipped(f"cdpr_{s}.yaml" if name == "default" else f"cdpr_{s}_{name}.yaml") for s in SIDES)
    if not all(p.exists() for p in paths):
        raise ConfigError(f"geometry: no shipped variant {name!r} (cdpr_<side>_{name}.yaml)")
    return paths


def load_yaml(path: str | Path) -> dict[str, Any]:
    """A YAML file's top-level mapping. Missing file, bad YAML or a non-mapping is a ConfigError naming the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:  # one line: the parser's own message spans several, with the source quoted
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ConfigError(f"{path}: not valid YAML{where} ({getattr(exc, 'problem', None) or exc})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data
