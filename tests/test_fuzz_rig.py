# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The rig loader and the strict YAML reader under documents of every wrong shape (issue 16)."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from fgnav._yaml import YamlProblem, load_yaml
from fgnav.errors import RigError
from fgnav.rig import load_rig, rig_from_dict, rig_template
from fgnav.testing.campaign import rig_problems
from fgnav.testing.mutate import _leaves, _set, _wrong_types

TEMPLATE = yaml.safe_load(rig_template())
FIXED = settings(derandomize=True, database=None, deadline=None, max_examples=60)

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
values = st.recursive(
    scalars,
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=6), kids, max_size=4),
    max_leaves=12,
)


def _paths() -> list[tuple[Any, ...]]:
    return [p for p, _ in _leaves(TEMPLATE)]


@FIXED
@given(path=st.sampled_from(_paths()), value=values)
def test_any_value_anywhere_is_a_clean_error_or_a_plausible_rig(path: tuple[Any, ...], value: Any) -> None:
    doc = copy.deepcopy(TEMPLATE)
    _set(doc, path, value)
    try:
        rig = rig_from_dict(doc, source="fuzz.yaml")
    except RigError as err:
        msg = str(err)
        assert msg.startswith("fuzz.yaml") and "\n" not in msg and "np." not in msg and len(msg) < 400
        return
    assert rig_problems(rig) == [], (path, value)


@pytest.mark.parametrize("path", _paths(), ids=lambda p: ".".join(map(str, p)))
def test_every_key_refuses_wrong_types_naming_the_key(path: tuple[Any, ...]) -> None:
    key = str(path[-1])
    value = TEMPLATE
    for p in path:
        value = value[p]
    for wrong, expect in _wrong_types(key, value):
        if expect.value != "detect":
            continue
        doc = copy.deepcopy(TEMPLATE)
        _set(doc, path, wrong)
        with pytest.raises(RigError) as exc:
            rig_from_dict(doc, source="r.yaml")
        named = [str(p) for p in path if isinstance(p, str)]
        assert named[-1] in str(exc.value) or (len(named) > 1 and named[-2] in str(exc.value)), (path, wrong, exc.value)


@FIXED
@given(text=st.text(max_size=300))
def test_load_yaml_refuses_cleanly_or_parses(text: str) -> None:
    try:
        load_yaml(text.encode("utf-8", "surrogatepass"))
    except YamlProblem as err:
        assert "\n" not in str(err)


@FIXED
@given(data=st.binary(max_size=300))
def test_load_rig_of_random_bytes(tmp_path_factory: pytest.TempPathFactory, data: bytes) -> None:
    p = tmp_path_factory.mktemp("r") / "rig.yaml"
    p.write_bytes(data)
    try:
        rig = load_rig(p)
    except RigError as err:
        assert str(err).startswith(str(p)) and "\n" not in str(err)
        return
    assert rig_problems(rig) == []


@pytest.mark.parametrize(
    "text, needle",
    [
        ("a: 1\na: 2\n", "key 'a' repeated"),
        ("? [1, 2]\n: 3\n", "a key must be a plain name"),
        ("a: &x [*x]\n", "refers to itself"),
        (
            "a0: &a0 [1,1,1,1,1,1,1,1,1,1]\n"
            + "".join(f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 10)}]\n" for k in range(1, 8)),
            "alias bomb",
        ),
        ("a: " + "[" * 100_000 + "1" + "]" * 100_000, "nested more than"),
        ("a:\n" + "".join(" " * (2 * i + 2) + "b:\n" for i in range(200)) + " " * 402 + "1\n", "nested"),
    ],
)
def test_load_yaml_refusals(text: str, needle: str) -> None:
    # the flow-nesting case segfaulted libyaml before the pre-scan; the alias bomb hung
    with pytest.raises(YamlProblem, match=needle):
        load_yaml(text.encode(), max_bytes=1 << 22)


def test_load_yaml_size_and_encoding() -> None:
    assert load_yaml("\ufeffa: 1".encode()) == {"a": 1}
    with pytest.raises(YamlProblem, match="not UTF-8"):
        load_yaml("a: 1".encode("utf-16"))
    with pytest.raises(YamlProblem, match="at most 100 are accepted"):
        load_yaml(b"a: 1\n" * 50, max_bytes=100)


@pytest.mark.parametrize(
    "change, needle",
    [
        (lambda d: d["imu"].update(earth_rotation="false"), "expected true or false"),
        (lambda d: d.update(schema_version=True), "schema_version True is not supported"),
        (lambda d: d["gnss"].update(lever_arm_m=[0, 0, 1e300]), "outside the plausible range"),
        (lambda d: d["imu"].update(gyroscope_noise_density=10**400), "integer of 401 digits"),
        (lambda d: d["imu"].update(body_R_imu="abc", mounting_rpy_deg=None), "expected a 3x3 rotation matrix"),
        (lambda d: d["origin"].update(lon_deg=500.0), "outside the plausible range"),
        (lambda d: d.update({1: 2}), "unknown key(s) ['1']"),
        # the calibration sigmas had no limit (campaign seed 16: 1e300 accepted, 3 cases)
        (lambda d: d["imu"]["gyroscope"].update(scale_sigma=[2e-4, 1e300, 2e-4]), "gyroscope.scale_sigma: 1e"),
        (lambda d: d["imu"]["accelerometer"].update(misalignment_sigma=[0.6, 0, 0]), "misalignment_sigma: 0.6 is"),
        (lambda d: d["stations"][0]["range"].update(bias_sigma_m=1e300), "range.bias_sigma_m: 1e"),
        (lambda d: d["stations"][0]["azimuth"].update(bias_sigma_deg=400.0), "azimuth.bias_sigma_deg: 400.0 is"),
    ],
)
def test_rig_values_that_used_to_pass_or_crash(tmp_path: Path, change: Any, needle: str) -> None:
    d = copy.deepcopy(TEMPLATE)
    change(d)
    if d["imu"].get("mounting_rpy_deg", 0) is None:
        del d["imu"]["mounting_rpy_deg"]
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(RigError, match=needle.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")) as exc:
        load_rig(p)
    assert str(p) in str(exc.value) and "\n" not in str(exc.value)


def test_every_template_value_is_inside_the_documented_limits() -> None:
    rig = rig_from_dict(TEMPLATE)
    assert rig_problems(rig) == []
    assert np.isfinite(rig.imu.accelerometer_noise_density)
