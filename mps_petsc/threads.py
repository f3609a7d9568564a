"""One thread per rank for the BLAS that PETSc and numpy call.

Debian's PETSc and numpy link OpenBLAS built with pthreads, which by default starts
one thread per core it may run on for large vector operations. This
solver runs one MPI rank per core, so a rank's BLAS threads compete with the other
ranks (and with any other run on the machine) and a dot product waits for a thread
that is not scheduled. Measured here (1e5-particle dam break, 20 steps, 1 rank, with
two other 1-rank runs on the 2 cores): PETSc's VecTDot took 2.2 ms a call with the
default threads and 0.04 ms with one; KSPSolve 4.06 → 2.73 s. One rank per core
wants one BLAS thread per rank.

A user's own setting wins: nothing changes where ``OPENBLAS_NUM_THREADS`` (or
``OMP_NUM_THREADS``, which OpenBLAS also reads) is set in the environment.
"""

from __future__ import annotations

import ctypes
import os

_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")


def user_has_chosen() -> bool:
    """Whether the environment names a BLAS thread count."""
    return any(os.environ.get(v) for v in _VARIABLES)


def limit_before_import() -> None:
    """Set ``OPENBLAS_NUM_THREADS=1`` unless the user set a count. OpenBLAS reads it
    when it is loaded, so this acts only before numpy or petsc4py is imported (the
    package's ``__init__`` calls it); :func:`limit_loaded` covers the other case."""
    if not user_has_chosen():
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def _loaded(symbol: str):
    """``symbol`` of every loaded library that exports it (OpenBLAS's own calls; the
    libraries are read from /proc/self/maps, so on another OS there are none and the
    environment variable is all there is)."""
    try:
        with open("/proc/self/maps") as maps:
            paths = sorted({line.split()[-1] for line in maps if "blas" in line.lower() and "/" in line})
    except OSError:
        return
    for path in paths:
        try:
            yield getattr(ctypes.CDLL(path), symbol)
        except (OSError, AttributeError):
            continue


def limit_loaded() -> int:
    """Set every loaded OpenBLAS to one thread (``openblas_set_num_threads``), for a
    process that imported numpy before this package (tests, scripts). Returns how
    many libraries were set; 0 where the user chose a count or none is loaded."""
    if os.environ.get("OPENBLAS_NUM_THREADS") != "1" and user_has_chosen():
        return 0
    done = 0
    for setter in _loaded("openblas_set_num_threads"):
        setter.argtypes, setter.restype = [ctypes.c_int], None
        setter(1)
        done += 1
    return done


def openblas_threads() -> int | None:
    """The thread count of the loaded OpenBLAS (None where there is none)."""
    for getter in _loaded("openblas_get_num_threads"):
        getter.restype = ctypes.c_int
        return int(getter())
    return None
