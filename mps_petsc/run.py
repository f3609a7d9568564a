"""A whole run: output directory, simulation, handlers, and the exit status.

Handlers, in order: snapshots, diagnostics, the progress line, checkpoints (last, so a
checkpoint holds what the others wrote for its step). A restart hands each stateful
handler its state from the checkpoint before the run starts."""

from __future__ import annotations

import os
import sys

from .checkpoint import Checkpointer
from .diagnostics import DiagnosticsWriter
from .errors import CaseError, CheckpointWriteError, SimulationError, SolverError
from .output import ParticleWriter, RunSummary
from .parallel import abort_on_error
from .simulation import Clock, Simulation
from .stability import Breach

EXIT_OK, EXIT_FAILED, EXIT_INTERRUPTED = 0, 3, 130


def prepare_output_dir(case: dict, case_path: str, comm) -> None:
    """Create ``output.dir`` (rank 0) and check that it is writable; the verdict is
    broadcast so every rank raises the same CaseError."""
    out = case["output"]["dir"]
    error = None
    if comm.is_root:
        try:
            os.makedirs(out, exist_ok=True)
            probe = os.path.join(out, ".write_test")
            with open(probe, "w") as fh:
                fh.write("")
            os.remove(probe)
        except OSError as exc:
            error = f"cannot write there ({exc.strerror})"
    error = comm.bcast(error)
    if error:
        raise CaseError(case_path, "output.dir", f"{out!r}: {error}")


class Progress:
    """Handler: one line on rank 0 every ``diagnostics.progress_seconds`` wall seconds."""

    def __init__(self, case: dict, clock, stream=sys.stdout):
        self.every = case["diagnostics"]["progress_seconds"]
        self.t_end = case["time"]["end"]
        self.outdir = case["output"]["dir"]
        self.clock, self.stream = clock, stream
        self.last_wall = 0.0
        self.last_step = 0

    def start(self, sim) -> None:
        self.last_step = sim.step_index
        self.start_time = sim.time
        self.start_wall = self.last_wall = self.clock()
        n = sim.comm.sum(sim.particles.n_own)  # collective: every rank takes part
        if sim.comm.is_root:
            self.stream.write(f"[mps] {sim.case['name']}: {n} particles on {sim.comm.size} rank(s), "
                              f"solver {sim.ppe.describe()}, t_end = {self.t_end:g} s\n")
            self.stream.flush()

    def finish(self, sim) -> None:
        """One closing line: where the run stopped and where its output is."""
        if sim.comm.is_root:
            self.stream.write(f"[mps] stopped at t = {sim.time:.6g} s after {sim.step_index} steps, wall "
                              f"{self.clock():.1f} s; output in {self.outdir} (run.json, diagnostics.csv, "
                              f"particles.h5; pictures: python -m mps_petsc.post.plot {self.outdir})\n")
            self.stream.flush()

    def after_step(self, sim) -> None:
        if sim.last.ppe_retried and sim.comm.is_root:  # rare, and worth a line (mps_petsc.ppe.RETRY_OPTIONS)
            self.stream.write(f"[mps] step {sim.step_index}: the pressure solve failed once and converged "
                              f"on a retry with another BoomerAMG set-up\n")
            self.stream.flush()
        now = self.clock()
        done = sim.time >= self.t_end * (1 - 1e-12)
        if not sim.comm.is_root or (now - self.last_wall < self.every and not done):
            return
        rate = (sim.step_index - self.last_step) / max(now - self.last_wall, 1e-9)
        frac = (sim.time - self.start_time) / max(self.t_end - self.start_time, 1e-300)
        left = (now - self.start_wall) * (1 - frac) / frac if frac > 0 else float("nan")
        self.stream.write(f"[mps] t = {sim.time:.4f}/{self.t_end:g} s  step {sim.step_index}  "
                          f"dt = {sim.dt:.2e}  {rate:.1f} steps/s  ksp {sim.last.ksp_iterations}  "
                          f"wall {now:.0f} s, ~{left:.0f} s left\n")
        self.stream.flush()
        self.last_wall, self.last_step = now, sim.step_index


def failure_record(exc, sim) -> dict:
    """What failed, by name, for run.json (``failure``): the stability check's
    quantity, or the kind of error."""
    if isinstance(exc, Breach):
        return exc.record()
    quantity = {SolverError: "KSP divergence", CheckpointWriteError: "checkpoint write"}.get(
        type(exc), getattr(exc, "quantity", "blow-up"))
    return {"quantity": quantity, "step": sim.step_index + 1, "time": sim.time + sim.dt, "ids": []}


def run_case(case: dict, comm, petsc_options: str, stop, restart=None) -> int:
    """Run ``case`` to the end, or from the checkpoint ``restart`` (a
    :class:`mps_petsc.checkpoint.Checkpoint`) on; return the exit status."""
    from petsc4py import PETSc

    clock = Clock(restart.wall_s if restart is not None else 0.0)
    summary = RunSummary(case, comm.size, petsc_options, clock)
    if restart is not None:
        summary.extra["restarted_from"] = os.path.abspath(restart.path)
    sim, outputs = None, []
    expected = (SimulationError, SolverError, CheckpointWriteError)
    with abort_on_error(comm, expected=expected):
        try:
            sim = Simulation(case, comm, PETSc.COMM_WORLD, restart=restart)
            summary.write(sim, "running")
            outputs = [ParticleWriter(case, petsc_options, comm.size), DiagnosticsWriter(case, clock)]
            if restart is not None:
                for h in outputs:
                    h.restore(restart.handlers.get(h.name))
            checkpoints = Checkpointer(case, clock, outputs, petsc_options)
            handlers = outputs + [Progress(case, clock), checkpoints]
            status = sim.run(handlers, should_stop=stop)
        except expected as exc:
            if comm.is_root:
                sys.stderr.write(f"mps_petsc: simulation failed: {exc}\n")
            if sim is not None:
                summary.extra["failure"] = failure_record(exc, sim)
                if outputs:
                    summary.extra.update(outputs[1].summary())
                    outputs[1].close()
                    if sim.rewind():  # the state before the failed step, as a last snapshot
                        outputs[0].finish(sim)
                        summary.extra["last_good"] = {"time": sim.time, "step": sim.step_index}
                summary.write(sim, "failed", str(exc))
            return EXIT_FAILED
    summary.extra.update(outputs[1].summary())
    summary.write(sim, status, "" if status == "finished" else "stopped by a signal")
    return EXIT_OK if status == "finished" else EXIT_INTERRUPTED
