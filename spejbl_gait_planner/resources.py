"""Find the files shipped in the package's ``config/`` folder, installed or in a checkout."""

from __future__ import annotations

from pathlib import Path
import sys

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
