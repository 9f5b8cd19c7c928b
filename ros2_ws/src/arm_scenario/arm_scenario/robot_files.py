"""Where a robot file is: a path, or a path inside pybullet_data (``kuka_iiwa/model.urdf``);
the ``<robot>`` element of a URDF text (:func:`urdf_root`).

pybullet ships its robot files as a separate top-level package,
``pybullet_data``; its directory is found with :func:`importlib.util.find_spec`
without importing it (nor pybullet): arm_scenario stays free of pybullet.
"""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from pathlib import Path

__all__ = ["pybullet_data_dir", "resolve_robot_file", "read_robot_file", "urdf_root"]


def urdf_root(text: str) -> ET.Element:
    """The ``<robot>`` element of a URDF document; ``ValueError`` saying why it is not one."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"robot description is not valid XML: {exc}") from None
    if root.tag != "robot":
        raise ValueError(f"robot description's root element is <{root.tag}>, not <robot>")
    return root


def pybullet_data_dir() -> Path | None:
    """The directory of the ``pybullet_data`` package, or ``None`` if it is not installed."""
    try:
        spec = importlib.util.find_spec("pybullet_data")
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(next(iter(spec.submodule_search_locations)))


def resolve_robot_file(spec, search_path=None) -> Path:
    """The file named by ``spec``: an existing path, else that path inside a search directory.

    Parameters
    ----------
    spec : str or os.PathLike
        ``/abs/arm.urdf``, ``rel/arm.urdf`` (from the working directory) or a
        path relative to a search directory such as ``franka_panda/panda.urdf``.
    search_path : sequence of path, optional
        Directories tried in order after the path itself; default
        ``[pybullet_data_dir()]`` when pybullet_data is installed.

    Returns
    -------
    pathlib.Path
        The resolved, existing file.

    Raises
    ------
    ValueError
        Naming ``spec`` and every place looked in when no file is found.
    """
    if not isinstance(spec, (str, Path)) or not str(spec).strip():
        raise ValueError(f"robot.urdf must be a non-empty path, got {spec!r}")
    path = Path(spec).expanduser()
    if path.is_file():
        return path.resolve()
    if search_path is None:
        data = pybullet_data_dir()
        search_path = [data] if data is not None else []
    tried = [str(path)]
    if not path.is_absolute():
        for base in search_path:
            candidate = Path(base) / path
            tried.append(str(candidate))
            if candidate.is_file():
                return candidate.resolve()
    raise ValueError(f"robot.urdf: no file {str(spec)!r} (looked in: {', '.join(tried)})")


def read_robot_file(spec, search_path=None) -> tuple[Path, str]:
    """``(path, text)`` of the robot file :func:`resolve_robot_file` finds."""
    path = resolve_robot_file(spec, search_path)
    return path, path.read_text(encoding="utf-8")
