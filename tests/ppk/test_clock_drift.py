"""A linear clock drift per aiding sensor: rig keys, applied to the stamps, estimated and written (issue 11)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from fgnav.errors import RigError
from fgnav.ppk.measurements import collect
from fgnav.ppk.refine import estimate_time_offsets
from fgnav.rig import Rig, load_rig, save_rig
from fgnav.sim.paper import PaperScenario, simulate_paper_flight


@pytest.fixture(scope="module")
def sim():  # type: ignore[no-untyped-def]
    return simulate_paper_flight(PaperScenario(seed=21, duration_s=120.0, radar=False))


def _stamps(t: np.ndarray, off: float, ppm: float, epoch: float) -> np.ndarray:
    """Stamps a clock with this offset and drift gives events at ``t``: the rig model solved for the stamp."""
    d = 1e-6 * ppm
    return (t - off + d * epoch) / (1.0 + d)


def _with_clock(rig: Rig, sensor: str, off: float, ppm: float, epoch: float | None) -> Rig:
    kw = {"time_offset_s": off, "time_drift_ppm": ppm, "time_drift_epoch_s": epoch}
    if sensor == "gnss":
        return dataclasses.replace(rig, gnss=dataclasses.replace(rig.gnss, **kw))
    return dataclasses.replace(
        rig, stations=tuple(dataclasses.replace(s, **kw) if s.id == sensor else s for s in rig.stations)
    )


def test_drift_keys_round_trip_and_are_checked(sim, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    plain = tmp_path / "plain.yaml"
    save_rig(sim.rig, plain)
    assert "time_drift" not in plain.read_text()  # a rig without a drift is written as before
    rig = _with_clock(_with_clock(sim.rig, "gnss", -0.19, 279.0, 1234.5), "laser1", 0.01, -40.0, None)
    path = tmp_path / "rig.yaml"
    save_rig(rig, path)
    back = load_rig(path)
    assert (back.gnss.time_drift_ppm, back.gnss.time_drift_epoch_s) == (279.0, 1234.5)
    assert (back.station("laser1").time_drift_ppm, back.station("laser1").time_drift_epoch_s) == (-40.0, None)
    doc = yaml.safe_load(path.read_text())
    doc["gnss"]["time_drift_ppm"] = 5e5
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(RigError, match=r"gnss\.time_drift_ppm: 500000.0 is outside the plausible range"):
        load_rig(path)
    doc["gnss"]["time_drift_ppm"] = 10.0
    doc["gnss"]["time_drift_epoch_s"] = "noon"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(RigError, match=r"gnss\.time_drift_epoch_s: expected a number"):
        load_rig(path)


@pytest.mark.parametrize("epoch", [37.25, None])
def test_the_rig_drift_undoes_a_drifting_clock(sim, epoch) -> None:  # type: ignore[no-untyped-def]
    fl = sim.flight
    ep = float(fl.imu["t"].iloc[0]) if epoch is None else epoch
    g = fl.gnss.copy()
    g["t"] = _stamps(g["t"].to_numpy(), 0.05, 800.0, ep)
    las = fl.laser.copy()
    las["t"] = _stamps(las["t"].to_numpy(), -0.02, -300.0, ep)
    drifting = dataclasses.replace(fl, gnss=g, laser=las)
    rig = _with_clock(_with_clock(sim.rig, "gnss", 0.05, 800.0, epoch), "laser1", -0.02, -300.0, epoch)
    ref, got = collect(fl, sim.rig), collect(drifting, rig)
    assert np.abs(got.gnss.t_s - ref.gnss.t_s).max() < 2e-9
    assert np.abs(got.tracks[0].t_s - ref.tracks[0].t_s).max() < 2e-9
    # without the drift the stamps are off by up to 800 ppm of the distance to the epoch
    off = collect(drifting, _with_clock(rig, "gnss", 0.05, 0.0, epoch)).gnss.t_s - ref.gnss.t_s
    assert np.abs(off).max() > 1e-6 * 700 * (ref.gnss.t_s.max() - ep) > 0.02


@pytest.mark.slow
def test_drift_is_estimated_and_written() -> None:
    # 5 cm GNSS whose clock runs 300 ppm fast against the IMU and the laser
    sim = simulate_paper_flight(PaperScenario(seed=12, duration_s=300.0, gnss_sigma_pos=(0.05, 0.05, 0.1)))
    fl = sim.flight
    g = fl.gnss.copy()
    g["t"] = _stamps(g["t"].to_numpy(), 0.0, 300.0, float(fl.imu["t"].iloc[0]))
    res = estimate_time_offsets(dataclasses.replace(fl, gnss=g), sim.rig, drift=True, max_iterations=3)
    d = {s: v[0] * 1e6 for s, v in res.drift.items()}
    # the drift of the GNSS relative to the stations is determined: 300 ppm to within 30
    assert abs(d["gnss"] - d["laser1"] - 300.0) < 30.0 and abs(d["gnss"] - d["radar1"] - 300.0) < 30.0, d
    # their common drift against this IMU is not (about 160 ppm): said so, and consistent with its sigma
    assert any(w.startswith("laser1 time drift") and "unobservable" in w for w in res.warnings), res.warnings
    assert abs(d["laser1"]) < 3 * res.drift["laser1"][1] * 1e6
    # written: ppm and the epoch the offsets hold at (mid-flight)
    mid = 0.5 * (fl.imu["t"].iloc[0] + fl.imu["t"].iloc[-1])
    assert res.rig.gnss.time_drift_ppm == pytest.approx(d["gnss"])
    assert res.rig.gnss.time_drift_epoch_s == pytest.approx(mid, abs=1.0)
    assert res.rig.gnss.time_offset_s == res.offset_s["gnss"]
