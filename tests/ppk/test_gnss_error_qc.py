"""QC of the GNSS Gauss-Markov error states (fgnav.ppk.gnss_error): a jump the model absorbs is flagged.

Before: a 15 m jump of the fixes for 20 s on the paper flight (rig: correlated GNSS error 1.5 m,
30 s) was explained by the error states at every epoch; the robust stage rejected none of them and
no QC column marked them (the benchmark's "QC-flagged" 1 % of the jump window).
"""

from __future__ import annotations

import numpy as np
import pytest

from fgnav import ppk
from fgnav.ppk.gnss_error import FLAG_SIGMAS, gnss_error_qc
from fgnav.sim.faults import SensorFaults
from fgnav.sim.paper import PaperScenario, simulate_paper_flight


def test_states_beyond_their_prior_are_flagged_in_spans() -> None:
    sigma = np.array([1.0, 1.0, 2.0])
    t = np.arange(10.0)
    G = np.zeros((10, 3))
    G[3:6, 0] = [3.5, 5.0, 3.1]  # beyond 3 sigma on E
    G[8, 2] = 5.9  # 2.95 sigma on U: inside
    node = np.arange(0, 20, 2)  # every other keyframe holds a GNSS epoch
    tk = np.arange(20) * 0.5  # keyframe epochs: the GNSS epochs and one between each pair
    q = gnss_error_qc(tk, node, t, G, sigma)
    # the keyframes of the flagged fixes (6, 8, 10) and those between them (7, 9)
    assert q.flagged == 5
    np.testing.assert_array_equal(np.flatnonzero(q.columns["gnss_err_flag"]), [6, 7, 8, 9, 10])
    assert np.isnan(q.columns["gnss_err_e"][1]) and q.columns["gnss_err_e"][8] == 5.0
    assert q.spans == [(3.0, 5.0, 3, 5.0, 5.0)]
    note = q.note()
    assert note is not None and ";" not in note and f"beyond {FLAG_SIGMAS:g} sigma" in note
    assert gnss_error_qc(tk, node, t, np.zeros((10, 3)), sigma).note() is None


@pytest.fixture(scope="module")
def jumped():  # type: ignore[no-untyped-def]
    return simulate_paper_flight(
        PaperScenario(seed=2024, duration_s=160.0, faults=SensorFaults(gnss_jumps=((100.0, 20.0, 15.0),)))
    )


@pytest.mark.parametrize("method", ["batch", "combined"])
def test_an_absorbed_gnss_jump_is_flagged(jumped, method: str) -> None:  # type: ignore[no-untyped-def]
    sol = ppk.solve(jumped.flight, jumped.rig, method=method)
    tr = sol.trajectory
    flag = np.asarray(tr.extra["gnss_err_flag"]) > 0
    jump = (tr.t_s >= 100.0) & (tr.t_s < 120.0)
    near = (tr.t_s >= 98.5) & (tr.t_s <= 121.5)  # the smoothed state leans into the jump's edges
    gnss_kf = np.isfinite(np.asarray(tr.extra["gnss_err_e"]))
    # measured: 17 of the 20 jumped GNSS epochs on this flight (the state eases off in the jump's
    # last seconds; 20 of 20 on the 300 s flight), none elsewhere; the station keyframes between
    # flagged fixes are flagged with them (measured: 81 % of the jump's keyframes)
    assert flag[jump & gnss_kf].mean() >= 0.8
    assert flag[jump].mean() >= 0.75
    assert not flag[~near].any()
    assert sol.diagnostics["gnss_error_flagged"] == int(flag.sum())
    assert "correlated-error state is beyond" in tr.meta["notes"]
    g = np.asarray(tr.extra["gnss_err_e"]), np.asarray(tr.extra["gnss_err_n"])
    assert np.nanmax(np.hypot(*g)[jump]) > 5.0  # the states did take the jump


def test_the_report_names_the_flagged_span(jumped) -> None:  # type: ignore[no-untyped-def]
    from fgnav.report.analysis import analyze

    tr = ppk.solve(jumped.flight, jumped.rig, method="batch").trajectory
    a = analyze(tr)
    ge = a.summary["gnss_error"]
    assert ge["flagged_epochs"] >= 16 and 98.0 <= ge["longest"][0] <= 101.0 and ge["max_m"] > 5.0
    rule = [r for r in a.verdict.reasons if r.rule == "gnss_error"]
    assert rule and rule[0].level.value == "check", a.verdict.reasons
    # a clean rig section (no correlated error): the rule is not evaluated, not passed
    tr.extra.pop("gnss_err_flag")
    b = analyze(tr)
    assert b.summary["gnss_error"] is None
    assert any(r == "gnss_error" for r, _ in b.verdict.not_evaluated), b.verdict.not_evaluated
