"""Find a package's share files (config, robot files) installed or in the tree."""

from __future__ import annotations

import importlib.util
from pathlib import Path

__all__ = ["share_path", "repo_root"]


def share_path(package: str, *parts: str) -> Path:
    """Path of ``share/<package>/<parts...>``.

    In the source tree (pip editable install) that is the package directory
    beside the Python module; after ``colcon build`` it is the ament share
    directory. The source tree wins when both exist.
    """
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.origin:
        src = Path(spec.origin).resolve().parent.parent
        if (src / "package.xml").exists():
            return src.joinpath(*parts)
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(package)).joinpath(*parts)


def repo_root() -> Path:
    """The repository root (for ``scenarios/`` and ``runs/``), from this file."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "scenarios").is_dir() and (parent / "ros2_ws").is_dir():
            return parent
    raise FileNotFoundError("not inside the ftc repository (no scenarios/ and ros2_ws/ above "
                            f"{here})")
