"""A strict check of ``metadata.yaml`` against what rosbag2 (Jazzy) requires.

Mirrors rosbag2_storage's ``yaml.hpp`` decode for version 9 (every key it
reads with ``node[key].as<T>()`` must be present with a value of that type)
and ``qos.cpp``'s v9 QoS decoding (enum names of ``rmw/qos_string_conversions``,
durations as ``{sec, nsec}`` unsigned integers).
"""

from __future__ import annotations

HISTORY = {"system_default", "keep_last", "keep_all", "unknown"}
RELIABILITY = {"system_default", "reliable", "best_effort", "unknown", "best_available"}
DURABILITY = {"system_default", "transient_local", "volatile", "unknown", "best_available"}
LIVELINESS = {"system_default", "automatic", "manual_by_topic", "unknown", "best_available"}

TOP_KEYS = ("version", "storage_identifier", "duration", "starting_time", "message_count",
            "topics_with_message_count", "compression_format", "compression_mode",
            "relative_file_paths", "files", "custom_data", "ros_distro")


def _uint(value, where):
    assert isinstance(value, int) and not isinstance(value, bool) and value >= 0, \
        f"{where}: expected an unsigned integer, got {value!r}"


def _str(value, where):
    assert isinstance(value, str), f"{where}: expected a string, got {value!r}"


def _duration(node, where):
    assert isinstance(node, dict) and set(node) == {"sec", "nsec"}, f"{where}: {node!r}"
    _uint(node["sec"], where + ".sec")
    _uint(node["nsec"], where + ".nsec")


def check_qos(profile: dict, where: str) -> None:
    assert isinstance(profile, dict), f"{where}: not a mapping"
    assert profile["history"] in HISTORY, f"{where}.history {profile['history']!r}"
    _uint(profile["depth"], where + ".depth")
    assert profile["reliability"] in RELIABILITY, f"{where}.reliability {profile['reliability']!r}"
    assert profile["durability"] in DURABILITY, f"{where}.durability {profile['durability']!r}"
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        _duration(profile[key], f"{where}.{key}")
    assert profile["liveliness"] in LIVELINESS, f"{where}.liveliness {profile['liveliness']!r}"
    assert isinstance(profile["avoid_ros_namespace_conventions"], bool)


def check_metadata(doc: dict) -> dict:
    """Assert that ``doc`` (the parsed file) is a valid v9 rosbag2 metadata file; return the body."""
    assert list(doc) == ["rosbag2_bagfile_information"], list(doc)
    m = doc["rosbag2_bagfile_information"]
    missing = [k for k in TOP_KEYS if k not in m]
    assert not missing, f"missing keys {missing}"
    assert m["version"] == 9
    assert m["storage_identifier"] == "mcap"
    assert set(m["duration"]) == {"nanoseconds"}
    _uint(m["duration"]["nanoseconds"], "duration.nanoseconds")
    assert set(m["starting_time"]) == {"nanoseconds_since_epoch"}
    _uint(m["starting_time"]["nanoseconds_since_epoch"], "starting_time.nanoseconds_since_epoch")
    _uint(m["message_count"], "message_count")
    assert isinstance(m["topics_with_message_count"], list)
    total = 0
    for i, entry in enumerate(m["topics_with_message_count"]):
        where = f"topics_with_message_count[{i}]"
        assert set(entry) == {"topic_metadata", "message_count"}, where
        _uint(entry["message_count"], where + ".message_count")
        total += entry["message_count"]
        tm = entry["topic_metadata"]
        for key in ("name", "type", "serialization_format", "type_description_hash"):
            _str(tm[key], f"{where}.topic_metadata.{key}")
        assert tm["serialization_format"] == "cdr"
        assert tm["type"].count("/") == 2, tm["type"]
        assert tm["type_description_hash"].startswith("RIHS01_") and \
            len(tm["type_description_hash"]) == 7 + 64, tm["type_description_hash"]
        # version >= 9: a YAML sequence of QoS mappings (not a string)
        assert isinstance(tm["offered_qos_profiles"], list), f"{where}: offered_qos_profiles"
        for j, p in enumerate(tm["offered_qos_profiles"]):
            check_qos(p, f"{where}.offered_qos_profiles[{j}]")
    assert total == m["message_count"], (total, m["message_count"])
    _str(m["compression_format"], "compression_format")
    _str(m["compression_mode"], "compression_mode")
    assert isinstance(m["relative_file_paths"], list) and m["relative_file_paths"]
    for p in m["relative_file_paths"]:
        _str(p, "relative_file_paths[]")
    assert isinstance(m["files"], list)
    for i, f in enumerate(m["files"]):
        assert set(f) == {"path", "starting_time", "duration", "message_count"}, f
        _str(f["path"], f"files[{i}].path")
        _uint(f["starting_time"]["nanoseconds_since_epoch"], f"files[{i}].starting_time")
        _uint(f["duration"]["nanoseconds"], f"files[{i}].duration")
        _uint(f["message_count"], f"files[{i}].message_count")
    assert sum(f["message_count"] for f in m["files"]) == m["message_count"]
    cd = m["custom_data"]
    assert cd is None or (isinstance(cd, dict) and all(isinstance(k, str) and isinstance(v, str)
                                                       for k, v in cd.items())), cd
    _str(m["ros_distro"], "ros_distro")
    return m
