"""Message definitions and type hashes of installed ROS message types.

A rosbag2 MCAP bag carries, per type, the complete ``ros2msg`` definition
(the type's ``.msg`` text followed by every type it uses, each after a
delimiter line of 80 ``=`` and ``MSG: <pkg>/<Type>``) and, per channel, the
type's ``RIHS01_`` hash. Both come from the files the message packages
install under ``share/<pkg>/msg/``: ``<Type>.msg`` and ``<Type>.json``
(the latter written by ``rosidl_generator_type_description``, with
``type_hashes``). The concatenation follows rosbag2's
``LocalMessageDefinitionSource::get_full_text`` (rosbag2_cpp, Jazzy):
dependencies found by the same field-type pattern, depth first, each listed
once, in sorted order per level; ``docs/message_definition_encoding.md`` of
rosbag2 describes the format.

No rclpy is needed: the share directory is found through ``AMENT_PREFIX_PATH``
when set, else under the Python prefix (the ``.venv`` the ROS wheels install
into), else beside the package's Python module.
"""

from __future__ import annotations

import functools
import importlib.util
import json
import os
import re
import sys
from pathlib import Path

__all__ = ["MessageTypeError", "share_dir", "split_type", "message_definition", "type_hash",
           "DELIMITER"]

DELIMITER = "=" * 80 + "\n"

# Field types of a .msg line: "pkg/Type[] name", "Type name", "float64[3] x" (rosbag2's regex).
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                         "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"})
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_RE = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")


class MessageTypeError(LookupError):
    """A message type that cannot be found or understood; the message says which."""


def split_type(type_name: str) -> tuple[str, str, str]:
    """``"sensor_msgs/msg/JointState"`` or ``"sensor_msgs/JointState"`` -> (pkg, "msg", Type)."""
    m = _TYPE_RE.match(type_name)
    if not m:
        raise MessageTypeError(f"type name {type_name!r} is not <package>/[msg/]<Type>")
    return m.group(1), m.group(2) or "msg", m.group(3)


@functools.lru_cache(maxsize=None)
def share_dir(package: str) -> Path:
    """``share/<package>`` of an installed ROS package (see the module doc for the search)."""
    candidates: list[Path] = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / "share" / package)
    candidates.append(Path(sys.prefix) / "share" / package)
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.origin:
        here = Path(spec.origin).resolve().parent
        candidates += [p / "share" / package for p in here.parents]
    for c in candidates:
        if (c / "package.xml").is_file() or (c / "msg").is_dir():
            return c
    raise MessageTypeError(f"no share directory for package {package!r} (looked in "
                           f"{', '.join(str(c) for c in candidates[:4])}, ...)")


@functools.lru_cache(maxsize=None)
def _msg_text(type_name: str) -> str:
    pkg, ns, name = split_type(type_name)
    path = share_dir(pkg) / ns / f"{name}.msg"
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise MessageTypeError(f"no definition of {type_name!r}: {path}: {exc.strerror}") from None


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of ``type_name``, as rosbag2 stores it."""
    seen: set[str] = set()

    def full(t: str, depth: int) -> str:
        if depth <= 0:
            raise MessageTypeError(f"definition of {type_name!r} nests too deeply (at {t!r})")
        text = _msg_text(t)
        out = text
        for dep in _dependencies(text, split_type(t)[0]):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + DELIMITER + f"MSG: {dep}\n" + full(dep, depth - 1)
        return out

    return full(type_name, 50)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The ``RIHS01_<sha256>`` type hash of ``type_name`` from its installed ``.json``."""
    pkg, ns, name = split_type(type_name)
    path = share_dir(pkg) / ns / f"{name}.json"
    full_name = f"{pkg}/{ns}/{name}"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise MessageTypeError(f"no type description of {type_name!r} at {path}: {exc}") from None
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == full_name:
            return str(entry["hash_string"])
    raise MessageTypeError(f"{path} has no hash for {full_name!r}")
