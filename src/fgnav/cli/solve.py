# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""``fgnav solve``: a flight (folder or log) and a rig in, a trajectory out."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

import click

from fgnav.cli.report import QC_OPTION, echo_report
from fgnav.cli.summary import diagnostic_lines
from fgnav.ppk.solution import Method

if TYPE_CHECKING:
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.ekf import EkfOptions
    from fgnav.ppk.window_problem import WindowOptions

_DEFAULT = Method.COMBINED


@click.command()
@click.argument("flight", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--rig",
    "rig_path",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    required=True,
    help="Sensor rig file (docs/rig.md).",
)
@click.option(
    "--method", type=click.Choice([m.value for m in Method]), default=_DEFAULT.value, show_default=True, help="Solver."
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Trajectory to write; the format follows the extension (.csv, .parquet, .sbet, .pos, .kml, "
    ".geojson, .tum, .kitti, .nmea; docs/export.md).",
)
@click.option(
    "--fusion",
    type=click.Choice(["two-filter", "outage"]),
    default="two-filter",
    show_default=True,
    help="combined: two-filter smoother of the causal pass estimates, or the paper's outage-duration weighting.",
)
@click.option("--tum", is_flag=True, help="Also write <output>.tum for evo.")
@click.option(
    "--report",
    "report_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Also write the accuracy report and QC verdict into this folder (docs/report.md).",
)
@QC_OPTION
@click.option(
    "--overwrite", is_flag=True, help="Replace existing output files (the trajectory, the .tum and the report)."
)
@click.option("--json", "as_json", is_flag=True, help="Print the run's summary as JSON on stdout.")
@click.option(
    "--no-noise-estimation",
    is_flag=True,
    help="Use the rig's and the file's sigmas as they are (default: scale each sensor group's noise to fit the data).",
)
@click.option(
    "--noise-span",
    type=click.FloatRange(min=0.0),
    default=600.0,
    show_default=True,
    metavar="SECONDS",
    help="Estimate the noise scale factors from the first SECONDS of the flight (0: the whole flight).",
)
@click.option(
    "--nonholonomic/--no-nonholonomic",
    default=None,
    help="Apply (or not) the wheeled-vehicle constraint of the rig's nonholonomic section "
    "(default: as the rig says, which is on for vehicle: ground; docs/solvers.md).",
)
@click.option(
    "--no-auto-time-offset",
    is_flag=True,
    help="Keep the rig's time offsets even where the post-fit residuals show a sensor clock offset "
    "(default: estimate the offsets and solve again; docs/solvers.md).",
)
@click.option(
    "--no-gap-check",
    is_flag=True,
    help="Keep the sigmas in gaps of the position aiding as solved (default: check them by outages "
    "simulated on the flight and scale their growth where they are too small; docs/solvers.md).",
)
def solve(
    flight: Path,
    rig_path: Path,
    method: str,
    output: Path,
    fusion: str,
    tum: bool,
    report_dir: Path | None,
    qc_path: Path | None,
    overwrite: bool,
    as_json: bool,
    no_noise_estimation: bool,
    noise_span: float,
    nonholonomic: bool | None,
    no_auto_time_offset: bool,
    no_gap_check: bool,
) -> None:
    """Solve FLIGHT (a flight folder or a log file) with the sensor rig."""
    from fgnav import ppk, progress
    from fgnav.cli.outputs import check_outputs
    from fgnav.export import check_time_base, format_for_path, write
    from fgnav.io import load_flight
    from fgnav.report import annotate, load_qc_options, make_report
    from fgnav.report.build import check_report_dir, jsonable
    from fgnav.rig import load_rig
    from fgnav.timescales import TimeBase

    # before any work: a result that cannot be written fails now, naming the user's path
    check_outputs(
        [(output, "-o"), (output.with_suffix(".tum") if tum else None, "--tum")],
        overwrite=overwrite,
        inputs=[flight, rig_path],
    )
    fmt = format_for_path(output)  # an unknown extension fails before the solve
    if report_dir is not None:
        check_report_dir(report_dir, overwrite=overwrite)
    qc = load_qc_options(qc_path) if qc_path else None
    rig = load_rig(rig_path)
    if nonholonomic is not None:
        rig = dataclasses.replace(rig, nonholonomic=dataclasses.replace(rig.nonholonomic, enabled=nonholonomic))
    with progress.task("load flight"):
        fl = load_flight(flight)
    check_time_base(fmt, TimeBase.from_flight_meta(fl.meta), source=str(flight))  # before the solve
    options = _options(
        Method(method), not no_noise_estimation, noise_span or None, not no_auto_time_offset, not no_gap_check
    )
    if Method(method) is Method.COMBINED and fusion != "two-filter":
        from fgnav.ppk.fusion import FusionOptions, Weighting
        from fgnav.ppk.window import WindowOptions

        base = options if isinstance(options, WindowOptions) else WindowOptions()
        options = dataclasses.replace(base, fusion=FusionOptions(weighting=Weighting(fusion)))
    sol = ppk.solve(fl, rig, method=Method(method), options=options)
    # wall-clock timings would make every rerun's file differ: they go to --json and --report only
    # (reruns are byte-identical, docs/robustness.md)
    traj = annotate(sol)
    traj = dataclasses.replace(traj, meta={k: v for k, v in traj.meta.items() if k != "timings_s"})
    with progress.task("export"):
        write(output, traj, fmt)
        if tum:
            write(output.with_suffix(".tum"), traj, "tum")
    rep = None
    if report_dir is not None:
        rep = make_report(
            traj,
            report_dir,
            flight=fl,
            rig=rig,
            solution=sol,
            options=qc,
            sources={"trajectory": output, "flight": flight, "rig": rig_path},
            overwrite=overwrite,
        )
    t = sol.trajectory.t_s
    diag: dict[str, object] = {}
    for k, v in sol.diagnostics.items():
        if k == "separation_spans":
            diag[k] = list(v)
            continue
        if isinstance(v, dict):
            v = {a: b for a, b in v.items() if isinstance(b, int | float | str | bool)}
        elif not isinstance(v, int | float | str | bool):
            continue
        diag[k] = v
    if as_json:
        doc = {
            "trajectory": str(output),
            "method": method,
            "epochs": len(t),
            "start_s": float(t[0]),
            "end_s": float(t[-1]),
            "timings_s": dict(sol.timings_s),
            "diagnostics": diag,
            "time_offsets": sol.diagnostics.get("time_offsets"),
            "report": None
            if rep is None or rep.verdict is None
            else {"html": str(rep.html), "qc_json": str(rep.json), **rep.verdict.to_dict()},
        }
        click.echo(json.dumps(jsonable(doc), indent=2))
        return
    click.echo(
        f"{method}: {len(t)} epochs {t[0]:.2f}-{t[-1]:.2f} s in {sol.timings_s.get('total', 0.0):.2f} s -> {output}"
    )
    ns = sol.trajectory.meta.get("noise_scale")
    if ns:
        n_it = sol.diagnostics.get("noise_scale_iterations")
        runs = ""
        if isinstance(n_it, int) and n_it > 0:
            settled = sol.diagnostics.get("noise_scale_converged") is not False
            runs = f" ({n_it} solve{'' if n_it == 1 else 's'}"
            runs += ")" if settled else "; not settled: a factor still moved at the last solve)"
        click.echo(f"  noise scale (sigma multipliers from the data): {ns}{runs}")
    for r in sol.diagnostics.get("time_offsets", []):
        if r["applied"]:
            click.echo(
                f"  clock offset {r['sensor']}: {r['offset_s'] * 1e3:+.1f} +- {r['sigma_s'] * 1e3:.1f} ms "
                f"(estimated against the IMU and applied; the rig says {r['rig_offset_s'] * 1e3:+.1f} ms: "
                f"fgnav calib time writes it)"
            )
        else:
            click.echo(
                f"  clock offset {r['sensor']}: not determined by the flight; its sigmas are inflated "
                f"(measure it with fgnav calib time)"
                if r["fired"]
                else f"  clock offset {r['sensor']}: not determined by the flight; the rig's kept"
            )
    gc = sol.diagnostics.get("gap_check")
    if gc:
        click.echo(f"  {gc['text']}")
    for w in sol.diagnostics.get("time_offset_warnings", []):
        click.echo(f"  warning: {w}")
    for line in sol.diagnostics.get("separation_spans", []):
        click.echo(f"  forward/backward separation: {line}")
    for line in diagnostic_lines(sol.diagnostics, sol.trajectory.meta):
        click.echo(f"  {line}")
    if rep is not None:
        echo_report(rep, as_json=False)


def _options(
    method: Method,
    noise_estimation: bool,
    span_s: float | None = 600.0,
    auto_time_offset: bool = True,
    gap_check: bool = True,
) -> BatchOptions | EkfOptions | WindowOptions:
    """The method's default options, with noise estimation, the time-offset and the gap checks switched as asked."""
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.ekf import EkfOptions
    from fgnav.ppk.window_problem import WindowOptions

    if method is Method.BATCH:
        return BatchOptions(
            noise_estimation=noise_estimation,
            noise_estimation_span_s=span_s,
            auto_time_offset=auto_time_offset,
            gap_check=gap_check,
        )
    if method is Method.EKF:
        return EkfOptions(
            noise_estimation=noise_estimation,
            noise_estimation_span_s=span_s,
            auto_time_offset=auto_time_offset,
            gap_check=gap_check,
        )
    w = WindowOptions()
    problem = dataclasses.replace(
        w.problem,
        noise_estimation=noise_estimation,
        noise_estimation_span_s=span_s,
        auto_time_offset=auto_time_offset,
        gap_check=gap_check,
    )
    return dataclasses.replace(w, problem=problem)
