from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fgnav.errors import FlightFormatError
from fgnav.io.flight import read_flight_csv, write_flight_csv
from fgnav.io.trajectory import read_trajectory, write_trajectory


def _write_imu(folder: Path, n: int = 20) -> pd.DataFrame:
    folder.mkdir(parents=True, exist_ok=True)
    t = np.arange(n) * 0.01
    df = pd.DataFrame({"t": t, "ax": 0.1, "ay": -0.2, "az": 9.8, "wx": 0.0, "wy": 0.01, "wz": -0.02})
    df.to_csv(folder / "imu.csv", index=False)
    return df


def test_round_trip_keeps_extra_columns(tmp_path: Path, short_sim) -> None:  # type: ignore[no-untyped-def]
    write_flight_csv(short_sim.flight, tmp_path / "f")
    back = read_flight_csv(tmp_path / "f")
    for name in ("imu", "gnss", "laser", "radar"):
        a, b = getattr(short_sim.flight, name), getattr(back, name)
        assert list(a.columns) == list(b.columns)
        np.testing.assert_allclose(
            a.select_dtypes("number").to_numpy(), b.select_dtypes("number").to_numpy(), rtol=1e-9, atol=1e-9
        )
    assert (back.laser["station"] == "laser1").all()


def test_write_refuses_to_overwrite(tmp_path: Path, short_sim) -> None:  # type: ignore[no-untyped-def]
    write_flight_csv(short_sim.flight, tmp_path / "f")
    with pytest.raises(FileExistsError):
        write_flight_csv(short_sim.flight, tmp_path / "f")


def test_missing_files_are_optional(tmp_path: Path) -> None:
    _write_imu(tmp_path / "f")
    fl = read_flight_csv(tmp_path / "f")
    assert fl.gnss is None and fl.laser is None and len(fl.imu) == 20


@pytest.mark.parametrize(
    "edit, needle",
    [
        (lambda df: df.drop(columns=["wz"]), "missing column"),
        (lambda df: df.assign(ax=df["ax"].astype(object).where(df.index != 5, "abc")), "row 7 column 'ax'"),
        (lambda df: df.assign(t=df["t"].where(df.index != 8, 0.0)), "row 10"),
        (lambda df: df.assign(ay=df["ay"].where(df.index != 3, np.nan)), "row 5 column 'ay'"),
    ],
)
def test_bad_imu_csv(tmp_path: Path, edit, needle: str) -> None:  # type: ignore[no-untyped-def]
    df = _write_imu(tmp_path / "f")
    src = tmp_path / "f" / "imu.csv"
    edit(df).to_csv(src, index=False)
    before = src.read_bytes()
    with pytest.raises(FlightFormatError) as exc:
        read_flight_csv(tmp_path / "f")
    assert needle in str(exc.value) and "imu.csv" in str(exc.value)
    assert src.read_bytes() == before  # input untouched


def test_bad_gnss_latitude(tmp_path: Path) -> None:
    _write_imu(tmp_path / "f")
    pd.DataFrame({"t": [0.0, 1.0], "lat": [43.0, 143.0], "lon": [125.0, 125.0], "h": [0, 0]}).to_csv(
        tmp_path / "f" / "gnss.csv", index=False
    )
    with pytest.raises(FlightFormatError, match="gnss.csv: row 3"):
        read_flight_csv(tmp_path / "f")


def test_not_a_folder(tmp_path: Path) -> None:
    with pytest.raises(FlightFormatError, match="imu.csv"):
        read_flight_csv(tmp_path)


def test_trajectory_round_trip(tmp_path: Path, short_sim) -> None:  # type: ignore[no-untyped-def]
    tr = short_sim.truth
    p = write_trajectory(tmp_path / "t.csv", tr, tum=True)
    back = read_trajectory(p)
    np.testing.assert_allclose(back.enu_p, tr.enu_p, atol=1e-6)
    np.testing.assert_allclose(back.rpy, tr.rpy, atol=1e-9)
    assert back.origin == pytest.approx(tr.origin)
    assert back.meta["method"] == "truth"
    tum = np.loadtxt(tmp_path / "t.tum")
    assert tum.shape == (len(tr.t_s), 8)


def test_atomic_output_has_normal_permissions(tmp_path: Path) -> None:
    import os

    from fgnav.atomic import atomic_write_text

    p = tmp_path / "x.txt"
    atomic_write_text(p, "a")
    umask = os.umask(0)
    os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~umask
    os.chmod(p, 0o640)
    atomic_write_text(p, "b")
    assert p.stat().st_mode & 0o777 == 0o640 and p.read_text() == "b"


def _write_stream(folder: Path, name: str, t: np.ndarray) -> None:
    if name == "gnss":
        df = pd.DataFrame({"t": t, "lat": 47.0, "lon": 8.0, "h": 500.0})
    else:
        df = pd.DataFrame({"t": t, "station": "laser1", "range": 100.0, "azimuth": 0.5, "elevation": 0.2})
    df.to_csv(folder / f"{name}.csv", index=False)


def test_imu_time_jump_is_an_error(tmp_path: Path) -> None:
    # found by the CLI campaign (seed 61): a first row 1e6 s early went through (increasing time)
    df = _write_imu(tmp_path / "f")
    df.loc[0, "t"] = -1e6
    df.to_csv(tmp_path / "f" / "imu.csv", index=False)
    with pytest.raises(FlightFormatError, match=r"imu\.csv: row 3: time 0\.01 is 1e\+06 s after the previous row"):
        read_flight_csv(tmp_path / "f")


@pytest.mark.parametrize("name", ["gnss", "laser"])
@pytest.mark.parametrize("where", ["first", "last"])
def test_aiding_rows_outside_the_imu_span_are_dropped(tmp_path: Path, name: str, where: str) -> None:
    _write_imu(tmp_path / "f", n=2000)  # 0 .. 19.99 s; the margin is 1 s
    t = np.arange(1.0, 19.0, 1.0)
    t[0 if where == "first" else -1] += -1e6 if where == "first" else 1e6
    _write_stream(tmp_path / "f", name, t)
    fl = read_flight_csv(tmp_path / "f")
    kept = getattr(fl, name)["t"].to_numpy()
    assert len(kept) == len(t) - 1 and kept.min() >= 0.0 and kept.max() < 20.0
    (w,) = [w for w in fl.meta["warnings"] if "outside the IMU's time span" in w]
    row = 2 if where == "first" else len(t) + 1
    assert f"{name}.csv: 1 row(s)" in w and f"first: row {row}," in w
    # just inside the margin is kept
    t2 = np.arange(1.0, 19.0, 1.0)
    t2[-1] = 20.9
    _write_stream(tmp_path / "f", name, t2)
    assert len(getattr(read_flight_csv(tmp_path / "f"), name)) == len(t2)
