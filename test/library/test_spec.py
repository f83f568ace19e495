"""The library grid: commands, names, continuation parents, neighbours, validation."""

from pathlib import Path

import pytest

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.library.spec import (gait_name, load_library_spec, spec_from_mapping,
                                              transition_name)

REPO = Path(__file__).resolve().parents[2]


def test_the_default_library_is_the_issue_grid():
    spec = load_library_spec(REPO / "config" / "library.yaml")
    assert spec.axes[0] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert spec.axes[1] == pytest.approx([-0.1, -0.05, 0.0, 0.05, 0.1])
    assert spec.axes[2] == pytest.approx([-0.6, -0.4, -0.2, 0.0, 0.2, 0.4, 0.6])
    assert spec.step_duration is None and spec.step_duration_bounds == (0.3, 0.8)
    assert spec.shape == (7, 5, 7)
    # each neighbour pair once each way: 6*5*7 + 7*4*7 + 7*5*6 undirected pairs
    assert len(spec.neighbour_pairs()) == 2 * (210 + 196 + 210)


def test_every_gait_reaches_the_root_through_neighbours():
    spec = load_library_spec(REPO / "config" / "library.yaml")
    root = spec.root()
    assert spec.command(root).forward_velocity == pytest.approx(0.3)
    assert spec.command(root).turn_rate == 0.0 and spec.command(root).lateral_velocity == 0.0
    for index in spec.indices():
        steps, current = 0, index
        while spec.parent(current) is not None:
            parent = spec.parent(current)
            assert sum(abs(a - b) for a, b in zip(parent, current)) == 1
            current, steps = parent, steps + 1
        assert current == root and steps == sum(abs(a - b) for a, b in zip(index, root))


def test_names_say_the_command():
    spec = spec_from_mapping({"vx": [0.0, 0.1, 0.1], "vy": [-0.05, 0, 0.05], "wz": [0, 0, 1]})
    name = gait_name(spec.command((1, 0, 0)))
    assert name == "gait_vx0.10_vy-0.05_wz+0.00"
    assert transition_name(name, "gait_vx0.00_vy+0.00_wz+0.00") == \
        "transition_vx0.10_vy-0.05_wz+0.00_to_vx0.00_vy+0.00_wz+0.00"


@pytest.mark.parametrize("data, key", [
    ({"vx": [0, 0.6], "vy": [0, 0, 1], "wz": [0, 0, 1]}, "vx"),
    ({"vx": [-0.1, 0.1, 0.1], "vy": [0, 0, 1], "wz": [0, 0, 1]}, "vx"),
    ({"vx": [0, 0.1, 0.1], "vy": [0, 0, 1], "wz": [0, 0, 0]}, "wz"),
    ({"vx": [0, 0.1, 0.1], "vy": [0, 0, 1]}, "wz"),
    ({"vx": [0, 0.1, 0.1], "vy": [0, 0, 1], "wz": [0, 0, 1], "step_duration": [0.8, 0.3]},
     "step_duration"),
    ({"vx": [0, 0.1, 0.1], "vy": [0, 0, 1], "wz": [0, 0, 1], "speed": 1}, "speed"),
    ({"vx": [0, 0.1, 0.1], "vy": [0, 0, 1], "wz": [0, 0, 1], "gait_config": "nope.yaml"},
     "gait_config"),
])
def test_a_bad_library_file_is_refused_naming_the_key(data, key):
    with pytest.raises(ConfigError, match=f"'{key}'"):
        spec_from_mapping(data)
