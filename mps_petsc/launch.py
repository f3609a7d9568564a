"""The one place that builds the ``mpirun`` command line (the study runner, the
validation scripts, the shell scripts and the tests all take it from here).

``mpirun_command(ranks)`` is a list for :mod:`subprocess`; ``python -m mps_petsc.launch
RANKS [--sigkill-timeout S]`` prints the same prefix, shell-quoted, for the shell
scripts::

    eval "mpi=($(.venv/bin/python -m mps_petsc.launch 2))"
    "${mpi[@]}" .venv/bin/python -m mps_petsc cases/dam_break.yaml

Nothing here imports mpi4py (MPI stays in :mod:`mps_petsc.parallel`): a process that
has initialised MPI cannot start an mpirun of its own (a child started with its
environment exits 1 without a word).
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil
import sys

# Debian's mpi4py, h5py-mpi and petsc4py are built against Open MPI; the generic
# ``mpirun`` alternative may point at another MPI, so the Open MPI binary is preferred.
DEBIAN_OPENMPI = "/usr/bin/mpirun.openmpi"


def mpirun_executable() -> str | None:
    """The mpirun to use: Debian's Open MPI binary where it exists, else ``mpirun`` on
    PATH; None when there is none."""
    if os.access(DEBIAN_OPENMPI, os.X_OK):
        return DEBIAN_OPENMPI
    return shutil.which("mpirun")


def mpirun_command(ranks: int, *, sigkill_timeout: float | None = None, quiet: bool = True) -> list[str]:
    """``mpirun -n RANKS`` and the flags this project always runs with.

    - ``--oversubscribe`` and ``--mca mpi_yield_when_idle 1``: more ranks than cores
      is allowed, and a waiting rank gives its core back instead of busy-polling
      (4 ranks on 2 cores, 100 steps: 2 s with it, > 100 s without, measured);
    - ``--bind-to none``: Open MPI 4.1 binds each of up to two ranks to a core, and a
      rank pinned to a core that another process also wants cannot move to the free
      one. Measured on the 2-core machine with one 1-rank run beside a 2-rank one
      (the dam break, 100 steps): 39.2 s bound, 3.7 s unbound; on the idle machine
      no difference beyond the noise (300 steps at 12 mm 2.67 / 2.16 s bound,
      2.32 / 2.31 s unbound; 20 steps at 1e5 4.41 / 4.40 s against 4.26 / 4.00 s).
      Unbound, OpenBLAS sees every core again; mps_petsc.threads keeps it at one
      thread per rank;
    - ``-q`` (``quiet``): no Open MPI banner lines in the run's output;
    - ``--allow-run-as-root`` when the caller is root (containers);
    - ``--mca odls_base_sigkill_timeout S`` when ``sigkill_timeout`` is given: on
      SIGINT/SIGTERM Open MPI 4.1 forwards SIGTERM to the ranks and kills them S
      seconds later (default 1 s), so S must leave the ranks time to write their
      checkpoint (run_scripts/run.sh uses 10). Left out otherwise: with it, a failed
      run keeps mpirun waiting twice as long before it returns (19.8 s against 1.7 s,
      measured).

    Raises ValueError for a rank count below 1 and FileNotFoundError when no mpirun
    is installed."""
    if int(ranks) != ranks or ranks < 1:
        raise ValueError(f"ranks must be a positive integer, got {ranks!r}")
    exe = mpirun_executable()
    if exe is None:
        raise FileNotFoundError("mpirun not found (install openmpi-bin)")
    cmd = [exe, "-n", str(int(ranks))]
    if quiet:
        cmd.append("-q")
    cmd += ["--oversubscribe", "--mca", "mpi_yield_when_idle", "1", "--bind-to", "none"]
    if sigkill_timeout is not None:
        cmd += ["--mca", "odls_base_sigkill_timeout", f"{sigkill_timeout:g}"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    return cmd


def main(argv=None) -> int:
    """Print :func:`mpirun_command` shell-quoted on one line; exit 2 on a bad argument."""
    p = argparse.ArgumentParser(prog="python -m mps_petsc.launch",
                                description="Print the mpirun prefix for RANKS ranks (shell-quoted).")
    p.add_argument("ranks", type=int)
    p.add_argument("--sigkill-timeout", type=float, metavar="S",
                   help="seconds Open MPI waits between SIGTERM and SIGKILL of the ranks")
    args = p.parse_args(argv)
    try:
        print(shlex.join(mpirun_command(args.ranks, sigkill_timeout=args.sigkill_timeout)))
    except (ValueError, FileNotFoundError) as exc:
        print(f"mps_petsc.launch: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
