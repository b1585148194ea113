# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""``fgnav calib refine`` and ``fgnav calib time``: calibration leftovers and time offsets from a flight."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

_RIG = click.option(
    "--rig",
    "rig_path",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    required=True,
    help="Rig file: its values and sigmas are the priors; the result is written back into it (backup kept).",
)
_YES = click.option("-y", "--yes", is_flag=True, help="Write the rig without asking.")
_DRY = click.option("--dry-run", is_flag=True, help="Only print the estimates.")
_SPACING = click.option(
    "--max-node-spacing-s", type=float, default=1.0, show_default=True, help="Keyframe spacing of the batch graph [s]."
)


def _write(rig_path: Path, new: Any, yes: bool, dry_run: bool, what: str) -> None:
    from fgnav.calib.rig_update import update_rig_file

    if dry_run:
        return
    if not yes and not click.confirm(f"write the {what} into {rig_path}?", default=True):
        click.echo("not written")
        return
    res = update_rig_file(rig_path, lambda _: new)
    click.echo(f"wrote {res.path}" + (f" (previous kept as {res.backup})" if res.backup else ""))


@click.command("refine")
@click.argument("flight", type=click.Path(exists=True, path_type=Path))
@_RIG
@_SPACING
@_YES
@_DRY
def refine(flight: Path, rig_path: Path, max_node_spacing_s: float, yes: bool, dry_run: bool) -> None:
    """Estimate the stations' calibration leftovers (channel biases, scales) from FLIGHT.

    Priors: each channel's bias_sigma / scale_sigma in the rig. Written back: the corrected
    scale and bias with the posterior sigmas.
    """
    from fgnav.calib.rig_update import with_note
    from fgnav.io import load_flight
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.refine import refine_calibration
    from fgnav.rig import load_rig

    rig = load_rig(rig_path)
    res = refine_calibration(load_flight(flight), rig, BatchOptions(max_node_spacing_s=max_node_spacing_s))
    click.echo("station   parameter         leftover        sigma      prior   determined")
    for r in res.table():
        click.echo(
            f"{r['sensor']:9s} {r['parameter']:16s} {r['estimate']:+11.4g} {r['sigma']:10.3g} {r['prior_sigma']:10.3g}"
            f"   {'yes' if r['observed'] else 'NO'}   {r['unit']}"
        )
    for w in res.warnings:
        click.echo(f"warning: {w}")
    new = with_note(res.rig, "flight_refine", {"source": str(flight), "estimates": res.table()})
    _write(rig_path, new, yes, dry_run, "refined station channels")


@click.command("time")
@click.argument("flight", type=click.Path(exists=True, path_type=Path))
@_RIG
@click.option(
    "--drift",
    is_flag=True,
    help="Also estimate a linear clock drift per sensor (written as time_drift_ppm; the offsets then hold mid-flight).",
)
@click.option(
    "--into-imu",
    is_flag=True,
    help="Write the GNSS offset as the IMU's time offset instead (every aiding sensor moves with it).",
)
@_SPACING
@_YES
@_DRY
def time_offsets(
    flight: Path, rig_path: Path, drift: bool, into_imu: bool, max_node_spacing_s: float, yes: bool, dry_run: bool
) -> None:
    """Estimate the time offset of every aiding sensor (GNSS, each station) relative to the IMU from FLIGHT."""
    import dataclasses

    from fgnav.calib.rig_update import with_note
    from fgnav.io import load_flight
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.refine import aiding_sensor, apply_time_offsets, current_time_offset, estimate_time_offsets
    from fgnav.rig import load_rig

    if drift and into_imu:
        raise click.UsageError("--into-imu moves a constant offset to the IMU; a drift stays with its sensor")
    rig = load_rig(rig_path)
    res = estimate_time_offsets(
        load_flight(flight), rig, drift=drift, options=BatchOptions(max_node_spacing_s=max_node_spacing_s)
    )
    click.echo(f"{res.iterations} solve(s); offsets added to each sensor's stamps (rig time_offset_s):")
    click.echo("sensor     rig [s]     estimate [s]   sigma [ms]   determined")
    for s, v in res.offset_s.items():
        old = current_time_offset(rig, s)
        line = f"{s:9s} {old:+9.4f}   {v:+12.4f}   {res.sigma_s[s] * 1e3:10.2f}   {'yes' if res.observed[s] else 'NO'}"
        if s in res.drift:
            epoch = aiding_sensor(res.rig, s).time_drift_epoch_s
            d_ppm, s_ppm = res.drift[s][0] * 1e6, res.drift[s][1] * 1e6
            line += f"   drift {d_ppm:+.1f} +- {s_ppm:.1f} ppm (the offset at t = {epoch:.3f} s)"
        click.echo(line)
    new = res.rig
    if "gnss" in res.offset_s:
        imu_off = res.imu_offset_s(rig)
        click.echo(f"as an IMU offset (GNSS unchanged): imu.time_offset_s {imu_off:+.4f} s")
        if into_imu:
            shift = res.offset_s["gnss"] - rig.gnss.time_offset_s
            moved = {s: v - shift for s, v in res.offset_s.items()}
            moved["gnss"] = rig.gnss.time_offset_s
            new = apply_time_offsets(rig, moved)
            new = dataclasses.replace(new, imu=dataclasses.replace(new.imu, time_offset_s=imu_off))
    for w in res.warnings:
        click.echo(f"warning: {w}")
    note = {
        "source": str(flight),
        "offset_s": res.offset_s,
        "sigma_s": res.sigma_s,
        "iterations": res.iterations,
        **({"drift_s_per_s": {s: list(d) for s, d in res.drift.items()}} if res.drift else {}),
    }
    _write(rig_path, with_note(new, "time_offsets", note), yes, dry_run, "time offsets")
