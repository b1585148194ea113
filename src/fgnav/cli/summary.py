# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The solver's diagnostics as the lines ``fgnav solve`` prints (``--json`` keeps every value).

One line per pass or solver, in words and with numbers rounded to what they say: what a user
reads after a solve, not a dump of Python dictionaries (before: ``forward: {'direction':
'forward', 'nodes': 491, ...}`` and 16-digit floats). Counts that are zero are left out; what
went wrong (windows re-initialized or not converged, rejected aiding, a lost aiding stream) is
always shown. Keys this module does not know are printed as ``key: value`` with the values
rounded, so a new diagnostic is never hidden.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["diagnostic_lines", "fmt_value"]

# shown elsewhere (the noise-scale line, the separation and gap-check lines), or not for people
_SHOWN_ELSEWHERE = {
    "noise_scale",
    "noise_scale_iterations",
    "noise_scale_converged",
    "separation_spans",
    "gap_check",
    "time_offsets",
    "time_offset_warnings",
    "forward_trajectory",
    "backward_trajectory",
    "rejected_t_s",
    "gnss_rejected_epochs",
    "station_rejected_rows",
    "direction",
}


def fmt_value(v: Any) -> str:
    """A value as text: floats to 4 significant digits, booleans as yes/no, containers compact."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    if isinstance(v, str):
        return v
    if isinstance(v, Mapping):
        return ", ".join(f"{k} {fmt_value(x)}" for k, x in v.items()) or "none"
    if isinstance(v, list | tuple):
        return "; ".join(fmt_value(x) for x in v) or "none"
    return str(v)


def _count(d: Mapping[str, Any], key: str) -> int:
    """A count of the diagnostics (0 when absent or None)."""
    return int(d.get(key) or 0)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _second_stage(d: Mapping[str, Any]) -> str:
    parts = []
    for key, what in (
        ("gnss_downweighted", "GNSS position epoch"),
        ("gnss_vel_downweighted", "GNSS velocity epoch"),
    ):
        n = _count(d, key)
        if n:
            parts.append(f"{_plural(n, what)} down-weighted")
    for key, what in (("range_removed", "station range"), ("angle_removed", "station angle pair")):
        n = _count(d, key)
        if n:
            parts.append(f"{_plural(n, what)} removed")
    return "second stage: " + ", ".join(parts) if parts else ""


def _graph_line(name: str, d: Mapping[str, Any]) -> str:
    """A batch graph or one sliding-window pass."""
    nodes = _count(d, "nodes")
    head = [_plural(nodes, "keyframe")]
    if "steps" in d:
        head.append(_plural(int(d["steps"]), "window"))
        head.append(f"{int(d.get('iterations', 0))} LM iterations")
    elif "stage1_iterations" in d:
        status = str(d.get("lm_status", "converged" if d.get("converged", True) else "not converged"))
        n2 = d.get("stage2_iterations")
        its = f"{int(d['stage1_iterations'])}" + (f" + {int(n2)} (second stage)" if isinstance(n2, int) else "")
        head.append(f"{its} LM iterations ({status})")
    parts = [", ".join(head)]
    for key, what in (("zupt_nodes", "zero-velocity updates at"), ("nonholonomic_nodes", "non-holonomic rows at")):
        n = _count(d, key)
        if n:
            parts.append(f"{what} {_plural(n, 'keyframe')}")
    stage = _second_stage(d)
    if stage:
        parts.append(stage)
    nc = d.get("windows_not_converged") or {}
    if isinstance(nc, Mapping) and nc:
        parts.append("windows not converged: " + ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in nc.items()))
    for msg in d.get("reinitialized") or ():
        parts.append(f"re-initialized at {msg}")
    n_bad = _count(d, "inconsistent_nodes")
    if n_bad:
        parts.append(f"{_plural(n_bad, 'keyframe')} from windows inconsistent with the data")
    n_fb = _count(d, "covariance_fallbacks")
    if n_fb:
        parts.append(f"dense covariance fallback in {_plural(n_fb, 'window')}")
    return f"{name}: " + "; ".join(parts)


def _ekf_line(d: Mapping[str, Any]) -> list[str]:
    head = f"ekf: {_plural(_count(d, 'epochs'), 'epoch')}"
    z = _count(d, "zupt_epochs")
    if z:
        head += f", zero-velocity updates at {_plural(z, 'epoch')}"
    streams = []
    for k, v in d.items():
        if k.endswith("_used") and isinstance(v, int):
            name = k[: -len("_used")]
            rej = _count(d, f"{name}_rejected")
            forced = _count(d, f"{name}_forced")
            notes = [f"{rej} rejected"] * bool(rej) + [f"forced back in {_plural(forced, 'time')}"] * bool(forced)
            if v or rej:
                streams.append(f"{name} {v}" + (f" ({', '.join(notes)})" if notes else ""))
    lines = [head + ("; used: " + ", ".join(streams) if streams else "")]
    gate = d.get("gate_probability")
    if isinstance(gate, float):
        lines[0] += f" (gate {gate:g})"
    consider = d.get("consider") or []
    if consider:
        lines.append("ekf consider parameters: " + fmt_value(list(consider)))
    return lines


def diagnostic_lines(diag: Mapping[str, Any], meta: Mapping[str, Any] | None = None) -> list[str]:
    """The lines for a solution's diagnostics (without the leading indent).

    ``meta``: the trajectory header, whose ``lost_aiding`` line names the streams the EKF lost.
    """
    lines: list[str] = []
    done: set[str] = set(_SHOWN_ELSEWHERE)
    if "epochs" in diag and any(k.endswith("_used") for k in diag):  # the EKF
        lines += _ekf_line(diag)
        done |= {k for k in diag if k.endswith(("_used", "_rejected", "_forced", "_rejected_to_end"))}
        done |= {"epochs", "zupt_epochs", "gate_probability", "consider", "nonholonomic"}
    elif "stage1_iterations" in diag:  # the batch graph
        lines.append(_graph_line("batch", diag))
        done |= {
            "nodes",
            "zupt_nodes",
            "nonholonomic_nodes",
            "stage1_iterations",
            "stage2_iterations",
            "converged",
            "lm_status",
            "final_cost",
            "gnss_downweighted",
            "gnss_vel_downweighted",
            "range_removed",
            "angle_removed",
        }
    elif "steps" in diag:  # one sliding-window pass
        lines.append(_graph_line(f"{diag.get('direction', 'window')} pass", diag))
        done |= {k for k in diag if k not in ("separation_flagged", "gnss_error_flagged", "lost_aiding")}
    for name in ("forward", "backward"):
        d = diag.get(name)
        if isinstance(d, Mapping):
            lines.append(_graph_line(f"{name} pass", d))
            done.add(name)
    if "separation_flagged" in diag:
        n = int(diag["separation_flagged"])
        lines.append(
            f"separation check: {_plural(n, 'keyframe')} flagged (sep_flag column)"
            if n
            else "separation check: the passes agree within their sigmas"
        )
        done.add("separation_flagged")
    n_g = _count(diag, "gnss_error_flagged")
    if n_g:
        lines.append(f"GNSS error states beyond their prior at {_plural(n_g, 'epoch')} (gnss_err_flag column)")
    done.add("gnss_error_flagged")
    if diag.get("lost_aiding") is True:
        text = (meta or {}).get("lost_aiding")
        lines.append(f"warning: lost aiding: {text}" if text else "warning: lost aiding (lost_aiding in the header)")
    done.add("lost_aiding")
    lines += [f"{k}: {fmt_value(v)}" for k, v in diag.items() if k not in done and _printable(v)]
    return lines


def _printable(v: Any) -> bool:
    if isinstance(v, bool | int | float | str):
        return True
    if isinstance(v, Mapping):
        return all(isinstance(x, bool | int | float | str) for x in v.values())
    if isinstance(v, list | tuple):
        return all(isinstance(x, bool | int | float | str) for x in _flat(v))
    return False


def _flat(v: Iterable[Any]) -> Iterable[Any]:
    for x in v:
        if isinstance(x, list | tuple):
            yield from _flat(x)
        else:
            yield x
