# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""``fgnav inspect LOG`` and ``fgnav import LOG -o FLIGHT_DIR``.

Thin layers over :func:`fgnav.io.inspect_log` and :func:`fgnav.io.import_log`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from fgnav.errors import FlightFormatError

_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def _parse_topics(values: tuple[str, ...]) -> dict[Any, str]:
    from fgnav.io.raw import Role

    out: dict[Any, str] = {}
    for v in values:
        role, sep, topic = v.partition("=")
        try:
            out[Role(role.strip())] = topic.strip()
        except ValueError as err:
            raise FlightFormatError(
                f"--topic {v!r}: expected ROLE=TOPIC with ROLE one of {', '.join(r.value for r in Role)}"
            ) from err
        if not sep or not topic.strip():
            raise FlightFormatError(f"--topic {v!r}: expected ROLE=TOPIC")
    return out


def _parse_tracks(values: tuple[str, ...]) -> dict[str, Any]:
    from fgnav.io.raw import TrackMapping

    out: dict[str, Any] = {}
    for v in values:
        topic, _, spec = v.partition(":")
        kw: dict[str, Any] = {}
        for item in filter(None, (s.strip() for s in spec.split(","))):
            key, sep, val = item.partition("=")
            if item == "deg":
                kw["angles_deg"] = True
            elif sep and key in ("range", "azimuth", "elevation"):
                kw[f"{key}_field"] = val
            elif sep and key == "station":
                kw["station"] = val
            else:
                raise FlightFormatError(
                    f"--track {v!r}: unknown item {item!r}; expected "
                    f"TOPIC[:range=F,azimuth=F,elevation=F,deg,station=ID]"
                )
        out[topic] = TrackMapping(**kw)
    return out


def _parse_columns(value: str | None) -> dict[str, str]:
    if not value:
        return {}
    p = Path(value)
    if p.is_file():
        import yaml

        try:
            data = yaml.safe_load(p.read_text(encoding="utf-8"))
        except yaml.YAMLError as err:
            raise FlightFormatError(f"{p}: not valid YAML: {str(err).splitlines()[0]}") from err
        if not isinstance(data, dict) or not all(isinstance(v, str) for v in data.values()):
            raise FlightFormatError(f"{p}: expected a mapping canonical-name: column-name")
        return {str(k): v for k, v in data.items()}
    out = {}
    for item in value.split(","):
        key, sep, val = item.partition("=")
        if not sep:
            raise FlightFormatError(f"--columns {value!r}: expected t=COL,ax=COL,... or a YAML file")
        out[key.strip()] = val.strip()
    return out


def _parse_origin(value: str | None) -> tuple[float, float, float] | None:
    if value is None:
        return None
    try:
        lat, lon, h = (float(v) for v in value.split(","))
    except ValueError as err:
        raise FlightFormatError(f"--local-origin {value!r}: expected LAT,LON,H (deg, deg, m)") from err
    return lat, lon, h


def _options(
    topic: tuple[str, ...],
    track: tuple[str, ...],
    columns: str | None,
    stamp: str,
    accel_unit: str,
    gyro_unit: str,
    time_unit: str,
    allow_partial: bool,
    max_gap_s: float,
    imu_instance: int,
    local_origin: str | None = None,
) -> Any:
    from fgnav.io.raw import AccelUnit, GyroUnit, ImportOptions, StampSource

    return ImportOptions(
        topics=_parse_topics(topic),
        tracks=_parse_tracks(track),
        stamp=StampSource(stamp),
        accel_unit=AccelUnit(accel_unit),
        gyro_unit=GyroUnit(gyro_unit),
        allow_partial=allow_partial,
        columns=_parse_columns(columns),
        time_unit_s=_TIME_UNITS[time_unit],
        max_gap_s=max_gap_s,
        imu_instance=imu_instance,
        local_origin=_parse_origin(local_origin),
    )


def _common(fn: Any) -> Any:
    opts: list[Callable[[Any], Any]] = [
        click.option(
            "--topic",
            multiple=True,
            metavar="ROLE=TOPIC",
            help="Use TOPIC (or ULog/DataFlash message) for imu, gnss, gnss_vel, laser or radar.",
        ),
        click.option(
            "--track",
            multiple=True,
            metavar="TOPIC[:SPEC]",
            help="Laser/radar topic mapping, e.g. /st1/aer:range=point.x,azimuth=point.y,"
            "elevation=point.z,deg,station=L1.",
        ),
        click.option(
            "--columns",
            default=None,
            metavar="MAP|FILE",
            help="CSV column map t=time,ax=acc_x,... or a YAML file of canonical: column.",
        ),
        click.option(
            "--stamp",
            type=click.Choice(["header", "receive"]),
            default="header",
            show_default=True,
            help="Measurement time: message header stamp or receive/log time.",
        ),
        click.option(
            "--accel-unit",
            type=click.Choice(["auto", "m/s^2", "g"]),
            default="auto",
            show_default=True,
            help="Accelerometer unit (auto: format, then a static-segment check).",
        ),
        click.option(
            "--gyro-unit",
            type=click.Choice(["auto", "rad/s", "deg/s"]),
            default="auto",
            show_default=True,
            help="Gyro unit.",
        ),
        click.option(
            "--time-unit",
            type=click.Choice(list(_TIME_UNITS)),
            default="s",
            show_default=True,
            help="Unit of a CSV time column (ms for millisecond ticks).",
        ),
        click.option(
            "--allow-partial",
            is_flag=True,
            help="Keep what can be read from a truncated or corrupt log (recorded in flight.yaml).",
        ),
        click.option(
            "--max-gap-s",
            type=float,
            default=0.5,
            show_default=True,
            help="Report stamp intervals above this (and above 5 median intervals) as gaps.",
        ),
        click.option(
            "--local-origin",
            default=None,
            metavar="LAT,LON,H",
            help="Geodetic origin (deg, deg, m) of positions given as local x, y, z (east, north, up) in a text log.",
        ),
        click.option(
            "--imu-instance",
            type=int,
            default=0,
            show_default=True,
            help="IMU instance of multi-IMU ULog/DataFlash logs.",
        ),
    ]
    for o in reversed(opts):
        fn = o(fn)
    return fn


@click.command("inspect")
@click.argument("log", type=click.Path(exists=True, path_type=Path))
@click.argument("more", nargs=-1, type=click.Path(exists=True, path_type=Path))
@_common
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
def inspect_cmd(log: Path, more: tuple[Path, ...], as_json: bool, **kw: Any) -> None:
    """Topics, types, counts, rates, span and gaps of LOG (plus MORE logs on its clock)."""
    from fgnav.io.importing import inspect_log

    summary = inspect_log(log, extra=more, options=_options(**kw))
    if as_json:
        import dataclasses
        import json

        from fgnav.report.build import jsonable

        doc = dataclasses.asdict(summary)
        for t in doc["topics"]:
            t["role"] = t["role"].value if t["role"] is not None else None
        doc["streams"] = summary.streams
        click.echo(json.dumps(jsonable(doc), indent=2))
        return
    click.echo(summary.to_text())


@click.command("import")
@click.argument("log", type=click.Path(exists=True, path_type=Path))
@click.argument("more", nargs=-1, type=click.Path(exists=True, path_type=Path))
@click.option(
    "-o",
    "--output",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Flight folder to write (CSV + Parquet + flight.yaml).",
)
@click.option(
    "--rig",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="Rig file whose default GNSS sigmas replace bad ones.",
)
@click.option("--overwrite", is_flag=True, help="Replace an existing flight in the output folder.")
@click.option("--no-parquet", is_flag=True, help="Write CSV only.")
@_common
def import_cmd(
    log: Path,
    more: tuple[Path, ...],
    out_dir: Path,
    rig: Path | None,
    overwrite: bool,
    no_parquet: bool,
    **kw: Any,
) -> None:
    """Normalize LOG (plus MORE logs on its clock, e.g. a .pos file) into FLIGHT_DIR."""
    from fgnav.cli.outputs import check_output
    from fgnav.io.flight import OUTPUT_NAMES
    from fgnav.io.importing import import_log
    from fgnav.rig import load_rig

    check_output(
        out_dir, overwrite=overwrite, inputs=[log, *more, *([rig] if rig else [])], folder=True, replaces=OUTPUT_NAMES
    )
    res = import_log(
        log,
        out_dir,
        extra=more,
        options=_options(**kw),
        rig=load_rig(rig) if rig else None,
        overwrite=overwrite,
        parquet=not no_parquet,
    )
    for name, df in res.flight.streams().items():
        t = df["t"].to_numpy()
        rate = (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0
        click.echo(f"{name}: {len(df)} rows, {t[0]:.3f} -> {t[-1]:.3f} s, {rate:.2f} Hz")
    for w in res.flight.meta.get("warnings", []):
        click.echo(f"warning: {w}", err=True)
    if res.flight.meta.get("partial"):
        click.echo(f"warning: partial import: {res.flight.meta['partial']}", err=True)
    click.echo(f"wrote {res.out_dir} ({', '.join(p.name for p in res.files)})")
