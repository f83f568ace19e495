"""Robot description loader: the packaged file, and targeted failures naming the key.

Every invalid input must raise :class:`ConfigError` whose ``key`` names the offending entry
(dotted path, list indices in brackets) and whose message shows the value. Inputs for which
the loader once let another exception escape (huge integers, deep nesting, NUL bytes) are
regression tests.
"""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import yaml

from spejbl_gait_planner.robot.config import (
    GEOMETRY_KEYS, JOINT_KINDS, load_robot_config, robot_config_from_mapping,
    RobotConfig, SEGMENT_NAMES)
from spejbl_gait_planner.errors import ConfigError, GaitPlannerError
from spejbl_gait_planner.resources import config_file, load_yaml_file

SPEJBL_MASS = 2.1385  # [kg], paper Table 2


@pytest.fixture(scope="module")
def packaged_mapping() -> dict[str, Any]:
    """Parse the packaged YAML file independently of the loader."""
    return yaml.safe_load(config_file("spejbl.yaml").read_text(encoding="utf-8"))


@pytest.fixture
def mapping(packaged_mapping: dict[str, Any]) -> dict[str, Any]:
    """Return a fresh deep copy of the valid mapping, free to mutate."""
    return copy.deepcopy(packaged_mapping)


def _set(mapping: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """Set the entry at a dotted path (``segments.foot.mass``) and return the mapping."""
    *parents, leaf = path.split(".")
    node = mapping
    for name in parents:
        node = node[name]
    node[leaf] = value
    return mapping


def _delete(mapping: dict[str, Any], path: str) -> dict[str, Any]:
    """Delete the entry at a dotted path and return the mapping."""
    *parents, leaf = path.split(".")
    node = mapping
    for name in parents:
        node = node[name]
    del node[leaf]
    return mapping


def _expect_error(build: Callable[[], Any], key: str, *, exact: bool = True) -> ConfigError:
    """Assert that ``build()`` raises ConfigError naming ``key`` (exactly or as a prefix)."""
    with pytest.raises(ConfigError) as info:
        build()
    error = info.value
    if exact:
        assert error.key == key, f"{error.key=} but expected {key!r} ({error})"
    else:
        assert error.key.startswith(key), f"{error.key=} does not start with {key!r}"
    assert f"'{error.key}'" in str(error), str(error)
    return error


# ----------------------------------------------------------------------------- valid file


def test_packaged_config_loads_with_the_papers_mass() -> None:
    config = load_robot_config()
    assert isinstance(config, RobotConfig)
    assert config.name == "spejbl"
    assert config.total_mass == pytest.approx(SPEJBL_MASS, abs=1e-12)


def test_packaged_config_values_are_the_yaml_values(packaged_mapping: dict[str, Any]) -> None:
    config = load_robot_config(config_file("spejbl.yaml"))
    raw = packaged_mapping
    assert config.name == raw["name"]
    for key in GEOMETRY_KEYS:
        assert getattr(config, key) == raw["geometry"][key], key
    assert config.foot_width == raw["foot"]["width"]
    assert config.foot_length == raw["foot"]["length"]
    assert config.friction_coefficient == raw["friction_coefficient"]
    assert config.gravity == raw["gravity"]
    assert set(config.segments) == set(SEGMENT_NAMES) == set(raw["segments"])
    for name, segment in config.segments.items():
        entry = raw["segments"][name]
        assert segment.mass == entry["mass"], name
        np.testing.assert_array_equal(segment.com, entry["com"], err_msg=name)
        np.testing.assert_array_equal(segment.inertia, np.diag(entry["inertia"]), err_msg=name)
    assert set(config.joints) == set(JOINT_KINDS) == set(raw["joints"])
    for kind, limits in config.joints.items():
        entry = raw["joints"][kind]
        assert (limits.lower, limits.upper, limits.torque_limit, limits.velocity_limit) == (
            entry["lower"], entry["upper"], entry["torque_limit"], entry["velocity_limit"]), kind


def test_packaged_values_match_the_paper() -> None:
    config = load_robot_config()
    assert (config.d1, config.d3, config.d4, config.d7) == (0.042, 0.120, 0.120, 0.140)
    assert (config.foot_width, config.foot_length) == (0.11, 0.17)
    assert config.friction_coefficient == 0.7
    masses = {name: segment.mass for name, segment in config.segments.items()}
    assert masses["pelvis"] == 0.3967
    assert masses["hip_pitch_roll"] + masses["hip_roll_yaw"] == pytest.approx(0.2604)
    assert (masses["thigh"], masses["shin"], masses["ankle"], masses["foot"]) == (
        0.1224, 0.0558, 0.1278, 0.3045)


def test_mapping_and_file_loaders_agree(mapping: dict[str, Any]) -> None:
    from_mapping = robot_config_from_mapping(mapping)
    from_file = load_robot_config()
    assert from_mapping.total_mass == from_file.total_mass
    assert from_mapping.l1 == from_file.l1


def test_gravity_is_optional(mapping: dict[str, Any]) -> None:
    assert robot_config_from_mapping(_delete(mapping, "gravity")).gravity == 9.81


def test_full_inertia_matrix_is_accepted(mapping: dict[str, Any]) -> None:
    matrix = [[1.6e-4, 1e-5, -2e-5], [1e-5, 1.5e-4, 1e-5], [-2e-5, 1e-5, 4e-5]]
    config = robot_config_from_mapping(_set(mapping, "segments.thigh.inertia", matrix))
    np.testing.assert_array_equal(config.segments["thigh"].inertia, matrix)


def test_integers_are_accepted_as_numbers(mapping: dict[str, Any]) -> None:
    config = robot_config_from_mapping(_set(mapping, "joints.knee.velocity_limit", 7))
    assert config.joints["knee"].velocity_limit == 7.0
    assert isinstance(config.joints["knee"].velocity_limit, float)


def test_config_error_is_a_domain_value_error() -> None:
    error = ConfigError("segments.foot.mass", -1.0, "must be > 0")
    assert isinstance(error, GaitPlannerError) and isinstance(error, ValueError)
    assert (error.key, error.value, error.reason) == ("segments.foot.mass", -1.0, "must be > 0")
    assert "segments.foot.mass" in str(error) and "-1.0" in str(error)


# ----------------------------------------------------------------------------- keys


@pytest.mark.parametrize("path", [
    "name", "geometry", "foot", "friction_coefficient", "segments", "joints",
    "geometry.d1", "geometry.l4", "foot.width", "segments.thigh", "segments.thigh.mass",
    "segments.pelvis.com", "segments.foot.inertia", "joints.knee", "joints.knee.upper",
    "joints.hip_yaw.velocity_limit",
])
def test_missing_key(mapping: dict[str, Any], path: str) -> None:
    error = _expect_error(lambda: robot_config_from_mapping(_delete(mapping, path)), path)
    assert "missing" in error.reason


@pytest.mark.parametrize("path", [
    "colour", "geometry.d9", "foot.height", "segments.tail", "segments.foot.density",
    "joints.wrist", "joints.knee.damping",
])
def test_unknown_key(mapping: dict[str, Any], path: str) -> None:
    error = _expect_error(lambda: robot_config_from_mapping(_set(mapping, path, 1.0)), path)
    assert "unknown key" in error.reason


def test_non_string_key(mapping: dict[str, Any]) -> None:
    mapping["geometry"][3] = 1.0
    _expect_error(lambda: robot_config_from_mapping(mapping), "geometry.3")


def test_non_string_key_at_root_is_named_plainly(mapping: dict[str, Any]) -> None:
    mapping[7] = 1.0
    _expect_error(lambda: robot_config_from_mapping(mapping), "7")


# ----------------------------------------------------------------------------- values


NUMBER_PATHS = ["geometry.d1", "geometry.l1", "foot.length", "friction_coefficient",
                "gravity", "segments.shin.mass", "joints.knee.lower",
                "joints.ankle_roll.torque_limit"]


@pytest.mark.parametrize("value", ["0.042", "", True, False, None, [0.042], {"v": 1.0}],
                         ids=["numeric-string", "empty-string", "true", "false", "none",
                              "list", "mapping"])
@pytest.mark.parametrize("path", NUMBER_PATHS)
def test_wrong_type_number(mapping: dict[str, Any], path: str, value: Any) -> None:
    error = _expect_error(lambda: robot_config_from_mapping(_set(mapping, path, value)), path)
    assert repr(value) in str(error)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("path", NUMBER_PATHS)
def test_non_finite_number(mapping: dict[str, Any], path: str, value: float) -> None:
    error = _expect_error(lambda: robot_config_from_mapping(_set(mapping, path, value)), path)
    assert "finite" in error.reason


@pytest.mark.parametrize("path, value", [
    ("geometry.d3", 12.0), ("foot.width", 1e300), ("segments.pelvis.mass", 2e4),
    ("segments.shin.com", [0.0, 0.0, -11.0]), ("segments.foot.inertia", [1e5, 1e5, 1e5]),
    ("joints.knee.lower", -7.0), ("joints.hip_pitch.torque_limit", 1e6),
    ("joints.knee.velocity_limit", 1e9), ("friction_coefficient", 50.0), ("gravity", 1e3)],
    ids=lambda item: str(item)[:24])
def test_absurd_magnitudes_are_refused_naming_the_key(mapping: dict[str, Any], path: str,
                                                      value: Any) -> None:
    error = _expect_error(lambda: robot_config_from_mapping(_set(mapping, path, value)), path,
                          exact=not isinstance(value, list))  # a vector names its entry
    assert "plausible" in error.reason


def test_large_but_plausible_robots_load(mapping: dict[str, Any]) -> None:
    """A human-sized variant (10x longer legs, 1000x heavier segments) is accepted."""
    for key in ("d3", "d4"):
        mapping = _set(mapping, f"geometry.{key}", 10 * mapping["geometry"][key])
    mapping = _set(mapping, "segments.pelvis.mass", 1000 * mapping["segments"]["pelvis"]["mass"])
    assert robot_config_from_mapping(mapping).d3 == pytest.approx(1.2)


@pytest.mark.parametrize("value", [math.nan, math.inf, "x", None, True])
def test_bad_vector_entry(mapping: dict[str, Any], value: Any) -> None:
    mapping["segments"]["thigh"]["com"][2] = value
    _expect_error(lambda: robot_config_from_mapping(mapping), "segments.thigh.com[2]")
    mapping = copy.deepcopy(mapping)
    mapping["segments"]["thigh"]["com"][2] = 0.06
    mapping["segments"]["ankle"]["inertia"][1] = value
    _expect_error(lambda: robot_config_from_mapping(mapping), "segments.ankle.inertia[1]")


@pytest.mark.parametrize("value", [[0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [], "abc", 0.1, None,
                                   (1, 2, 3, 4)])
def test_wrong_vector_shape(mapping: dict[str, Any], value: Any) -> None:
    _expect_error(lambda: robot_config_from_mapping(_set(mapping, "segments.foot.com", value)),
                  "segments.foot.com")


@pytest.mark.parametrize("path", ["name", "geometry", "foot", "segments", "joints",
                                  "segments.foot", "joints.knee"])
@pytest.mark.parametrize("value", ["text", 3, [1, 2], None])
def test_wrong_type_of_sections(mapping: dict[str, Any], path: str, value: Any) -> None:
    if path == "name" and isinstance(value, str):
        value = ""  # any non-empty string is a valid name
    _expect_error(lambda: robot_config_from_mapping(_set(mapping, path, value)), path)


@pytest.mark.parametrize("data", [None, [], [1, 2], "spejbl", 42, 1.5])
def test_root_must_be_a_mapping(data: Any) -> None:
    _expect_error(lambda: robot_config_from_mapping(data), "<root>")


@pytest.mark.parametrize("value", [-0.1, 0.0, -1e-12])
def test_non_positive_mass(mapping: dict[str, Any], value: float) -> None:
    error = _expect_error(
        lambda: robot_config_from_mapping(_set(mapping, "segments.thigh.mass", value)),
        "segments.thigh.mass")
    assert "must be in (0, " in error.reason and "mass" in error.reason


@pytest.mark.parametrize("path", ["geometry.d1", "geometry.d3", "geometry.d4", "geometry.d7",
                                  "foot.width", "foot.length", "friction_coefficient",
                                  "gravity"])
@pytest.mark.parametrize("value", [0.0, -0.05])
def test_non_positive_lengths_and_constants(mapping: dict[str, Any], path: str,
                                            value: float) -> None:
    _expect_error(lambda: robot_config_from_mapping(_set(mapping, path, value)), path,
                  exact=path != "foot.length")  # a short sole may fail as geometry.l1


@pytest.mark.parametrize("inertia", [
    [1e-4, -1e-5, 1e-4],                                  # negative principal moment
    [1e-4, 0.0, 1e-4],                                    # zero principal moment
    [[1e-4, 2e-4, 0.0], [2e-4, 1e-4, 0.0], [0.0, 0.0, 1e-4]],  # symmetric, indefinite
], ids=["negative", "zero", "indefinite-matrix"])
def test_inertia_not_positive_definite(mapping: dict[str, Any], inertia: Any) -> None:
    error = _expect_error(
        lambda: robot_config_from_mapping(_set(mapping, "segments.shin.inertia", inertia)),
        "segments.shin.inertia")
    assert "positive definite" in error.reason


@pytest.mark.parametrize("inertia", [
    [1e-5, 1e-5, 1e-3],
    [[1e-5, 0.0, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 1e-5]],
], ids=["principal", "matrix"])
def test_inertia_violating_triangle_inequality(mapping: dict[str, Any], inertia: Any) -> None:
    error = _expect_error(
        lambda: robot_config_from_mapping(_set(mapping, "segments.shin.inertia", inertia)),
        "segments.shin.inertia")
    assert "triangle" in error.reason


def test_inertia_matrix_not_symmetric(mapping: dict[str, Any]) -> None:
    matrix = [[1e-4, 1e-5, 0.0], [0.0, 1e-4, 0.0], [0.0, 0.0, 1e-4]]
    error = _expect_error(
        lambda: robot_config_from_mapping(_set(mapping, "segments.pelvis.inertia", matrix)),
        "segments.pelvis.inertia")
    assert "symmetric" in error.reason


def test_inertia_matrix_with_a_short_row(mapping: dict[str, Any]) -> None:
    matrix = [[1e-4, 0.0, 0.0], [0.0, 1e-4], [0.0, 0.0, 1e-4]]
    _expect_error(
        lambda: robot_config_from_mapping(_set(mapping, "segments.pelvis.inertia", matrix)),
        "segments.pelvis.inertia[1]")


@pytest.mark.parametrize("kind", JOINT_KINDS)
def test_inverted_joint_limits(mapping: dict[str, Any], kind: str) -> None:
    joint = mapping["joints"][kind]
    joint["lower"], joint["upper"] = joint["upper"], joint["lower"]
    error = _expect_error(lambda: robot_config_from_mapping(mapping), f"joints.{kind}.upper")
    assert "greater than lower" in error.reason


def test_equal_joint_limits(mapping: dict[str, Any]) -> None:
    _set(mapping, "joints.knee.lower", 0.0)
    _expect_error(lambda: robot_config_from_mapping(mapping), "joints.knee.upper")


@pytest.mark.parametrize("field", ["torque_limit", "velocity_limit"])
@pytest.mark.parametrize("value", [-2.5, 0.0])
def test_non_positive_torque_or_velocity_limit(mapping: dict[str, Any], field: str,
                                               value: float) -> None:
    path = f"joints.hip_pitch.{field}"
    _expect_error(lambda: robot_config_from_mapping(_set(mapping, path, value)), path)


@pytest.mark.parametrize("kind", ["ankle_roll", "hip_roll", "hip_yaw"])
def test_roll_and_yaw_ranges_contain_zero(mapping: dict[str, Any], kind: str) -> None:
    _set(mapping, f"joints.{kind}.lower", 0.1)
    _expect_error(lambda: robot_config_from_mapping(mapping), f"joints.{kind}")


@pytest.mark.parametrize("l1", [0.0, 0.01, -0.17, -0.2], ids=["toe", "ahead", "heel", "behind"])
def test_l1_outside_the_sole(mapping: dict[str, Any], l1: float) -> None:
    error = _expect_error(lambda: robot_config_from_mapping(_set(mapping, "geometry.l1", l1)),
                          "geometry.l1")
    assert "sole" in error.reason


def test_sole_shorter_than_the_ankle_offset(mapping: dict[str, Any]) -> None:
    _expect_error(lambda: robot_config_from_mapping(_set(mapping, "foot.length", 0.09)),
                  "geometry.l1")


@pytest.mark.parametrize("name", ["", 0, None, ["spejbl"]])
def test_bad_name(mapping: dict[str, Any], name: Any) -> None:
    _expect_error(lambda: robot_config_from_mapping(_set(mapping, "name", name)), "name")


# ----------------------------------------------------------------------------- files


def test_missing_file(tmp_path: Path) -> None:
    error = _expect_error(lambda: load_robot_config(tmp_path / "nope.yaml"), "<file>")
    assert "nope.yaml" in str(error)


def test_directory_instead_of_file(tmp_path: Path) -> None:
    _expect_error(lambda: load_robot_config(tmp_path), "<file>")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="root (or a non-POSIX system) reads files without read permission")
def test_unreadable_file(tmp_path: Path) -> None:
    path = tmp_path / "secret.yaml"
    path.write_text(config_file("spejbl.yaml").read_text(encoding="utf-8"), encoding="utf-8")
    path.chmod(0)
    try:
        _expect_error(lambda: load_robot_config(path), "<file>")
    finally:
        path.chmod(0o600)


def test_file_that_is_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: sp\xe9jbl\n".encode("latin-1"))
    _expect_error(lambda: load_robot_config(path), "<file>")


@pytest.mark.parametrize("text", [
    "name: [unclosed\n",
    "geometry:\n  d1: 0.042\n d3: 0.12\n",
    "name: spejbl\n\tgeometry: {}\n",
    "foot: {width: 0.11, length: }}\n",
    "a: b: c\n",
    "- item\nkey: value\n",
    "name: &a spejbl\nother: *undefined\n",
], ids=["unclosed", "indentation", "tab", "brace", "nested-colon", "mixed", "alias"])
def test_invalid_yaml_syntax(tmp_path: Path, text: str) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text(text, encoding="utf-8")
    error = _expect_error(lambda: load_robot_config(path), "<file>")
    assert "not valid YAML" in error.reason


@pytest.mark.parametrize("text", ["", "# only a comment\n", "---\n", "- 1\n- 2\n", "spejbl\n"])
def test_yaml_that_is_not_a_mapping(tmp_path: Path, text: str) -> None:
    path = tmp_path / "scalar.yaml"
    path.write_text(text, encoding="utf-8")
    _expect_error(lambda: load_robot_config(path), "<root>")


def test_python_tag_is_rejected_without_running_it(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.yaml"
    path.write_text(f"!!python/object/apply:os.system ['touch {marker}']\n", encoding="utf-8")
    error = _expect_error(lambda: load_robot_config(path), "<file>")
    assert "not valid YAML" in error.reason
    assert not marker.exists()


@pytest.mark.parametrize("old, new, file_name, key", [
    ("name: spejbl", "name: !!python/object/apply:os.getcwd []", "evil.yaml", "<file>"),
    ("gravity: 9.81", "gravity: 2024-01-01", "date.yaml", "gravity"),
], ids=["python-tag-inside-a-value-is-rejected", "other-types-are-type-errors"])
def test_yaml_tags_in_the_packaged_file(tmp_path: Path, old: str, new: str, file_name: str,
                                        key: str) -> None:
    text = config_file("spejbl.yaml").read_text(encoding="utf-8").replace(old, new)
    path = tmp_path / file_name
    path.write_text(text, encoding="utf-8")
    _expect_error(lambda: load_robot_config(path), key)


def test_load_yaml_file_reads_safely(tmp_path: Path) -> None:
    path = tmp_path / "plain.yaml"
    path.write_text("a: [1, 2.5, .nan]\n", encoding="utf-8")
    data = load_yaml_file(path)
    assert data["a"][:2] == [1, 2.5] and math.isnan(data["a"][2])


def test_valid_file_round_trip(tmp_path: Path, mapping: dict[str, Any]) -> None:
    path = tmp_path / "copy.yaml"
    path.write_text(yaml.safe_dump(_set(mapping, "name", "copy")), encoding="utf-8")
    config = load_robot_config(str(path))
    assert config.name == "copy" and config.total_mass == pytest.approx(SPEJBL_MASS)


# ----------------------------------------------------------------------------- known escapes
# The loader lets these inputs escape as other exception types (see the report for fixes).


def test_integer_too_large_for_a_float(mapping: dict[str, Any]) -> None:
    _expect_error(
        lambda: robot_config_from_mapping(_set(mapping, "segments.foot.mass", 10 ** 400)),
        "segments.foot.mass")


def test_yaml_integer_too_large_for_a_float(tmp_path: Path) -> None:
    text = config_file("spejbl.yaml").read_text(encoding="utf-8").replace(
        "gravity: 9.81", "gravity: 1" + "0" * 400)
    path = tmp_path / "huge.yaml"
    path.write_text(text, encoding="utf-8")
    _expect_error(lambda: load_robot_config(path), "gravity")


def test_yaml_integer_with_too_many_digits(tmp_path: Path) -> None:
    path = tmp_path / "digits.yaml"
    path.write_text("gravity: 1" + "0" * 5000 + "\n", encoding="utf-8")
    _expect_error(lambda: load_robot_config(path), "<file>")


def test_error_message_for_a_huge_integer_value(mapping: dict[str, Any]) -> None:
    _expect_error(lambda: robot_config_from_mapping(_set(mapping, "colour", 10 ** 5000)),
                  "colour")


def test_deeply_nested_yaml(tmp_path: Path) -> None:
    path = tmp_path / "deep.yaml"
    path.write_text("[" * 1000 + "]" * 1000 + "\n", encoding="utf-8")
    _expect_error(lambda: load_robot_config(path), "<file>")


def test_path_with_a_nul_byte() -> None:
    _expect_error(lambda: load_robot_config("spejbl\0.yaml"), "<file>")
