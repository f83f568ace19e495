"""The feasible command region's figure and the report of what is infeasible and why."""

from spejbl_gait_planner.library.figures import coverage_report, plot_region

from library_helpers import synthetic_entries, synthetic_spec


def test_the_report_counts_coverage_and_names_every_infeasible_entry_with_its_reason(tmp_path):
    entries = synthetic_entries(synthetic_spec(), infeasible=("gait_vx0.10_vy+0.00_wz-0.20",))
    text = coverage_report(entries)
    assert "gaits: 8 of 9 verified feasible" in text
    assert "infeasible: gait_vx0.10_vy+0.00_wz-0.20: torque violated by 0.1" in text
    assert "transitions: 20 of 24 verified feasible" in text
    path = plot_region(entries, tmp_path)
    assert path.is_file() and path.stat().st_size > 10_000
