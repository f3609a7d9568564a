"""The compiled neighbour search against a brute-force one (mps_petsc.kernels).

Every pair the MPS operators sum over comes from ``candidate_pairs`` (linked cells)
and ``pairs_within`` (the r < r_e cut with the weight). Both are branch-free loops
whose buffers are written one slot ahead of what they keep, so a wrong bound or a
kept/dropped mix-up would show here first: on a disordered cloud, with ghosts
(rows only for the first n_own particles) and with a few far-flung particles that
make the cell side grow, the pairs must be exactly the brute-force set, rows in
ascending j, with the same geometry.
"""

import numpy as np
import pytest

from mps_petsc import kernels
from mps_petsc.neighbours import PairList


def brute_force(position, n_own, cutoff):
    """(i, j) with i < n_own, j != i and |x_j − x_i| < cutoff, grouped by i, j ascending."""
    d = position[None, :, :] - position[:n_own, None, :]
    d2 = (d**2).sum(axis=2)
    d2[np.arange(n_own), np.arange(n_own)] = np.inf
    i, j = np.nonzero(d2 < cutoff**2)  # row-major: grouped by i, j ascending
    return i, j


def clouds():
    rng = np.random.default_rng(7)
    l0 = 0.01
    # a jittered lattice whose particles are stored in random order (a developed flow)
    g = np.stack(np.meshgrid(np.arange(40), np.arange(30), indexing="ij"), -1).reshape(-1, 2) * l0
    jittered = g + rng.uniform(-0.3, 0.3, g.shape) * l0
    yield "shuffled lattice", jittered[rng.permutation(len(jittered))], l0
    # the same in lattice order (the branch-predictable case)
    yield "ordered lattice", g.astype(float), l0
    # a few particles far away: the cell side doubles (kernels._cells)
    far = np.array([[50.0, 0.0], [0.0, -30.0], [50.0 + 0.5 * l0, 0.0]])
    yield "far-flung", np.concatenate([jittered, far]), l0


@pytest.mark.parametrize("name, position, l0", list(clouds()), ids=lambda v: v if isinstance(v, str) else "")
@pytest.mark.parametrize("own_fraction", [1.0, 0.7])  # 0.7: the rest are ghosts, no rows
def test_pairs_are_the_brute_force_set(name, position, l0, own_fraction):
    position = np.ascontiguousarray(position, dtype=np.float64)
    n_own = int(own_fraction * len(position))
    re, skin = 2.1 * l0, 0.3 * l0
    candidates = PairList(position, n_own, re + skin)
    ci, cj = brute_force(position, n_own, re + skin)
    np.testing.assert_array_equal(candidates.i, ci)
    np.testing.assert_array_equal(candidates.j, cj)

    pairs = candidates.at(position, re)
    i, j = brute_force(position, n_own, re)
    np.testing.assert_array_equal(pairs.i, i)
    np.testing.assert_array_equal(pairs.j, j)
    # The same arithmetic per pair (x_j − x_i, its length, r_e/r − 1): equal to the bit.
    dx = position[j] - position[i]
    r = np.sqrt(dx[:, 0] * dx[:, 0] + dx[:, 1] * dx[:, 1])
    np.testing.assert_array_equal(pairs.dx, dx)
    np.testing.assert_array_equal(pairs.r, r)
    np.testing.assert_array_equal(pairs.w, re / r - 1.0)


def test_far_flung_particles_widen_the_cells():
    """The far-flung cloud does make candidate_pairs' grid coarser than its half
    cut-off cells (so the scan's reach changes), and the test above covers that path."""
    _, position, l0 = list(clouds())[2]
    cutoff = 2.4 * l0
    h = kernels._cells(np.ascontiguousarray(position), 0.5 * cutoff)[4]
    assert h > 0.5 * cutoff


def test_empty_and_single():
    one = np.zeros((1, 2))
    indptr, j = kernels.candidate_pairs(one, 1, 0.1)
    assert indptr.tolist() == [0, 0] and len(j) == 0
    pi, pj, dx, r, w = kernels.pairs_within(one, indptr, j, 0.1)
    assert len(pi) == len(pj) == len(r) == 0
    two = np.array([[0.0, 0.0], [0.05, 0.0]])
    pairs = PairList(two, 2, 0.1).at(two, 0.06)
    assert pairs.i.tolist() == [0, 1] and pairs.j.tolist() == [1, 0]
