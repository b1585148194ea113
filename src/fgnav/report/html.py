# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The report page: one self-contained HTML file (inline CSS, figures as PNG data URIs)."""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Mapping, Sequence
from typing import Any

from fgnav import __version__

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:#222;background:#fafafa}
main{max-width:1100px;margin:0 auto;padding:0 1.2em 2em}
header.verdict{padding:.8em 1.2em;font-size:1.15em;color:#fff}
.verdict-ok{background:#2e7d32}.verdict-check{background:#ef6c00}.verdict-fail{background:#c62828}
.badge{font-weight:700;text-transform:uppercase;margin-right:.6em;letter-spacing:.05em}
h1{font-size:1.4em;margin:.8em 0 .2em}h2{font-size:1.15em;margin:1.4em 0 .4em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.4em 0;font-size:.9em;background:#fff}
td,th{border:1px solid #ddd;padding:.25em .6em;text-align:right}th{background:#f0f0f0}
td:first-child,th:first-child{text-align:left}
figure{margin:.4em 0;background:#fff;border:1px solid #ddd;padding:.4em}
figure img{max-width:100%;height:auto;display:block}figcaption{font-size:.85em;color:#555}
.na{color:#888;font-style:italic}.level-fail{color:#c62828;font-weight:600}.level-check{color:#ef6c00;font-weight:600}
footer{font-size:.8em;color:#777;margin-top:2em}
"""


def _e(x: Any) -> str:
    return html.escape(str(x))


def _num(v: Any, fmt: str = "{:.3f}") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int | float):
        return fmt.format(v)
    return _e(v)


def _reasons_text(summary: Mapping[str, Any]) -> str:
    reasons = summary.get("reasons") or []
    if not reasons:
        n = len(summary.get("not_evaluated") or [])
        return "every evaluated QC rule passed" + (f" ({n} not evaluated, see QC)" if n else "")
    return "; ".join(str(r["message"]) for r in reasons)


def _table(header: Sequence[str] | None, rows: Sequence[Sequence[Any]], *, table_id: str = "") -> str:
    ident = f' id="{_e(table_id)}"' if table_id else ""
    out = [f"<table{ident}>"]
    if header:
        out.append("<tr>" + "".join(f"<th>{_e(h)}</th>" for h in header) + "</tr>")
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>")
    out.append("</table>")
    return "".join(out)


def _kv_table(d: Mapping[str, Any] | None, table_id: str, what: str) -> str:
    if not d:
        return f'<p class="na" id="{_e(table_id)}">{_e(what)}: not available</p>'
    return _table(["key", "value"], [[_e(k), _num(v, "{:.4g}")] for k, v in d.items()], table_id=table_id)


def render_html(
    summary: Mapping[str, Any],
    figures: Mapping[str, tuple[str, bytes | None, str]],
    *,
    title: str,
) -> str:
    """Render the report page.

    Args:
        summary: the QC summary (``docs/report.md``) with its verdict.
        figures: name -> (caption, PNG bytes or None when not available, why not / file name).
        title: page title (the flight's name).

    Returns:
        The HTML text.
    """
    v = summary["verdict"]
    fl = summary["flight"]
    sig = summary.get("sigma") or {}
    out = summary.get("outages") or {}
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>fgnav report: {_e(title)}</title><style>{_CSS}</style></head><body>",
        f'<header class="verdict verdict-{_e(v)}" id="verdict"><span class="badge">{_e(v)}</span>'
        f'<span id="verdict-line">{_e(_reasons_text(summary))}</span></header><main>',
        f"<h1>{_e(title)}</h1>",
    ]
    h = sig.get("horizontal_m") or {}
    u = sig.get("vertical_m") or {}
    rows = [
        ["method", _e(fl.get("method"))],
        ["trajectory", _e(fl.get("trajectory") or "–")],
        ["flight", _e(fl.get("flight") or "–")],
        ["truth", _e(fl.get("truth") or "–")],
        ["span", f"{fl['start_s']:.2f} – {fl['end_s']:.2f} s ({fl['duration_s']:.1f} s, {fl['epochs']} epochs)"],
        ["horizontal sigma mean / p95 / max [m]", " / ".join(_num(h.get(k)) for k in ("mean", "p95", "max"))],
        ["vertical sigma mean / p95 / max [m]", " / ".join(_num(u.get(k)) for k in ("mean", "p95", "max"))],
        ["longest GNSS outage [s]", _num(out.get("longest_gnss_outage_s"), "{:.1f}")],
        ["longest span without position aiding [s]", _num(out.get("longest_unaided_s"), "{:.1f}")],
    ]
    sep = summary.get("separation")
    if sep:
        rows.append(
            [
                "forward-backward separation rms / max [m]",
                f"{sep['position_m']['rmse']:.3f} / {sep['position_m']['max']:.3f}",
            ]
        )
    parts.append("<h2>Summary</h2>" + _table(None, rows, table_id="summary"))
    # QC reasons
    parts.append("<h2>QC</h2>")
    reasons = summary.get("reasons") or []
    if reasons:
        parts.append('<ul id="reasons">')
        for r in reasons:
            parts.append(f'<li class="level-{_e(r["level"])}">{_e(r["level"])}: {_e(r["message"])}</li>')
        parts.append("</ul>")
    else:
        parts.append('<p id="reasons">every evaluated rule passed</p>')
    ne = summary.get("not_evaluated") or []
    if ne:
        parts.append(
            '<p class="na">not evaluated: ' + "; ".join(f"{_e(x['rule'])} ({_e(x['why'])})" for x in ne) + "</p>"
        )
    th = summary.get("thresholds") or {}
    parts.append(
        "<details><summary>thresholds</summary>"
        + _table(["threshold", "value"], [[_e(k), _num(x, "{:g}")] for k, x in th.items()], table_id="thresholds")
        + "</details>"
    )
    # figures
    for name, (caption, png, note) in figures.items():
        parts.append(f'<section id="fig-{_e(name)}"><h2>{_e(caption)}</h2>')
        if png:
            b64 = base64.b64encode(png).decode("ascii")
            parts.append(
                f'<figure><img id="img-{_e(name)}" alt="{_e(caption)}" src="data:image/png;base64,{b64}">'
                f"<figcaption>{_e(note)}</figcaption></figure>"
            )
        else:
            parts.append(f'<p class="na">not available: {_e(note)}</p>')
        parts.append("</section>")
    # measurements
    meas = summary.get("measurements") or {}
    parts.append("<h2>Aiding measurements</h2>")
    sensors = (summary.get("aiding") or {}).get("sensors") or {}
    if sensors:
        parts.append(
            _table(
                ["sensor", "epochs", "rate [Hz]", "first [s]", "last [s]", "longest gap [s]"],
                [
                    [
                        _e(n),
                        str(s["epochs"]),
                        _num(s["rate_hz"], "{:.2f}"),
                        _num(s["first_s"], "{:.2f}"),
                        _num(s["last_s"], "{:.2f}"),
                        _num(s["longest_gap_s"], "{:.2f}"),
                    ]
                    for n, s in sensors.items()
                ],
                table_id="sensors",
            )
        )
    else:
        parts.append('<p class="na">aiding availability: not available (give the flight)</p>')
    res = meas.get("residuals")
    if res:
        parts.append(
            _table(
                ["factor", "count", "used", "down-weighted", "rejected", "rms (normalized)", "mean", "max norm"],
                [
                    [
                        _e(n),
                        str(r["count"]),
                        str(r["used"]),
                        str(r["downweighted"]),
                        str(r["rejected"]),
                        " / ".join(f"{x:.2f}" for x in r["rms"]),
                        " / ".join(f"{x:+.2f}" for x in r["mean"]),
                        f"{r['max_norm']:.2f}",
                    ]
                    for n, r in res.items()
                ],
                table_id="residuals",
            )
        )
    else:
        parts.append('<p class="na">post-fit residuals: not available (give the flight and the rig)</p>')
    solver = meas.get("solver")
    if solver:
        keys = sorted({k for c in solver.values() for k in c})
        parts.append(
            "<p>second-stage decisions of the solver:</p>"
            + _table(
                ["pass", *keys],
                [[_e(p), *(str(c.get(k, "–")) for k in keys)] for p, c in solver.items()],
                table_id="solver-decisions",
            )
        )
    else:
        parts.append('<p class="na">solver decisions: not available</p>')
    # noise scale, alignment, timings
    parts.append("<h2>Noise scale factors, alignment, timings</h2>")
    parts.append("<h3>noise scale factors estimated from the data</h3>")
    parts.append(_kv_table(summary.get("noise_scale"), "noise-scale", "noise scale factors"))
    parts.append("<h3>alignment</h3>")
    parts.append(_kv_table(summary.get("alignment"), "alignment", "alignment source and sigma"))
    parts.append("<h3>solve timings [s]</h3>")
    parts.append(_kv_table(summary.get("timings_s"), "timings", "solve timings"))
    truth = summary.get("truth")
    parts.append("<h2>Accuracy against the truth</h2>")
    if truth:
        st = truth["statistics"]
        cols = list(next(iter(st.values())).keys())
        parts.append(
            _table(
                ["statistic", *[f"{c} [{'m/s' if c.startswith('V') else 'm'}]" for c in cols]],
                [[_e(k), *(_num(row[c], "{:.4f}") for c in cols)] for k, row in st.items()],
                table_id="table4",
            )
        )
        ins = truth["inside_2sigma"]
        parts.append(
            "<p>inside 2 sigma: "
            + ", ".join(f"{_e(k)} {_num(None if x is None else 100 * x, '{:.1f}')} %" for k, x in ins.items())
            + "</p>"
        )
        samples = truth.get("inside_2sigma_samples")
        if samples:
            parts.append(
                "<p id='consistency-samples'>position, independent samples (95 % interval of the share): "
                + ", ".join(
                    f"{_e(k)} {a['n_eff']:.0f} ({100 * a['low']:.0f}-{100 * a['high']:.0f} %)"
                    for k, a in samples["axes"].items()
                )
                + f"; verdict: {_e(samples['verdict'])}</p>"
            )
    else:
        parts.append('<p class="na">no truth given</p>')
    notes = summary.get("notes") or []
    parts.append("<h2>Solver notes</h2>")
    parts.append(
        "<ul id='notes'>" + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul>" if notes else '<p class="na">none</p>'
    )
    secs = summary.get("report_seconds")
    parts.append(
        f"<footer>fgnav {_e(__version__)} report, schema {_e(summary.get('schema'))}"
        + (f", made in {secs:.1f} s" if isinstance(secs, float) else "")
        + "; the figures are also PNG files beside this page, the QC summary is qc.json.</footer>"
    )
    parts.append("</main></body></html>")
    return "\n".join(parts)
