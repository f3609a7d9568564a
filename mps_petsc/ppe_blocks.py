"""Blocks of the PPE with no Dirichlet row, found across ranks and pinned (issue 19, part 2).

The PPE matrix −L (module ppe) couples particle i to every pressure-carrying j within
r_e, and every row of the MPS Laplacian sums to zero: Σ_j a_ij (P_j − P_i). A
connected component of the matrix's graph (a splash, a pair of particles pushed into
the dummy layers, a droplet whose pnd passes β n0) that holds no Dirichlet row is
therefore a singular block of its own: the constant on that block is a null vector,
and CG either stalls or returns whatever constant the round-off gives. The
free-surface test does not see such a group when its members are close to each other
or to dummies; ``scheme.free_surface.min_neighbours`` made them surface, which
changes the physics of every sparse neighbourhood. Here they are found instead, and
each is made well posed by one pinned row.

Components, across ranks (label propagation over the halo): each rank labels the
connected components of its local graph (owned and ghost PPE particles, the pairs
of the PPE; a compiled union-find, ``kernels.components``). Every particle carries a
label, the smallest global id of its block found so far, and a flag, whether its
block holds a Dirichlet row. A local component gives all its members the smallest
label and the "or" of the flags of its members, owned and ghost; the ghosts are then
refreshed from their owners (:meth:`Halo.refresh`) and the pass repeats until no
rank changes (a collective "any"). Labels only fall and flags only rise, so it ends;
it takes one pass more than the number of rank cuts a block's shortest paths cross.
Pair lists are symmetric across ranks (the halo is wider than r_e), so information
crosses each cut both ways.

Pinning: the member whose id equals its block's label (the smallest id, owned by
exactly one rank) becomes a Dirichlet row, P = 0, eliminated from its neighbours'
columns like any other (module ppe); the block's other rows are its own equations,
unchanged. The block's pressure level is undetermined by the PPE (only its
differences are), and the original, CMPS and GC gradients read differences only;
the Tanaka–Masunaga gradient and the clamp of negative pressures do read the level.
The level chosen: after the solve every pinned block is shifted by one constant so
that its mean pressure equals the mean of its members' pressures before the solve
(the previous step's), so a group that breaks away keeps the pressure level it had
(:meth:`Pins.level`). That is the same as pinning the row at the value that gives
the block that mean: adding a constant to a block satisfies all its rows but the
pinned one, whose equation is the one dropped.

Cost, measured on one rank on a 400 × 250 lattice (1e5 particles, 1.2e6 pairs):
45 ms with scipy's csgraph and ``np.minimum.at`` and two label passes, against 170 ms
for the pair list itself; the compiled union-find and spread, and one pass where there
are no ghosts, replace that (figures in docs/results/performance.md); one halo refresh
per pass on several ranks.

Left alone: a closed domain with no Dirichlet row anywhere and one block (the
periodic channel): the solver attaches the constant null space and returns zero mean
(module ppe), as before. A single particle with no PPE neighbour is already made
Dirichlet by the step (row sum 0), and is not counted here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .neighbours import Pairs

LABEL_FIELD, REACH_FIELD = "block_label", "block_reach"


@dataclass
class Pins:
    """Result of :func:`find_and_pin` on this rank."""

    pinned: np.ndarray  # per owned particle: this rank's pinned rows (new Dirichlet rows)
    member: np.ndarray  # per owned particle: in a block with no Dirichlet row (pinned blocks)
    label: np.ndarray  # per owned particle: smallest id of its block (-1: not a PPE particle)
    n_pinned: int  # blocks pinned over all ranks
    n_blocks: int  # blocks of the PPE over all ranks
    iterations: int  # label-propagation passes

    def level(self, comm, p_new: np.ndarray, p_old: np.ndarray) -> np.ndarray:
        """``p_new`` (owned) with each pinned block shifted so that its mean equals the
        mean of ``p_old`` over the same members (over all ranks). Collective."""
        if self.n_pinned == 0:
            return p_new
        lab = self.label[self.member]
        keys, inv = np.unique(lab, return_inverse=True)
        d = np.bincount(inv, weights=p_old[self.member] - p_new[self.member], minlength=len(keys))
        c = np.bincount(inv, minlength=len(keys)).astype(np.float64)
        everyone = comm.allgather((keys, d, c))
        all_keys = np.concatenate([e[0] for e in everyone])
        all_d = np.concatenate([e[1] for e in everyone])
        all_c = np.concatenate([e[2] for e in everyone])
        ukeys, uinv = np.unique(all_keys, return_inverse=True)
        shift = np.bincount(uinv, weights=all_d) / np.bincount(uinv, weights=all_c)
        out = p_new.copy()
        out[self.member] += shift[np.searchsorted(ukeys, lab)]
        return out


def find_and_pin(pairs: Pairs, unknown: np.ndarray, dirichlet: np.ndarray, ids: np.ndarray,
                 comm, halo=None, ps=None) -> Pins:
    """Find the blocks of the PPE graph with no Dirichlet row and choose their pins.

    ``pairs``: the PPE pairs (i owned, j owned or ghost; only i, j are read);
    ``unknown``, ``dirichlet``, ``ids``: per local particle (owned + ghost; the
    ghosts' ``dirichlet`` refreshed); ``halo`` and ``ps``: the step's halo and
    particle set, through which the labels travel (``None`` on one rank without
    periodic images: no ghost). The caller adds ``pins.pinned`` to its Dirichlet
    rows (and refreshes them) when ``n_pinned`` > 0. Collective.
    """
    n_own = pairs.n_own
    n = len(unknown)
    # The local graph's components, once (the pairs do not change between passes).
    comp, _n_comp = kernels.components(np.asarray(pairs.i), np.asarray(pairs.j), unknown, n)
    big = np.int64(2**53)  # above every id; exact through the halo's float64 rows
    label = np.where(unknown, ids, big).astype(np.int64)
    reach = (dirichlet & unknown).astype(np.int8)
    iterations = 0
    while True:
        iterations += 1
        comp_label, comp_reach = kernels.spread_min_max(comp, _n_comp, label, reach, big)
        new_label, new_reach = comp_label[:n_own], comp_reach[:n_own]
        changed = not (np.array_equal(new_label, label[:n_own]) and np.array_equal(new_reach, reach[:n_own]))
        label[:n_own], reach[:n_own] = new_label, new_reach
        if halo is None or ps is None or (comm.size == 1 and n == n_own):
            # No ghosts (one rank, no periodic image): the local components are the
            # whole blocks, so one pass is final; a second would only confirm it.
            break
        # Ghosts changed locally too (their component's values) but are owned elsewhere:
        # refresh them from their owners; a change there shows in the owner's `changed`.
        ps[LABEL_FIELD], ps[REACH_FIELD] = label[:n_own].copy(), reach[:n_own].copy()
        halo.refresh(ps, [LABEL_FIELD, REACH_FIELD])  # collective: every rank, ghosts or none
        label[n_own:], reach[n_own:] = ps[LABEL_FIELD][n_own:], ps[REACH_FIELD][n_own:]
        if not comm.any(changed):
            break
    own_unknown = unknown[:n_own]
    lab_own = np.where(own_unknown, label[:n_own], -1)
    head = own_unknown & (lab_own == ids[:n_own])  # one per block, on its owner
    free = own_unknown & (reach[:n_own] == 0)
    n_blocks = int(comm.sum(int(head.sum())))
    n_free = int(comm.sum(int((head & free).sum())))
    n_dirichlet = int(comm.sum(int((dirichlet[:n_own] & own_unknown).sum())))
    if n_dirichlet == 0 and n_blocks == 1:
        free = np.zeros(n_own, bool)  # one closed block: the solver's null space (module ppe)
        n_free = 0
    if ps is not None:
        for name in (LABEL_FIELD, REACH_FIELD):
            ps.fields.pop(name, None)
    return Pins(pinned=head & free, member=free, label=lab_own, n_pinned=n_free, n_blocks=n_blocks,
                iterations=iterations)


def pin_rows(ps, pairs: Pairs, carries_p: np.ndarray, comm, halo) -> Pins:
    """The step's call (module timestep, after the Dirichlet rows are refreshed): find
    the blocks with no Dirichlet row among the pressure-carrying particles and add their
    pins to ``ps["dirichlet"]`` (owned; the caller refreshes the ghosts when
    ``n_pinned`` > 0)."""
    pins = find_and_pin(pairs, carries_p, ps["dirichlet"], ps["id"], comm, halo=halo, ps=ps)
    if pins.n_pinned:
        ps["dirichlet"][: pairs.n_own] |= pins.pinned
    return pins
