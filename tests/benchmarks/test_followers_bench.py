"""`cdpr bench followers`: its cases have the benchmark shape and the per-follower summary the README table needs
(one follower here; the measured values are not asserted)."""

from cdpr_gym.benchmarks.followers import run


def test_the_followers_benchmark_reports_cases_and_a_summary_per_follower():
    report = run(followers=("panda",))
    assert [c["case"] for c in report["cases"]] == ["panda: mink IK per step, both arms, p50",
                                                   "panda: mink IK per step, both arms, p99",
                                                   "panda: env step, state only"]
    for c in report["cases"]:
        assert {"case", "ours", "anchor", "unit", "ratio"} <= set(c) and c["ours"] > 0 and c["ratio"] > 0
    assert set(report["followers"]) == {"seed", "panda"}
    assert set(report["followers"]["panda"]) == {"ik_ms_p50", "ik_ms_p99", "steps_per_s", "tracking_mm_p50",
                                                 "tracking_mm_p99", "expert_success_seed0"}
    assert len(report["load_average"]) == 3
