# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""``fgnav stats``: accuracy of trajectories against a truth, in the layout of Table 4."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click


@click.command()
@click.argument("trajectories", nargs=-1, required=True, type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--truth",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None,
    help="Reference trajectory CSV (e.g. truth.csv of a simulation); without it only the "
    "forward-backward separation of combined solutions is reported.",
)
@click.option("--paper/--no-paper", default=True, show_default=True, help="Append the paper's Table 4 rows.")
@click.option("--markdown", type=click.Path(dir_okay=False, path_type=Path), help="Also write the table as Markdown.")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False, path_type=Path), help="Also write it as CSV.")
@click.option("--json", "as_json", is_flag=True, help="Print the statistics as JSON on stdout.")
@click.option("--overwrite", is_flag=True, help="Replace existing --markdown/--csv files.")
def stats(
    trajectories: tuple[Path, ...],
    truth: Path | None,
    paper: bool,
    markdown: Path | None,
    csv_path: Path | None,
    as_json: bool,
    overwrite: bool,
) -> None:
    """Errors of TRAJECTORIES against --truth (Table 4 layout) and forward-backward separations."""
    from fgnav.atomic import atomic_write_text
    from fgnav.cli.outputs import check_outputs

    check_outputs([(markdown, "--markdown"), (csv_path, "--csv")], overwrite=overwrite, inputs=[*trajectories, truth])
    from fgnav.errors import FgnavError
    from fgnav.io.trajectory import read_trajectory
    from fgnav.ppk.evaluate import (
        compute_errors,
        consistency_detail,
        consistency_summary,
        format_table,
        shares_inside,
        table4,
    )
    from fgnav.ppk.fusion import SEPARATION_GROUPS, outage_comparison, separation_statistics
    from fgnav.report.build import jsonable

    trajs = {}
    for p in trajectories:
        tr = read_trajectory(p)
        trajs[f"{p.stem} ({tr.meta.get('method', '?')})"] = tr
    sep_cols = [c for cols in SEPARATION_GROUPS.values() for c in cols]
    with_sep = {n: t for n, t in trajs.items() if all(c in t.extra for c in sep_cols)}
    doc: dict[str, Any] = {"separation": {}, "table4": None, "inside_2sigma": {}}
    for name, tr in with_sep.items():
        sep = separation_statistics(tr)
        doc["separation"][name] = sep.to_dict(orient="records")
        if not as_json:
            click.echo(f"forward-backward separation, {name}:")
            click.echo(sep.to_string(index=False, float_format=lambda v: f"{v:.4f}"))
            click.echo("")
    if truth is None:
        if not with_sep:
            raise FgnavError("nothing to report: give --truth, or a combined trajectory (with sep_* columns)")
        if as_json:
            click.echo(json.dumps(jsonable(doc), indent=2))
        return
    ref = read_trajectory(truth)
    table = table4(trajs, ref, with_paper=paper)
    doc["table4"] = [
        {"algorithm": str(ix[0]), "statistic": str(ix[1]), **row}
        for ix, row in zip(table.index, table.to_dict(orient="records"), strict=True)
    ]
    if not as_json:
        click.echo(format_table(table), nl=False)
    for name, tr in trajs.items():
        err = compute_errors(tr, ref)
        c = shares_inside(err)
        doc["inside_2sigma"][name] = c
        if all(v == v for v in c.values()) and not as_json:
            click.echo(f"inside 2 sigma, {name}: " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in c.items()))
        if tr.sigma_p is None:
            continue
        det = consistency_detail(err)
        summ = consistency_summary(det)
        doc.setdefault("inside_2sigma_samples", {})[name] = summ
        if not as_json:
            click.echo(
                "  position, independent samples and 95 % interval of the share: "
                + ", ".join(f"{k} {a.n_eff:.0f} ({100 * a.low:.0f}-{100 * a.high:.0f} %)" for k, a in det.items())
                + f"; error/sigma RMS {'/'.join(f'{a.error_sigma_rms:.2f}' for a in det.values())}: "
                + _verdict_text(summ["verdict"])
            )
    others = {n: t for n, t in trajs.items() if n not in with_sep}
    doc["per_outage"] = {}
    for name, tr in with_sep.items():
        cmp = outage_comparison(tr, ref, others)
        doc["per_outage"][name] = cmp.to_dict(orient="records")
        if len(cmp) and not as_json:
            click.echo(f"per outage, 3-D position error [m], {name} (forward, backward, fused, others):")
            click.echo(cmp.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    if as_json:
        click.echo(json.dumps(jsonable(doc), indent=2))
    if markdown:
        atomic_write_text(markdown, format_table(table, fmt="markdown"))
    if csv_path:
        atomic_write_text(csv_path, format_table(table, fmt="csv"))


def _verdict_text(verdict: str) -> str:
    """The :func:`fgnav.ppk.evaluate.consistency_verdict` in a sentence."""
    return {
        "meets": "the sigmas are honest (90-99 % inside 2 sigma)",
        "sigma too small": "the sigmas are too small (the share lies below 90 % beyond doubt)",
        "sigma too large": "the sigmas are too large (the share lies above 99 % beyond doubt)",
        "undecided": "too few independent samples to tell whether the sigmas are honest",
    }[verdict]
