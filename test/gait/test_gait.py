"""Cyclic half step: chaining two half steps in the world frame closes the gait."""

import numpy as np
import pinocchio as pin
import pytest

from spejbl_gait_planner.robot.frames import R_REP_FROM_PAPER, SAGITTAL_MIRROR
from spejbl_gait_planner.gait.half_step import build_half_step, cycle_displacement
from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.gait.parameters import GaitParameters, LAYOUT

from helpers import spejbl

#: Physical frames and their names in the mirrored (other-foot) description.
MIRROR_NAMES = {"pelvis": "pelvis", "r_hip": "l_hip", "l_hip": "r_hip", "r_knee": "l_knee",
                "l_knee": "r_knee", "r_ankle": "l_ankle", "l_ankle": "r_ankle",
                "torso_com": "torso_com"}


def _random_parameters(seed):
    robot = spejbl()
    base = initial_parameters(robot, GaitOptions()).to_vector()
    rng = np.random.default_rng(seed)
    noise = rng.normal(scale=0.03, size=base.size)
    noise[LAYOUT["pose"]] *= 0.2
    return GaitParameters.from_vector(base + noise)


def _point_states(robot, q, base_velocity, dq):
    """World positions and velocities of the named frames, right sole at the origin."""
    data = robot.model.createData()
    configuration = robot.pin_configuration(q)
    velocity = np.concatenate([R_REP_FROM_PAPER.T @ base_velocity[:3],
                               R_REP_FROM_PAPER.T @ base_velocity[3:], dq])
    pin.forwardKinematics(robot.model, data, configuration, velocity)
    pin.updateFramePlacements(robot.model, data)
    states = {}
    for name in MIRROR_NAMES:
        frame_id = robot.model.getFrameId(name)
        linear = pin.getFrameVelocity(robot.model, data, frame_id,
                                      pin.LOCAL_WORLD_ALIGNED).linear
        states[name] = (data.oMf[frame_id].translation.copy(), linear.copy())
    return states


@pytest.mark.parametrize("seed", [40, 41, 42])
def test_two_half_steps_chain_continuously_in_the_world(seed):
    robot = spejbl()
    step = build_half_step(robot, _random_parameters(seed), 0.58)
    # end of half step 1, just after impact: right foot may move, left sole at rest
    after = _point_states(robot, step.q_final, step.impact.stance_foot_velocity_after,
                          step.impact.dq_after)
    # start of half step 2: the mirrored description rooted at the left sole
    q0, dq0, _ = step.sample(np.array([0.0]))
    start = _point_states(robot, q0[0], np.zeros(6), dq0[0])
    left_sole = step.step
    rotation = left_sole[:3, :3] @ SAGITTAL_MIRROR
    for name, other in MIRROR_NAMES.items():
        position = left_sole[:3, 3] + rotation @ start[other][0]
        velocity = rotation @ start[other][1]
        assert np.allclose(position, after[name][0], atol=1e-9), name
        assert np.allclose(velocity, after[name][1], atol=1e-9), name


def test_spline_ends_match_the_cyclic_conditions():
    robot = spejbl()
    step = build_half_step(robot, _random_parameters(43), 0.58)
    q, dq, _ = step.sample(np.array([0.0, 0.58]))
    assert np.allclose(q[0], step.q_initial, atol=1e-12)
    assert np.allclose(q[1], robot.exchange @ step.q_initial, atol=1e-12)
    assert np.allclose(dq[0], robot.exchange @ step.impact.dq_after, atol=1e-12)
    assert np.allclose(dq[1], step.dq_before_impact, atol=1e-12)


def test_cycle_displacement_of_a_straight_step():
    step = np.eye(4)
    step[:3, 3] = [0.2, 0.14, 0.0]
    assert np.allclose(cycle_displacement(step), [0.4, 0.0])


def test_cycle_displacement_with_toe_out_is_a_straight_walk():
    """Yawed feet alternate between 0 and psi; the cycle translation follows the bisector."""
    psi = 0.2
    step = np.eye(4)
    step[:2, :2] = [[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]]
    step[:3, 3] = [0.2, 0.14, 0.0]
    displacement = cycle_displacement(step)
    mirrored = np.array([0.2, -0.14])
    rotated = step[:2, :2] @ mirrored
    assert np.allclose(displacement, step[:2, 3] + rotated)


def test_parameter_vector_round_trips_through_the_layout():
    x = np.arange(43, dtype=float)
    assert np.array_equal(GaitParameters.from_vector(x).to_vector(), x)
