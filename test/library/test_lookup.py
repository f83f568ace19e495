"""Choosing the next gait and transition for a command, clamped to the feasible region."""

import re

import pytest

from spejbl_gait_planner.gait.stride import TurningCommand
from spejbl_gait_planner.library.lookup import GaitLibrary

from library_helpers import synthetic_entries, synthetic_spec

BAD = "gait_vx0.10_vy+0.00_wz-0.20"


@pytest.fixture(scope="module")
def library():
    return GaitLibrary(synthetic_entries(synthetic_spec(), infeasible=(BAD,)))


def test_a_command_on_the_grid_chooses_its_gait_unclamped(library):
    choice = library.nearest(TurningCommand(0.2, 0.0, 0.2))
    assert choice.entry.row["name"] == "gait_vx0.20_vy+0.00_wz+0.20" and not choice.clamped
    between = library.nearest((0.24, 0.0, -0.05))
    assert between.entry.row["name"] == "gait_vx0.20_vy+0.00_wz+0.00" and not between.clamped


def test_a_command_outside_the_feasible_region_is_clamped_and_says_so(library):
    choice = library.nearest((0.9, 0.0, 0.0))
    assert choice.entry.row["name"] == "gait_vx0.30_vy+0.00_wz+0.00" and choice.clamped
    assert "outside" in choice.message and "vx 0.9" in choice.message
    # the infeasible gait is never chosen: its command goes to a feasible neighbour
    near_bad = library.nearest((0.1, 0.0, -0.2))
    assert near_bad.entry.row["name"] != BAD and near_bad.clamped


def test_the_transition_between_neighbours_and_none_otherwise(library):
    a, b = "gait_vx0.10_vy+0.00_wz+0.00", "gait_vx0.20_vy+0.00_wz+0.00"
    assert library.transition(a, b).row["source"] == a
    assert library.transition(a, "gait_vx0.30_vy+0.00_wz+0.00") is None
    assert library.transition(a, BAD) is None


def test_the_next_step_walks_one_neighbour_at_a_time_towards_the_command(library):
    current = "gait_vx0.10_vy+0.00_wz+0.00"
    gait, transition, choice = library.next_step(current, (0.3, 0.0, 0.2))
    assert choice.entry.row["name"] == "gait_vx0.30_vy+0.00_wz+0.20"
    assert transition.row["source"] == current and transition.row["target"] == gait.row["name"]
    assert gait.row["name"] in ("gait_vx0.20_vy+0.00_wz+0.00", "gait_vx0.10_vy+0.00_wz+0.20")
    same, none, _ = library.next_step(current, (0.1, 0.0, 0.0))
    assert same.row["name"] == current and none is None
    with pytest.raises(KeyError, match=re.escape(BAD)):
        library.next_step(BAD, (0.1, 0.0, 0.0))
