# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Choosing which topics feed which stream (shared by the bag and MCAP readers)."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

from fgnav.errors import LogFormatError
from fgnav.io.raw import ImportOptions, Role
from fgnav.io.rosmsg import classify

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Candidate:
    """A topic as listed in the log's index: name, type, message count and top-level fields.

    ``role`` is set when the reader already knows the topic's role from its schema (protobuf
    MCAP channels); otherwise the role comes from :func:`fgnav.io.rosmsg.classify`.
    """

    topic: str
    msgtype: str
    count: int
    fields: tuple[str, ...] = ()
    role: Role | None = None


def _score(c: Candidate) -> tuple[int, int]:
    # prefer raw IMU topics (data_raw) and the busiest topic
    return (1 if "raw" in c.topic.lower() else 0, c.count)


def assign_roles(cands: Sequence[Candidate], opts: ImportOptions, *, path: str) -> dict[str, Role]:
    """Topic -> role: the user's ``--topic`` overrides first, then by message type.

    Raises:
        LogFormatError: if an override names a topic that is not in the log.
    """
    names = {c.topic for c in cands}
    out: dict[str, Role] = {}
    for role, topic in opts.topics.items():
        if topic not in names:
            raise LogFormatError(
                f"{path}: topic {topic!r} given for {role.value} is not in the log "
                f"(topics: {', '.join(sorted(names)) or 'none'})"
            )
        out[topic] = role
    for topic in opts.tracks:
        if topic in names and topic not in out:
            out[topic] = Role.RADAR if "radar" in topic.lower() else Role.LASER
    taken = set(out.values())
    by_role: dict[Role, list[Candidate]] = {}
    for c in cands:
        if c.topic in out:
            continue
        cls = c.role if c.role is not None else classify(c.msgtype, c.topic, c.fields)
        if cls is not None and cls not in taken and c.count > 0:
            by_role.setdefault(cls, []).append(c)
    for role, cs in by_role.items():
        best = max(cs, key=_score)
        if len(cs) > 1:
            logger.info(
                "%s: %d %s topics; using %s (override with --topic %s=NAME)",
                path,
                len(cs),
                role.value,
                best.topic,
                role.value,
            )
        out[best.topic] = role
    return out
