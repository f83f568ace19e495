"""The walker benchmark drives a scripted walk to rest and reports its decision times."""

from spejbl_gait_planner.walker.benchmark import benchmark_walker


def test_a_short_benchmark_walks_to_rest_and_reports_the_decisions(library_dir):
    results = benchmark_walker(library_dir, duration=6.0)
    assert results['walker_decisions'] >= 4
    assert results['walker_walk_s'] >= 6.0
    assert 0.0 <= results['walker_decision_p50_ms'] <= results['walker_decision_p99_ms']
    assert results['walker_decision_p99_ms'] <= results['walker_decision_max_ms']
