# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""ROS 1 bags and ROS 2 bags (sqlite3 or mcap storage).

ROS 1 ``.bag`` files go through :mod:`fgnav.io.ros1bag` (index-driven), one-file ROS 2 bags with
mcap storage through :mod:`fgnav.io.mcap_reader`; everything else, and any layout those do not
handle, through ``rosbags``' AnyReader. Message definitions come from the bag itself (ROS 1
connection headers, MCAP schemas, rosbag2 >= v8 metadata); types a bag does not define fall back
to the ROS 2 Humble typestore.
"""

from __future__ import annotations

import logging
import re
import sqlite3
import struct
from pathlib import Path
from typing import Any

import numpy as np

from fgnav import progress
from fgnav.errors import LogFormatError
from fgnav.io.raw import (
    AccelUnit,
    GyroUnit,
    ImportOptions,
    RawLog,
    RawStream,
    Role,
    TopicInfo,
    norm_msgtype,
)
from fgnav.io.rosmsg import imu_frame, orientation_stream, rows_from_messages, track_mapping
from fgnav.io.topics import Candidate, assign_roles

logger = logging.getLogger(__name__)


def _fields(reader: Any, msgtype: str) -> tuple[str, ...]:
    try:
        return tuple(name for name, _ in reader.typestore.fielddefs[msgtype][1])
    except (KeyError, AttributeError, IndexError, TypeError):
        return ()


_MSGTYPE = re.compile(r"[A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*)+")
"""A ROS message type name (``sensor_msgs/msg/NavSatFix``, ``nav2_msgs/action/X_FeedbackMessage``, ROS 1
``sensor_msgs/NavSatFix``): no spaces, no empty parts."""


def _check_connections(path: Path, conns: Any, is2: bool) -> None:
    """Every connection names a message type and counts its messages, or the bag's index is damaged.

    A ROS 2 bag's ``metadata.yaml`` is trusted by rosbags as it parses: two of its lines swapped
    can make a topic's type ``sensor_msgs/msg/NavSatFix RIHS01_...`` (its messages then silently
    not read) or its count a string (a TypeError further on).
    """
    where = path / "metadata.yaml" if is2 and path.is_dir() else path
    for c in conns:
        n = c.msgcount
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise LogFormatError(
                f"{where}: topic {c.topic}: message count {str(n)[:40]!r} is not a count (damaged index)"
            )
        if not isinstance(c.msgtype, str) or not _MSGTYPE.fullmatch(c.msgtype):
            raise LogFormatError(
                f"{where}: topic {c.topic}: {str(c.msgtype)[:60]!r} is not a ROS message type name (damaged index)"
            )


def read_rosbag(path: Path, opts: ImportOptions) -> RawLog:
    """Read a ROS 1 ``.bag`` file or a ROS 2 bag folder into a :class:`RawLog`.

    Args:
        path: the ``.bag`` file, or the ROS 2 bag folder (with ``metadata.yaml``).
        opts: topic overrides, track mappings, ``allow_partial``.

    Raises:
        LogFormatError: unreadable or truncated bag, or a message that does not decode.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.rosbag1 import ReaderError as Ros1Error
    from rosbags.rosbag2 import ReaderError as Ros2Error
    from rosbags.typesys import Stores, get_typestore

    single = _single_mcap(path)
    if single is not None:
        # one-file MCAP storage: the MCAP reader walks its chunk index (much faster than
        # rosbags' per-message path) and decodes with the schemas embedded in the file
        from fgnav.io.mcap_reader import read_mcap

        log = read_mcap(single, opts)
        log.path, log.format = str(path), "ros2-bag"
        log.notes.append(f"ROS 2 bag with mcap storage: {single.name} read with the mcap library")
        return log
    if path.is_file() and path.suffix.lower() == ".bag":
        from fgnav.io.ros1bag import Ros1Unsupported

        try:
            return _read_ros1_direct(path, opts)
        except Ros1Unsupported as err:
            logger.debug("%s: %s; reading with rosbags", path, err)
    errors: tuple[type[BaseException], ...] = (
        AnyReaderError,
        Ros1Error,
        Ros2Error,
        OSError,
        ValueError,
        KeyError,
        IndexError,
        AssertionError,
        EOFError,
        struct.error,
        TypeError,
        OverflowError,
        MemoryError,
        sqlite3.Error,
    )
    try:
        import apsw  # rosbags reads sqlite3 storage through apsw when it is installed

        errors += (apsw.Error,)
    except ImportError:
        pass
    partial: str | None = None
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except errors as err:
        mcaps = sorted(path.glob("*.mcap")) if path.is_dir() else []
        if opts.allow_partial and len(mcaps) == 1:
            # rosbags needs the MCAP summary; the streaming MCAP reader can salvage a truncated file
            from fgnav.io.mcap_reader import read_mcap

            logger.warning("%s: %s; reading %s sequentially", path, err, mcaps[0].name)
            return read_mcap(mcaps[0], opts)
        hint = " (use --allow-partial to read what is left)" if mcaps else ""
        raise LogFormatError(
            f"{path}: not a readable ROS bag ({type(err).__name__}: "
            f"{str(err).splitlines()[0] if str(err) else 'no detail'}){hint}"
        ) from err
    try:
        fmt = "ros2-bag" if reader.is2 else "ros1-bag"
        conns = reader.connections
        _check_connections(path, conns, reader.is2)
        cands: dict[str, Candidate] = {}
        for c in conns:
            prev = cands.get(c.topic)
            cands[c.topic] = Candidate(
                c.topic,
                c.msgtype,
                (prev.count if prev else 0) + c.msgcount,
                _fields(reader, c.msgtype),
            )
        roles = assign_roles(list(cands.values()), opts, path=str(path))
        raws: dict[str, list[bytes]] = {t: [] for t in roles}
        stamps: dict[str, list[int]] = {t: [] for t in cands}
        i = 0
        try:
            n_msgs = sum(c.msgcount for c in conns)
            msgs = progress.track(reader.messages(), "read bag", total=n_msgs, unit="messages")
            for i, (con, ts, raw) in enumerate(msgs):  # noqa: B007 - i is reported when the read stops
                stamps[con.topic].append(ts)
                if con.topic in raws:
                    raws[con.topic].append(bytes(raw))
        except errors as err:
            msg = f"read stopped after {i} messages ({type(err).__name__}: {err})"
            if not opts.allow_partial:
                raise LogFormatError(
                    f"{path}: message {i}: {msg.split('(', 1)[1][:-1]}; the bag is "
                    f"truncated or corrupt (use --allow-partial to keep what was read)"
                ) from err
            partial = msg
            logger.warning("%s: %s", path, msg)
        streams: list[RawStream] = []
        for topic, role in roles.items():
            msgtype = cands[topic].msgtype
            recv = np.asarray(stamps[topic], np.int64)
            streams.append(_decode(reader, path, topic, msgtype, role, raws[topic], recv, opts))
            if role is Role.IMU:
                att = orientation_stream(topic, raws[topic], recv, cdr=bool(reader.is2))
                if att is not None:
                    streams.append(att)
        topics = [
            TopicInfo(t, norm_msgtype(c.msgtype), np.asarray(stamps[t], np.int64), roles.get(t))
            for t, c in cands.items()
        ]
        return RawLog(
            path=str(path),
            imu_stamp="instantaneous",
            format=fmt,
            time_scale="unix",
            streams=streams,
            topics=topics,
            partial=partial,
            notes=[f"read with rosbags ({fmt}); message definitions from the bag where present, else ROS 2 Humble"],
        )
    finally:
        reader.close()


def _single_mcap(path: Path) -> Path | None:
    """Return the storage file of a ROS 2 bag folder with exactly one ``.mcap`` file, else None."""
    import yaml

    meta = path / "metadata.yaml"
    if not path.is_dir() or not meta.is_file():
        return None
    try:
        info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        files = list(info.get("relative_file_paths") or [])
        storage = info.get("storage_identifier")
        compression = info.get("compression_mode") or ""
    except (yaml.YAMLError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
        return None  # let rosbags report what is wrong with the metadata
    if storage != "mcap" or len(files) != 1 or compression.upper() == "FILE" or not (path / files[0]).is_file():
        return None
    return path / str(files[0])


class _Deser:
    """The two things :func:`_decode` needs from a reader: ``deserialize`` and ``is2``."""

    is2 = False

    def __init__(self, typestore: Any) -> None:
        self.typestore = typestore

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        return self.typestore.deserialize_ros1(raw, msgtype)


def _read_ros1_direct(path: Path, opts: ImportOptions) -> RawLog:
    """ROS 1 bag through :mod:`fgnav.io.ros1bag` (index-driven, vectorized).

    Raises:
        Ros1Unsupported: a layout the direct reader does not handle (the caller uses rosbags).
        LogFormatError: an unreadable chunk (unless ``allow_partial``) or message.
    """
    from fgnav.io import ros1bag

    try:
        bag = ros1bag.open_index(path)
        ts = ros1bag.typestore(bag)
    except ros1bag.Ros1Unsupported:
        raise
    except (
        OSError,
        EOFError,
        KeyError,
        ValueError,
        IndexError,
        struct.error,
        UnicodeDecodeError,
    ) as err:
        raise ros1bag.Ros1Unsupported(f"index not readable directly ({type(err).__name__}: {err})") from err
    except Exception as err:  # rosbags' msg parser raises its own errors on odd definitions
        raise ros1bag.Ros1Unsupported(f"message definitions ({type(err).__name__}: {err})") from err
    rdr = _Deser(ts)
    by_topic: dict[str, list[int]] = {}
    for c in bag.connections.values():
        by_topic.setdefault(c.topic, []).append(c.cid)
    counts = {cid: sum(n.get(cid, 0) for _, n in bag.chunks) for cid in bag.connections}
    cands = [
        Candidate(
            t,
            bag.connections[ids[0]].msgtype,
            sum(counts[i] for i in ids),
            _fields(rdr, bag.connections[ids[0]].msgtype),
        )
        for t, ids in by_topic.items()
    ]
    roles = assign_roles(cands, opts, path=str(path))
    wanted = {cid for t in roles for cid in by_topic[t]}
    bad: list[str] = []

    def on_error(k: int, pos: int, err: Exception) -> None:
        cids = [c for c in bag.chunks[k][1] if c in wanted] or list(bag.chunks[k][1])
        first = sum(n.get(cids[0], 0) for _, n in bag.chunks[:k])
        lost = sum(bag.chunks[k][1].values())
        bad.append(
            f"chunk {k} at byte {pos} (topic {bag.connections[cids[0]].topic} from message {first}) "
            f"is unreadable ({type(err).__name__}: {err}); its {lost} messages skipped"
        )

    stamps, payloads = ros1bag.read_chunks(bag, wanted, on_error=on_error)
    if bad and not opts.allow_partial:
        raise LogFormatError(
            f"{path}: {bad[0].split('; its')[0]}; the bag is corrupt (use --allow-partial to skip the chunk)"
        )
    for b in bad:
        logger.warning("%s: %s", path, b)
    streams = []
    for topic, role in roles.items():
        ids = by_topic[topic]
        recv = np.concatenate([a for i in ids for a in stamps[i]] or [np.zeros(0, np.int64)])
        raws = [p for i in ids for chunk in payloads[i] for p in chunk]
        streams.append(_decode(rdr, path, topic, bag.connections[ids[0]].msgtype, role, raws, recv, opts))
        if role is Role.IMU:
            att = orientation_stream(topic, raws, recv, cdr=False)
            if att is not None:
                streams.append(att)
    topics = [
        TopicInfo(
            t,
            norm_msgtype(bag.connections[ids[0]].msgtype),
            np.concatenate([a for i in ids for a in stamps[i]] or [np.zeros(0, np.int64)]),
            roles.get(t),
        )
        for t, ids in by_topic.items()
    ]
    return RawLog(
        path=str(path),
        imu_stamp="instantaneous",
        format="ros1-bag",
        time_scale="unix",
        streams=streams,
        topics=topics,
        partial="; ".join(bad) or None,
        notes=["ROS 1 bag read through its index (fgnav.io.ros1bag); message definitions from the bag"],
    )


def _decode(
    reader: Any,
    path: Path,
    topic: str,
    msgtype: str,
    role: Role,
    raws: list[bytes],
    recv: np.ndarray,
    opts: ImportOptions,
) -> RawStream:
    def deser(i: int, raw: bytes) -> Any:
        try:
            return reader.deserialize(raw, msgtype)
        except Exception as err:  # rosbags raises assorted errors on bad bytes or unknown types
            raise LogFormatError(
                f"{path}: topic {topic} message {i}: cannot decode {msgtype} ({type(err).__name__}: {err})"
            ) from err

    df = None
    if role is Role.IMU and raws:
        df = imu_frame(raws, recv, deser(0, raws[0]), cdr=bool(reader.is2))
    if df is None:
        msgs = [deser(i, r) for i, r in enumerate(raws)]
        mapping = track_mapping(msgtype, topic, opts.tracks) if role in (Role.LASER, Role.RADAR) else None
        df = rows_from_messages(role, msgtype, topic, msgs, recv, path=str(path), mapping=mapping)
        if mapping is not None and mapping.station is not None:
            df["station"] = mapping.station
    # REP-103 says SI. The static |a| tells g from m/s^2 unambiguously, so a driver publishing g
    # is converted; fast rotation cannot be told from deg/s, so gyro rates stay rad/s (warning only)
    return RawStream(
        role=role,
        source=topic,
        msgtype=norm_msgtype(msgtype),
        data=df,
        accel_unit=AccelUnit.AUTO,
        gyro_unit=GyroUnit.RADPS,
    )
