# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""ArduPilot DataFlash ``.bin`` logs through ``pymavlink``.

- IMU: ``IMU`` records of instance ``imu_instance`` (field ``I``; older logs: ``IMU``, ``IMU2``,
  ``IMU3`` message names): ``GyrX..Z`` [rad/s], ``AccX..Z`` [m/s^2], body FRD -> FLU, stamped by
  ``TimeUS``. These are the *logged* samples (often 25-50 Hz), not the sensor rate.
- GNSS: ``GPS`` (``Lat``, ``Lng`` deg, ``Alt`` m above mean sea level, ``Spd``, ``GCrs`` deg,
  ``VZ`` down m/s, ``Status`` < 3 dropped) joined with ``GPA`` by ``TimeUS`` (``HAcc``, ``VAcc``,
  ``SAcc`` 1-sigma; ``Und`` = MSL minus ellipsoidal height as ArduPilot logs it, so the
  ellipsoidal height is ``Alt - Und`` when the log has it; else ``h`` stays MSL, noted).
- Attitude (for the alignment): ``ATT`` ``Roll, Pitch, Yaw`` [deg] (the EKF's, FRD -> NED, Z-Y-X)
  -> the ``enu_R_imu`` quaternion of the IMU's FLU axes.
- Magnetometer (for the alignment): ``MAG`` instance 0 ``MagX..Z`` [mGauss], body FRD -> FLU [T];
  records with ``Health`` 0 dropped.
- Events: ``CAM`` (else ``TRIG``) records, the camera triggers (``TimeUS``, image number ``Img``).
- Time scale ``ardupilot-boot`` (microseconds since boot); the GPS-time offset is recorded.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fgnav.errors import LogFormatError
from fgnav.frames import ENU_R_NED, FLU_R_FRD, rpy2matrices
from fgnav.io.noise import quiet_prints
from fgnav.io.raw import AccelUnit, GyroUnit, ImportOptions, RawLog, RawStream, Role, TopicInfo

logger = logging.getLogger(__name__)

GPS_EPOCH_UNIX_S = 315964800
EVENT_MESSAGES = ("CAM", "TRIG")
"""Camera-trigger records (CAM: image taken with feedback, TRIG: trigger sent), CAM preferred."""

HEAD = b"\xa3\x95"
"""The two bytes that start every DataFlash record."""
BLOCK = 512
"""Block-based loggers leave logs whose size is a multiple of this; their last record may be incomplete."""


@dataclass(frozen=True)
class RecordLayout:
    """Where a DataFlash file is damaged (from :func:`record_layout`).

    Attributes:
        bad_bytes: bytes that are not part of any record (skipped by pymavlink).
        bad_runs: number of such runs.
        first_bad: offset of the first one, or None.
        cut_at: offset of a last record that the end of the file cuts short, or None.
    """

    bad_bytes: int = 0
    bad_runs: int = 0
    first_bad: int | None = None
    cut_at: int | None = None


def record_layout(raw: bytes) -> RecordLayout:
    """Walk the records of a DataFlash log by the lengths its ``FMT`` records declare.

    Bytes between records that are not a record header are counted as damage; trailing 0x00 or
    0xFF padding is not. A last record longer than what is left of the file is reported as cut,
    and so are the 1 or 2 bytes of a record header (``0xA3``, ``0xA3 0x95``) that end the file: a
    cut just after the start of a record (too short to hold the message type).
    """
    lengths = {0x80: 89}
    off, end = 0, len(raw)
    bad = runs = 0
    first: int | None = None
    while off + 3 <= end:
        kind = raw[off + 2]
        if raw[off : off + 2] == HEAD and kind in lengths:
            if kind == 0x80 and off + 5 <= end and raw[off + 4] >= 3:
                lengths[raw[off + 3]] = raw[off + 4]
            size = lengths[kind]
            if off + size > end:
                return RecordLayout(bad, runs, first, off)
            off += size
            continue
        nxt = raw.find(HEAD, off + 1)
        rest = raw[off:] if nxt < 0 else raw[off:nxt]
        if nxt < 0 and not rest.strip(b"\x00\xff"):
            return RecordLayout(bad, runs, first, None)  # padding at the end of a block-based log
        first = off if first is None else first
        bad += len(rest)
        runs += 1
        if nxt < 0:
            return RecordLayout(bad, runs, first, None)
        off = nxt
    tail = raw[off:end]  # fewer than 3 bytes: no record fits, not even its header
    if tail and HEAD.startswith(tail):
        return RecordLayout(bad, runs, first, off)
    if tail.strip(b"\x00\xff"):
        first = off if first is None else first
        bad += len(tail)
        runs += 1
    return RecordLayout(bad, runs, first, None)


IMU_FIELDS = ("TimeUS", "AccX", "AccY", "AccZ", "GyrX", "GyrY", "GyrZ")
GPS_FIELDS = ("TimeUS", "Lat", "Lng", "Alt", "Spd", "GCrs", "VZ", "Status", "NSats", "GWk", "GMS")
GPA_FIELDS = ("TimeUS",)
GPA_OPTIONAL = ("HAcc", "VAcc", "SAcc", "Und")
EVENT_FIELDS = ("TimeUS",)
EVENT_OPTIONAL = ("Img",)
ATT_FIELDS = ("TimeUS", "Roll", "Pitch", "Yaw")
MAG_FIELDS = ("TimeUS", "MagX", "MagY", "MagZ")
MAG_OPTIONAL = ("Health",)


def _numeric(df: pd.DataFrame, c: str) -> bool:
    return pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c])


def layout_problem(df: pd.DataFrame, need: Sequence[str], optional: Sequence[str] = ()) -> str | None:
    """What makes the records of one message unusable, in plain field names, or None.

    Args:
        df: the message's records (``to_dict`` rows).
        need: fields that must be there and numeric.
        optional: fields that may be absent but must be numeric when present (also ``I``).

    A damaged ``FMT`` record renames a column or gives it a character type (``n``, ``N``, ``Z``):
    pymavlink then decodes strings where fgnav expects numbers.
    """
    missing = [c for c in need if c not in df.columns]
    if missing:
        return f"field{'s' if len(missing) > 1 else ''} {', '.join(missing)} missing"
    present = [*need, *(c for c in (*optional, "I") if c in df.columns)]
    bad = [c for c in dict.fromkeys(present) if not _numeric(df, c)]
    if bad:
        return f"field{'s' if len(bad) > 1 else ''} {', '.join(bad)} not numeric"
    return None


def read_dataflash(path: Path, opts: ImportOptions) -> RawLog:
    """Read an ArduPilot DataFlash log into a :class:`RawLog`.

    Args:
        path: the ``.bin`` file.
        opts: ``imu_instance``; ``topics`` may name ``IMU2`` etc. for old logs.

    Raises:
        LogFormatError: unreadable file, or no IMU records.
    """
    from pymavlink import DFReader

    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as err:
        raise LogFormatError(f"{path}: cannot read ({err.strerror or err})") from err
    if raw[:2] != HEAD:
        raise LogFormatError(
            f"{path}: not a readable DataFlash log (no 0xA3 0x95 record header at byte 0; {len(raw)} bytes)"
        )
    layout = record_layout(raw)
    partial = None
    warnings: list[str] = []
    if layout.bad_bytes:
        why = (
            f"{layout.bad_bytes} byte(s) in {layout.bad_runs} place(s) are not DataFlash records (first at byte "
            f"{layout.first_bad}): the log is corrupt"
        )
        if not opts.allow_partial:
            raise LogFormatError(f"{path}: {why}; use --allow-partial to skip the damaged bytes")
        partial = f"{why}; the damaged bytes were skipped"
    if layout.cut_at is not None:
        why = f"the log ends inside a record at byte {layout.cut_at} of {len(raw)}"
        if len(raw) % BLOCK:
            if not opts.allow_partial:
                raise LogFormatError(
                    f"{path}: {why} (the file is cut short); use --allow-partial to keep what was read"
                )
            partial = "; ".join(filter(None, [partial, f"{why}; the records before it were used"]))
        else:
            warnings.append(
                f"{why}: the last record is incomplete (the file size is a multiple of {BLOCK} bytes, as a block-based "
                f"logger leaves it); the records before it were used"
            )
    try:
        with quiet_prints(logger, str(path)):
            reader = DFReader.DFReader_binary(str(path), zero_time_base=False)
    except Exception as err:  # pymavlink raises assorted errors on bad headers
        raise LogFormatError(f"{path}: not a readable DataFlash log ({type(err).__name__}: {err})") from err
    counts = {reader.id_to_name[i]: int(c) for i, c in enumerate(reader.counts) if c and i in reader.id_to_name}
    imu_name = opts.topics.get(
        Role.IMU,
        "IMU" if opts.imu_instance == 0 or "IMU2" not in counts else f"IMU{opts.imu_instance + 1}",
    )
    gps_name = opts.topics.get(Role.GNSS, "GPS")
    for role, name in ((Role.IMU, imu_name), (Role.GNSS, gps_name)):
        if role in opts.topics and name not in counts:
            raise LogFormatError(
                f"{path}: message {name!r} given for {role.value} is not in the log "
                f"(messages: {', '.join(sorted(counts))})"
            )
    wanted = [imu_name, gps_name, "GPA", *ALIGNMENT_MESSAGES, *EVENT_MESSAGES]
    rows: dict[str, list[dict[str, Any]]] = {n: [] for n in wanted}
    n = 0
    try:
        with quiet_prints(logger, str(path)):
            while True:
                m = reader.recv_match(type=wanted)
                if m is None:
                    break
                rows[m.get_type()].append(m.to_dict())
                n += 1
    except Exception as err:  # a corrupt record: pymavlink raises struct.error, IndexError ...
        if not opts.allow_partial:
            raise LogFormatError(
                f"{path}: record {n}: cannot decode ({type(err).__name__}: {err}); use "
                f"--allow-partial to keep the {n} records read"
            ) from err
        partial = "; ".join(filter(None, [partial, f"read stopped after {n} records ({type(err).__name__}: {err})"]))

    def check(name: str, need: Sequence[str], optional: Sequence[str] = ()) -> pd.DataFrame:
        df = pd.DataFrame(rows[name])
        damage = layout_problem(df, need, optional) if len(df) else None
        if damage is not None:
            raise LogFormatError(f"{path}: message {name}: {damage} (expected the ArduPilot layout)")
        return df

    imu = check(imu_name, IMU_FIELDS)
    imu_label = imu_name
    if "I" in imu.columns and imu_name == "IMU":
        imu = imu.loc[imu["I"] == opts.imu_instance]
        imu_label = f"IMU[{opts.imu_instance}]"
    streams: list[RawStream] = []
    topics: list[TopicInfo] = []
    extra: dict[str, Any] = {}
    if len(imu):
        acc = imu[["AccX", "AccY", "AccZ"]].to_numpy(float) @ FLU_R_FRD.T
        gyr = imu[["GyrX", "GyrY", "GyrZ"]].to_numpy(float) @ FLU_R_FRD.T
        df = pd.DataFrame(
            {
                "stamp_ns": imu["TimeUS"].to_numpy(np.int64) * 1000,
                "ax": acc[:, 0],
                "ay": acc[:, 1],
                "az": acc[:, 2],
                "wx": gyr[:, 0],
                "wy": gyr[:, 1],
                "wz": gyr[:, 2],
                "msg_index": np.arange(len(imu)),
            }
        )
        streams.append(
            RawStream(
                Role.IMU,
                imu_label,
                f"ardupilot/{imu_name}",
                df,
                AccelUnit.MPS2,
                GyroUnit.RADPS,
                [f"{imu_name} instance {opts.imu_instance}: GyrX..Z, AccX..Z; body FRD -> FLU"],
            )
        )
    gps = check(gps_name, GPS_FIELDS)
    gps_label = gps_name
    if "I" in gps.columns:
        gps = gps.loc[gps["I"] == 0]
        gps_label = f"{gps_name}[0]"
    if len(gps):
        streams.append(_gnss(gps, check("GPA", GPA_FIELDS, GPA_OPTIONAL), gps_label, extra))
    ev_name = next((n for n in EVENT_MESSAGES if rows[n]), None)
    if ev_name is not None:
        ev = check(ev_name, EVENT_FIELDS, EVENT_OPTIONAL)
        if "I" in ev.columns:
            ev = ev.loc[ev["I"] == ev["I"].iloc[0]]
        df_ev = pd.DataFrame({"stamp_ns": ev["TimeUS"].to_numpy(np.int64) * 1000})
        if "Img" in ev.columns:
            df_ev["seq"] = ev["Img"].to_numpy(np.int64)
        streams.append(
            RawStream(Role.EVENT, ev_name, f"ardupilot/{ev_name}", df_ev, notes=[f"{ev_name}: camera trigger times"])
        )
    streams += alignment_streams(rows)
    for name, need, optional in (("ATT", ATT_FIELDS, ()), ("MAG", MAG_FIELDS, MAG_OPTIONAL)):
        damage = layout_problem(pd.DataFrame(rows[name]), need, optional) if rows[name] else None
        if damage is not None:
            warnings.append(
                f"message {name}: {damage} (expected the ArduPilot layout); its {len(rows[name])} records not used"
            )
    used = {s.source: s.role for s in streams}
    for name, c in sorted(counts.items()):
        if name in rows and rows[name]:
            recs = pd.DataFrame(rows[name])
            if layout_problem(recs, ("TimeUS",)) is not None:  # a damaged FMT record (warned above)
                topics.append(TopicInfo(name, f"ardupilot/{name}", np.zeros(0, np.int64), None, count=c))
                continue
            # the instance key is the log's integer column ``I`` (None: a single instance)
            groups: Iterable[tuple[Any, pd.DataFrame]] = recs.groupby("I") if "I" in recs.columns else [(None, recs)]
            for inst, g in groups:
                label = name if inst is None else f"{name}[{int(inst)}]"
                st = g["TimeUS"].to_numpy(np.int64) * 1000
                topics.append(TopicInfo(label, f"ardupilot/{name}", st, used.get(label)))
        else:
            topics.append(TopicInfo(name, f"ardupilot/{name}", np.zeros(0, np.int64), None, count=c))
    return RawLog(
        path=str(path),
        imu_stamp="instantaneous",
        format="ardupilot-dataflash",
        time_scale="ardupilot-boot",
        streams=streams,
        topics=topics,
        partial=partial,
        extra=extra,
        notes=["read with pymavlink; stamps are TimeUS (microseconds since boot)"],
        warnings=warnings,
    )


def _gnss(gps: pd.DataFrame, gpa: pd.DataFrame, name: str, extra: dict[str, Any]) -> RawStream:
    stamp = gps["TimeUS"].to_numpy(np.int64) * 1000
    crs = np.deg2rad(gps["GCrs"].to_numpy(float))
    spd = gps["Spd"].to_numpy(float)
    df = pd.DataFrame(
        {
            "stamp_ns": stamp,
            "lat": gps["Lat"].to_numpy(float),
            "lon": gps["Lng"].to_numpy(float),
            "h": gps["Alt"].to_numpy(float),
            "fix_ok": gps["Status"].to_numpy(int) >= 3,
            "ve": spd * np.sin(crs),
            "vn": spd * np.cos(crs),
            "vu": -gps["VZ"].to_numpy(float),
            "msg_index": np.arange(len(gps)),
            "fix_type": gps["Status"].to_numpy(int),
            "satellites_used": gps["NSats"].to_numpy(int),
        }
    )
    notes = ["GPS Lat/Lng/Alt; velocity from Spd, GCrs, VZ (down) -> ENU; Status < 3 dropped"]
    if len(gpa):
        if "I" in gpa.columns:
            gpa = gpa.loc[gpa["I"] == 0]
        acc = gpa.drop_duplicates("TimeUS").set_index("TimeUS")
        idx = gps["TimeUS"].to_numpy()

        def get(c: str) -> np.ndarray:
            return acc[c].reindex(idx).to_numpy(float) if c in acc.columns else np.full(len(idx), np.nan)

        df["std_e"] = df["std_n"] = get("HAcc")
        df["std_u"] = get("VAcc")
        df["std_ve"] = df["std_vn"] = df["std_vu"] = get("SAcc")
        und = get("Und")
        if np.isfinite(und).any() and np.nanmax(np.abs(und)) > 0:
            df["h"] = df["h"].to_numpy() - np.nan_to_num(und)
            notes.append("h = Alt (MSL) - GPA.Und (Und = MSL - ellipsoid height, as ArduPilot logs it): ellipsoidal")
        else:
            notes.append("h is Alt above mean sea level: the log has no undulation, so it is NOT ellipsoidal")
        notes.append("GPA HAcc/VAcc/SAcc as 1-sigma")
    else:
        notes.append("h is Alt above mean sea level (no GPA records)")
    gps_s = gps["GWk"].to_numpy(float) * 604800 + gps["GMS"].to_numpy(float) * 1e-3
    ok = gps["GWk"].to_numpy() > 0
    if ok.any():
        extra["gpst_minus_boot_s"] = float(np.median(gps_s[ok] - stamp[ok] * 1e-9))
    return RawStream(Role.GNSS, name, f"ardupilot/{name.split('[')[0]}", df, notes=notes)


ALIGNMENT_MESSAGES = ("ATT", "MAG")
MGAUSS = 1e-7
"""Tesla per milligauss."""


def attitude_frame(rpy_deg_ned: np.ndarray) -> pd.DataFrame:
    """(N, 3) ArduPilot roll, pitch, yaw [deg] (FRD -> NED) to ``qw, qx, qy, qz`` of ``enu_R_flu``."""
    from scipy.spatial.transform import Rotation

    R = ENU_R_NED @ rpy2matrices(np.deg2rad(np.asarray(rpy_deg_ned, float))) @ FLU_R_FRD.T
    xyzw = Rotation.from_matrix(R).as_quat()
    return pd.DataFrame({"qw": xyzw[:, 3], "qx": xyzw[:, 0], "qy": xyzw[:, 1], "qz": xyzw[:, 2]})


def alignment_streams(rows: dict[str, list[dict[str, Any]]]) -> list[RawStream]:
    """``ATT`` as the log's attitude and ``MAG`` (instance 0) as the magnetometer, where present."""
    out: list[RawStream] = []
    att = pd.DataFrame(rows.get("ATT", []))
    if len(att) and layout_problem(att, ATT_FIELDS) is None:
        df = attitude_frame(att[["Roll", "Pitch", "Yaw"]].to_numpy(float))
        df.insert(0, "stamp_ns", att["TimeUS"].to_numpy(np.int64) * 1000)
        out.append(
            RawStream(Role.ATTITUDE, "ATT", "ardupilot/ATT", df, notes=["ATT Roll/Pitch/Yaw (FRD -> NED) -> enu_R_imu"])
        )
    mag = pd.DataFrame(rows.get("MAG", []))
    if len(mag) and layout_problem(mag, MAG_FIELDS, MAG_OPTIONAL) is None:
        if "I" in mag.columns:
            mag = mag.loc[mag["I"] == 0]
        if "Health" in mag.columns:
            mag = mag.loc[mag["Health"] != 0]
        m = mag[["MagX", "MagY", "MagZ"]].to_numpy(float) @ FLU_R_FRD.T * MGAUSS
        df = pd.DataFrame(
            {"stamp_ns": mag["TimeUS"].to_numpy(np.int64) * 1000, "mx": m[:, 0], "my": m[:, 1], "mz": m[:, 2]}
        )
        if len(df):
            out.append(
                RawStream(
                    Role.MAG, "MAG[0]", "ardupilot/MAG", df, notes=["MAG instance 0 MagX..Z [mGauss], FRD -> FLU [T]"]
                )
            )
    return out
