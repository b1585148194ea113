# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Fuzz tests of every reader (issue 16): hypothesis draws a fault or a mutation of a real seed
log, and the reader must answer with a one-line error naming the file, or accept the file with
plausible content (warning about what it dropped); never a traceback, garbage or a silent cut.

The corpus is fixed (``derandomize``) so CI is deterministic; the full campaign (1000 cases per
text reader, 300 per binary format, with a time limit per case) is ``benchmarks/robustness.py``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fgnav.testing import campaign, seeds
from fgnav.testing.mutate import BINARY_KINDS, RIG_KINDS, TEXT_KINDS, Mutation

FAILURES = ("traceback", "hang", "garbage", "truncation", "bad_message")
EXAMPLES = {True: 20, False: 12}  # text readers, binary formats


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("fuzz")
    return {"root": root, "cache": {}, "refs": campaign.references(root / "refs")}


def _cases(reader: str) -> st.SearchStrategy[campaign.Case]:
    spec = campaign.READERS[reader]
    kinds = {"text": TEXT_KINDS, "binary": BINARY_KINDS, "rig": RIG_KINDS}
    frac = st.floats(0.0, 1.0, exclude_max=True, allow_nan=False)

    def mutation(k: int) -> st.SearchStrategy[campaign.Case]:
        m = st.builds(Mutation, st.sampled_from(kinds[spec.targets[k].kind]), frac, frac, st.integers(0, 999))
        return m.map(lambda mu: campaign.Case(reader, 0, target=k, mutation=mu))

    muts = st.integers(0, len(spec.targets) - 1).flatmap(mutation)
    faults = [f for f in spec.faults if f != "none"]
    if not faults:
        return muts
    return st.one_of(muts, st.sampled_from(faults).map(lambda f: campaign.Case(reader, 0, fault=f)))


def _check(world: dict[str, Any], case: campaign.Case) -> None:
    outcome, detail, noisy = campaign._run_one(case, world["root"], world["cache"], world["refs"][case.reader])
    assert outcome not in FAILURES, f"{case}: {outcome}: {detail}"
    assert not noisy, f"{case}: third-party output: {detail}"


def _fuzz(reader: str) -> Any:
    @pytest.mark.timeout(300)
    @settings(
        derandomize=True,
        max_examples=EXAMPLES[campaign.READERS[reader].text],
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )
    @given(case=_cases(reader))
    def test(world: dict[str, Any], case: campaign.Case) -> None:
        _check(world, case)

    test.__name__ = f"test_fuzz_{reader.replace(' ', '_').replace('.', '')}"
    return test


for _name in campaign.READERS:
    globals()[f"test_fuzz_{_name.replace(' ', '_').replace('.', '')}"] = _fuzz(_name)


# ---- faults every reader must report, and what it says -------------------------------------


@pytest.mark.parametrize(
    "reader, fault, needle",
    [
        ("csv contract", "imu_accel_g", "look like g; the contract wants m/s^2"),
        ("csv contract", "imu_gyro_degps", "look like deg/s; the contract wants rad/s"),
        ("csv contract", "gnss_radians", "lat/lon look like radians"),
        ("csv contract", "gnss_time_ms", "is the gnss.csv time in ms (divide by 1000)?"),
        ("csv contract", "imu_time_ms", "is the time in ms"),
        ("csv contract", "gnss_clock_offset", "do the streams share one clock"),
        ("csv contract", "imu_huge", "is beyond any IMU's range"),
        ("csv contract", "gnss_jump", "further from its neighbours than 2000 m/s allows"),
        ("csv contract", "track_angles_deg", "azimuth/elevation look like degrees"),
        ("csv contract", "imu_backward", "is before the previous row's"),
        ("px4 ulog", "imu_accel_g", "--accel-unit g"),
        ("dataflash", "gnss_clock_offset", "do the streams share one clock"),
        ("ros1 bag", "track_angles_deg", "say so with --track /laser/aer:...,deg"),
    ],
)
def test_fault_is_an_error_that_names_the_fix(world: dict[str, Any], reader: str, fault: str, needle: str) -> None:
    outcome, detail, _ = campaign._run_one(campaign.Case(reader, 0, fault=fault), world["root"], world["cache"], None)
    assert outcome == "error" and needle in detail, detail


@pytest.mark.parametrize(
    "reader, fault, needle",
    [
        ("csv contract", "imu_dup_rows", "exact duplicate row(s)"),
        ("csv contract", "gnss_negative_sigma", "the rig's sigma is used there"),
        ("ros2 sqlite3", "imu_dup_rows", "exact duplicate message(s) dropped"),
        ("ros1 bag", "imu_backward", "stamps go backwards"),
        ("px4 ulog", "imu_time_jump", "beyond 1 time jump(s)"),
        ("dataflash", "gnss_jump", "fixes jumping faster than 2000 m/s"),
        ("mcap", "imu_huge", "beyond any IMU's range"),
        ("rtklib .pos", "gnss_absurd_height", "lat/lon/height out of range"),
        ("i2nav text", "imu_nan", "NaN/inf values dropped"),
    ],
)
def test_damage_is_dropped_with_a_warning(world: dict[str, Any], reader: str, fault: str, needle: str) -> None:
    d, _ = campaign.prepare(campaign.Case(reader, 0, fault=fault), world["root"], world["cache"])
    flight = campaign.READERS[reader].read(d)
    assert any(needle in w for w in flight.meta["warnings"]), flight.meta["warnings"]
    assert campaign.flight_problems(flight) == []


def test_radians_without_velocity_to_confirm_them_are_a_warning(world: dict[str, Any]) -> None:
    # NavSatFix has no velocity: radians cannot be told from a flight in the Gulf of Guinea
    d, _ = campaign.prepare(campaign.Case("mcap", 0, fault="gnss_radians"), world["root"], world["cache"])
    flight = campaign.READERS["mcap"].read(d)
    assert any("if they are radians" in w for w in flight.meta["warnings"])


def test_cut_ulog_and_dataflash_need_allow_partial(tmp_path: Path) -> None:
    from fgnav.errors import LogFormatError
    from fgnav.io import ImportOptions, read_log

    data = seeds.seed_data()
    for path in (seeds.write_ulog(data, tmp_path / "a.ulg"), seeds.write_dataflash(data, tmp_path / "a.bin")):
        raw = path.read_bytes()
        full = read_log(path)
        cut = tmp_path / f"cut{path.suffix}"
        cut.write_bytes(raw[: int(len(raw) * 0.6) + 1])
        with pytest.raises(LogFormatError, match=r"cut.*(cut short|ends inside).*--allow-partial"):
            read_log(cut)
        part = read_log(cut, ImportOptions(allow_partial=True))
        assert part.meta["partial"] and 0 < len(part.imu) < len(full.imu)


@pytest.mark.parametrize("into", [1, 2, 3])
def test_dataflash_cut_just_after_a_record_starts_needs_allow_partial(tmp_path: Path, into: int) -> None:
    # a cut leaving only 0xA3 or 0xA3 0x95 of the next record used to be read as complete: the walk
    # of the records stopped 3 bytes before the end and looked no further (campaign seed 61 #50)
    from fgnav.errors import LogFormatError
    from fgnav.io import ImportOptions, read_log

    path = seeds.write_dataflash(seeds.seed_data(), tmp_path / "a.bin")
    raw = path.read_bytes()
    full = read_log(path)
    starts = sorted(seeds.dataflash_record_ends(raw) - {len(raw)})
    kinds = [raw[s + 2] for s in starts]
    last_gps = max(s for s, k in zip(starts, kinds, strict=True) if k == 0x82)
    imu10 = [s for s, k in zip(starts, kinds, strict=True) if k == 0x81][9]
    # a FMT record, an IMU record, the last GPS record, the last record of the file
    for start in (starts[1], imu10, last_gps, starts[-1]):
        cut = tmp_path / f"cut{start}.bin"
        cut.write_bytes(raw[: start + into])
        assert (start + into) % 512, "a block-sized file would be a warning"
        with pytest.raises(
            LogFormatError, match=rf"cut{start}\.bin: the log ends inside a record at byte {start} .*--allow-partial"
        ):
            read_log(cut)
        if start == starts[1]:
            continue  # cut among the FMT records: nothing to keep
        part = read_log(cut, ImportOptions(allow_partial=True))
        assert f"inside a record at byte {start}" in part.meta["partial"]
        assert 0 < len(part.imu) <= len(full.imu)


def test_dataflash_campaign_seed_61_cases(world: dict[str, Any]) -> None:
    # four cuts 1-2 bytes into an IMU record read as complete, and a message with a pandas repr
    cases = campaign.make_cases("dataflash", 300, seed=61)
    for i in (50, 95, 103, 237):
        outcome, detail, _ = campaign._run_one(cases[i], world["root"], world["cache"], world["refs"]["dataflash"])
        assert outcome == "error" and "ends inside a record" in detail and "--allow-partial" in detail, detail
    # a flipped column name of the GPA FMT record was "message IMU/GPS: field Index(['TimeUS'], dtype='str')"
    outcome, detail, _ = campaign._run_one(cases[241], world["root"], world["cache"], world["refs"]["dataflash"])
    assert (outcome, detail) == (
        "error",
        "<case>/log.bin: message GPA: field TimeUS missing (expected the ArduPilot layout)",
    )


def test_ros2_metadata_with_swapped_lines_is_a_damaged_index(world: dict[str, Any]) -> None:
    # campaign seed 97: two lines of metadata.yaml swapped made the GNSS topic's type
    # "sensor_msgs/msg/NavSatFix RIHS01_..." (its fixes silently not read) or a count the string
    # "6 RIHS01_..." (a TypeError in the reader)
    cases = campaign.make_cases("ros2 sqlite3", 300, seed=97)
    ref = world["refs"]["ros2 sqlite3"]
    out = [campaign._run_one(cases[i], world["root"], world["cache"], ref) for i in (20, 287)]
    assert out[0][0] == "error" and "metadata.yaml: topic /fix: 'sensor_msgs/msg/NavSatFix RIHS01_" in out[0][1]
    assert out[0][1].endswith("is not a ROS message type name (damaged index)")
    assert out[1][0] == "error" and "metadata.yaml: topic /fix: message count '6 RIHS01_" in out[1][1]


def _damage_fmt(raw: bytes, name: str, column: str, *, rename: str | None = None, char: str | None = None) -> bytes:
    """The DataFlash log with the FMT record of ``name`` changed: ``column`` renamed, or its type made ``char``."""
    for off in range(0, len(raw), 89):
        if raw[off + 2] != 0x80:
            break
        if raw[off + 5 : off + 9].rstrip(b"\0").decode() == name:
            fmt = raw[off + 9 : off + 25].rstrip(b"\0").decode()
            cols = raw[off + 25 : off + 89].rstrip(b"\0").decode().split(",")
            k = cols.index(column)
            if rename is not None:
                cols[k] = rename
            if char is not None:
                fmt = fmt[:k] + char + fmt[k + 1 :]
            body = fmt.encode().ljust(16, b"\0") + ",".join(cols).encode().ljust(64, b"\0")
            return raw[: off + 9] + body + raw[off + 89 :]
    raise AssertionError(f"no FMT record of {name}")


@pytest.mark.parametrize(
    "name, column, change, needle",
    [
        ("GPA", "TimeUS", {"rename": "TimeUX"}, "message GPA: field TimeUS missing"),
        ("IMU", "AccY", {"rename": "AccQ"}, "message IMU: field AccY missing"),
        ("GPS", "Lat", {"rename": "Lbt"}, "message GPS: field Lat missing"),
        ("IMU", "GyrX", {"char": "n"}, "message IMU: field GyrX not numeric"),  # was a ValueError traceback
        ("GPA", "HAcc", {"char": "n"}, "message GPA: field HAcc not numeric"),  # was a ValueError traceback
    ],
)
def test_dataflash_damaged_fmt_names_the_message_and_field(
    tmp_path: Path, name: str, column: str, change: dict[str, str], needle: str
) -> None:
    from fgnav.errors import LogFormatError
    from fgnav.io import read_log

    path = seeds.write_dataflash(seeds.seed_data(), tmp_path / "a.bin")
    path.write_bytes(_damage_fmt(path.read_bytes(), name, column, **change))
    with pytest.raises(LogFormatError) as exc:
        read_log(path)
    msg = str(exc.value)
    assert msg == f"{path}: {needle} (expected the ArduPilot layout)", msg


def test_random_bytes_as_dataflash_is_one_line_and_quiet(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    import os

    from fgnav.errors import LogFormatError
    from fgnav.io import read_log

    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"\xa3\x95" + os.urandom(200_000))
    with pytest.raises(LogFormatError) as exc:
        read_log(junk)
    out, err = capfd.readouterr()
    assert "\n" not in str(exc.value) and str(junk) in str(exc.value)
    assert len((out + err).splitlines()) < 5  # pymavlink would print thousands of "bad header" lines
