"""Starting from standing onto a turning library gait and stopping from it, verified."""

import numpy as np

from spejbl_gait_planner.library.start_stop import plan_start, plan_stop
from spejbl_gait_planner.options import GaitOptions

from helpers import spejbl
from stride_helpers import neighbour_strides


def test_start_and_stop_join_a_turning_gait_and_every_phase_is_verified():
    turning = neighbour_strides()[1].stride
    first = turning.half_steps[0]
    start = plan_start(spejbl(), GaitOptions(), turning)
    assert all(phase.feasible for phase in start.report.phases)
    q, dq, _ = start.half_step.sample(np.array([0.0, start.half_step.duration]))
    assert np.abs(dq[0]).max() <= 1e-9  # from rest
    assert np.abs(q[1] - first.q_final).max() <= 1e-9  # onto the gait's pre-impact state
    assert np.abs(dq[1] - first.dq_before_impact).max() <= 1e-9
    stop = plan_stop(spejbl(), GaitOptions(), turning)
    assert all(phase.feasible for phase in stop.report.phases)
    q, dq, _ = stop.half_step.sample(np.array([0.0, stop.half_step.duration]))
    assert np.abs(q[0] - first.q_initial).max() <= 1e-9  # from the gait's post-impact state
    assert np.abs(dq[0] - first.dq_initial).max() <= 1e-9
