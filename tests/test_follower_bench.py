"""Env benchmark plumbing (tiny step counts; rates are not asserted)."""

from cdpr_gym.benchmarks import env as bench


def test_ours_rates_are_measured_for_both_cases():
    assert bench.ours_steps_per_second("state", 3) > 0
    assert bench.ours_steps_per_second("pixels_agent_pos", 2) > 0


def test_case_ratio_and_missing_anchor():
    case = bench._case("x", 30.0, 10.0, "n")
    assert case["ratio"] == 3.0 and case["unit"] == "steps/s"
    assert bench._case("x", 30.0, None, "n")["ratio"] is None
