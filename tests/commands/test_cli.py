"""The `cdpr` CLI: lazy dispatch, help, a quick workspace run with --json, the benchmark registry."""

import importlib
import json
import subprocess
import sys

import pytest

from cdpr_gym.benchmarks import BENCHMARKS
from cdpr_gym.cli import COMMANDS, main

HEAVY = ("mujoco", "torch", "lerobot")  # what `--help` must not load (gymnasium: `import cdpr_gym` registers the envs)


def _cdpr(*args):
    return subprocess.run([sys.executable, "-m", "cdpr_gym.cli", *args], capture_output=True, text=True, timeout=300)


def test_help_lists_every_command_without_importing_them():
    r = _cdpr("--help")
    assert r.returncode == 0
    for name in COMMANDS:
        assert name in r.stdout
    probe = "import sys, cdpr_gym.cli as c; c._top_parser(); print('mujoco' in sys.modules, 'torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_every_command_help_imports_no_heavy_library():
    """`cdpr X --help` for every X, one after another in a fresh interpreter: which heavy modules each loaded."""
    probe = f"""
import contextlib, io, json, sys
from cdpr_gym.cli import COMMANDS, main
loaded = {{}}
for name in COMMANDS:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        main([name, "--help"])
    assert "usage: cdpr " + name in out.getvalue(), name
    loaded[name] = [m for m in {HEAVY!r} if m in sys.modules]
print(json.dumps(loaded))
"""
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    loaded = json.loads(r.stdout)
    assert set(loaded) == set(COMMANDS)
    assert loaded == {name: [] for name in COMMANDS}


def test_unknown_command_is_a_clear_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["fly"])
    assert exc.value.code == 2
    assert "unknown command 'fly'" in capsys.readouterr().err


def test_workspace_command_writes_json_and_png(tmp_path):
    r = _cdpr("workspace", "--side", "left", "--spacing", "0.08", "--out", str(tmp_path), "--json",
              str(tmp_path / "ws.json"))
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "ws.json").read_text())["cdpr_left"]
    # the default layout relies on passive orientation: its fixture is judged at the passive orientation
    assert summary["tension_mode"] == "nominal" and summary["fixture_renderable"], summary
    assert summary["nominal_mode"]["passive_below_15_fraction_fixture"] == 1.0
    assert summary["zero_orientation_litres"] > 30
    assert (tmp_path / "cdpr_left_workspace.png").stat().st_size > 10_000


def test_bad_arguments_name_the_option(tmp_path):
    r = _cdpr("workspace", "--spacing", "-1", "--out", str(tmp_path))
    assert r.returncode != 0 and "--spacing" in r.stderr


def test_bench_help_lists_the_registry_and_each_entry_resolves(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name, (target, text) in BENCHMARKS.items():
        assert f"{name:<8} {text}" in out
        module, function = target.split(":")
        assert callable(getattr(importlib.import_module(module), function)), target
