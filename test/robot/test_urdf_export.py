"""URDF export: structure, limits, mass, and the same kinematics and dynamics as the core.

The exported URDF is rooted at the pelvis while the internal model is rooted at the right
foot, so the tests compare what does not depend on the root: poses relative to ``r_sole``
and joint torques when the right foot is held by the ground wrench the internal model
predicts. Both the packaged SPEJBL description and a deliberately irregular variant (l4 != 0,
full inertia matrices, off-centre masses) are checked.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
import yaml

from spejbl_gait_planner.robot import urdf_export
from spejbl_gait_planner.robot.config import load_robot_config, robot_config_from_mapping
from spejbl_gait_planner.robot.dynamics import inverse_dynamics
from spejbl_gait_planner.robot.model import (
    build_robot_model, JOINT_NAMES, LINK_NAMES, mdh_frame_name, RobotModel)
from spejbl_gait_planner.resources import config_file
from spejbl_gait_planner.robot.urdf_export import robot_to_urdf, write_urdf

SPEJBL_MASS = 2.1385  # [kg], paper Table 2
POSE_TOLERANCE = 1e-10  # [m] and [1] (rotation matrix entries)
TORQUE_TOLERANCE = 1e-9  # [N m] and [N]
RANDOM_STATES = 60

LEFT_CHAIN = ("l_hip_yaw", "l_hip_roll", "l_hip_pitch", "l_knee", "l_ankle_pitch",
              "l_ankle_roll")
RIGHT_CHAIN = ("r_hip_yaw", "r_hip_roll", "r_hip_pitch", "r_knee", "r_ankle_pitch",
               "r_ankle_roll")

#: URDF frame -> internal frame on the same body with the same pose for every q.
SAME_POSE_FRAMES = {
    "r_sole": "r_sole", "l_sole": "l_sole", "pelvis": "pelvis",
    "r_ankle_link": "r_ankle", "l_ankle_link": "l_ankle",
    "r_hip_pitch_roll": "r_hip", "l_hip_pitch_roll": "l_hip",
}
#: URDF frame whose origin is the point of an internal frame (same point, other body).
SAME_POINT_FRAMES = {"r_shin": "r_knee", "l_shin": "l_knee", "r_thigh": "r_hip",
                     "l_thigh": "l_hip", "r_foot": "r_ankle", "l_foot": "l_ankle"}


def _variant_mapping() -> dict:
    """Make the packaged description irregular: every frame offset and inertia matters."""
    mapping = yaml.safe_load(config_file("spejbl.yaml").read_text(encoding="utf-8"))
    variant = copy.deepcopy(mapping)
    variant["name"] = "spejbl_variant"
    variant["geometry"].update({"d1": 0.05, "d3": 0.13, "d4": 0.11, "d7": 0.15, "l1": -0.08,
                                "l4": 0.012})
    variant["foot"] = {"width": 0.1, "length": 0.16}
    variant["gravity"] = 9.80665
    segments = variant["segments"]
    segments["thigh"]["inertia"] = [[1.6e-4, 1.0e-5, -2.0e-5],
                                    [1.0e-5, 1.5e-4, 1.2e-5],
                                    [-2.0e-5, 1.2e-5, 4.0e-5]]
    segments["thigh"]["com"] = [0.004, -0.003, 0.055]
    segments["foot"]["com"] = [-0.07, 0.006, 0.012]
    segments["foot"]["inertia"] = [[3.4e-4, 2.0e-5, 3.0e-5],
                                   [2.0e-5, 7.4e-4, -1.0e-5],
                                   [3.0e-5, -1.0e-5, 1.03e-3]]
    segments["pelvis"]["com"] = [0.01, 0.004, 0.055]
    segments["pelvis"]["inertia"] = [[1.2e-3, 5.0e-5, 1.0e-4],
                                     [5.0e-5, 8.0e-4, -4.0e-5],
                                     [1.0e-4, -4.0e-5, 1.0e-3]]
    segments["hip_roll_yaw"]["com"] = [0.003, 0.002, 0.015]
    return variant


@pytest.fixture(scope="module", params=["spejbl", "variant"])
def robot(request: pytest.FixtureRequest) -> RobotModel:
    """Build the internal model: packaged SPEJBL or the irregular variant."""
    if request.param == "spejbl":
        return build_robot_model(load_robot_config())
    return build_robot_model(robot_config_from_mapping(_variant_mapping()))


@pytest.fixture(scope="module")
def spejbl() -> RobotModel:
    """Build the internal model of the packaged SPEJBL description."""
    return build_robot_model(load_robot_config())


@pytest.fixture(scope="module")
def urdf_text(robot: RobotModel) -> str:
    """Export the URDF of ``robot``."""
    return robot_to_urdf(robot)


@pytest.fixture(scope="module")
def fixed_model(urdf_text: str) -> pin.Model:
    """Pinocchio model of the URDF with the pelvis fixed to the world."""
    return pin.buildModelFromXML(urdf_text)


@pytest.fixture(scope="module")
def floating_model(urdf_text: str, robot: RobotModel) -> pin.Model:
    """Pinocchio model of the URDF with the pelvis on a free-flyer, robot's gravity."""
    model = pin.buildModelFromXML(urdf_text, pin.JointModelFreeFlyer())
    model.gravity = robot.model.gravity.copy()
    return model


def _random_joint_values(robot: RobotModel, rng: np.random.Generator) -> np.ndarray:
    """Joint values q1..q12 [rad] uniformly within the limits."""
    return rng.uniform(robot.limits.lower, robot.limits.upper)


def _urdf_configuration(model: pin.Model, q: np.ndarray,
                        base: np.ndarray | None = None) -> np.ndarray:
    """Pinocchio configuration of a URDF model from q1..q12 (and a free-flyer base pose)."""
    configuration = pin.neutral(model)
    if base is not None:
        configuration[:7] = base
    for k, name in enumerate(JOINT_NAMES):
        configuration[model.joints[model.getJointId(name)].idx_q] = q[k]
    return configuration


def _urdf_tangent(model: pin.Model, values: np.ndarray,
                  base: np.ndarray | None = None) -> np.ndarray:
    """Pinocchio velocity-space vector of a URDF model from 12 joint values (+ base 6)."""
    vector = np.zeros(model.nv)
    if base is not None:
        vector[:6] = base
    for k, name in enumerate(JOINT_NAMES):
        vector[model.joints[model.getJointId(name)].idx_v] = values[k]
    return vector


def _internal_poses(robot: RobotModel, q: np.ndarray) -> dict[str, np.ndarray]:
    """Poses in r_sole of every internal frame (named and MDH) at q."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.pin_configuration(q))
    model = robot.model
    world_to_sole = data.oMf[model.getFrameId("r_sole")].inverse()
    return {frame.name: (world_to_sole * data.oMf[i]).homogeneous
            for i, frame in enumerate(model.frames)}


def _urdf_poses(model: pin.Model, q: np.ndarray) -> dict[str, np.ndarray]:
    """Poses in r_sole of every URDF frame at q (fixed-base URDF model)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, _urdf_configuration(model, q))
    world_to_sole = data.oMf[model.getFrameId("r_sole")].inverse()
    return {frame.name: (world_to_sole * data.oMf[i]).homogeneous
            for i, frame in enumerate(model.frames)}


# ----------------------------------------------------------------------------- structure


def test_urdf_is_xml_with_expected_tree(urdf_text: str) -> None:
    root = ET.fromstring(urdf_text)
    assert root.tag == "robot"
    links = [link.get("name") for link in root.findall("link")]
    assert len(links) == len(set(links)) == 15
    assert set(links) == set(LINK_NAMES) | {"r_sole", "l_sole"}
    joints = {joint.get("name"): joint for joint in root.findall("joint")}
    assert len(joints) == 14
    revolute = [name for name, joint in joints.items() if joint.get("type") == "revolute"]
    assert sorted(revolute) == sorted(JOINT_NAMES)
    children = {joint.find("child").get("link") for joint in joints.values()}
    assert set(links) - children == {"pelvis"}, "the pelvis must be the only root"
    parent_of = {joint.find("child").get("link"): (name, joint.find("parent").get("link"))
                 for name, joint in joints.items()}
    for chain, foot in ((LEFT_CHAIN, "l_foot"), (RIGHT_CHAIN, "r_foot")):
        walked, link = [], foot
        while link != "pelvis":
            joint, link = parent_of[link]
            walked.append(joint)
        assert tuple(reversed(walked)) == chain
    assert parent_of["r_sole"] == ("r_sole_joint", "r_foot")
    assert parent_of["l_sole"] == ("l_sole_joint", "l_foot")
    assert joints["r_sole_joint"].get("type") == joints["l_sole_joint"].get("type") == "fixed"


def test_every_body_link_has_inertial_and_visual(urdf_text: str) -> None:
    root = ET.fromstring(urdf_text)
    for link in root.findall("link"):
        name = link.get("name")
        if name in ("r_sole", "l_sole"):
            assert link.find("inertial") is None
            continue
        assert float(link.find("inertial/mass").get("value")) > 0.0, name
        assert link.findall("visual"), name
    shapes = {link.get("name"): [g.tag for g in link.findall("visual/geometry/*")]
              for link in root.findall("link")}
    for name in ("r_shin", "l_shin", "r_thigh", "l_thigh"):
        assert shapes[name] == ["cylinder"], name
    assert "box" in shapes["pelvis"]


def test_sole_visuals_have_the_foot_size(robot: RobotModel, urdf_text: str) -> None:
    root = ET.fromstring(urdf_text)
    for foot in ("r_foot", "l_foot"):
        link = root.find(f"link[@name='{foot}']")
        size = [float(v) for v in link.find("visual/geometry/box").get("size").split()]
        assert size[:2] == pytest.approx([robot.config.foot_length, robot.config.foot_width])


def test_visuals_load_in_pinocchio(urdf_text: str, fixed_model: pin.Model) -> None:
    geometry = pin.buildGeomFromUrdfString(fixed_model, urdf_text, pin.GeometryType.VISUAL)
    assert geometry.ngeoms == 14  # one per body link, two on the pelvis (bar and torso)


def test_no_absolute_paths_or_packages(urdf_text: str) -> None:
    assert "file://" not in urdf_text and "package://" not in urdf_text
    assert "/home/" not in urdf_text and "/tmp" not in urdf_text


def test_export_is_deterministic(robot: RobotModel, urdf_text: str) -> None:
    assert robot_to_urdf(robot) == urdf_text


def test_spejbl_zero_pose_axes_are_rep_aligned(spejbl: RobotModel) -> None:
    """For SPEJBL every joint origin is a pure translation and every axis is +-x, +-y, +-z."""
    root = ET.fromstring(robot_to_urdf(spejbl))
    expected_axes = {"hip_yaw": [0, 0, 1], "hip_roll": [1, 0, 0], "hip_pitch": [0, 1, 0],
                     "knee": [0, 1, 0], "ankle_pitch": [0, 1, 0], "ankle_roll": [1, 0, 0]}
    for joint in root.findall("joint"):
        name = joint.get("name")
        assert [float(v) for v in joint.find("origin").get("rpy").split()] == [0.0] * 3
        if joint.get("type") != "revolute":
            continue
        axis = [float(v) for v in joint.find("axis").get("xyz").split()]
        sign = 1.0 if name.startswith("l_") else -1.0  # the right chain runs backwards
        assert axis == [sign * v for v in expected_axes[name[2:]]], name


# ----------------------------------------------------------------------------- mass, limits


def test_total_mass(robot: RobotModel, fixed_model: pin.Model,
                    floating_model: pin.Model) -> None:
    assert pin.computeTotalMass(floating_model) == pytest.approx(robot.total_mass, abs=1e-12)
    # With a fixed base Pinocchio lumps the root link (pelvis) into the universe body.
    assert sum(inertia.mass for inertia in fixed_model.inertias) == pytest.approx(
        robot.total_mass, abs=1e-12)


def test_spejbl_total_mass_is_the_papers(spejbl: RobotModel) -> None:
    model = pin.buildModelFromXML(robot_to_urdf(spejbl), pin.JointModelFreeFlyer())
    assert pin.computeTotalMass(model) == pytest.approx(SPEJBL_MASS, abs=1e-12)


def test_joint_names_and_limits(robot: RobotModel, fixed_model: pin.Model) -> None:
    assert sorted(fixed_model.names[1:]) == sorted(JOINT_NAMES)
    assert fixed_model.nq == fixed_model.nv == 12
    for k, name in enumerate(JOINT_NAMES):
        joint = fixed_model.joints[fixed_model.getJointId(name)]
        assert fixed_model.lowerPositionLimit[joint.idx_q] == pytest.approx(
            robot.limits.lower[k], abs=1e-15), name
        assert fixed_model.upperPositionLimit[joint.idx_q] == pytest.approx(
            robot.limits.upper[k], abs=1e-15), name
        assert fixed_model.effortLimit[joint.idx_v] == pytest.approx(
            robot.limits.torque[k], abs=1e-15), name
        assert fixed_model.velocityLimit[joint.idx_v] == pytest.approx(
            robot.limits.velocity[k], abs=1e-15), name


def test_limits_follow_the_internal_model(robot: RobotModel, fixed_model: pin.Model) -> None:
    internal = robot.model
    for name in JOINT_NAMES:
        i_joint = internal.joints[internal.getJointId(name)]
        u_joint = fixed_model.joints[fixed_model.getJointId(name)]
        assert fixed_model.lowerPositionLimit[u_joint.idx_q] == pytest.approx(
            internal.lowerPositionLimit[i_joint.idx_q], abs=1e-15)
        assert fixed_model.upperPositionLimit[u_joint.idx_q] == pytest.approx(
            internal.upperPositionLimit[i_joint.idx_q], abs=1e-15)


# ----------------------------------------------------------------------------- kinematics


def test_spejbl_zero_pose_from_the_paper_geometry(spejbl: RobotModel) -> None:
    """Independent of the core: Table 1 lengths place the URDF frames at q = 0."""
    c = spejbl.config
    poses = _urdf_poses(pin.buildModelFromXML(robot_to_urdf(spejbl)), np.zeros(12))
    hip_height = c.d1 + c.d3 + c.d4
    expected = {
        "r_sole": [0.0, 0.0, 0.0], "l_sole": [0.0, c.d7, 0.0],
        "r_foot": [c.l1, 0.0, c.d1], "l_foot": [c.l1, c.d7, c.d1],
        "r_shin": [c.l1, 0.0, c.d1 + c.d3], "l_shin": [c.l1, c.d7, c.d1 + c.d3],
        "r_thigh": [c.l1, 0.0, hip_height], "l_thigh": [c.l1, c.d7, hip_height],
        "pelvis": [c.l1, 0.5 * c.d7, hip_height],
    }
    for name, position in expected.items():
        np.testing.assert_allclose(poses[name][:3, 3], position, atol=1e-14, err_msg=name)
    for name in LINK_NAMES + ("r_sole", "l_sole"):
        np.testing.assert_allclose(poses[name][:3, :3], np.eye(3), atol=1e-14, err_msg=name)


def test_zero_pose_link_frames_match_export_helper(robot: RobotModel,
                                                   fixed_model: pin.Model) -> None:
    poses = _urdf_poses(fixed_model, np.zeros(12))
    for name, pose in urdf_export.link_frames_zero_pose(robot).items():
        np.testing.assert_allclose(poses[name], pose, atol=1e-14, err_msg=name)


def test_forward_kinematics_matches_internal_model(robot: RobotModel,
                                                   fixed_model: pin.Model) -> None:
    rng = np.random.default_rng(1234)
    zero_urdf = _urdf_poses(fixed_model, np.zeros(12))
    zero_internal = _internal_poses(robot, np.zeros(12))
    # Every URDF body link is rigidly attached to the internal body of the same index.
    offsets = {name: np.linalg.inv(zero_internal[mdh_frame_name(body)]) @ zero_urdf[name]
               for body, name in enumerate(LINK_NAMES)}
    for _ in range(RANDOM_STATES):
        q = _random_joint_values(robot, rng)
        urdf_poses = _urdf_poses(fixed_model, q)
        internal = _internal_poses(robot, q)
        for urdf_name, internal_name in SAME_POSE_FRAMES.items():
            np.testing.assert_allclose(urdf_poses[urdf_name], internal[internal_name],
                                       rtol=0.0, atol=POSE_TOLERANCE,
                                       err_msg=f"{urdf_name} at {q=}")
        for urdf_name, internal_name in SAME_POINT_FRAMES.items():
            np.testing.assert_allclose(urdf_poses[urdf_name][:3, 3],
                                       internal[internal_name][:3, 3], rtol=0.0,
                                       atol=POSE_TOLERANCE, err_msg=f"{urdf_name} at {q=}")
        for body, name in enumerate(LINK_NAMES):
            np.testing.assert_allclose(
                urdf_poses[name], internal[mdh_frame_name(body)] @ offsets[name], rtol=0.0,
                atol=POSE_TOLERANCE, err_msg=f"{name} at {q=}")


def test_knee_values_flex_the_knees_as_in_the_paper(spejbl: RobotModel) -> None:
    """Joint values are the paper's: the right knee flexes for q3 < 0, the left for q10 > 0.

    Flexion puts the hip behind the knee (seen from the foot) and the ankle behind the knee
    (seen from the hip), whichever end of the chain is the root.
    """
    model = pin.buildModelFromXML(robot_to_urdf(spejbl))
    q = np.zeros(12)
    q[2], q[9] = -0.5, 0.5  # r_knee, l_knee within their limits [-2, 0] and [0, 2]
    poses = _urdf_poses(model, q)
    assert poses["r_thigh"][0, 3] < poses["r_shin"][0, 3]  # right hip behind the right knee
    data = model.createData()  # the pelvis is the URDF root: look at the left leg from it
    pin.framesForwardKinematics(model, data, _urdf_configuration(model, q))
    left_knee = data.oMf[model.getFrameId("l_shin")].translation
    left_ankle = data.oMf[model.getFrameId("l_foot")].translation
    assert left_ankle[0] < left_knee[0]
    np.testing.assert_allclose(poses["r_thigh"][:3, 3],
                               _internal_poses(spejbl, q)["r_hip"][:3, 3], atol=1e-12)


# ----------------------------------------------------------------------------- dynamics


def _pelvis_state(robot: RobotModel, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
                  ) -> tuple[pin.SE3, pin.Motion, pin.Motion]:
    """Pelvis pose in r_sole, its spatial velocity and spatial acceleration (LOCAL)."""
    model = robot.model
    data = model.createData()
    velocity = np.concatenate([np.zeros(6), dq])
    acceleration = np.concatenate([np.zeros(6), ddq])
    pin.forwardKinematics(model, data, robot.pin_configuration(q), velocity, acceleration)
    pin.updateFramePlacements(model, data)
    pelvis = robot.frame_ids["pelvis"]
    sole = robot.frame_ids["r_sole"]
    placement = data.oMf[sole].inverse() * data.oMf[pelvis]
    return (placement, pin.getFrameVelocity(model, data, pelvis, pin.LOCAL),
            pin.getFrameAcceleration(model, data, pelvis, pin.LOCAL))


def test_internal_r_sole_is_the_world(robot: RobotModel) -> None:
    """The test below places the URDF world at r_sole: the internal r_sole is the origin."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.pin_configuration(np.zeros(12)))
    np.testing.assert_allclose(data.oMf[robot.frame_ids["r_sole"]].homogeneous, np.eye(4),
                               atol=1e-15)


def test_inverse_dynamics_matches_internal_model(robot: RobotModel,
                                                 floating_model: pin.Model) -> None:
    """Pelvis moving as in the internal model + ground wrench on r_foot: same torques."""
    model = floating_model
    data = model.createData()
    foot_joint = model.frames[model.getFrameId("r_foot")].parentJoint
    assert model.names[foot_joint] == "r_ankle_roll"
    rng = np.random.default_rng(4321)
    for _ in range(RANDOM_STATES):
        q = _random_joint_values(robot, rng)
        dq = rng.uniform(-robot.limits.velocity, robot.limits.velocity)
        ddq = rng.uniform(-30.0, 30.0, size=12)
        expected = inverse_dynamics(robot, q, dq, ddq, data=robot.model.createData())
        placement, velocity, acceleration = _pelvis_state(robot, q, dq, ddq)

        configuration = _urdf_configuration(model, q, pin.SE3ToXYZQUAT(placement))
        tangent_v = _urdf_tangent(model, dq, velocity.vector)
        tangent_a = _urdf_tangent(model, ddq, acceleration.vector)
        pin.forwardKinematics(model, data, configuration)
        ground_world = pin.Force(expected.force, expected.moment)  # at the r_sole origin
        external = [pin.Force.Zero() for _ in range(model.njoints)]
        external[foot_joint] = data.oMi[foot_joint].actInv(ground_world)
        generalized = pin.rnea(model, data, configuration, tangent_v, tangent_a, external)

        np.testing.assert_allclose(generalized[:6], np.zeros(6), rtol=0.0,
                                   atol=TORQUE_TOLERANCE, err_msg=f"base at {q=}")
        torque = np.array([generalized[model.joints[model.getJointId(name)].idx_v]
                           for name in JOINT_NAMES])
        np.testing.assert_allclose(torque, expected.torque, rtol=0.0, atol=TORQUE_TOLERANCE,
                                   err_msg=f"at {q=}, {dq=}, {ddq=}")


def test_static_torques_match_with_base_at_rest(spejbl: RobotModel) -> None:
    """A simpler cross-check: static pose, the URDF's sole reaction equals the weight."""
    model = pin.buildModelFromXML(robot_to_urdf(spejbl), pin.JointModelFreeFlyer())
    data = model.createData()
    q = np.zeros(12)
    expected = inverse_dynamics(spejbl, q, np.zeros(12), np.zeros(12))
    np.testing.assert_allclose(expected.force, [0.0, 0.0, spejbl.weight], atol=1e-12)
    placement, _, _ = _pelvis_state(spejbl, q, np.zeros(12), np.zeros(12))
    configuration = _urdf_configuration(model, q, pin.SE3ToXYZQUAT(placement))
    pin.forwardKinematics(model, data, configuration)
    foot_joint = model.getJointId("r_ankle_roll")
    external = [pin.Force.Zero() for _ in range(model.njoints)]
    external[foot_joint] = data.oMi[foot_joint].actInv(
        pin.Force(expected.force, expected.moment))
    generalized = pin.rnea(model, data, configuration, np.zeros(model.nv), np.zeros(model.nv),
                           external)
    np.testing.assert_allclose(generalized[:6], np.zeros(6), atol=TORQUE_TOLERANCE)


# ----------------------------------------------------------------------------- writing


def test_write_urdf_creates_parents_and_round_trips(spejbl: RobotModel,
                                                    tmp_path: Path) -> None:
    target = tmp_path / "a" / "b" / "spejbl.urdf"
    written = write_urdf(spejbl, target)
    assert written == target
    text = target.read_text(encoding="utf-8")
    assert text == robot_to_urdf(spejbl)
    assert pin.buildModelFromXML(text).nq == 12
    assert sorted(p.name for p in target.parent.iterdir()) == ["spejbl.urdf"]
    assert target.stat().st_mode & 0o777 == 0o644


def test_write_urdf_accepts_str_and_overwrites(spejbl: RobotModel, tmp_path: Path) -> None:
    target = tmp_path / "robot.urdf"
    target.write_text("old", encoding="utf-8")
    write_urdf(spejbl, str(target))
    assert target.read_text(encoding="utf-8") == robot_to_urdf(spejbl)
    assert [p.name for p in tmp_path.iterdir()] == ["robot.urdf"]


def test_write_urdf_failure_keeps_old_file_and_leaves_no_temp(
        spejbl: RobotModel, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "robot.urdf"
    target.write_text("old", encoding="utf-8")

    def failing_replace(source: str, destination: str) -> None:
        raise OSError(28, "No space left on device", str(destination))

    monkeypatch.setattr(urdf_export.os, "replace", failing_replace)
    with pytest.raises(OSError, match="No space left"):
        write_urdf(spejbl, target)
    assert target.read_text(encoding="utf-8") == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["robot.urdf"]


def test_write_urdf_onto_a_directory_fails_cleanly(spejbl: RobotModel, tmp_path: Path) -> None:
    target = tmp_path / "taken"
    target.mkdir()
    with pytest.raises(OSError):
        write_urdf(spejbl, target)
    assert [p.name for p in tmp_path.iterdir()] == ["taken"]
    assert list(target.iterdir()) == []


def test_write_urdf_parent_is_a_file(spejbl: RobotModel, tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    with pytest.raises(OSError):
        write_urdf(spejbl, blocker / "robot.urdf")
    assert os.listdir(tmp_path) == ["file"]
