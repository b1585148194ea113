# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""``fgnav simulate``: write simulated flights and calibration data sets."""

from __future__ import annotations

from pathlib import Path

import click

from fgnav.cli.sim_calib import SIM_COMMANDS, refuse_non_empty


def _windows(values: tuple[str, ...], opt: str) -> tuple[tuple[float, float], ...]:
    out = []
    for v in values:
        try:
            a, b = v.split(":")
            out.append((float(a), float(b)))
        except ValueError as err:
            raise click.BadParameter(f"expected START:LENGTH in seconds, found {v!r}", param_hint=opt) from err
    return tuple(out)


def _windows3(values: tuple[str, ...], opt: str) -> tuple[tuple[float, float, float], ...]:
    out = []
    for v in values:
        try:
            a, b, c = v.split(":")
            out.append((float(a), float(b), float(c)))
        except ValueError as err:
            raise click.BadParameter(f"expected START:LENGTH:METRES, found {v!r}", param_hint=opt) from err
    return tuple(out)


@click.group()
def simulate() -> None:
    """Write simulated flights and calibration data (with their truth)."""


@simulate.command("paper")
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option("--seed", type=int, default=2024, show_default=True, help="Random seed.")
@click.option("--duration-s", type=float, default=600.0, show_default=True, help="Flight length [s].")
@click.option("--imu-rate-hz", type=float, default=100.0, show_default=True, help="IMU rate [Hz].")
@click.option("--gnss-outage", multiple=True, metavar="START:LENGTH", help="GNSS outage window [s]; repeatable.")
@click.option(
    "--occlusion", multiple=True, metavar="START:LENGTH", help="Laser/radar occlusion window [s]; repeatable."
)
@click.option(
    "--gnss-gross-errors",
    type=int,
    default=0,
    show_default=True,
    help="Number of GNSS epochs with a 15-40 m gross error.",
)
@click.option(
    "--track-gross-fraction",
    type=float,
    default=0.0,
    show_default=True,
    help="Fraction of laser/radar epochs replaced by false returns.",
)
@click.option(
    "--aiding-outage", multiple=True, metavar="START:LENGTH", help="All position aiding lost [s]; repeatable."
)
@click.option("--gnss-jump", multiple=True, metavar="START:LENGTH:METRES", help="GNSS position jump; repeatable.")
@click.option(
    "--gnss-multipath", multiple=True, metavar="START:LENGTH:SIGMA_M", help="GNSS multipath burst; repeatable."
)
@click.option("--laser-false-returns", type=float, default=0.0, help="Fraction of laser epochs ranging another object.")
@click.option("--laser-occlusion", multiple=True, metavar="START:LENGTH", help="Laser occlusion window [s].")
@click.option("--radar-false-alarms", type=float, default=0.0, help="Radar false plots per second.")
@click.option("--radar-track-swap", multiple=True, metavar="START:LENGTH", help="Radar tracks another aircraft [s].")
@click.option("--imu-gap", multiple=True, metavar="START:LENGTH", help="IMU samples missing [s]; repeatable.")
@click.option("--imu-duplicates", type=float, default=0.0, help="Fraction of IMU samples logged twice.")
@click.option(
    "--imu-saturation", multiple=True, metavar="START:LENGTH", help="Vibration shock clipped by the accelerometer."
)
@click.option("--rig-knows-offsets", is_flag=True, help="The rig's time_offset_s undo the --clock-offset values.")
@click.option(
    "--bias-walk", is_flag=True, help="The IMU biases also walk as the rig's random walks declare (docs/robustness.md)."
)
@click.option("--no-laser", is_flag=True, help="No laser station.")
@click.option("--no-radar", is_flag=True, help="No radar station.")
@click.option(
    "--calibration-leftovers",
    "leftovers_seed",
    type=int,
    default=None,
    metavar="SEED",
    help="Also write rig_leftovers.yaml: stated calibration sigmas and one outcome drawn from them (docs/rig.md).",
)
@click.option(
    "--clock-offset",
    multiple=True,
    metavar="SENSOR:SECONDS",
    help="Stamps of SENSOR (gnss or a station id) read SECONDS early; repeatable.",
)
@click.option("--overwrite", is_flag=True, help="Write into a non-empty folder, replacing existing files.")
@refuse_non_empty
def paper(
    out: Path,
    seed: int,
    duration_s: float,
    imu_rate_hz: float,
    gnss_outage: tuple[str, ...],
    occlusion: tuple[str, ...],
    gnss_gross_errors: int,
    track_gross_fraction: float,
    aiding_outage: tuple[str, ...],
    gnss_jump: tuple[str, ...],
    gnss_multipath: tuple[str, ...],
    laser_false_returns: float,
    laser_occlusion: tuple[str, ...],
    radar_false_alarms: float,
    radar_track_swap: tuple[str, ...],
    imu_gap: tuple[str, ...],
    imu_duplicates: float,
    imu_saturation: tuple[str, ...],
    rig_knows_offsets: bool,
    bias_walk: bool,
    no_laser: bool,
    no_radar: bool,
    leftovers_seed: int | None,
    clock_offset: tuple[str, ...],
    overwrite: bool,
) -> None:
    """Simulate the reference paper's flight into OUT (flight/, rig.yaml, truth.csv).

    The fault options (docs/robustness.md) build sensor faults into the data; which measurements
    are faulty is written to OUT/faults.yaml.
    """
    from fgnav.cli.outputs import check_output
    from fgnav.sim.faults import SensorFaults
    from fgnav.sim.paper import PaperScenario, simulate_paper_flight, write_simulation

    if duration_s < 120:
        raise click.BadParameter("must be at least 120 s", param_hint="--duration-s")
    check_output(
        out,
        overwrite=overwrite,
        folder=True,
        replaces=("rig.yaml", "truth.csv", "flight/imu.csv", "faults.yaml"),
        option="OUT",
    )
    sc = PaperScenario(
        seed=seed,
        duration_s=duration_s,
        imu_rate_hz=imu_rate_hz,
        gnss_outages=_windows(gnss_outage, "--gnss-outage"),
        track_occlusions=_windows(occlusion, "--occlusion"),
        gnss_gross_errors=gnss_gross_errors,
        track_gross_errors=track_gross_fraction,
        laser=not no_laser,
        radar=not no_radar,
        clock_offsets_s=_clock(clock_offset),
        rig_knows_clock_offsets=rig_knows_offsets,
        bias_walk=bias_walk,
        faults=SensorFaults(
            aiding_outages=_windows(aiding_outage, "--aiding-outage"),
            gnss_jumps=_windows3(gnss_jump, "--gnss-jump"),
            gnss_multipath=_windows3(gnss_multipath, "--gnss-multipath"),
            laser_false_returns=laser_false_returns,
            laser_occlusions=_windows(laser_occlusion, "--laser-occlusion"),
            radar_false_alarms=radar_false_alarms,
            radar_track_swaps=_windows(radar_track_swap, "--radar-track-swap"),
            imu_gaps=_windows(imu_gap, "--imu-gap"),
            imu_duplicates=imu_duplicates,
            imu_saturation=_windows(imu_saturation, "--imu-saturation"),
        ),
    )
    paths = write_simulation(simulate_paper_flight(sc), out, overwrite=overwrite, leftovers_seed=leftovers_seed)
    for name, p in paths.items():
        click.echo(f"{name:7s} {p}")


def _clock(items: tuple[str, ...]) -> tuple[tuple[str, float], ...]:
    out = []
    for it in items:
        name, _, sec = it.partition(":")
        try:
            out.append((name, float(sec)))
        except ValueError as err:
            raise click.BadParameter(f"expected SENSOR:SECONDS, found {it!r}", param_hint="--clock-offset") from err
        if not name:
            raise click.BadParameter(f"expected SENSOR:SECONDS, found {it!r}", param_hint="--clock-offset")
    return tuple(out)


for _cmd in SIM_COMMANDS:
    simulate.add_command(_cmd)
