"""The house: layers only point down, no module imports itself back (no import circle, function-local and
TYPE_CHECKING imports included), no module is over ~600 lines, and the tests mirror the tree. Every import is read
with `ast` from the files, wherever it stands in them."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("cdpr_gym", "recorder", "policies")
CORE_ALLOWED = ("numpy", "scipy", "yaml", "cdpr_gym.core", "cdpr_gym.config", "cdpr_gym.errors")
MAX_LINES = 600
#: each package's floor: a module imports only from floors below its own, or from its own package
FLOORS = {
    "cdpr_gym.errors": 0, "cdpr_gym.config": 0.5, "cdpr_gym.timing": 0.5, "cdpr_gym.processes": 0.5,
    "cdpr_gym.core": 1,
    "cdpr_gym.follower": 2,
    "cdpr_gym.envs": 3, "cdpr_gym.master": 3,
    "cdpr_gym.inputs": 3.5,
    "cdpr_gym.registration": 4, "cdpr_gym.teleop": 4, "cdpr_gym.view": 4,
    "recorder": 5, "cdpr_gym.studies": 5, "cdpr_gym.testbench": 5,
    "policies": 6,
    "cdpr_gym.benchmarks": 6.5, "cdpr_gym.plugins": 6.5,
    "cdpr_gym.commands": 7, "cdpr_gym.cli": 7,
}
FACES = ("cdpr_gym",)  # package faces that import what they present (cdpr_gym registers the envs)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_modules() -> dict[str, Path]:
    """Every module of the project's packages (not the installed lerobot plugin shim), by dotted name."""
    paths = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py") if "lerobot_robot_cdpr" not in p.parts]
    return {module_name(p): p for p in sorted(paths)}


def imports(path: Path, package: str | None = None) -> set[str]:
    """Absolute names of every module `path` imports, anywhere in the file (relative imports resolved against
    `package`, by default the package the file lies in); `from pkg import name` also counts as `pkg.name`."""
    tree = ast.parse(path.read_text(), filename=str(path))
    if package is None:
        package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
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


def import_graph() -> dict[str, set[str]]:
    """Module → the project modules it imports (a name imported from a package is that package's face, unless
    the name is a module of it)."""
    mods = project_modules()
    graph = {}
    for name, path in mods.items():
        graph[name] = {n for n in imports(path) if n in mods and n != name}
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles: strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in graph:
        if v not in index:
            visit(v)
    return out


def _within(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def floor_of(name: str) -> tuple[str, float] | None:
    """The (package, floor) a module lies on: the longest FLOORS entry it is within."""
    best = max((p for p in FLOORS if _within(name, (p,))), key=len, default=None)
    return None if best is None else (best, FLOORS[best])


def _offences(forbidden, importers=None) -> list[str]:
    out = []
    for name, path in project_modules().items():
        if importers is not None and not importers(name):
            continue
        bad = sorted(n for n in imports(path) if forbidden(name, n))
        if bad:
            out.append(f"{path.relative_to(ROOT)}: {', '.join(bad)}")
    return out


def test_the_parser_sees_function_local_relative_and_type_checking_imports(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("from typing import TYPE_CHECKING\nfrom . import fk\nfrom ..master import sim\n\n"
                     "if TYPE_CHECKING:\n    import mujoco\n\ndef f():\n    import torch\n")
    found = imports(probe, package="cdpr_gym.core")
    assert {"cdpr_gym.core.fk", "cdpr_gym.master.sim", "mujoco", "torch"} <= found


def test_the_circle_finder_finds_a_circle_closed_by_a_function_local_import():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle_anywhere():
    graph = import_graph()
    assert {"cdpr_gym.teleop.runner", "cdpr_gym.core.geometry", "recorder.session"} <= set(graph)
    assert circles(graph) == []


def test_no_module_is_over_600_lines():
    long = {n: len(p.read_text().splitlines()) for n, p in project_modules().items()}
    assert {n: k for n, k in long.items() if k > MAX_LINES} == {}


def test_every_module_lies_on_a_floor_and_imports_only_from_floors_below_or_its_own_package():
    mods = project_modules()
    assert [n for n in mods if n not in FACES and floor_of(n) is None] == []

    def upward(importer: str, name: str) -> bool:
        if importer in FACES or name not in mods:
            return False
        (pi, fi), (pn, fn) = floor_of(importer), floor_of(name)
        return pi != pn and fn >= fi

    assert _offences(upward) == []


def test_the_core_imports_only_stdlib_numpy_scipy_yaml_and_itself():
    def forbidden(importer: str, name: str) -> bool:
        top = name.split(".")[0]
        if top in sys.stdlib_module_names and top != "cdpr_gym":
            return False
        return not _within(name, CORE_ALLOWED)

    assert _offences(forbidden, lambda m: _within(m, ("cdpr_gym.core",))) == []


def test_the_test_equipment_is_imported_by_benchmarks_and_commands_only():
    users = ("cdpr_gym.testbench", "cdpr_gym.benchmarks", "cdpr_gym.commands")
    assert _offences(lambda imp, n: _within(n, ("cdpr_gym.testbench",)), lambda m: not _within(m, users)) == []


def test_the_view_is_imported_by_commands_and_the_recorder_session_only():
    users = ("cdpr_gym.view", "cdpr_gym.commands", "recorder.session")
    assert _offences(lambda imp, n: _within(n, ("cdpr_gym.view",)), lambda m: not _within(m, users)) == []


def test_the_master_devices_know_nothing_of_the_loop_runtime_ui_or_follower():
    above = ("cdpr_gym.teleop", "cdpr_gym.view", "cdpr_gym.inputs", "cdpr_gym.envs", "cdpr_gym.follower")
    assert _offences(lambda imp, n: _within(n, above), lambda m: _within(m, ("cdpr_gym.master",))) == []


def test_below_the_cli_layer_nothing_imports_recorder_or_policies():
    below = lambda m: _within(m, ("cdpr_gym",)) and floor_of(m) is not None and floor_of(m)[1] < 6.5  # noqa: E731
    assert _offences(lambda imp, n: _within(n, ("recorder", "policies")), below) == []
    assert _offences(lambda imp, n: _within(n, ("policies",)), lambda m: _within(m, ("recorder",))) == []


def test_the_follower_and_the_envs_know_nothing_of_the_master():
    envs = lambda m: _within(m, ("cdpr_gym.envs", "cdpr_gym.follower"))  # noqa: E731
    assert _offences(lambda imp, n: _within(n, ("cdpr_gym.master", "cdpr_gym.teleop")), envs) == []
    follower = lambda m: _within(m, ("cdpr_gym.follower",))  # noqa: E731
    assert _offences(lambda imp, n: _within(n, ("cdpr_gym.envs",)), follower) == []


def test_the_tests_mirror_the_tree_and_only_the_cli_tests_import_commands():
    tests = sorted((ROOT / "tests").rglob("test_*.py"))
    folders = {p.parent.relative_to(ROOT / "tests").as_posix() for p in tests} - {"."}
    assert folders, "tests/ has no subfolders"
    for folder in folders:  # tests/teleop/ tests cdpr_gym/teleop, tests/recorder/ tests recorder/, ...
        assert (ROOT / folder).is_dir() or (ROOT / "cdpr_gym" / folder).is_dir(), folder
    bad = [f"{p.relative_to(ROOT)}: {', '.join(sorted(n for n in imports(p) if _within(n, ('cdpr_gym.commands',))))}"
           for p in tests if "commands" not in p.parts and any(_within(n, ("cdpr_gym.commands",)) for n in imports(p))]
    assert bad == []


def test_every_folder_with_modules_is_a_package_setuptools_finds():
    folders = {p.parent for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    assert sorted(str(f.relative_to(ROOT)) for f in folders if not (f / "__init__.py").exists()) == []
