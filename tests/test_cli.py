"""The `cdpr` CLI: lazy dispatch, help, a quick workspace run with --json, clear errors."""

import json
import subprocess
import sys

from cdpr_gym.cli import COMMANDS, main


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


def test_unknown_command_is_a_clear_error(capsys):
    try:
        main(["fly"])
    except SystemExit as exc:
        assert exc.code == 2
    assert "unknown command 'fly'" in capsys.readouterr().err


def test_workspace_command_writes_json_and_png(tmp_path):
    r = _cdpr("workspace", "--side", "left", "--spacing", "0.08", "--out", str(tmp_path), "--json",
              str(tmp_path / "ws.json"))
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "ws.json").read_text())["cdpr_left"]
    assert summary["fixture_inside"] and summary["zero_orientation_litres"] > 30
    assert (tmp_path / "cdpr_left_workspace.png").stat().st_size > 10_000


def test_bad_arguments_name_the_option(tmp_path):
    r = _cdpr("workspace", "--spacing", "-1", "--out", str(tmp_path))
    assert r.returncode != 0 and "--spacing" in r.stderr
