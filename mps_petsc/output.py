"""What a run leaves in ``output.dir`` (docs/outputs.md): particles.h5 with its XDMF
companion, and run.json.

Snapshots are gathered to rank 0 and written there in particle-id order, so the file
is the same whatever the number of ranks (I/O only: no rank computes with the
gathered set). h5py's MPI build is not needed for this and is not used.
"""

from __future__ import annotations

import json
import os
import resource
import sys

import h5py
import numpy as np

from . import __version__, threads
from .config import dump_case
from .events import phase
from .times import stored_time

SNAPSHOT_FIELDS = ("id", "position", "velocity", "pressure", "pnd", "kind", "free_surface")


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, in MiB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def sort_by_id(comm, fields: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Redistribute particles so rank r holds the r-th contiguous range of ids, sorted.

    Cut ids come from a global histogram of the ids (equal counts per rank, as the slab
    cuts do for positions); one all-to-all moves every field."""
    from .decomposition import pack_rows, send_plan, unpack_rows

    ids = fields["id"]
    if comm.size == 1:
        order = np.argsort(ids, kind="stable")
        return {k: v[order] for k, v in fields.items()}
    lo = comm.min(ids.min() if len(ids) else np.iinfo(np.int64).max)
    hi = comm.max(ids.max() if len(ids) else np.iinfo(np.int64).min)
    edges = np.linspace(lo, hi + 1, 64 * comm.size + 1)
    cum = np.concatenate([[0], np.cumsum(comm.sum(np.histogram(ids, bins=edges)[0].astype(np.int64)))])
    cuts = np.interp(cum[-1] * np.arange(1, comm.size) / comm.size, cum, edges)
    dest = np.searchsorted(cuts, ids, side="right").astype(np.int64)
    order, counts = send_plan(dest, comm.size)
    names = list(fields)
    got = unpack_rows(comm.alltoallv(pack_rows(fields, names, order), counts), fields)
    order = np.argsort(got["id"], kind="stable")
    return {k: v[order] for k, v in got.items()}


def write_json_atomic(path: str, data: dict) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=2, sort_keys=False)
        fh.write("\n")
    os.replace(tmp, path)


class ParticleWriter:
    """Handler: a snapshot every ``output.every`` seconds of simulated time.

    Its state (:meth:`state`: snapshots written, next snapshot time) goes into each
    checkpoint; a restarted run passes it back (:meth:`restore`) and :meth:`start`
    then drops the snapshots written after the checkpoint, so the file continues
    without gaps or duplicate steps."""

    name = "particles"

    def __init__(self, case: dict, petsc_options: str, ranks: int):
        self.case = case
        self.every = case["output"]["every"]
        self.dir = case["output"]["dir"]
        self.path = os.path.join(self.dir, "particles.h5")
        self.xdmf = os.path.join(self.dir, "particles.xdmf")
        # Collective parallel HDF5 where h5py has MPI (Debian's h5py picks its MPI build
        # under mpirun), else gathered to rank 0; the file says which.
        self.collective = ranks > 1 and h5py.get_config().mpi
        self.meta = {"case": dump_case(case), "version": __version__, "ranks": ranks,
                     "petsc_options": petsc_options,
                     "io": "collective parallel HDF5 (mpio)" if self.collective else "gathered to rank 0"}
        self.count = 0
        self.next_time = 0.0
        self.index = []  # (k, time, n) of every snapshot, for the XDMF file (rank 0)
        self.last_time = None
        self.resume = None  # the state stored in the checkpoint of a restart

    def state(self) -> dict:
        return {"count": self.count, "next_time": self.next_time}

    def restore(self, state: dict | None) -> None:
        self.resume = state

    def start(self, sim) -> None:
        if sim.comm.is_root:
            self.index = self._open(sim.step_index)
        self.index = sim.comm.bcast(self.index)
        self.count = (self.index[-1][0] + 1) if self.index else 0
        last_t = self.index[-1][1] if self.index else None
        self.last_time = last_t
        self.next_time = 0.0 if last_t is None else last_t + self.every
        if self.resume is not None:
            self.next_time = self.resume["next_time"]
        if sim.step_index == 0 and self.count == 0:
            self.write(sim)

    def _open(self, step: int) -> list:
        """Rank 0: create the file, or on restart open it and forget the snapshots past
        the restart (a later step, or written after the checkpoint, such as the final
        snapshot of an interrupted run); they will be rewritten. A file that a killed
        run left unreadable is moved aside. Returns the index of what remains."""
        mode = "w" if step == 0 or not os.path.exists(self.path) else "a"
        try:
            f = h5py.File(self.path, mode)
        except OSError as exc:
            aside = self.path + ".damaged"
            os.replace(self.path, aside)
            sys.stderr.write(f"mps_petsc: warning: {self.path} does not open ({exc}); moved to {aside}\n")
            f = h5py.File(self.path, "w")
        keep_below = None if self.resume is None else self.resume["count"]
        with f:
            for k, v in self.meta.items():
                f.attrs[k] = v
            if "snapshots" not in f:
                f.create_group("snapshots")
            snaps = f["snapshots"]
            for k in list(snaps):
                if snaps[k].attrs["step"] > step or (keep_below is not None and int(k) >= keep_below):
                    del snaps[k]
            return sorted((int(k), float(snaps[k].attrs["time"]), len(snaps[k]["id"])) for k in snaps)

    def after_step(self, sim) -> None:
        if sim.time >= self.next_time - 0.5 * sim.dt:
            self.write(sim)

    def finish(self, sim) -> None:
        """The last state is always in the file, whatever ``output.every``."""
        if self.last_time is None or self.last_time < sim.time - 1e-12 * max(1.0, sim.time):
            self.write(sim)

    def gather(self, sim) -> dict | None:
        ps = sim.particles
        data = {name: sim.comm.gather_arrays(ps.owned(name)) for name in SNAPSHOT_FIELDS}
        if not sim.comm.is_root:
            return None
        order = np.argsort(data["id"], kind="stable")
        return {k: v[order] for k, v in data.items()}

    def write(self, sim) -> None:
        with phase("mps:output"):
            if self.collective:
                n = self.write_collective(sim)
            else:
                n = self.write_gathered(sim)
            if sim.comm.is_root:
                self.index.append((self.count, stored_time(sim.time), n))
                self.write_xdmf()
            self.last_time = sim.time  # on every rank: finish() must decide alike everywhere
            self.count += 1
            self.next_time += self.every
            while self.next_time <= sim.time:
                self.next_time += self.every

    def write_gathered(self, sim) -> int:
        """Gather to rank 0, which writes the snapshot alone."""
        data = self.gather(sim)
        if not sim.comm.is_root:
            return 0
        with h5py.File(self.path, "a") as f:
            g = f["snapshots"].create_group(str(self.count))
            g.attrs["time"] = stored_time(sim.time)
            g.attrs["step"] = sim.step_index
            for name, arr in data.items():
                g.create_dataset(name, data=arr)
        return len(data["id"])

    def write_collective(self, sim) -> int:
        """Collective parallel HDF5: the particles are sorted by id across the ranks
        (each rank receives one contiguous id range), and each rank writes its block of
        every dataset at its offset. Group and dataset creation are collective."""
        comm = sim.comm
        block = sort_by_id(comm, {name: sim.particles.owned(name) for name in SNAPSHOT_FIELDS})
        n = len(block["id"])
        offset, total = comm.exscan(n), int(comm.sum(n))
        with h5py.File(self.path, "a", driver="mpio", comm=comm.mpi) as f:
            g = f["snapshots"].create_group(str(self.count))
            g.attrs["time"] = stored_time(sim.time)
            g.attrs["step"] = sim.step_index
            for name, arr in block.items():
                dset = g.create_dataset(name, shape=(total,) + arr.shape[1:], dtype=arr.dtype)
                if n:
                    dset[offset:offset + n] = arr
        return total

    def write_xdmf(self) -> None:
        h5 = os.path.basename(self.path)
        grids = []
        for k, t, n in self.index:
            base = f"{h5}:/snapshots/{k}"
            attrs = "".join(
                f'<Attribute Name="{name}" AttributeType="Scalar" Center="Node">'
                f'<DataItem Dimensions="{n}" NumberType="{nt}" Precision="{pr}" Format="HDF">{base}/{name}</DataItem>'
                f"</Attribute>"
                for name, nt, pr in (("pressure", "Float", 8), ("pnd", "Float", 8), ("id", "Int", 8),
                                     ("kind", "Int", 1), ("free_surface", "UChar", 1)))
            vel = (f'<Attribute Name="velocity" AttributeType="Matrix" Center="Node">'
                   f'<DataItem Dimensions="{n} 2" NumberType="Float" Precision="8" Format="HDF">{base}/velocity</DataItem>'
                   f"</Attribute>")
            grids.append(
                f'<Grid Name="snapshot_{k}" GridType="Uniform"><Time Value="{t!r}"/>'
                f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>'
                f'<Geometry GeometryType="XY"><DataItem Dimensions="{n} 2" NumberType="Float" Precision="8" '
                f'Format="HDF">{base}/position</DataItem></Geometry>{attrs}{vel}</Grid>')
        text = ('<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n<Xdmf Version="2.0"><Domain>'
                '<Grid Name="particles" GridType="Collection" CollectionType="Temporal">\n'
                + "\n".join(grids) + "\n</Grid></Domain></Xdmf>\n")
        tmp = self.xdmf + ".tmp"
        with open(tmp, "w") as fh:
            fh.write(text)
        os.replace(tmp, self.xdmf)


class RunSummary:
    """run.json: written with status "running" at the start, updated at the end."""

    def __init__(self, case: dict, ranks: int, petsc_options: str, clock):
        self.path = os.path.join(case["output"]["dir"], "run.json")
        self.case, self.ranks, self.clock = case, ranks, clock
        self.petsc_options = petsc_options
        self.extra: dict = {}

    def write(self, sim, status: str, reason: str = "") -> None:
        """Collective when ``sim`` is given: rank 0 writes, and no rank returns before the
        file is in place (a rank that exits with a non-zero status makes mpirun kill
        the others, rank 0 included)."""
        n = int(sim.comm.sum(sim.particles.n_own)) if sim is not None else 0
        rss = float(sim.comm.max(peak_rss_mb())) if sim is not None else peak_rss_mb()
        if sim is not None:
            self.extra["load_imbalance"] = sim.slabs.imbalance(sim.particles.n_own)
        if sim is None or sim.comm.is_root:
            self._write(sim, status, reason, n, rss)
        if sim is not None:
            sim.comm.barrier()

    def _write(self, sim, status: str, reason: str, n: int, rss: float) -> None:
        data = {"status": status, "reason": reason,
                "time": stored_time(sim.time) if sim is not None else 0.0,
                "steps": sim.step_index if sim is not None else 0,
                "wall_s": self.clock(), "ranks": self.ranks, "n_particles": n,
                "case": self.case["name"], "version": __version__, "petsc_options": self.petsc_options,
                "peak_rss_mb": rss,
                # threads of the loaded OpenBLAS per rank (module threads; null: none loaded)
                "blas_threads": threads.openblas_threads(),
                # shapes moved onto the lattice of the run's spacing (module snap); [] if none
                "geometry_adjusted": self.case.get("geometry_adjusted", [])}
        if sim is not None:  # PPE blocks with no Dirichlet row pinned (module ppe_blocks), every step counted
            data["pinned_blocks_total"] = sim.pinned_total["blocks"]
            data["steps_with_pinned_blocks"] = sim.pinned_total["steps"]
            # pressure solves that failed once and converged on a retry (ppe.RETRY_OPTIONS)
            data["ppe_retries"] = sim.ppe.retries
        data.update(self.extra)
        write_json_atomic(self.path, data)
