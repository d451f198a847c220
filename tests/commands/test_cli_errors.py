"""Bad input on the `cdpr` CLI: one line on stderr, `cdpr <cmd>: <message>`, exit 2; `--debug` re-raises."""

import pytest

from cdpr_gym.cli import main
from cdpr_gym.errors import DatasetError, UnknownNameError
from tests.commands.one_line import one_line_error


def test_missing_geometry_file(capsys, tmp_path):
    line = one_line_error(capsys, ["workspace", "--geometry", str(tmp_path / "missing.yaml")])
    assert "missing.yaml" in line


def test_a_json_path_that_cannot_be_written_is_one_line_naming_it(capsys, tmp_path):
    (tmp_path / "file").write_text("")
    line = one_line_error(capsys, ["workspace", "--side", "left", "--spacing", "0.2", "--out", str(tmp_path / "ws"),
                                   "--json", str(tmp_path / "file" / "ws.json")])
    assert "--json" in line and "file/ws.json" in line


def test_unknown_task(capsys, tmp_path):
    assert "unknown task 'bogus'" in one_line_error(capsys, ["demo", "--task", "bogus", "--out", str(tmp_path)])
    line = one_line_error(capsys, ["record", "--task", "bogus", "--root", str(tmp_path / "ds")])
    assert "unknown task 'bogus'" in line and "pick_place" in line
    assert not (tmp_path / "ds").exists()


def test_unknown_camera(capsys, tmp_path):
    line = one_line_error(capsys, ["record", "--task", "pick_place", "--root", str(tmp_path / "ds"),
                                    "--cameras", "head,nose"])
    assert "unknown camera 'nose'" in line and "left_wrist" in line
    assert not (tmp_path / "ds").exists()


@pytest.mark.parametrize("value", ["0", "-3"])
def test_record_rejects_non_positive_max_steps(capsys, tmp_path, value):
    line = one_line_error(capsys, ["record", "--task", "pick_place", "--root", str(tmp_path / "ds"),
                                    "--max-steps", value])
    assert "--max-steps" in line and value in line
    assert not (tmp_path / "ds").exists()


def test_replay_of_a_missing_dataset(capsys):
    assert "/nonexistent" in one_line_error(capsys, ["replay", "--root", "/nonexistent", "--episode", "0"])


def test_debug_shows_the_error_itself(tmp_path):
    with pytest.raises(DatasetError):
        main(["--debug", "replay", "--root", "/nonexistent", "--episode", "0"])
    with pytest.raises(UnknownNameError):
        main(["record", "--task", "bogus", "--root", str(tmp_path / "ds"), "--debug"])


def test_experts_loop_options_are_validated(capsys):
    experts = ["experts", "--task", "pick_place"]
    assert "loop rate" in one_line_error(capsys, [*experts, "--episodes", "1", "--loop-rate", "300"])
    assert "drop --direct" in one_line_error(capsys, [*experts, "--direct", "--loop-rate", "100"])
    assert "needs --tension-mode measured" in one_line_error(
        capsys, ["experts", "--task", "pick_place", "--orientation-hold", "on", "--tension-mode", "nominal"])
    assert "seconds" in one_line_error(capsys, ["experts", "--task", "pick_place", "--loop-latency", "-1"])
    assert "twisty" in one_line_error(capsys, ["experts", "--task", "pick_place", "--geometry", "twisty"])
