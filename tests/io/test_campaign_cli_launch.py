# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The campaign's CLI cases forked from a warm parent give what ``python -m fgnav`` gives (issue 16).

``benchmarks/robustness.py --cli-launch fork`` runs the CLI's 1000/300 cases per reader in
children forked from a process that imported the CLI; these tests hold it to the interpreter it
stands in for: the same outcome, message and noise on the same cases, a hang killed at the
limit, and an exception inside the forked CLI printed and counted as a traceback.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from fgnav.testing import campaign

READERS = ("csv contract", "rig yaml", "px4 ulog", "dataflash", "rtklib .pos", "mcap")


def _norm(detail: str) -> str:
    """The message without the run's temporary folder (each run makes its own)."""
    return re.sub(r"/\S*?fgnav-cli-campaign-[^/]+/case\d+-[^/\s:]+", "<case>", detail)


@pytest.mark.timeout(300)
def test_forked_cli_cases_match_python_m_fgnav() -> None:
    cases = [c for name in READERS for c in campaign.make_cases(name, 3, seed=61)]
    by_exec = campaign.run_cli_cases(cases, workers=2, launch="exec")
    by_fork = campaign.run_cli_cases(cases, workers=2, launch="fork")
    assert [r.case for r in by_exec] == [r.case for r in by_fork]
    outcomes = {r.outcome for r in by_exec}
    # the sample holds refused and read cases, so both paths of the classification are compared
    assert "error" in outcomes and outcomes & {"accepted", "warned"}, outcomes
    for a, b in zip(by_exec, by_fork, strict=True):
        assert (a.outcome, _norm(a.detail), a.noisy) == (b.outcome, _norm(b.detail), b.noisy), a.case
    # (its speed, 0.14 against 1 s a case, is benchmarks/robustness.py's to show, not a timed test's)


def test_forked_cli_case_over_the_limit_is_a_hang() -> None:
    cases = campaign.make_cases("csv contract", 2, seed=61)
    res = campaign.run_cli_cases(cases, workers=1, launch="fork", time_limit_s=0.0)
    assert [r.outcome for r in res] == ["hang", "hang"]
    assert all(r.detail == "over 0 s" for r in res)


def test_exception_inside_the_forked_cli_is_a_traceback(tmp_path: Path) -> None:
    # a non-string argument makes the CLI's own argument handling raise: uncaught, as a new
    # interpreter would print it, and the campaign must count it as a traceback
    out, err = tmp_path / "out", tmp_path / "err"
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        campaign._cli_child([object()], out, err)  # type: ignore[list-item]
    _, status = os.waitpid(pid, 0)
    code = os.waitstatus_to_exitcode(status)
    assert code == 1
    stderr = err.read_text()
    assert "Traceback (most recent call last)" in stderr and "TypeError" in stderr
    case = campaign.make_cases("csv contract", 1, seed=61)[0]
    expect = campaign.Expect.ANY
    r = campaign._classify_cli(case, tmp_path, expect, None, (code, out.read_text(), stderr), 20.0, 0.1)
    assert r.outcome == "traceback" and "TypeError" in r.detail


def test_unknown_launch_is_refused() -> None:
    with pytest.raises(ValueError, match="launch must be"):
        campaign.run_cli_cases([], launch="spawn")
