"""Find the files shipped in ``config/`` (installed or in a checkout) and read YAML files."""

from __future__ import annotations

from pathlib import Path
import sys
from typing import Any

import yaml

from spejbl_gait_planner.errors import ConfigError

PACKAGE_NAME = "spejbl_gait_planner"


def config_file(name: str) -> Path:
    """Return the path of ``config/<name>`` from the source tree or the install's share dir.

    Raises:
        FileNotFoundError: when no candidate location holds the file.
    """
    candidates = [
        Path(__file__).resolve().parent.parent / "config" / name,
        Path(sys.prefix) / "share" / PACKAGE_NAME / "config" / name,
    ]
    try:  # a colcon / ROS install
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory(PACKAGE_NAME)) / "config" / name)
    except Exception:  # noqa: BLE001 - ament index absent or package not registered
        pass
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"config file {name!r} not found in {[str(c) for c in candidates]}")


def load_yaml_file(path: str | Path) -> Any:
    """Read a YAML file safely; unreadable or unparsable files raise ConfigError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ConfigError("<file>", str(path), f"cannot be read: {error}") from error
    try:
        return yaml.safe_load(text)
    except (yaml.YAMLError, ValueError, RecursionError) as error:
        raise ConfigError("<file>", str(path), f"is not valid YAML: {error}") from error
