# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The QC verdict of a flight: ``ok``, ``check`` or ``fail``, with its reasons, as data.

:func:`judge` reads the QC summary of :func:`fgnav.report.analysis.analyze` (a JSON-able dict,
``docs/report.md``) and applies the rules below with the thresholds of :class:`QcOptions`. Each
rule gives ``check`` or ``fail`` (the worse level wins); a rule whose input is missing is listed in
``not_evaluated`` and does not change the verdict.

- ``sigma_missing``: no sigma columns (check); a non-finite sigma (fail).
- ``sigma_horizontal``: ``sqrt(std_e^2 + std_n^2)`` above ``sigma_h_check_m`` (check) or
  ``sigma_h_fail_m`` (fail) for more than ``sigma_tolerance_s`` in all.
- ``sigma_vertical``: ``std_u``, likewise with ``sigma_u_check_m`` / ``sigma_u_fail_m``.
- ``separation``: keyframes where the forward and backward passes disagree beyond their sigmas
  (the solver's check, ``sep_flag``, confirmed at the flight-wide false-alarm rate
  ``separation_false_alarm``, or a window that failed its own consistency check; in older files
  ``separation_k`` sigma on any axis), for a longest span above ``separation_check_s`` /
  ``separation_fail_s``. The solver flags a keyframe at 3 sigma (a local decision: which estimate
  to output there); a consistent flight of N keyframes crosses that about 0.27 % x N times, so the
  verdict asks for the chi-square quantile at ``separation_false_alarm / N`` (Bonferroni: a
  consistent flight is flagged with probability at most ``separation_false_alarm`` whatever the
  correlation between keyframes).
- ``unaided``: the longest span without any position aiding above ``unaided_check_s`` /
  ``unaided_fail_s``.
- ``aiding_rate``: fewer than ``min_aiding_rate_hz`` / ``fail_aiding_rate_hz`` position aiding
  epochs per second.
- ``rejected``: the share of down-weighted or rejected aiding measurements above
  ``rejected_check_fraction`` / ``rejected_fail_fraction``.
- ``noise_scale``: a noise scale factor ``f`` with ``max(f, 1/f)`` above
  ``noise_scale_check_ratio`` / ``noise_scale_fail_ratio``.
- ``residual_rms``: the RMS of a normalized post-fit residual component above
  ``residual_rms_check`` / ``residual_rms_fail``.
- ``time_offset``: a sensor whose post-fit residuals fit a shift of its stamps beyond
  ``time_offset_sigmas`` of its 1-sigma and ``time_offset_min_s``
  (:func:`fgnav.ppk.residuals.time_offset_tests`): check. Its clock disagrees with the others'
  (or with the IMU's where the vehicle accelerates), and the solution is biased along the track.
- ``truth_consistency`` (with a truth): the share of position axis-epochs inside 2 sigma below
  ``inside_2sigma_check`` / ``inside_2sigma_fail``.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fgnav.errors import ReportError


class Verdict(enum.Enum):
    """The QC verdict, from best to worst."""

    OK = "ok"
    CHECK = "check"
    FAIL = "fail"

    @property
    def rank(self) -> int:
        """0, 1, 2 for ok, check, fail."""
        return list(Verdict).index(self)


@dataclass(frozen=True)
class QcOptions:
    """Thresholds of the QC rules (module docstring). Distances [m], times [s], rates [Hz].

    Attributes:
        sigma_h_check_m: horizontal 1-sigma above which the flight needs a check [m].
        sigma_h_fail_m: horizontal 1-sigma above which it fails [m].
        sigma_u_check_m: vertical 1-sigma, check [m].
        sigma_u_fail_m: vertical 1-sigma, fail [m].
        sigma_tolerance_s: time a sigma may spend above a threshold before the rule fires [s].
        separation_k: separation limit in separation sigmas.
        separation_check_s: longest span beyond the limit that passes [s].
        separation_fail_s: longest span beyond the limit that is not a failure [s].
        separation_false_alarm: probability that a consistent flight is flagged by the
            ``separation`` rule (flight-wide, Bonferroni over its keyframes).
        gap_s: aiding gaps up to this long count as continuous aiding [s] (as the fusion's
            ``max_gap_s``).
        unaided_check_s: longest span without position aiding that passes [s].
        unaided_fail_s: longest span without position aiding that is not a failure [s].
        min_aiding_rate_hz: position aiding epochs per second below which the flight needs a check.
        fail_aiding_rate_hz: likewise, fail.
        rejected_check_fraction: share of down-weighted or rejected measurements, check.
        rejected_fail_fraction: likewise, fail.
        noise_scale_check_ratio: a noise scale factor outside ``[1/r, r]`` needs a check.
        noise_scale_fail_ratio: likewise, fail.
        residual_rms_check: RMS of a normalized residual component above which to check.
        residual_rms_fail: likewise, fail.
        time_offset_sigmas: a post-fit time offset beyond this many sigmas needs a check.
        time_offset_min_s: and at least this large [s].
        gnss_error_check_epochs: GNSS epochs whose correlated-error state is beyond 3 sigma of its
            prior (``gnss_err_flag``) above which the flight needs a check.
        gnss_error_fail_s: longest such span above which it fails [s].
        inside_2sigma_check: with a truth, share of position axis-epochs inside 2 sigma below
            which to check.
        inside_2sigma_fail: likewise, fail.
        gnss_outlier_sigma: residual flag threshold of GNSS epochs (the solvers' default).
        track_outlier_sigma: residual flag threshold of station measurements.
    """

    sigma_h_check_m: float = 1.0
    sigma_h_fail_m: float = 5.0
    sigma_u_check_m: float = 2.0
    sigma_u_fail_m: float = 10.0
    sigma_tolerance_s: float = 5.0
    separation_k: float = 3.0
    separation_check_s: float = 1.0
    separation_fail_s: float = 10.0
    separation_false_alarm: float = 0.01
    gap_s: float = 2.5
    unaided_check_s: float = 10.0
    unaided_fail_s: float = 120.0
    min_aiding_rate_hz: float = 0.5
    fail_aiding_rate_hz: float = 0.05
    rejected_check_fraction: float = 0.05
    rejected_fail_fraction: float = 0.25
    noise_scale_check_ratio: float = 2.0
    noise_scale_fail_ratio: float = 5.0
    residual_rms_check: float = 2.0
    residual_rms_fail: float = 5.0
    time_offset_sigmas: float = 5.0
    time_offset_min_s: float = 0.01
    gnss_error_check_epochs: float = 0.0
    gnss_error_fail_s: float = 120.0
    inside_2sigma_check: float = 0.8
    inside_2sigma_fail: float = 0.5
    gnss_outlier_sigma: float = 4.0
    track_outlier_sigma: float = 4.0

    def to_dict(self) -> dict[str, float]:
        """Return the thresholds by name."""
        return dataclasses.asdict(self)


def load_qc_options(path: str | Path) -> QcOptions:
    """Read QC thresholds from a YAML file of ``name: value`` (names of :class:`QcOptions`).

    Raises:
        ReportError: naming the file and the unknown key or bad value.
    """
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ReportError(f"{path}: cannot read QC options ({err.strerror})") from err
    except yaml.YAMLError as err:
        raise ReportError(f"{path}: not valid YAML: {str(err).splitlines()[0]}") from err
    return qc_options_from_dict(data or {}, source=str(path))


def qc_options_from_dict(data: Any, *, source: str = "QC options") -> QcOptions:
    """Build :class:`QcOptions` from a mapping, rejecting unknown keys and non-numbers.

    Raises:
        ReportError: naming ``source`` and the key.
    """
    if not isinstance(data, Mapping):
        raise ReportError(f"{source}: expected a mapping of threshold names to numbers")
    names = {f.name for f in dataclasses.fields(QcOptions)}
    unknown = sorted(set(map(str, data)) - names)
    if unknown:
        raise ReportError(f"{source}: unknown key(s) {unknown}; allowed: {sorted(names)}")
    out: dict[str, float] = {}
    for k, v in data.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or v < 0:
            raise ReportError(f"{source}: key {k!r}: expected a non-negative number, found {v!r}")
        out[str(k)] = float(v)
    return QcOptions(**out)


@dataclass(frozen=True)
class Reason:
    """Why a rule fired.

    Attributes:
        rule: the rule's name (module docstring).
        level: ``check`` or ``fail``.
        message: one line for a person.
        value: the measured quantity.
        threshold: the threshold it crossed.
    """

    rule: str
    level: Verdict
    message: str
    value: float
    threshold: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {
            "rule": self.rule,
            "level": self.level.value,
            "message": self.message,
            "value": self.value,
            "threshold": self.threshold,
        }


@dataclass(frozen=True)
class QcVerdict:
    """The verdict of a flight.

    Attributes:
        verdict: the worst level of the reasons (``ok`` without any).
        reasons: the rules that fired, worst first.
        not_evaluated: ``(rule, why)`` for the rules whose input was missing.
    """

    verdict: Verdict
    reasons: tuple[Reason, ...] = ()
    not_evaluated: tuple[tuple[str, str], ...] = ()

    @property
    def line(self) -> str:
        """The one-line verdict: ``ok``, or ``check: reason; reason``."""
        if not self.reasons:
            return self.verdict.value
        return f"{self.verdict.value}: " + "; ".join(r.message for r in self.reasons)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {
            "verdict": self.verdict.value,
            "line": self.line,
            "reasons": [r.to_dict() for r in self.reasons],
            "not_evaluated": [{"rule": r, "why": w} for r, w in self.not_evaluated],
        }


def _graded(rule: str, value: float, check: float, fail: float, text: str, *, below: bool = False) -> Reason | None:
    """Return a reason if ``value`` crosses ``check`` (or ``fail``); ``below``: smaller is worse."""
    worse_fail = value < fail if below else value > fail
    worse_check = value < check if below else value > check
    if worse_fail:
        return Reason(rule, Verdict.FAIL, text.format(value=value, threshold=fail), float(value), float(fail))
    if worse_check:
        return Reason(rule, Verdict.CHECK, text.format(value=value, threshold=check), float(value), float(check))
    return None


def _span(span: Any) -> str:
    return f"t = {span[0]:.1f}-{span[1]:.1f} s" if span else "-"


def judge(summary: Mapping[str, Any], options: QcOptions | None = None) -> QcVerdict:
    """Apply the QC rules to a summary from :func:`fgnav.report.analysis.analyze`.

    Args:
        summary: the QC summary (``docs/report.md``: ``sigma``, ``separation``, ``outages``,
            ``aiding``, ``measurements``, ``noise_scale``, ``truth``).
        options: thresholds.

    Returns:
        The verdict with its reasons.
    """
    o = options or QcOptions()
    reasons: list[Reason | None] = []
    missing: list[tuple[str, str]] = []
    sig = summary.get("sigma") or {}
    if not sig.get("available"):
        reasons.append(Reason("sigma_missing", Verdict.CHECK, "the trajectory has no sigmas", 0.0, 0.0))
    elif sig.get("nonfinite_epochs", 0):
        n = sig["nonfinite_epochs"]
        reasons.append(Reason("sigma_missing", Verdict.FAIL, f"sigma not finite at {n} epochs", float(n), 0.0))
    else:
        for rule, key, check, fail, name in (
            ("sigma_horizontal", "horizontal_m", o.sigma_h_check_m, o.sigma_h_fail_m, "horizontal"),
            ("sigma_vertical", "vertical_m", o.sigma_u_check_m, o.sigma_u_fail_m, "vertical"),
        ):
            s = sig[key]
            for level, thr, over in (
                (Verdict.FAIL, fail, s["time_above_fail_s"]),
                (Verdict.CHECK, check, s["time_above_check_s"]),
            ):
                if over > o.sigma_tolerance_s:
                    reasons.append(
                        Reason(
                            rule,
                            level,
                            f"{name} sigma above {thr:g} m for {over:.1f} s (max {s['max']:.2f} m)",
                            float(s["max"]),
                            float(thr),
                        )
                    )
                    break
    sep = summary.get("separation")
    if sep:
        span = float(sep["longest_beyond_s"])
        reasons.append(
            _graded(
                "separation",
                span,
                o.separation_check_s,
                o.separation_fail_s,
                f"forward and backward passes disagree beyond their sigmas for {{value:.1f}} s "
                f"(longest span {_span(sep.get('longest_beyond'))}; max {sep.get('max_beyond_m', 0.0):.2f} m there)",
            )
        )
    else:
        missing.append(("separation", "not a combined solution (no sep_* columns)"))
    ge = summary.get("gnss_error")
    if ge:
        n = float(ge["flagged_epochs"])
        longest = float(ge["longest_s"])
        text = (
            f"GNSS correlated-error state beyond 3 sigma of its prior at {n:.0f} epoch(s), longest "
            f"{longest:.1f} s ({_span(ge.get('longest'))}, up to {ge.get('max_m', 0.0):.2f} m): a jump or "
            "multipath the solver explained as receiver error"
        )
        if longest > o.gnss_error_fail_s:
            reasons.append(Reason("gnss_error", Verdict.FAIL, text, longest, o.gnss_error_fail_s))
        elif n > o.gnss_error_check_epochs:
            reasons.append(Reason("gnss_error", Verdict.CHECK, text, n, o.gnss_error_check_epochs))
    else:
        missing.append(("gnss_error", "no GNSS error states (the rig declares no correlated GNSS error)"))
    out = summary.get("outages") or {}
    if out.get("longest_unaided_s") is not None:
        span = float(out["longest_unaided_s"])
        at = out.get("longest_unaided") or [0.0, 0.0]
        reasons.append(
            _graded(
                "unaided",
                span,
                o.unaided_check_s,
                o.unaided_fail_s,
                f"{{value:.1f}} s without position aiding (t = {at[0]:.1f}-{at[1]:.1f} s)",
            )
        )
    else:
        missing.append(("unaided", "no aiding epochs (give the flight, or a combined trajectory)"))
    aid = summary.get("aiding") or {}
    if aid.get("position_rate_hz") is not None:
        reasons.append(
            _graded(
                "aiding_rate",
                float(aid["position_rate_hz"]),
                o.min_aiding_rate_hz,
                o.fail_aiding_rate_hz,
                "only {value:.2f} position aiding epochs per second",
                below=True,
            )
        )
    else:
        missing.append(("aiding_rate", "no aiding epochs (give the flight, or a combined trajectory)"))
    meas = summary.get("measurements") or {}
    frac = meas.get("rejected_fraction")
    if frac is not None:
        reasons.append(
            _graded(
                "rejected",
                float(frac),
                o.rejected_check_fraction,
                o.rejected_fail_fraction,
                f"{{value:.1%}} of the aiding measurements down-weighted or rejected ({meas.get('rejected_source')})",
            )
        )
    else:
        missing.append(("rejected", "no measurement counts (give the flight and rig, or a solution)"))
    res = meas.get("residuals")
    if res:
        worst_name, worst = "", 0.0
        for name, r in res.items():
            for comp, v in zip(r["components"], r["rms"], strict=True):
                if v > worst:
                    worst_name, worst = f"{name} {comp}" if len(r["components"]) > 1 else name, float(v)
        reasons.append(
            _graded(
                "residual_rms",
                worst,
                o.residual_rms_check,
                o.residual_rms_fail,
                f"normalized residual RMS {{value:.2f}} for {worst_name} (sigmas too optimistic?)",
            )
        )
    else:
        missing.append(("residual_rms", "no residuals (give the flight and the rig)"))
    tos = meas.get("time_offsets")
    if tos is not None:
        bad = [x for x in tos if x["significant"]]
        if bad:
            worst = max(bad, key=lambda x: abs(x["offset_s"]) / max(x["sigma_s"], 1e-12))
            text = ", ".join(f"{x['sensor']} {1e3 * x['offset_s']:+.0f} +- {1e3 * x['sigma_s']:.0f} ms" for x in bad)
            reasons.append(
                Reason(
                    "time_offset",
                    Verdict.CHECK,
                    f"stamps fit the trajectory best shifted by {text} (a clock offset the rig does not give; "
                    "fgnav calib time estimates it)",
                    float(worst["offset_s"]),
                    float(o.time_offset_min_s),
                )
            )
    else:
        missing.append(("time_offset", "no residuals (give the flight and the rig)"))
    ns = summary.get("noise_scale")
    if ns:
        numeric = {k: float(v) for k, v in ns.items() if isinstance(v, int | float) and v > 0}
        if numeric:
            name, f = max(numeric.items(), key=lambda kv: max(kv[1], 1.0 / kv[1]))
            ratio = max(f, 1.0 / f)
            reasons.append(
                _graded(
                    "noise_scale",
                    ratio,
                    o.noise_scale_check_ratio,
                    o.noise_scale_fail_ratio,
                    f"noise scale factor {name} = {f:.2f}, far from 1",
                )
            )
    else:
        missing.append(("noise_scale", "noise scale factors not available"))
    truth = summary.get("truth")
    if truth and truth.get("inside_2sigma"):
        vals = [truth["inside_2sigma"][k] for k in ("E", "N", "U") if truth["inside_2sigma"].get(k) is not None]
        if vals:
            worst = min(vals)
            reasons.append(
                _graded(
                    "truth_consistency",
                    worst,
                    o.inside_2sigma_check,
                    o.inside_2sigma_fail,
                    "only {value:.0%} of the position errors inside 2 sigma (sigmas too small?)",
                    below=True,
                )
            )
    fired = sorted((r for r in reasons if r is not None), key=lambda r: -r.level.rank)
    level = max((r.level for r in fired), key=lambda v: v.rank, default=Verdict.OK)
    return QcVerdict(verdict=level, reasons=tuple(fired), not_evaluated=tuple(missing))


__all__ = ["QcOptions", "QcVerdict", "Reason", "Verdict", "judge", "load_qc_options", "qc_options_from_dict"]
