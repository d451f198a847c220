"""The layers only point down: every module's imports (top-level and function-local, parsed with `ast`) obey
the design card's rules — CLI/benchmarks → recorder, policies → envs, master → core, follower."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE_ALLOWED = ("numpy", "scipy", "yaml", "cdpr_gym.core", "cdpr_gym.config", "cdpr_gym.errors")
CLI_LAYER = ("cdpr_gym/commands/", "cdpr_gym/benchmarks/", "cdpr_gym/plugins/", "cdpr_gym/cli.py")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, package: str | None = None) -> set[str]:
    """Absolute names of every module `path` imports, anywhere in the file (relative imports resolved against
    `package`, by default the package the file lies in); `from pkg import name` also counts as `pkg.name`."""
    tree = ast.parse(path.read_text(), filename=str(path))
    if package is None:
        package = _module_name(path) if path.name == "__init__.py" else _module_name(path).rpartition(".")[0]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            names.add(module)
            names.update(f"{module}.{a.name}" for a in node.names)  # `from pkg import module`
    return names


def modules(*folders: str) -> list[Path]:
    return sorted(p for f in folders for p in (ROOT / f).rglob("*.py"))


def _within(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _offences(paths: list[Path], forbidden) -> list[str]:
    out = []
    for p in paths:
        bad = sorted(n for n in imports(p) if forbidden(n))
        if bad:
            out.append(f"{p.relative_to(ROOT)}: {', '.join(bad)}")
    return out


def test_the_parser_sees_function_local_relative_and_type_checking_imports(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("from typing import TYPE_CHECKING\nfrom . import fk\nfrom ..master import sim\n\n"
                     "if TYPE_CHECKING:\n    import mujoco\n\ndef f():\n    import torch\n")
    found = imports(probe, package="cdpr_gym.core")
    assert {"cdpr_gym.core.fk", "cdpr_gym.master.sim", "mujoco", "torch"} <= found


def test_the_core_imports_only_stdlib_numpy_scipy_yaml_and_itself():
    def forbidden(name: str) -> bool:
        top = name.split(".")[0]
        if top in sys.stdlib_module_names and top != "cdpr_gym":
            return False
        return not _within(name, CORE_ALLOWED)

    assert _offences(modules("cdpr_gym/core"), forbidden) == []


def test_below_the_cli_layer_nothing_imports_recorder_or_policies():
    paths = [p for p in modules("cdpr_gym") if not str(p.relative_to(ROOT)).startswith(CLI_LAYER)]
    assert any("master" in str(p) for p in paths) and any("envs" in str(p) for p in paths)
    assert _offences(paths, lambda n: _within(n, ("recorder", "policies"))) == []


def test_the_recorder_never_imports_policies():
    assert _offences(modules("recorder"), lambda n: _within(n, ("policies",))) == []


def test_the_follower_and_the_envs_know_nothing_of_the_master():
    assert _offences(modules("cdpr_gym/envs", "cdpr_gym/follower"), lambda n: _within(n, ("cdpr_gym.master",))) == []


def test_the_follower_imports_no_envs():
    assert _offences(modules("cdpr_gym/follower"), lambda n: _within(n, ("cdpr_gym.envs",))) == []

