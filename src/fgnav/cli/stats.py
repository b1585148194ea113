# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""``fgnav stats``: accuracy of trajectories against a truth, in the layout of Table 4."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("trajectories", nargs=-1, required=True, type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--truth", type=click.Path(exists=True, dir_okay=False, path_type=Path), required=True,
              help="Reference trajectory CSV (e.g. truth.csv of a simulation).")
@click.option("--paper/--no-paper", default=True, show_default=True, help="Append the paper's Table 4 rows.")
@click.option("--markdown", type=click.Path(dir_okay=False, path_type=Path), help="Also write the table as Markdown.")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False, path_type=Path), help="Also write it as CSV.")
def stats(trajectories: tuple[Path, ...], truth: Path, paper: bool, markdown: Path | None,
          csv_path: Path | None) -> None:
    """Max and mean absolute ENU position/velocity errors of TRAJECTORIES against --truth."""
    from fgnav.io.atomic import atomic_write_text
    from fgnav.io.trajectory import read_trajectory
    from fgnav.ppk.evaluate import format_table, sigma_consistency, table4

    ref = read_trajectory(truth)
    trajs = {}
    for p in trajectories:
        tr = read_trajectory(p)
        trajs[f"{p.stem} ({tr.meta.get('method', '?')})"] = tr
    table = table4(trajs, ref, with_paper=paper)
    click.echo(format_table(table), nl=False)
    for name, tr in trajs.items():
        c = sigma_consistency(tr, ref)
        if all(v == v for v in c.values()):
            click.echo(f"inside 2 sigma, {name}: " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in c.items()))
    if markdown:
        atomic_write_text(markdown, format_table(table, fmt="markdown"))
    if csv_path:
        atomic_write_text(csv_path, format_table(table, fmt="csv"))
