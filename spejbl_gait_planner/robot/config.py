"""Robot description: load and validate the YAML file that describes a SPEJBL-like biped.

The file format is documented in ``config/spejbl.yaml``. Loading is strict: unknown keys,
missing keys, wrong types, non-finite numbers, absurd magnitudes (the ranges of
:data:`spejbl_gait_planner.ranges.RANGES`, e.g. a 10 km leg or a 1e300 kg torso), non-positive
masses, inertias that are not positive definite
(or violate the triangle inequality) and inverted limits all raise
:class:`~spejbl_gait_planner.errors.ConfigError` naming the key and the value.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.ranges import check_number
from spejbl_gait_planner.resources import config_file, load_yaml_file

#: Leg segments from the foot up (right leg); the left leg uses the same names, mirrored.
SEGMENT_NAMES: tuple[str, ...] = (
    "foot", "ankle", "shin", "thigh", "hip_pitch_roll", "hip_roll_yaw", "pelvis")
#: Joint kinds of one leg from the foot up (paper q1..q6 for the right leg).
JOINT_KINDS: tuple[str, ...] = (
    "ankle_roll", "ankle_pitch", "knee", "hip_pitch", "hip_roll", "hip_yaw")
GEOMETRY_KEYS: tuple[str, ...] = ("d1", "d3", "d4", "d7", "l1", "l4")

DEFAULT_ROBOT_CONFIG_NAME = "spejbl.yaml"


@dataclass(frozen=True)
class SegmentInertial:
    """Mass properties of one segment (REP 103 axes at the zero pose, right leg).

    Attributes:
        mass: [kg].
        com: centre of mass relative to the segment origin [m], shape (3,).
        inertia: rotational inertia about the centre of mass [kg m^2], shape (3, 3).
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class JointLimits:
    """Limits of one joint of the right leg in the paper's sign convention.

    Attributes:
        lower, upper: position limits [rad].
        torque_limit: largest admissible |torque| [N m].
        velocity_limit: largest admissible |velocity| [rad/s].
        armature: reflected rotor inertia of the joint's motor [kg m^2] (optional, 0 by
            default), added to the joint's diagonal of the mass matrix.
    """

    lower: float
    upper: float
    torque_limit: float
    velocity_limit: float
    armature: float = 0.0


@dataclass(frozen=True)
class RobotConfig:
    """Validated description of the biped (all SI units).

    Attributes:
        name: robot name.
        d1, d3, d4, d7, l1, l4: Table 1 lengths [m] (Khalil-Kleinfinger MDH).
        foot_width: lp, sole width [m].
        foot_length: Lp, sole length [m].
        friction_coefficient: mu [1].
        gravity: magnitude of gravity [m/s^2].
        segments: mass properties by segment name (``SEGMENT_NAMES``).
        joints: limits by joint kind (``JOINT_KINDS``), right leg.
    """

    name: str
    d1: float
    d3: float
    d4: float
    d7: float
    l1: float
    l4: float
    foot_width: float
    foot_length: float
    friction_coefficient: float
    gravity: float
    segments: Mapping[str, SegmentInertial]
    joints: Mapping[str, JointLimits]

    @property
    def total_mass(self) -> float:
        """Mass of the whole robot [kg] (pelvis once, every leg segment twice)."""
        return sum(s.mass * (1 if n == "pelvis" else 2) for n, s in self.segments.items())


def require_mapping(value: Any, key: str) -> Mapping[str, Any]:
    """Return ``value`` if it is a mapping, else raise ConfigError naming ``key``."""
    if not isinstance(value, Mapping):
        raise ConfigError(key, value, "must be a mapping")
    return value


def check_keys(mapping: Mapping[str, Any], key: str, required: tuple[str, ...],
               optional: tuple[str, ...] = ()) -> None:
    """Refuse non-string, unknown (not in ``required`` or ``optional``) and missing keys.

    Args:
        mapping: the section read.
        key: its dotted path ('' for the root), the prefix of the keys named in errors.
        required: the keys the section must hold.
        optional: the keys it may hold besides.
    """
    for name in mapping:
        if not isinstance(name, str):
            raise ConfigError(f"{key}.{name}" if key else str(name), name,
                              "keys must be strings")
        if name not in required and name not in optional:
            raise ConfigError(f"{key}.{name}" if key else name, mapping[name],
                              f"unknown key; expected one of {sorted(required + optional)}")
    for name in required:
        if name not in mapping:
            raise ConfigError(f"{key}.{name}" if key else name, None, "missing key")


def _vector(value: Any, key: str, size: int, quantity: str) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise ConfigError(key, value, f"must be a list of {size} numbers")
    return np.array([check_number(v, f"{key}[{i}]", quantity) for i, v in enumerate(value)])


def _inertia(value: Any, key: str) -> np.ndarray:
    """Accept principal moments [ixx, iyy, izz] or a full symmetric 3x3 matrix."""
    if isinstance(value, (list, tuple)) and len(value) == 3 and all(
            isinstance(row, (list, tuple)) for row in value):
        matrix = np.array([_vector(row, f"{key}[{i}]", 3, "inertia")
                           for i, row in enumerate(value)])
        if not np.allclose(matrix, matrix.T, rtol=0.0, atol=1e-12):
            raise ConfigError(key, value, "inertia matrix must be symmetric")
    else:
        matrix = np.diag(_vector(value, key, 3, "inertia"))
    eigenvalues = np.linalg.eigvalsh(matrix)
    if eigenvalues.min() <= 0.0:
        raise ConfigError(key, value, "inertia must be positive definite")
    a, b, c = eigenvalues
    if c > a + b + 1e-12:
        raise ConfigError(key, value, "principal moments violate the triangle inequality")
    return matrix


def _segment(value: Any, key: str) -> SegmentInertial:
    mapping = require_mapping(value, key)
    check_keys(mapping, key, ("mass", "com", "inertia"))
    return SegmentInertial(
        mass=check_number(mapping["mass"], f"{key}.mass", "mass"),
        com=_vector(mapping["com"], f"{key}.com", 3, "offset"),
        inertia=_inertia(mapping["inertia"], f"{key}.inertia"))


def _joint(value: Any, key: str) -> JointLimits:
    mapping = require_mapping(value, key)
    check_keys(mapping, key, ("lower", "upper", "torque_limit", "velocity_limit"),
               ("armature",))
    lower = check_number(mapping["lower"], f"{key}.lower", "joint_angle")
    upper = check_number(mapping["upper"], f"{key}.upper", "joint_angle")
    if not lower < upper:
        raise ConfigError(f"{key}.upper", upper, f"must be greater than lower = {lower}")
    return JointLimits(
        lower=lower, upper=upper,
        torque_limit=check_number(mapping["torque_limit"], f"{key}.torque_limit",
                                  "torque_limit"),
        velocity_limit=check_number(mapping["velocity_limit"], f"{key}.velocity_limit",
                                    "velocity_limit"),
        armature=check_number(mapping.get("armature", 0.0), f"{key}.armature", "armature"))


def robot_config_from_mapping(data: Any) -> RobotConfig:
    """Validate a parsed YAML mapping and build a :class:`RobotConfig`."""
    root = require_mapping(data, "<root>")
    check_keys(root, "", ("name", "geometry", "foot", "friction_coefficient", "segments",
                          "joints"), ("gravity",))
    if not isinstance(root["name"], str) or not root["name"]:
        raise ConfigError("name", root["name"], "must be a non-empty string")
    geometry = require_mapping(root["geometry"], "geometry")
    check_keys(geometry, "geometry", GEOMETRY_KEYS)
    lengths = {k: check_number(geometry[k], f"geometry.{k}",
                               "offset" if k in ("l1", "l4") else "length")
               for k in GEOMETRY_KEYS}
    foot = require_mapping(root["foot"], "foot")
    check_keys(foot, "foot", ("width", "length"))
    foot_width = check_number(foot["width"], "foot.width", "length")
    foot_length = check_number(foot["length"], "foot.length", "length")
    if not -foot_length < lengths["l1"] < 0.0:
        raise ConfigError("geometry.l1", geometry["l1"],
                          f"the ankle must lie over the sole: -foot.length = {-foot_length}"
                          " < l1 < 0")
    friction = check_number(root["friction_coefficient"], "friction_coefficient",
                            "friction_coefficient")
    gravity = check_number(root.get("gravity", 9.81), "gravity", "gravity")
    segments_map = require_mapping(root["segments"], "segments")
    check_keys(segments_map, "segments", SEGMENT_NAMES)
    segments = {n: _segment(segments_map[n], f"segments.{n}") for n in SEGMENT_NAMES}
    joints_map = require_mapping(root["joints"], "joints")
    check_keys(joints_map, "joints", JOINT_KINDS)
    joints = {n: _joint(joints_map[n], f"joints.{n}") for n in JOINT_KINDS}
    for kind in ("ankle_roll", "hip_roll", "hip_yaw"):
        limits = joints[kind]
        if not limits.lower < 0.0 < limits.upper:
            raise ConfigError(f"joints.{kind}", {"lower": limits.lower, "upper": limits.upper},
                              "roll and yaw ranges must contain 0 (the mirrored gait needs it)")
    return RobotConfig(name=root["name"], **lengths, foot_width=foot_width,
                       foot_length=foot_length, friction_coefficient=friction, gravity=gravity,
                       segments=segments, joints=joints)


def load_robot_config(path: str | Path | None = None) -> RobotConfig:
    """Load and validate a robot description (default: the packaged SPEJBL file)."""
    return robot_config_from_mapping(
        load_yaml_file(path if path is not None else config_file(DEFAULT_ROBOT_CONFIG_NAME)))
