"""Report files replaced in one step, safe with two study processes side by side.

Each study process rewrites the study's report files after every run, and the
documented way to use both cores runs two groups as two processes on one output
folder. A scratch name shared by both (``ensemble_cd.tmp.png``) let one process move
the other's half-written file away, and the second ``os.replace`` then failed with
FileNotFoundError (measured: a Test 6 study died so). The scratch file here is named
by the process id, so each process replaces the target with a whole file of its own;
the last writer's view stands, and ``--report`` rewrites all from the runs on disk.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable


def write_atomically(path: Path, write: Callable[[Path], None]) -> None:
    """Call ``write(scratch)`` and move the scratch file onto ``path`` (os.replace:
    atomic on one file system). The scratch keeps ``path``'s suffix, so writers that
    infer the format from the name (matplotlib's savefig) still do."""
    path = Path(path)
    scratch = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        write(scratch)
        os.replace(scratch, path)
    finally:
        if scratch.exists():
            scratch.unlink()
