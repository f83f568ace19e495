"""The MuJoCo model: URDF sole collision boxes, free pelvis, initial state on the ground."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from helpers import spejbl
import mujoco
import numpy as np
import pytest
from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.simulation.mujoco_model import (build_mujoco_biped, ContactSettings,
                                                         foot_normal_forces, place_on_ground)
from spejbl_gait_planner.robot.urdf_export import link_frames_zero_pose, robot_to_urdf


def test_urdf_has_one_sole_collision_box_per_foot():
    """Only the feet collide: a foot-sized box whose lower face is the sole plane."""
    robot = spejbl()
    root = ET.fromstring(robot_to_urdf(robot))
    frames = link_frames_zero_pose(robot)
    boxes = {}
    for link in root.iter("link"):
        for collision in link.iter("collision"):
            boxes.setdefault(link.get("name"), []).append(collision)
    assert sorted(boxes) == ["l_foot", "r_foot"]
    for name, (collision,) in boxes.items():
        size = np.array(collision.find("geometry/box").get("size").split(), float)
        assert size[:2] == pytest.approx([robot.config.foot_length, robot.config.foot_width])
        centre = np.array(collision.find("origin").get("xyz").split(), float)
        sole = frames[name[0] + "_sole"]
        centre_in_sole = np.linalg.solve(sole, frames[name] @ np.append(centre, 1.0))[:3]
        # centred on the sole between toe (x = 0) and heel (x = -Lp), lower face on z = 0
        assert centre_in_sole == pytest.approx(
            [-0.5 * robot.config.foot_length, 0.0, 0.5 * size[2]], abs=1e-12)


def test_mujoco_model_matches_the_robot():
    """Free joint, ground, armature and mass come out as configured."""
    robot = spejbl()
    biped = build_mujoco_biped(robot_to_urdf(robot), robot, ContactSettings(armature=5e-3))
    model = biped.model
    assert model.nq == 19 and model.nv == 18
    assert biped.total_mass == pytest.approx(robot.total_mass, rel=1e-12)
    assert model.dof_armature[biped.dof_index] == pytest.approx(np.full(12, 5e-3))
    assert model.opt.timestep == 0.00025
    assert model.geom_solref[biped.sole_geoms[0]] == pytest.approx([0.005, 1.0])
    assert model.geom_friction[biped.ground_geom][0] == robot.config.friction_coefficient
    default = build_mujoco_biped(robot_to_urdf(robot), robot, ContactSettings())
    assert default.model.dof_armature[default.dof_index] == pytest.approx(
        robot.limits.armature)


def test_place_on_ground_keeps_the_stance_foot_still():
    """The initial state puts r_sole at the world origin, at rest; joints read back."""
    robot = spejbl()
    biped = build_mujoco_biped(robot_to_urdf(robot), robot, ContactSettings())
    data = mujoco.MjData(biped.model)
    rng = np.random.default_rng(4)
    q = rng.uniform(-0.2, 0.2, 12)
    q[2], q[9] = -0.6, 0.6  # knees bent
    dq = rng.uniform(-1.0, 1.0, 12)
    pelvis = frame_placements(robot, q, ["pelvis"])["pelvis"]
    place_on_ground(biped, data, pelvis, q, dq, stance=0)
    sole = biped.sole_bodies[0]
    assert data.xpos[sole] == pytest.approx(np.zeros(3), abs=1e-12)
    assert data.xmat[sole].reshape(3, 3) == pytest.approx(np.eye(3), abs=1e-12)
    velocity = np.zeros(6)
    mujoco.mj_objectVelocity(biped.model, data, mujoco.mjtObj.mjOBJ_BODY, sole, velocity, 0)
    assert velocity == pytest.approx(np.zeros(6), abs=1e-12)
    left = frame_placements(robot, q, ["l_sole"])["l_sole"]
    assert data.xpos[biped.sole_bodies[1]] == pytest.approx(left[:3, 3], abs=1e-12)
    assert np.array_equal(data.qpos[biped.qpos_index], q)


def test_standing_robot_weighs_its_mass():
    """Standing still on both flat soles, the ground carries the body weight."""
    robot = spejbl()
    biped = build_mujoco_biped(robot_to_urdf(robot), robot, ContactSettings())
    data = mujoco.MjData(biped.model)
    q = np.zeros(12)
    pelvis = frame_placements(robot, q, ["pelvis"])["pelvis"]
    place_on_ground(biped, data, pelvis, q, np.zeros(12), stance=0)
    forces = []
    for _ in range(2000):  # hold the zero pose with the PD of the walks
        data.qfrc_applied[biped.dof_index] = (-20.0 * data.qpos[biped.qpos_index]
                                              - 0.4 * data.qvel[biped.dof_index])
        mujoco.mj_step(biped.model, data)
        forces.append(foot_normal_forces(biped, data).sum())
    assert np.mean(forces[-400:]) == pytest.approx(robot.weight, rel=1e-3)


@pytest.mark.parametrize("field, value", [("timestep", 0.0), ("time_constant", -1.0),
                                          ("friction", float("nan")), ("armature", -1e-3),
                                          ("time_constant", 1e-4)])
def test_bad_settings_are_named(field, value):
    with pytest.raises(ConfigError, match=field):
        ContactSettings(**{field: value}).validate()
