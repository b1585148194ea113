# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Every module of fgnav imports as the first fgnav module of a process.

A circular import shows only for some import orders: a Dask worker's first import of the solvers
went through ``fgnav.ppk.measurements`` and ended in "cannot import name 'Measurements' from
partially initialized module" while the test process, which had imported the package another way,
passed. Each module is imported after every fgnav module was removed from ``sys.modules``
(the third-party libraries stay loaded), in a subprocess of its own.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import fgnav

SCRIPT = r"""
import importlib, pkgutil, sys, traceback
import fgnav
names = sorted(m.name for m in pkgutil.walk_packages(fgnav.__path__, "fgnav.") if not m.name.endswith("__main__"))
bad = []
for name in names:
    for k in [k for k in sys.modules if k == "fgnav" or k.startswith("fgnav.")]:
        del sys.modules[k]
    try:
        importlib.import_module(name)
    except Exception as err:
        bad.append(f"{name}: {type(err).__name__}: {err}")
print(len(names))
print("\n".join(bad))
"""


def test_every_module_imports_first() -> None:
    r = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300, cwd=Path(fgnav.__file__).parents[1]
    )
    assert r.returncode == 0, r.stderr[-2000:]
    count, *bad = r.stdout.strip().splitlines()
    assert int(count) > 100  # the walk found the package
    assert not [b for b in bad if b], "\n".join(bad)
