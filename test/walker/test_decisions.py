"""The decision log rebuilds the walker's walk table with a freshly prepared library."""

import numpy as np
import pytest

from spejbl_gait_planner.walker.decisions import walk_from_decisions
from spejbl_gait_planner.walker.walker import Decision


def test_walk_from_decisions_reproduces_the_walkers_table(scripted, library_dir):
    walker = scripted.walker
    own = walker.table()
    rebuilt = walk_from_decisions(library_dir, walker.decisions)  # replans start and stop
    assert rebuilt.phase == own.phase and rebuilt.stance == own.stance
    for name in ('t', 'pelvis_position', 'pelvis_orientation', 'q', 'dq', 'tau'):
        np.testing.assert_allclose(getattr(rebuilt, name), getattr(own, name), atol=1e-9,
                                   rtol=0, err_msg=name)


def test_the_log_names_each_phase_and_its_times_join(scripted):
    decisions = scripted.walker.decisions
    assert [d.index for d in decisions] == list(range(len(decisions)))
    for a, b in zip(decisions, decisions[1:]):
        assert abs(a.start + a.duration - b.start) <= 1e-9
    assert all(d.decision_s >= 0.0 for d in decisions)
    transitions = [d for d in decisions if d.phase == 'gait_transition']
    assert transitions and all(d.source and d.target for d in transitions)


def test_a_decision_the_library_lacks_is_refused_naming_it(scripted, library_dir):
    walker = scripted.walker
    bad = list(walker.decisions)
    d = next(d for d in bad if d.phase == 'gait_transition')
    bad[d.index] = Decision(d.index, d.start, d.duration, d.phase, d.gait, 'gait_nowhere',
                            d.target, d.command, 0.0)
    with pytest.raises(ValueError, match=f'decision {d.index} .*gait_nowhere'):
        walk_from_decisions(library_dir, bad, prepared=walker.prepared)
    with pytest.raises(ValueError, match='empty'):
        walk_from_decisions(library_dir, [])
