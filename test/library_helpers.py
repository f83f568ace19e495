"""Synthetic library entries (no solving) for the store, lookup, figures and CLI tests."""

from __future__ import annotations

import numpy as np

from spejbl_gait_planner.library.entries import Entry, FEASIBLE, INDEX_FIELDS, INFEASIBLE
from spejbl_gait_planner.library.spec import (gait_name, LibrarySpec, spec_from_mapping,
                                              transition_name)

#: A 3 x 1 x 3 grid: vx 0.1..0.3, vy 0, wz -0.2..0.2.
GRID = {"name": "synthetic", "vx": [0.1, 0.3, 0.1], "vy": [0.0, 0.0, 0.05],
        "wz": [-0.2, 0.2, 0.2], "step_duration": 0.58}


def synthetic_spec() -> LibrarySpec:
    """Return the spec of ``GRID``."""
    return spec_from_mapping(GRID)


def _arrays(seed: int) -> dict[str, np.ndarray]:
    generator = np.random.default_rng(seed)
    return {"x": generator.normal(size=24), "t": np.linspace(0.0, 0.58, 6),
            "q": generator.normal(size=(6, 12)), "dq": generator.normal(size=(6, 12)),
            "tau": generator.normal(size=(6, 12)), "joint_names": np.array(["j"] * 12)}


def synthetic_entries(spec: LibrarySpec, infeasible: tuple[str, ...] = ()) -> list[Entry]:
    """Return an entry per gait and transition of ``spec``; J = 5 + vx + |wz|.

    Gaits named in ``infeasible`` (and their transitions) are infeasible, without files.
    """
    entries, names = [], {}
    for seed, index in enumerate(spec.indices()):
        command = spec.command(index)
        name = names[index] = gait_name(command)
        row = {key: "" for key in INDEX_FIELDS}
        bad = name in infeasible
        row.update(kind="gait", name=name, vx=command.forward_velocity,
                   vy=command.lateral_velocity, wz=command.turn_rate,
                   status=INFEASIBLE if bad else FEASIBLE, step_duration=0.58,
                   cost=5.0 + command.forward_velocity + abs(command.turn_rate),
                   reason="torque violated by 0.1" if bad else "")
        entries.append(Entry(row, {} if bad else _arrays(seed)))
    for seed, (a, b) in enumerate(spec.neighbour_pairs()):
        row = {key: "" for key in INDEX_FIELDS}
        bad = names[a] in infeasible or names[b] in infeasible
        row.update(kind="transition", name=transition_name(names[a], names[b]),
                   source=names[a], target=names[b], vx=spec.axes[0][a[0]], vy=0.0,
                   wz=spec.axes[2][a[2]], status=INFEASIBLE if bad else FEASIBLE, cost=6.0,
                   reason="not planned" if bad else "")
        entries.append(Entry(row, {} if bad else _arrays(100 + seed)))
    return entries
