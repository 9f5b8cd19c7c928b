"""The messages of a bag to play, loaded and sorted by receive time (:func:`load_messages`).

Read with :mod:`ftc_tools.bag_reader` (sequential scan, tolerant of a file
cut short); every selected message is loaded before playback starts (a 20 s
run of this system is about 100,000 messages, 30 MB). The topics' recorded
QoS offers come from ``metadata.yaml``, else the MCAP channel metadata.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import yaml

from . import bag_reader
from .play_options import PlayError

__all__ = ["BagMessages", "load_messages"]

@dataclass
class BagMessages:
    """The messages to play, sorted by ``log_time``.

    ``topics``: one dict per played topic (``name``, ``type``,
    ``offered_qos_profiles`` as a list of dicts, ``serialization_format``);
    ``log_time`` int64 ns; ``topic_index`` into ``topics``; ``data`` the CDR
    bytes; ``start_ns`` the bag's first receive time (all topics).
    """

    topics: list
    log_time: np.ndarray
    topic_index: np.ndarray
    data: list
    start_ns: int
    truncated: bool = False
    skipped: dict = field(default_factory=dict)


def _as_list(offers) -> list:
    if isinstance(offers, list):
        return offers
    if isinstance(offers, str) and offers.strip():
        try:
            value = yaml.safe_load(offers)
        except yaml.YAMLError:
            return []
        return value if isinstance(value, list) else []
    return []


def _metadata_topics(bag: bag_reader.Bag) -> dict:
    out = {}
    for entry in (bag.metadata or {}).get("topics_with_message_count", []) or []:
        tm = (entry or {}).get("topic_metadata") or {}
        if tm.get("name"):
            out[tm["name"]] = tm
    return out


def load_messages(path, topics=(), *, exclude=()) -> BagMessages:
    """Every message of the bag at ``path`` on ``topics`` (all if empty), sorted by log time.

    Raises :class:`PlayError` naming the bag and the problem.
    """
    try:
        bag = bag_reader.open_bag(path)
    except bag_reader.BagReadError as exc:
        raise PlayError(str(exc)) from None
    meta_topics = _metadata_topics(bag)
    wanted = set(topics)
    excluded = set(exclude)
    index: dict[str, int] = {}
    infos: list[dict] = []
    logs: list[int] = []
    tidx: list[int] = []
    data: list[bytes] = []
    skipped: dict[str, str] = {}
    start = None
    truncated = False
    for f in bag.files:
        scan = bag_reader._Scan(f)
        chan_topic: dict[int, int | None] = {}
        try:
            for cid, t_log, _t_pub, payload in scan.messages():
                start = t_log if start is None else min(start, t_log)
                k = chan_topic.get(cid, -1)
                if k == -1:
                    k = chan_topic[cid] = _channel_topic(scan, cid, f, wanted, excluded,
                                                         meta_topics, index, infos, skipped)
                if k is None:
                    continue
                logs.append(t_log)
                tidx.append(k)
                data.append(payload)
        except bag_reader.BagReadError as exc:
            raise PlayError(str(exc)) from None
        truncated |= scan.truncated
    if wanted:
        absent = sorted(wanted - set(index) - set(skipped))
        for t in absent:
            skipped[t] = "not in the bag"
    log = np.asarray(logs, dtype=np.int64)
    order = np.argsort(log, kind="stable")
    return BagMessages(topics=infos, log_time=log[order],
                       topic_index=np.asarray(tidx, dtype=np.int32)[order],
                       data=[data[i] for i in order.tolist()], start_ns=int(start or 0),
                       truncated=truncated, skipped=skipped)


def _channel_topic(scan, cid, f, wanted, excluded, meta_topics, index, infos, skipped):
    ch = scan.channels.get(cid)
    if ch is None:
        raise PlayError(f"{f}: message on channel {cid} before its channel record")
    name = ch.topic
    if (wanted and name not in wanted) or name in excluded:
        return None
    if name in index:
        return index[name]
    if ch.message_encoding != "cdr":
        skipped[name] = f"message encoding {ch.message_encoding!r} is not cdr"
        return None
    schema = scan.schemas.get(ch.schema_id)
    tm = meta_topics.get(name, {})
    type_name = (schema.name if schema else "") or tm.get("type", "")
    offers = _as_list(tm.get("offered_qos_profiles")) or \
        _as_list(ch.metadata.get("offered_qos_profiles"))
    index[name] = len(infos)
    infos.append({"name": name, "type": type_name, "offered_qos_profiles": offers,
                  "serialization_format": "cdr"})
    return index[name]
