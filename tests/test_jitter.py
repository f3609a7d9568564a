"""particles.jitter: a seeded perturbation of the fluid's start positions that depends
on (seed, id) only, so that an ensemble member is the same run on any rank count."""

import numpy as np
import pytest

from mps_petsc import initial


def test_offsets_are_bounded_and_centred():
    """Uniform in [-a, a]: 2e5 draws lie inside, with mean within 5 standard errors of 0
    (a / sqrt(3 n)) and the variance of a uniform law, a^2 / 3, to 1 %."""
    a, n = 2.5e-3, 100_000
    d = initial.jitter(np.arange(n), seed=3, amplitude=a)
    assert d.shape == (n, 2) and np.all(np.abs(d) <= a)
    assert np.all(np.abs(d.mean(axis=0)) < 5 * a / np.sqrt(3 * n))
    assert np.allclose(d.var(axis=0), a**2 / 3, rtol=0.01)
    assert abs(np.corrcoef(d[:, 0], d[:, 1])[0, 1]) < 5 / np.sqrt(n)  # the two coordinates independent


def test_offset_of_a_particle_is_its_own_whatever_the_order():
    ids = np.arange(1000, 1500)
    d = initial.jitter(ids, seed=7, amplitude=1.0)
    perm = np.random.default_rng(0).permutation(ids.size)
    assert np.array_equal(initial.jitter(ids[perm], seed=7, amplitude=1.0), d[perm])
    assert np.array_equal(initial.jitter(ids[:10], seed=7, amplitude=1.0), d[:10])  # a rank's share


def test_seeds_differ():
    ids = np.arange(200)
    assert not np.allclose(initial.jitter(ids, 1, 1.0), initial.jitter(ids, 2, 1.0))


class _Ps:
    def __init__(self, pos, kind):
        self.fields = {"position": pos.copy(), "velocity": np.zeros_like(pos), "kind": kind,
                       "id": np.arange(len(kind), dtype=np.int64)}
        self.n_own = len(kind)

    def __getitem__(self, k):
        return self.fields[k]

    def owned(self, k):
        return self.fields[k][: self.n_own]


@pytest.mark.parametrize("amplitude", [0.0, 1e-6])
def test_apply_moves_the_fluid_only(amplitude):
    pos = np.arange(40, dtype=float).reshape(20, 2) * 0.01
    kind = np.array([0, 1] * 10)
    ps = _Ps(pos, kind)
    case = {"particles": {"jitter": amplitude, "seed": 1, "spacing": 0.01},
            "initial": {"velocity": "none", "params": {}}}
    initial.apply(case, ps, fluid_kind=0)
    moved = np.abs(ps["position"] - pos).max(axis=1)
    assert np.all(moved[kind == 1] == 0.0)
    if amplitude == 0.0:
        assert np.all(moved == 0.0)
    else:
        assert np.all(moved[kind == 0] > 0) and np.all(moved <= amplitude * 0.01)
