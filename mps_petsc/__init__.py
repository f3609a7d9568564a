"""mps_petsc: a parallel, PETSc-backed Moving Particle Semi-implicit solver for 2D
incompressible free-surface flow, after Pérez Gutiérrez (2016).

``mps_petsc.load(OUTDIR)`` reads a run's results (:mod:`mps_petsc.post.results`).
Importing the package imports nothing else (no PETSc, h5py or matplotlib; it sets
``OPENBLAS_NUM_THREADS=1`` unless the user chose a count, :mod:`mps_petsc.threads`): ``load``
is imported on first use."""

__version__ = "0.1.0"

from . import threads as _threads

# One BLAS thread per rank unless the user set a count (module threads: OpenBLAS
# reads it when it loads, so before numpy or petsc4py is imported).
_threads.limit_before_import()


def __getattr__(name):
    # Lazy, so that ``import mps_petsc`` stays free of numpy/h5py for the solver's
    # command line, which must split argv before petsc4py is initialised.
    if name == "load":
        from .post.results import load

        return load
    raise AttributeError(f"module 'mps_petsc' has no attribute {name!r}")
