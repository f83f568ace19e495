"""Point times on the grid and the incremental phase chain's placements."""

import numpy as np

from spejbl_gait_planner.walk.phase_chain import PhaseChain
from spejbl_gait_planner.walker.timeline import grid_floor, MIN_GAP, point_times


def test_point_times_lie_on_the_grid_plus_the_phase_boundaries():
    times = point_times(0.123, 0.5005, 100.0, first=True)
    assert times[0] == 0.123 and times[-1] == 0.5005
    inner = times[1:-1]
    np.testing.assert_allclose(inner * 100.0, np.round(inner * 100.0), atol=1e-9)
    assert inner[0] == 0.13 and inner[-1] == 0.5  # 0.5 is 0.5 ms before the end: kept
    assert np.all(np.diff(times) >= MIN_GAP)
    assert point_times(0.1, 0.10005, 100.0, first=False).tolist() == [0.10005]
    assert grid_floor(0.129999, 100.0) == 0.12 and grid_floor(0.13, 100.0) == 0.13


def test_placing_phases_agrees_with_chaining_them(scripted):
    """PhaseChain.place (the walker's, no sampling) puts phases where append does."""
    walker = scripted.walker
    prepared = walker.prepared
    phases = [p.phase for p in walker.phases[:14]]
    placed, appended = PhaseChain(prepared.robot, prepared.rule), PhaseChain(
        prepared.robot, prepared.rule)
    for phase, planned in zip(phases, walker.phases):
        placement = placed.place(phase, planned.placement.duration)
        span = appended.append(phase)
        assert span.mirrored == placement.mirrored
        assert abs(span.start_time - placement.start_time) <= 1e-12
        np.testing.assert_allclose(appended.sole, placement.sole, atol=1e-12)
        np.testing.assert_allclose(planned.placement.sole, placement.sole, atol=1e-12)
