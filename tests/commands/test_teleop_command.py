"""`cdpr teleop` and `cdpr experts` on bad input: one line naming the option and the choices that exist."""

import pytest

from cdpr_gym.cli import main


def _error(capsys, argv: list[str]) -> str:
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_teleop_human_on_the_sim_master_names_the_operators_teleop_takes(capsys):
    line = _error(capsys, ["teleop", "--operator", "human", "--view", "none", "--seconds", "1"])
    assert "--operator human" in line and "scripted or keyboard" in line and "--master dynamixel" in line
    assert "agent" not in line  # teleop has no agent operator to suggest


@pytest.mark.parametrize("value", ["-1", "0", "nan", "inf"])
def test_teleop_seconds_must_be_a_positive_duration(capsys, value):
    assert "--seconds" in _error(capsys, ["teleop", "--view", "none", "--seconds", value])


@pytest.mark.parametrize("value", ["-1", "nan"])
def test_experts_loop_latency_must_be_finite_and_not_negative(capsys, value):
    assert "--loop-latency" in _error(capsys, ["experts", "--task", "pick_place", "--loop-latency", value])
