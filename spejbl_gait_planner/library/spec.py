"""What a library holds: its grid of commands, their names, neighbours and continuation.

A library YAML (``config/library.yaml``) gives three axes ``[first, last, step]`` of the
commanded velocity (vx [m/s] along the path, vy [m/s] across it, wz [rad/s]), Ts (a number,
or ``[min, max]``: Ts free), the gait file and a per-gait time budget. Every grid point is a
gait (a stride, ``gait.stride``); every pair of grid neighbours (one axis one step apart)
gives two transitions, one each way. Gaits are solved by continuation: each from its
``parent``, the neighbour one step closer to the root (vx nearest 0.3 m/s, vy = wz = 0),
first along vy, then along wz, then along vx.
"""

from __future__ import annotations

from dataclasses import dataclass
import hashlib
import json
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.gait.stride import TurningCommand

#: The three command axes, in grid order.
AXES: tuple[str, str, str] = ("vx", "vy", "wz")
#: vx [m/s] of the continuation's root (the nearest grid value is used).
ROOT_VX = 0.3
_KEYS = ("name", *AXES, "step_duration", "gait_config", "max_solve_time")


@dataclass(frozen=True)
class LibrarySpec:
    """A validated library YAML.

    Attributes:
        name: the library's name.
        axes: the grid values of vx, vy, wz [m/s, m/s, rad/s].
        step_duration: Ts [s] when fixed, else None.
        step_duration_bounds: (min, max) Ts [s] when Ts is free, else None.
        gait_config: the gait file (None: the packaged one).
        max_solve_time: wall-clock budget of one gait's solve [s].
    """

    name: str
    axes: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
    step_duration: float | None
    step_duration_bounds: tuple[float, float] | None
    gait_config: str | None
    max_solve_time: float

    @property
    def shape(self) -> tuple[int, int, int]:
        """Return the grid's size along vx, vy, wz."""
        return tuple(len(axis) for axis in self.axes)  # type: ignore[return-value]

    @property
    def fingerprint(self) -> str:
        """Return a short hash of everything that defines the library's entries."""
        data = {"axes": self.axes, "Ts": self.step_duration,
                "bounds": self.step_duration_bounds, "gait_config": self.gait_config,
                "gait_file": _file_text(self.gait_config), "budget": self.max_solve_time}
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]

    def indices(self) -> list[tuple[int, int, int]]:
        """Return every grid index (i, j, k), vx slowest."""
        return [tuple(index) for index in np.ndindex(*self.shape)]  # type: ignore[misc]

    def command(self, index: tuple[int, int, int]) -> TurningCommand:
        """Return the command of a grid index (vx = 0 is a prescribed 0, not free)."""
        vx, vy, wz = (self.axes[a][index[a]] for a in range(3))
        return TurningCommand(forward_velocity=vx, lateral_velocity=vy, turn_rate=wz)

    def root(self) -> tuple[int, int, int]:
        """Return the continuation's root: vx nearest ``ROOT_VX``, vy and wz nearest 0."""
        targets = (ROOT_VX, 0.0, 0.0)
        return tuple(int(np.argmin(np.abs(np.array(axis) - target)))  # type: ignore[return-value]
                     for axis, target in zip(self.axes, targets))

    def parent(self, index: tuple[int, int, int]) -> tuple[int, int, int] | None:
        """Return the neighbour a gait is warm-started from (None for the root)."""
        root = self.root()
        for axis in (1, 2, 0):
            if index[axis] != root[axis]:
                moved = list(index)
                moved[axis] += 1 if index[axis] < root[axis] else -1
                return tuple(moved)  # type: ignore[return-value]
        return None

    def neighbour_pairs(self) -> list[tuple[tuple[int, int, int], tuple[int, int, int]]]:
        """Return (A, B) for every ordered pair of grid neighbours (both directions)."""
        pairs = []
        for index in self.indices():
            for axis in range(3):
                if index[axis] + 1 < self.shape[axis]:
                    other = list(index)
                    other[axis] += 1
                    pairs += [(index, tuple(other)), (tuple(other), index)]
        return pairs  # type: ignore[return-value]


def gait_name(command: TurningCommand) -> str:
    """Return the entry name of a gait, e.g. ``gait_vx0.30_vy-0.05_wz+0.20``."""
    return (f"gait_vx{command.forward_velocity:.2f}_vy{command.lateral_velocity:+.2f}"
            f"_wz{command.turn_rate:+.2f}")


def transition_name(source: str, target: str) -> str:
    """Return the entry name of the transition from gait ``source`` to gait ``target``."""
    return f"transition_{source.removeprefix('gait_')}_to_{target.removeprefix('gait_')}"


def _file_text(path: str | None) -> str:
    return "" if path is None else Path(path).read_text(encoding="utf-8")


def _axis(value: Any, key: str) -> tuple[float, ...]:
    if not (isinstance(value, (list, tuple)) and len(value) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                    for v in value)):
        raise ConfigError(key, value, "must be [first, last, step] of finite numbers")
    first, last, step = map(float, value)
    if step <= 0.0 or last < first:
        raise ConfigError(key, value, "needs step > 0 and last >= first")
    count = int(round((last - first) / step)) + 1
    if count > 50:
        raise ConfigError(key, value, f"gives {count} values; at most 50 per axis")
    values = tuple(round(first + n * step, 10) + 0.0 for n in range(count))
    if key == "vx" and values[0] < 0.0:
        raise ConfigError(key, value, "vx must be >= 0 m/s (the stride walks forwards)")
    return values


def spec_from_mapping(data: Any, directory: Path = Path(".")) -> LibrarySpec:
    """Validate a library mapping (relative paths from ``directory``).

    Raises:
        ConfigError: an unknown or missing key, or a bad value, naming it.
    """
    if not isinstance(data, Mapping):
        raise ConfigError("library", data, "must be a mapping")
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise ConfigError(unknown[0], data[unknown[0]], f"unknown key; allowed: {list(_KEYS)}")
    for key in AXES:
        if key not in data:
            raise ConfigError(key, None, "is required: [first, last, step]")
    axes = tuple(_axis(data[key], key) for key in AXES)
    ts = data.get("step_duration", [0.3, 0.8])
    if isinstance(ts, (list, tuple)):
        if not (len(ts) == 2 and all(isinstance(v, (int, float)) for v in ts)
                and 0.0 < ts[0] < ts[1]):
            raise ConfigError("step_duration", ts, "must be Ts [s] or [min, max] with "
                                                   "0 < min < max")
        fixed, bounds = None, (float(ts[0]), float(ts[1]))
    elif isinstance(ts, (int, float)) and not isinstance(ts, bool) and ts > 0:
        fixed, bounds = float(ts), None
    else:
        raise ConfigError("step_duration", ts, "must be Ts [s] > 0 or [min, max]")
    config = data.get("gait_config")
    if config is not None:
        path = Path(config) if Path(config).is_absolute() else directory / config
        if not path.is_file():
            raise ConfigError("gait_config", config, f"no such file: {path}")
        config = str(path)
    budget = data.get("max_solve_time", 60.0)
    if isinstance(budget, bool) or not isinstance(budget, (int, float)) or not budget > 0:
        raise ConfigError("max_solve_time", budget, "must be a number of seconds > 0")
    name = str(data.get("name", "library"))
    return LibrarySpec(name=name, axes=axes, step_duration=fixed, step_duration_bounds=bounds,
                       gait_config=config, max_solve_time=float(budget))


def load_library_spec(path: str | Path) -> LibrarySpec:
    """Read and validate a library YAML.

    Raises:
        ConfigError: the file cannot be read or holds a bad value (named).
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as error:
        raise ConfigError("library", str(path), f"cannot be read: {error}") from error
    return spec_from_mapping(data, path.parent)


__all__ = ["AXES", "LibrarySpec", "ROOT_VX", "gait_name", "load_library_spec",
           "spec_from_mapping", "transition_name"]
