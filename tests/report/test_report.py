"""fgnav.report: the page, its figures, qc.json, and the QC verdict on real solutions."""

from __future__ import annotations

import base64
import dataclasses
import json
import shutil
import struct
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from fgnav import ppk
from fgnav.errors import ReportError
from fgnav.io import read_trajectory, write_trajectory
from fgnav.report import QcOptions, Verdict, analyze, annotate, load_qc_options, make_report
from fgnav.report.figures import FIGURES
from fgnav.sim.paper import PaperScenario, simulate_paper_flight

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_MAGIC, "not a PNG"
    w, h = struct.unpack(">II", data[16:24])
    return w, h


class Page(HTMLParser):
    """Collects the ids, classes and images of the report page."""

    def __init__(self) -> None:
        super().__init__()
        self.ids: dict[str, dict[str, str]] = {}
        self.imgs: list[dict[str, str]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):  # type: ignore[no-untyped-def]
        a = {k: v or "" for k, v in attrs}
        if "id" in a:
            self.ids[a["id"]] = {"tag": tag, **a}
        if tag == "img":
            self.imgs.append(a)

    def handle_data(self, data):  # type: ignore[no-untyped-def]
        self.text.append(data)


@pytest.fixture(scope="module")
def outage_case(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """150 s flight: GNSS out 60-90 s, stations occluded 70-85 s (15 s without any aiding)."""
    sim = simulate_paper_flight(
        PaperScenario(seed=21, duration_s=150.0, gnss_outages=((60.0, 30.0),), track_occlusions=((70.0, 15.0),))
    )
    sol = ppk.solve(sim.flight, sim.rig, method="combined")
    d = tmp_path_factory.mktemp("outage")
    path = write_trajectory(d / "traj.csv", annotate(sol))
    return sim, sol, path


@pytest.fixture(scope="module")
def report_dir(outage_case, tmp_path_factory):  # type: ignore[no-untyped-def]
    sim, _, path = outage_case
    out = tmp_path_factory.mktemp("rep") / "report"
    rep = make_report(
        read_trajectory(path),
        out,
        flight=sim.flight,
        rig=sim.rig,
        truth=sim.truth,
        sources={"trajectory": path},
    )
    return rep


def test_page_has_the_verdict_and_every_figure(report_dir) -> None:  # type: ignore[no-untyped-def]
    rep = report_dir
    page = Page()
    page.feed(rep.html.read_text(encoding="utf-8"))
    assert page.ids["verdict"]["class"] == f"verdict verdict-{rep.verdict.verdict.value}"
    for name in FIGURES:
        assert f"fig-{name}" in page.ids, name
    # every figure is available here (combined, flight, rig, truth): embedded, non-empty, = the PNG file
    assert set(rep.figures) == set(FIGURES)
    by_id = {i["id"]: i for i in page.imgs}
    for name, path in rep.figures.items():
        src = by_id[f"img-{name}"]["src"]
        assert src.startswith("data:image/png;base64,")
        data = base64.b64decode(src.split(",", 1)[1])
        assert data == path.read_bytes()
        w, h = png_size(data)
        assert w >= 400 and h >= 200
        assert len(data) > 10_000, name  # a blank canvas compresses to a few kB
    js = json.loads(rep.json.read_text(encoding="utf-8"))
    assert js["schema"] == "fgnav-qc/1" and js["verdict"] == rep.verdict.verdict.value
    assert js["figures"] == {k: f"{k}.png" for k in FIGURES}
    assert "Table 4" not in js and js["truth"]["statistics"]["mean"]["E"] < 0.5


def test_outage_case_verdict_names_the_unaided_span(report_dir) -> None:  # type: ignore[no-untyped-def]
    v = report_dir.verdict
    assert v.verdict is Verdict.CHECK
    r = {x.rule: x for x in v.reasons}
    assert "unaided" in r and r["unaided"].level is Verdict.CHECK
    assert abs(r["unaided"].value - 15.0) < 1.0
    s = report_dir.summary
    assert abs(s["outages"]["longest_gnss_outage_s"] - 31.0) < 1.5
    assert s["separation"]["sigma_source"].startswith("sep_std")
    # the solvers estimate noise scale factors by default: the report shows them and evaluates their rule
    assert "noise_scale" not in {x["rule"] for x in s["not_evaluated"]}
    assert set(s["noise_scale"]) >= {"gnss_pos", "accel", "gyro"}
    assert "noise scale factors estimated from the data" in report_dir.html.read_text(encoding="utf-8")


def test_header_keys_carry_timings_and_solver_decisions(outage_case) -> None:  # type: ignore[no-untyped-def]
    sim, sol, path = outage_case
    traj = read_trajectory(path)
    assert "timings_s" in traj.meta and "solver_qc" in traj.meta
    a = analyze(traj, flight=sim.flight, rig=sim.rig)
    assert a.summary["timings_s"]["total"] == pytest.approx(sol.timings_s["total"], rel=1e-3)
    assert a.summary["measurements"]["solver"]["forward"] == {
        k: sol.diagnostics["forward"][k]
        for k in ("gnss_downweighted", "gnss_vel_downweighted", "range_removed", "angle_removed")
    }


def test_inflated_sigma_and_separation_fail(outage_case) -> None:  # type: ignore[no-untyped-def]
    sim, _, path = outage_case
    traj = read_trajectory(path)
    big = dataclasses.replace(traj, sigma_p=traj.sigma_p * 100.0)
    v = analyze(big).verdict
    assert v.verdict is Verdict.FAIL and "sigma_horizontal" in {r.rule for r in v.reasons}
    # the solver flagged a 20 s stretch where its passes disagree (sep_flag)
    ex = dict(traj.extra)
    assert not np.any(np.asarray(ex["sep_flag"]) > 0)  # this flight has none
    bad = (traj.t_s > 100) & (traj.t_s < 120)
    ex["sep_flag"] = bad.astype(float)
    # a flag whose chi-square stays below the flight-wide threshold is a false alarm of the local
    # 3-sigma check (about 0.27 % of a consistent flight's keyframes): not a reason
    ex["sep_nis_p"] = np.where(bad, 16.0, np.asarray(ex["sep_nis_p"], float))
    a = analyze(dataclasses.replace(traj, extra=ex))
    assert 20.0 < a.summary["separation"]["nis_threshold"] < 35.0
    assert "separation" not in {r.rule for r in a.verdict.reasons if r.level is not Verdict.OK}
    # significant flight-wide: 20 s flagged fails, the message gives the span's own separation
    ex["sep_nis_p"] = np.where(bad, 60.0, np.asarray(ex["sep_nis_p"], float))
    for c, x in (("sep_e", 4.0), ("sep_n", 0.0), ("sep_u", 0.0)):
        ex[c] = np.where(bad, x, np.asarray(ex[c], float))
    v = analyze(dataclasses.replace(traj, extra=ex)).verdict
    sep = [r for r in v.reasons if r.rule == "separation"]
    assert sep and sep[0].level is Verdict.FAIL and 18.0 < sep[0].value < 21.0
    assert "max 4.00 m there" in sep[0].message
    # a window that failed its own consistency check counts whatever its chi-square
    ex["sep_nis_p"] = np.where(bad, 1.0, np.asarray(ex["sep_nis_p"], float))
    ex["window_inconsistent"] = bad.astype(float)
    v = analyze(dataclasses.replace(traj, extra=ex)).verdict
    assert [r for r in v.reasons if r.rule == "separation" and r.level is Verdict.FAIL]
    # an older file without the solver's check and sigma columns: 50 m apart for 20 s fails on the axis rule
    old = {k: v for k, v in traj.extra.items() if k != "sep_flag" and not k.startswith("sep_std")}
    old["sep_e"] = np.where(bad, 50.0, np.asarray(old["sep_e"], float))
    a = analyze(dataclasses.replace(traj, extra=old))
    assert a.summary["separation"]["sigma_source"].startswith("sqrt(2) x fused sigma")
    sep = [r for r in a.verdict.reasons if r.rule == "separation"]
    assert sep and sep[0].level is Verdict.FAIL and 18.0 < sep[0].value < 21.0


def test_noise_scale_and_alignment_header_keys(outage_case) -> None:  # type: ignore[no-untyped-def]
    _, _, path = outage_case
    traj = read_trajectory(path)
    meta = dict(traj.meta, noise_scale="gnss_pos=2.30, gnss_vel=1.05, accel=1.00")
    meta["alignment"] = "source=gnss-course sigma_yaw_deg=0.8"
    a = analyze(dataclasses.replace(traj, meta=meta))
    assert a.summary["noise_scale"] == {"gnss_pos": 2.30, "gnss_vel": 1.05, "accel": 1.00}
    assert a.summary["alignment"] == {"source": "gnss-course", "sigma_yaw_deg": 0.8}
    r = [x for x in a.verdict.reasons if x.rule == "noise_scale"]
    assert r and r[0].level is Verdict.CHECK and "gnss_pos = 2.30" in r[0].message


def test_report_from_the_file_alone(outage_case, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    _, _, path = outage_case
    rep = make_report(read_trajectory(path), tmp_path / "r", sources={"trajectory": path})
    s = rep.summary
    assert s["aiding"]["source"].startswith("trajectory")
    assert s["measurements"]["residuals"] is None
    assert {"residuals", "errors_position", "errors_velocity"}.isdisjoint(rep.figures)
    assert {"map", "sigma", "separation", "aiding"} <= set(rep.figures)
    assert "post-fit residuals: not available" in rep.html.read_text(encoding="utf-8")
    with pytest.raises(FileExistsError):
        make_report(read_trajectory(path), tmp_path / "r")


def test_clean_batch_solution_is_ok(short_sim) -> None:  # type: ignore[no-untyped-def]
    sol = ppk.solve(short_sim.flight, short_sim.rig, method="batch")
    a = analyze(sol.trajectory, flight=short_sim.flight, rig=short_sim.rig, truth=short_sim.truth, solution=sol)
    assert a.verdict.verdict is Verdict.OK, a.verdict.line
    assert a.summary["truth"]["inside_2sigma"]["E"] > 0.8
    # with how many independent samples: a smoother's errors are correlated over many keyframes
    # (12-16 samples of 751 epochs here, 2026-12-24), far fewer than white errors would give
    samples = a.summary["truth"]["inside_2sigma_samples"]
    assert all(1.0 <= s["n_eff"] < 0.1 * a.summary["truth"]["epochs"] for s in samples["axes"].values())
    assert samples["verdict"] in ("meets", "undecided")
    assert "separation" in {r for r, _ in a.verdict.not_evaluated}
    # stricter thresholds turn the same flight into a check, with the sigma as the reason
    strict = QcOptions(sigma_h_check_m=0.01)
    b = analyze(sol.trajectory, options=strict)
    assert b.verdict.verdict is Verdict.CHECK and b.verdict.reasons[0].rule == "sigma_horizontal"


def test_qc_options_file(tmp_path: Path) -> None:
    p = tmp_path / "qc.yaml"
    p.write_text("sigma_h_check_m: 0.3\nunaided_fail_s: 30\n", encoding="utf-8")
    o = load_qc_options(p)
    assert o.sigma_h_check_m == 0.3 and o.unaided_fail_s == 30.0 and o.separation_k == 3.0
    p.write_text("sigma_h_chek_m: 0.3\n", encoding="utf-8")
    with pytest.raises(ReportError, match=r"qc.yaml: unknown key\(s\) \['sigma_h_chek_m'\]"):
        load_qc_options(p)
    p.write_text("sigma_h_check_m: abc\n", encoding="utf-8")
    with pytest.raises(ReportError, match="'sigma_h_check_m': expected a non-negative number"):
        load_qc_options(p)


_CHECK_SCRIPT = """
<script>
window.__errors = [];
window.addEventListener('error', e => window.__errors.push(String(e.message || e.type)), true);
window.addEventListener('load', () => {
  const imgs = Array.from(document.images).map(i => ({id: i.id, ok: i.complete && i.naturalWidth > 0,
                                                     w: i.naturalWidth, h: i.naturalHeight}));
  const pre = document.createElement('pre'); pre.id = 'fgnav-check';
  pre.textContent = JSON.stringify({imgs: imgs, errors: window.__errors});
  document.body.appendChild(pre);
});
</script>
"""


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


# The only optional test: it needs Debian's chromium (skipped when absent); the HTML/PNG checks above always run.
@pytest.mark.skipif(_chromium() is None, reason="chromium not installed (apt-get install chromium)")
def test_page_renders_in_headless_chromium(report_dir, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    html = report_dir.html.read_text(encoding="utf-8")
    page = tmp_path / "check.html"
    page.write_text(html.replace("</body>", _CHECK_SCRIPT + "</body>"), encoding="utf-8")
    with tempfile.TemporaryDirectory() as profile:
        args = [
            _chromium(),
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            "--virtual-time-budget=10000",
            "--dump-dom",
            page.as_uri(),
        ]
        out = subprocess.run(args, capture_output=True, text=True, timeout=120, check=True).stdout
        shot = tmp_path / "shot.png"
        subprocess.run(
            [*args[:-3], "--window-size=1200,1600", f"--screenshot={shot}", report_dir.html.as_uri()],
            capture_output=True,
            timeout=120,
            check=True,
        )
    start = out.index('<pre id="fgnav-check">') + len('<pre id="fgnav-check">')
    res = json.loads(out[start : out.index("</pre>", start)].replace("&quot;", '"'))
    assert res["errors"] == []
    assert {i["id"] for i in res["imgs"]} == {f"img-{n}" for n in FIGURES}
    assert all(i["ok"] and i["w"] >= 400 for i in res["imgs"]), res["imgs"]
    w, h = png_size(shot.read_bytes())
    assert (w, h) == (1200, 1600) and shot.stat().st_size > 50_000
