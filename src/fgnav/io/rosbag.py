# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""ROS 1 bags and ROS 2 bags (sqlite3 or mcap storage) through ``rosbags``' AnyReader.

Message definitions come from the bag itself (ROS 1 connection headers, ROS 2 mcap schemas,
rosbag2 >= v8 metadata); types a bag does not define fall back to the ROS 2 Humble typestore.
"""

from __future__ import annotations

import logging
import struct
from pathlib import Path
from typing import Any

import numpy as np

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
from fgnav.io.rosmsg import imu_frame, rows_from_messages, track_mapping
from fgnav.io.topics import Candidate, assign_roles

logger = logging.getLogger(__name__)


def _fields(reader: Any, msgtype: str) -> tuple[str, ...]:
    try:
        return tuple(name for name, _ in reader.typestore.fielddefs[msgtype][1])
    except (KeyError, AttributeError, IndexError, TypeError):
        return ()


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
    errors = (
        AnyReaderError,
        Ros1Error,
        Ros2Error,
        OSError,
        ValueError,
        KeyError,
        IndexError,
        AssertionError,
        EOFError,
    )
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
            skipped: list[str] = []
            fast = (
                None
                if reader.is2
                else _ros1_indexed(
                    reader, set(roles), path, skipped if opts.allow_partial else None
                )
            )
            if fast is not None:
                raws, stamps = fast
                partial = "; ".join(skipped) or None
            else:
                for i, (con, ts, raw) in enumerate(reader.messages()):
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
        topics = [
            TopicInfo(t, norm_msgtype(c.msgtype), np.asarray(stamps[t], np.int64), roles.get(t))
            for t, c in cands.items()
        ]
        return RawLog(
            path=str(path),
            format=fmt,
            time_scale="unix",
            streams=streams,
            topics=topics,
            partial=partial,
            notes=[
                f"read with rosbags ({fmt}); message definitions from the bag "
                f"where present, else ROS 2 Humble"
            ],
        )
    finally:
        reader.close()


def _single_mcap(path: Path) -> Path | None:
    """The storage file of a ROS 2 bag folder with exactly one ``.mcap`` file, else None."""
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
    if (
        storage != "mcap"
        or len(files) != 1
        or compression.upper() == "FILE"
        or not (path / files[0]).is_file()
    ):
        return None
    return path / files[0]


_U32 = struct.Struct("<I")
_OP_MSGDATA = 2


def _ros1_indexed(
    reader: Any, wanted: set[str], path: Path, skipped: list[str] | None = None
) -> tuple[dict[str, list[bytes]], dict[str, list[int]]] | None:
    """Read ROS 1 payloads through the bag's own index.

    One decompression per chunk, no per-message objects, and no data read at all for the topics
    fgnav does not use (their index stamps suffice).

    Returns None when the rosbags reader does not expose the index (then the generic path runs).
    Payloads of a topic come in file order, with the matching log stamps. With ``skipped`` given,
    an unreadable chunk is left out and described there; without, it raises LogFormatError.
    """
    readers = getattr(reader, "readers", [])
    if len(readers) != 1 or not hasattr(readers[0], "indexes") or not hasattr(readers[0], "chunks"):
        return None
    r1 = readers[0]
    stamps: dict[str, list[int]] = {}
    entries: dict[str, list[Any]] = {}
    for con in r1.connections:
        idx = r1.indexes.get(con.id, [])
        if con.topic in wanted:
            entries.setdefault(con.topic, []).extend(idx)
        else:
            stamps.setdefault(con.topic, []).extend(e.time for e in idx)
    raws: dict[str, list[bytes]] = {t: [] for t in wanted}
    by_chunk: dict[int, list[tuple[int, str, int]]] = {}
    for topic, es in entries.items():
        for e in es:
            by_chunk.setdefault(e.chunk_pos, []).append((e.offset, topic, e.time))
    for topic in wanted:
        stamps[topic] = []
    done = {t: 0 for t in wanted}
    for n_chunk, pos in enumerate(sorted(by_chunk)):
        recs = sorted(by_chunk[pos])
        try:
            chunk = r1.chunks[pos]
            r1.bio.seek(chunk.datapos)
            data = r1.bio.read(chunk.datasize)
            if len(data) != chunk.datasize:
                raise EOFError("cut short")
            buf = chunk.decompressor(data)
            got = [_msgdata(buf, off) for off, _, _ in recs]
        except (OSError, ValueError, EOFError, struct.error, IndexError, RuntimeError) as err:
            topic = recs[0][1]
            what = (
                f"chunk {n_chunk} at byte {pos} (topic {topic} from message {done[topic]}) is "
                f"unreadable ({type(err).__name__}: {err})"
            )
            if skipped is None:
                raise LogFormatError(
                    f"{path}: {what}; the bag is corrupt (use --allow-partial to skip the chunk)"
                ) from err
            skipped.append(f"{what}: {len(recs)} messages skipped")
            logger.warning("%s: %s", path, skipped[-1])
            continue
        for (_, topic, ns), payload in zip(recs, got, strict=True):
            raws[topic].append(payload)
            stamps[topic].append(ns)
            done[topic] += 1
    return raws, stamps


def _msgdata(buf: bytes, off: int) -> bytes:
    """Payload of the message-data record at ``off`` of a chunk (connection records skipped)."""
    while True:
        hlen = _U32.unpack_from(buf, off)[0]
        end = off + 4 + hlen
        p, op = off + 4, -1
        while p < end:
            flen = _U32.unpack_from(buf, p)[0]
            if buf[p + 4 : p + 7] == b"op=":
                op = buf[p + 7]
            p += 4 + flen
        dlen = _U32.unpack_from(buf, end)[0]
        if op == _OP_MSGDATA:
            if end + 4 + dlen > len(buf):
                raise ValueError("message record runs past its chunk")
            return buf[end + 4 : end + 4 + dlen]
        if op == -1 or dlen > len(buf):
            raise ValueError(f"bad record header at chunk offset {off}")
        off = end + 4 + dlen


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
                f"{path}: topic {topic} message {i}: cannot decode {msgtype} "
                f"({type(err).__name__}: {err})"
            ) from err

    df = None
    if role is Role.IMU and raws:
        df = imu_frame(raws, recv, deser(0, raws[0]), cdr=bool(reader.is2))
    if df is None:
        msgs = [deser(i, r) for i, r in enumerate(raws)]
        mapping = (
            track_mapping(msgtype, topic, opts.tracks) if role in (Role.LASER, Role.RADAR) else None
        )
        df = rows_from_messages(role, msgtype, topic, msgs, recv, path=str(path), mapping=mapping)
        if mapping is not None and mapping.station is not None:
            df["station"] = mapping.station
    # REP-103 says SI; AUTO lets the static-segment check catch drivers that publish g or deg/s
    return RawStream(
        role=role,
        source=topic,
        msgtype=norm_msgtype(msgtype),
        data=df,
        accel_unit=AccelUnit.AUTO,
        gyro_unit=GyroUnit.AUTO,
    )
