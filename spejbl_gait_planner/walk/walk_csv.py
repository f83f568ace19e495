"""The walk file ``walk.csv`` (format in docs/walks.md): one row per sample of a whole walk.

Columns: ``t, phase, stance, pelvis_x, pelvis_y, pelvis_z, pelvis_qx, pelvis_qy, pelvis_qz,
pelvis_qw``, then ``q_<joint>``, ``dq_<joint>`` and ``tau_<joint>`` for the 12 joints in URDF
joint order (:data:`~spejbl_gait_planner.robot.model.JOINT_NAMES`). Units: s, m, rad, rad/s,
N m. ``t`` is the time since the start of the walk; ``phase`` names the phase a row belongs
to (``cyclic`` for a half step of the cyclic gait); ``stance`` is ``r``, ``l`` or ``both``.
The pelvis columns are the pose of the URDF root link ``pelvis`` in the odom frame (REP 103,
z up, the ground at z = 0; odom is the first stance sole frame of the walk), the orientation
as a unit quaternion (x, y, z, w) with w >= 0. An impact instant is two rows with the same t:
the pre-impact state, then the post-impact state (same positions; velocities, torques and the
stance leg change). Every other pair of rows has increasing t. Numbers are written with
``repr`` so that reading gives back the same floats.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
import io
import os
from pathlib import Path

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.errors import GaitPlannerError
from spejbl_gait_planner.robot.model import JOINT_NAMES
from spejbl_gait_planner.solve.solver import GaitSolution
from spejbl_gait_planner.walk.chain import walk_samples
from spejbl_gait_planner.walk.results import write_atomic

#: Values of the ``stance`` column.
STANCES = ("r", "l", "both")
#: Phase name of the cyclic gait's half steps.
PHASE_CYCLIC = "cyclic"
#: Rate of the walk file [Hz].
WALK_RATE = 1000.0
#: Largest position jump [m, rad] accepted across an impact pair, and quaternion norm error.
CONTINUITY_TOLERANCE, QUATERNION_TOLERANCE = 1e-9, 1e-9

POSE_COLUMNS = ("pelvis_x", "pelvis_y", "pelvis_z", "pelvis_qx", "pelvis_qy", "pelvis_qz",
                "pelvis_qw")


def walk_columns() -> list[str]:
    """Header row of walk.csv."""
    columns = ["t", "phase", "stance", *POSE_COLUMNS]
    for prefix in ("q", "dq", "tau"):
        columns.extend(f"{prefix}_{name}" for name in JOINT_NAMES)
    return columns


class WalkFileError(GaitPlannerError, ValueError):
    """A walk table or file is malformed; names the row (file line) and the column."""


@dataclass(frozen=True)
class WalkTable:
    """The rows of a walk file (module docstring), N rows.

    Attributes:
        t: (N,) time [s].
        phase: (N,) phase names.
        stance: (N,) ``r``, ``l`` or ``both``.
        pelvis_position: (N, 3) [m] in odom.
        pelvis_orientation: (N, 4) unit quaternions (x, y, z, w), odom from pelvis.
        q, dq, tau: (N, 12) joint positions [rad], velocities [rad/s], torques [N m].
    """

    t: np.ndarray
    phase: tuple[str, ...]
    stance: tuple[str, ...]
    pelvis_position: np.ndarray
    pelvis_orientation: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray

    def __len__(self) -> int:
        """Return the number of rows."""
        return int(self.t.size)

    @property
    def impacts(self) -> np.ndarray:
        """Return the indices i of the pre-impact rows (row i + 1 is the post-impact row)."""
        return np.flatnonzero(np.diff(self.t) == 0.0)

    def pelvis_poses(self) -> np.ndarray:
        """Return the (N, 4, 4) pelvis poses in odom."""
        poses = np.tile(np.eye(4), (len(self), 1, 1))
        for i, (position, quaternion) in enumerate(zip(self.pelvis_position,
                                                       self.pelvis_orientation)):
            poses[i, :3, :3] = pin.Quaternion(*quaternion[[3, 0, 1, 2]]).matrix()
            poses[i, :3, 3] = position
        return poses


def _row_label(row: int) -> str:
    return f"row {row + 1} (file line {row + 2})"


def validate_walk_table(table: WalkTable) -> None:
    """Raise WalkFileError naming the first row and column that break the format."""
    count = len(table)
    if table.t.shape != (count,) or count == 0:
        raise WalkFileError(f"t must be a non-empty (N,) array, got {table.t.shape=}")
    shapes = {"pelvis_position": 3, "pelvis_orientation": 4, "q": 12, "dq": 12, "tau": 12}
    for name, width in shapes.items():
        values = getattr(table, name)
        if values.shape != (count, width):
            raise WalkFileError(f"{name} must have shape ({count}, {width}), got "
                                f"{values.shape}")
    for name in ("phase", "stance"):
        if len(getattr(table, name)) != count:
            raise WalkFileError(f"{name} must have {count} entries")
    columns = walk_columns()
    numbers = np.column_stack([table.t, table.pelvis_position, table.pelvis_orientation,
                               table.q, table.dq, table.tau])
    bad = np.argwhere(~np.isfinite(numbers))
    if bad.size:
        row, column = bad[0]
        name = columns[0] if column == 0 else columns[column + 2]
        raise WalkFileError(f"{_row_label(row)}, column {name}: not a finite number "
                            f"({numbers[row, column]!r})")
    for row, (phase, stance) in enumerate(zip(table.phase, table.stance)):
        if stance not in STANCES:
            raise WalkFileError(f"{_row_label(row)}, column stance: {stance!r} is not one of "
                                f"{STANCES}")
        if not isinstance(phase, str) or not phase or phase != phase.strip() or any(
                c in phase for c in ",\r\n\""):
            raise WalkFileError(f"{_row_label(row)}, column phase: {phase!r} must be a "
                                "non-empty name without spaces at its ends, commas, quotes "
                                "or line breaks")
    norm_error = np.abs(np.linalg.norm(table.pelvis_orientation, axis=1) - 1.0)
    if norm_error.max() > QUATERNION_TOLERANCE:
        row = int(np.argmax(norm_error))
        raise WalkFileError(f"{_row_label(row)}, columns pelvis_q*: the quaternion is not of "
                            f"unit norm (error {norm_error[row]:.3e})")
    if table.t[0] < 0.0:
        raise WalkFileError(f"{_row_label(0)}, column t: the walk starts at {table.t[0]!r} s "
                            "< 0")
    steps = np.diff(table.t)
    if np.any(steps < 0.0):
        row = int(np.flatnonzero(steps < 0.0)[0]) + 1
        raise WalkFileError(f"{_row_label(row)}, column t: time goes back from "
                            f"{table.t[row - 1]!r} to {table.t[row]!r} s")
    same = np.flatnonzero(steps == 0.0)
    for first, second in zip(same, same[1:]):
        if second == first + 1:
            raise WalkFileError(f"{_row_label(int(second) + 1)}, column t: three rows at "
                                f"t = {table.t[second]!r} s (an impact is exactly two rows)")
    for row in same:
        jump = max(float(np.abs(table.q[row + 1] - table.q[row]).max()),
                   float(np.abs(table.pelvis_position[row + 1]
                                - table.pelvis_position[row]).max()))
        if jump > CONTINUITY_TOLERANCE:
            raise WalkFileError(f"{_row_label(int(row) + 1)}: an impact pair (same t) must "
                                f"keep the positions, but they jump by {jump:.3e}")


def walk_csv_text(table: WalkTable) -> str:
    """Return the walk file's text (validated first)."""
    validate_walk_table(table)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(walk_columns())
    numbers = np.column_stack([table.pelvis_position, table.pelvis_orientation, table.q,
                               table.dq, table.tau])
    for t, phase, stance, row in zip(table.t, table.phase, table.stance, numbers):
        writer.writerow([repr(float(t)), phase, stance, *(repr(float(v)) for v in row)])
    return buffer.getvalue()


def write_walk_csv(table: WalkTable, path: str | os.PathLike[str]) -> Path:
    """Write ``table`` to ``path`` atomically (a bad table leaves an existing file intact).

    Raises:
        WalkFileError: the table breaks the format (nothing is written).
    """
    path = Path(path)
    write_atomic(path, walk_csv_text(table))
    return path


def read_walk_csv(path: str | os.PathLike[str]) -> WalkTable:
    """Read and validate a walk file.

    Raises:
        WalkFileError: a wrong header, a short row or a bad value (names line and column).
        OSError: the file cannot be read.
    """
    path = Path(path)
    columns = walk_columns()
    with path.open(newline="", encoding="utf-8") as stream:
        rows = list(csv.reader(stream))
    if not rows:
        raise WalkFileError(f"{path}: empty file, expected the header {columns}")
    header = [name.strip() for name in rows[0]]
    if header != columns:
        index = next((i for i, (a, b) in enumerate(zip(header, columns)) if a != b),
                     min(len(header), len(columns)))
        found = header[index] if index < len(header) else "<missing>"
        expected = columns[index] if index < len(columns) else "<none>"
        raise WalkFileError(f"{path}: header column {index + 1} is {found!r}, expected "
                            f"{expected!r}")
    body = rows[1:]
    numbers = np.empty((len(body), len(columns) - 2))
    for row, values in enumerate(body):
        if len(values) != len(columns):
            raise WalkFileError(f"{path}: {_row_label(row)} has {len(values)} fields, "
                                f"expected {len(columns)}")
        for column, text in enumerate(values):
            if column in (1, 2):
                continue
            try:
                numbers[row, column - 2 if column > 2 else 0] = float(text)
            except ValueError:
                raise WalkFileError(f"{path}: {_row_label(row)}, column {columns[column]}: "
                                    f"{text!r} is not a number") from None
    table = WalkTable(t=numbers[:, 0].copy(), phase=tuple(r[1] for r in body),
                      stance=tuple(r[2] for r in body), pelvis_position=numbers[:, 1:4].copy(),
                      pelvis_orientation=numbers[:, 4:8].copy(), q=numbers[:, 8:20].copy(),
                      dq=numbers[:, 20:32].copy(), tau=numbers[:, 32:44].copy())
    try:
        validate_walk_table(table)
    except WalkFileError as error:
        raise WalkFileError(f"{path}: {error}") from None
    return table


def pose_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Return the unit quaternion (x, y, z, w), w >= 0, of a rotation matrix."""
    coefficients = np.array(pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs())
    coefficients /= np.linalg.norm(coefficients)
    return -coefficients if coefficients[3] < 0.0 else coefficients


def cyclic_walk_table(solution: GaitSolution, half_steps: int,
                      rate: float = WALK_RATE) -> WalkTable:
    """Tabulate ``half_steps`` chained cyclic half steps (:func:`chain.walk_samples`).

    The first row is the cycle's post-impact state at t = 0 (the cyclic gait starts at full
    speed); every impact k Ts between two half steps is a pre-/post-impact row pair; the last
    row is the pre-impact state at the end. Half step k has the right foot in stance for even
    k and the left for odd k.
    """
    walk = walk_samples(solution, half_steps, rate)
    robot = solution.robot
    ends = np.flatnonzero(np.diff(walk.half_step_index) != 0)  # pre-impact rows
    start = walk.half_step  # local samples of the planned (right-stance) half step
    order = np.insert(np.arange(walk.times.size), ends + 1, ends)  # duplicate each end
    post = np.zeros(order.size, dtype=bool)
    post[ends + 1 + np.arange(ends.size)] = True  # the inserted copies become post-impact
    index = walk.half_step_index[order].copy()
    index[post] += 1
    dq, tau = walk.velocity[order].copy(), walk.effort[order].copy()
    for row in np.flatnonzero(post):
        mirror = robot.exchange if index[row] % 2 else np.eye(12)
        dq[row], tau[row] = mirror @ start.dq[0], mirror @ start.torque[0]
    pelvis = walk.pelvis[order]
    return WalkTable(
        t=walk.times[order].copy(), phase=(PHASE_CYCLIC,) * order.size,
        stance=tuple("l" if k % 2 else "r" for k in index),
        pelvis_position=pelvis[:, :3, 3].copy(),
        pelvis_orientation=np.array([pose_quaternion(pose[:3, :3]) for pose in pelvis]),
        q=walk.position[order].copy(), dq=dq, tau=tau)


def write_cyclic_walk(solution: GaitSolution, half_steps: int,
                      path: str | os.PathLike[str], rate: float = WALK_RATE) -> WalkTable:
    """Write ``half_steps`` of the cyclic gait as a walk file at ``rate`` [Hz]; return it."""
    table = cyclic_walk_table(solution, half_steps, rate)
    write_walk_csv(table, path)
    return table


__all__ = ["PHASE_CYCLIC", "STANCES", "WALK_RATE", "WalkFileError", "WalkTable",
           "cyclic_walk_table", "pose_quaternion", "read_walk_csv", "validate_walk_table",
           "walk_columns", "walk_csv_text", "write_cyclic_walk", "write_walk_csv"]
