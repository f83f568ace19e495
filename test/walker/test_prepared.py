"""The prepared library: every stride and transition ready, the start and stop planned."""

import numpy as np

from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.walk.phase_chain import SingleSupportPhase


def test_every_gait_and_transition_is_prepared_with_its_landing_pose(scripted):
    prepared = scripted.walker.prepared
    library = prepared.source.library
    assert set(prepared.strides) == set(library.names)
    assert set(prepared.hops) == set(library.transitions)
    assert prepared.start_gait.name == library.nearest((0.2, 0.0, 0.0)).entry.row['name']
    for phases in [*prepared.strides.values(), *prepared.hops.values()]:
        for phase in phases:
            assert isinstance(phase, SingleSupportPhase)
            half_step = phase.half_step
            q_end = np.asarray(half_step.sample(np.array([half_step.duration]))[0])[-1]
            landing = frame_placements(prepared.robot, q_end, ['l_sole'])['l_sole']
            np.testing.assert_allclose(prepared.swing(phase), landing, atol=1e-12)


def test_the_stop_ends_in_the_pose_the_start_leaves(scripted):
    prepared = scripted.walker.prepared
    assert prepared.restart_error <= 1e-9
    assert np.abs(prepared.start.double_support[0].dq[0]).max() <= 1e-9
    assert np.abs(prepared.stop.double_support[-1].dq[-1]).max() <= 1e-9
    names = [getattr(p, 'name', '') or p.phase.name for p in prepared.stop_phases]
    assert names == ['termination', 'settle', 'standing']
