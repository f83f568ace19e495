"""Termination: the landing impact with both soles down, then the settle to standing at rest."""

from __future__ import annotations

from double_support_helpers import landing, rule, standing
from helpers import spejbl
import numpy as np
import pytest
from spejbl_gait_planner.gait.double_support_phase import PhaseError, sample_double_support
from spejbl_gait_planner.gait.phase_verification import verify_double_support
from spejbl_gait_planner.gait.standing_phases import SETTLE, settle_phase
from spejbl_gait_planner.robot.double_support import closure_jacobian
from spejbl_gait_planner.robot.double_support_impact import double_support_impact
from spejbl_gait_planner.robot.kinematics import frame_placements


@pytest.fixture(scope="module", params=[0, 1, 2])
def settled(request):
    """Impact of a landing in the standing stance, and the settle that follows."""
    robot = spejbl()
    q, dq, ddq = landing(request.param)
    impact = double_support_impact(robot, q, dq, cop_margin=rule().cop_margin,
                                   ddq_before=ddq).check()
    phase = settle_phase(robot, q, impact.dq_after, standing())
    return impact, sample_double_support(robot, phase, rule())


def test_the_settle_starts_in_the_post_impact_state_exactly(settled) -> None:
    impact, samples = settled
    robot = spejbl()
    np.testing.assert_allclose(samples.q[0], impact.q, atol=1e-9)
    np.testing.assert_allclose(samples.dq[0], impact.dq_after, atol=1e-9)
    twist = closure_jacobian(robot, impact.q) @ impact.dq_after
    assert np.abs(twist[:6]).max() > 1e-2  # the pelvis is moving after the impact


def test_the_settle_ends_at_rest_in_the_standing_pose(settled) -> None:
    _, samples = settled
    np.testing.assert_allclose(samples.q[-1], standing().q, atol=1e-9)
    np.testing.assert_allclose(samples.dq[-1], 0.0, atol=1e-9)
    np.testing.assert_allclose(samples.ddq[-1], 0.0, atol=1e-9)
    pelvis = frame_placements(spejbl(), samples.q[-1], ["pelvis"])["pelvis"]
    np.testing.assert_allclose(pelvis, standing().pose.pelvis_pose(), atol=1e-12)


def test_the_settle_keeps_both_soles_fixed_and_passes_the_dense_verification(settled) -> None:
    _, samples = settled
    robot = spejbl()
    data = robot.new_data()
    for q in samples.q:
        placements = frame_placements(robot, q, ["r_sole", "l_sole"], data)
        np.testing.assert_allclose(placements["r_sole"], np.eye(4), atol=1e-10)
        np.testing.assert_allclose(placements["l_sole"], standing().left_sole, atol=1e-10)
    report = verify_double_support(robot, samples).check()
    assert report.phase == SETTLE and report.feasible
    assert min(report.end_normal_forces) > 0.3 * robot.weight  # standing on both feet
    assert "left normal force cap" not in {m.constraint for m in report.margins}


def test_a_landing_elsewhere_than_the_standing_stance_is_refused() -> None:
    robot = spejbl()
    q, dq, _ = landing(0)
    other = standing()
    moved = other.pose.pelvis_pose()
    sole = other.left_sole.copy()
    sole[0, 3] += 0.03
    from spejbl_gait_planner.robot.kinematics import whole_body_configuration
    q_elsewhere = whole_body_configuration(robot, moved, sole)
    with pytest.raises(PhaseError, match="phase 'settle': left sole placement"):
        settle_phase(robot, q_elsewhere, np.zeros(12), other)
    with pytest.raises(PhaseError, match="duration"):
        settle_phase(robot, q, dq, other, duration=0.0)
