"""One BLAS thread per rank (module ``mps_petsc.threads``), and the user's own count
kept.

The program is run as a subprocess (the environment variable acts only before numpy
loads, so it cannot be tested in this process); run.json's ``blas_threads`` is what the
loaded OpenBLAS reports. Where no OpenBLAS is loaded (another BLAS), the field is null
and the tests are skipped.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np  # noqa: F401  (numpy first, as a script would: limit_loaded's case)
import pytest

from mps_petsc import threads

REPO = Path(__file__).resolve().parents[1]
SHORT = ("cases/dam_break.yaml", "time.end=0.002", "output.every=0.001")


def _run(tmp_path, **env_extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    env.update(env_extra)
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "mps_petsc", *SHORT, f"output.dir={out}"], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads((out / "run.json").read_text())


def _needs_openblas():
    if threads.openblas_threads() is None:
        pytest.skip("no OpenBLAS loaded in this process (another BLAS): nothing to limit")


def test_a_run_uses_one_blas_thread(tmp_path):
    _needs_openblas()
    assert _run(tmp_path)["blas_threads"] == 1


def test_the_users_count_is_kept(tmp_path):
    _needs_openblas()
    # 2 differs from the package's 1; OpenBLAS caps it at the cores it sees, and every
    # machine this runs on has at least 2 (the MPI tests need them).
    assert _run(tmp_path, OPENBLAS_NUM_THREADS="2")["blas_threads"] == min(2, os.cpu_count())


def test_limit_loaded_acts_on_a_blas_loaded_before_the_package():
    _needs_openblas()
    # This process imported numpy before mps_petsc (above), so the variable came too late
    # for the library; limit_loaded sets it in place unless the user chose a count.
    if threads.user_has_chosen() and os.environ.get("OPENBLAS_NUM_THREADS") != "1":
        pytest.skip("the user's environment names a BLAS thread count")
    assert threads.limit_loaded() >= 1
    assert threads.openblas_threads() == 1
