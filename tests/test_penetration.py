"""Where the penetration check (``checks.penetration``, mps_petsc.stability) puts the
solid: between the centre lines of the first and the last particle layer of every wall
and body, so that a fluid particle touching a face is not "inside" and one past the
first layer is.

The case that made it matter: in the dam break a splash droplet (free surface, P = 0,
held off by the collision model alone) lands on the top of the far wall. With the
solid's box running to the wall's top face, 3 of 4 jittered 6 mm runs stopped on
touching it (docs/results/dam_break.md).
"""

import numpy as np
import pytest

from conftest import CASES
from mps_petsc import geometry, kernels
from mps_petsc.config import load_case
from mps_petsc.particles import FLUID
from mps_petsc.stability import _solid_regions


def _inside(boxes, x):
    """The check's own test (kernels.inside_boxes, as Checks.penetration calls it):
    a fluid particle at ``x`` strictly inside any box."""
    points = np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64)
    lo = np.array([b[0] for b in boxes], dtype=np.float64).reshape(-1, 2)
    hi = np.array([b[1] for b in boxes], dtype=np.float64).reshape(-1, 2)
    inside = kernels.inside_boxes(points, np.ones(len(points), bool), lo, hi)
    return inside[0] if np.ndim(x) == 1 else inside


@pytest.mark.parametrize("name", ["dam_break.yaml", "spheric_test6_re100.yaml"])
def test_boxes_end_on_particle_centres(name):
    """Every solid particle lies in the closure of the boxes (none strictly outside by
    more than round-off), and no solid particle centre is strictly inside a box's
    boundary band: each box's edges are particle centre lines. Round-off: positions
    are sums of a few multiples of l0, 1e-9 l0 covers them."""
    case = load_case(CASES / name, [])
    l0 = case["particles"]["spacing"]
    parts = geometry.generate(case, 0, -np.inf, np.inf)
    solid = parts["position"][parts["kind"] != FLUID]
    boxes = _solid_regions(case)
    tol = 1e-9 * l0
    closed = np.any([np.all((solid >= lo - tol) & (solid <= hi + tol), axis=1) for lo, hi, _ in boxes], axis=0)
    assert closed.all(), solid[~closed][:5]
    for lo, hi, _ in boxes:
        for axis in (0, 1):
            for edge in (lo[axis], hi[axis]):
                assert np.isclose(solid[:, axis], edge, rtol=0, atol=tol).any(), (name, lo, hi)


def test_touching_the_open_walls_top_is_not_inside():
    """The dam break's far wall (open top at y = 0.6 m): a fluid particle whose centre is
    on the top face (½ l0 above the top row) or above the row's centre is outside; below
    the top row's centre line, within the wall's thickness, it is inside. So are the
    wall's inner side and the floor at their first layer's centre line."""
    case = load_case(CASES / "dam_break.yaml", [])
    l0 = case["particles"]["spacing"]
    boxes = _solid_regions(case)
    wall = next(s for s in case["geometry"] if s["type"] == "wall_box")
    x_wall = wall["max"][0] + 1.5 * l0  # over the wall's second layer
    top = wall["max"][1]
    assert not _inside(boxes, np.array([x_wall, top]))
    assert not _inside(boxes, np.array([x_wall, top - 0.5 * l0 + 1e-6 * l0]))
    assert _inside(boxes, np.array([x_wall, top - 0.5 * l0 - 1e-3 * l0]))
    y_mid = 0.5 * top
    assert not _inside(boxes, np.array([wall["max"][0] + 0.49 * l0, y_mid]))  # between face and first layer
    assert _inside(boxes, np.array([wall["max"][0] + 0.51 * l0, y_mid]))
    assert not _inside(boxes, np.array([0.5 * wall["max"][0], wall["min"][1] - 0.49 * l0]))
    assert _inside(boxes, np.array([0.5 * wall["max"][0], wall["min"][1] - 0.51 * l0]))


def _drop_onto_gap(solid_distance, steps=2000, dt=5e-4, l0=6e-3, restitution=0.2):
    """One fluid particle with no pressure (a splash droplet) falls from rest at 0.8 l0
    above the middle of a gap of a solid lattice (two columns l0 apart, three rows deep),
    under gravity and the collision model alone; the lowest height its centre reaches
    above the top row's centres, in l0."""
    from mps_petsc.collision import close_pairs, collide
    from mps_petsc.neighbours import Pairs
    from mps_petsc.particles import WALL

    solid = np.array([[cx, -k * l0] for cx in (-l0, 0.0, l0, 2 * l0) for k in range(3)])
    kind = np.r_[FLUID, np.full(len(solid), WALL)]
    x = np.array([0.5 * l0, 0.8 * l0])
    u = np.zeros((1 + len(solid), 2))
    lowest = np.inf
    for _ in range(steps):
        u[0] += dt * np.array([0.0, -9.81])
        dx = solid - x
        r = np.linalg.norm(dx, axis=1)
        near = r < 2.1 * l0
        pairs = Pairs(np.zeros(near.sum(), np.int64), 1 + np.nonzero(near)[0], dx[near], r[near],
                      np.zeros(near.sum()), 1)
        close = close_pairs(pairs, kind, l0, 0.5, solid_distance)
        u[0] += collide(close, u, kind, restitution)[0]
        x = x + dt * u[0]
        lowest = min(lowest, x[1] / l0)
    return lowest


def test_a_droplet_on_a_gap_of_the_wall_is_held_above_it():
    """At 0.5 l0 the gap (l0 wide) is exactly a particle's collision diameter: the
    droplet reaches the row with the pair normals horizontal and falls through the
    lattice. Against solids at 0.7 l0 the normals still have a vertical part when the
    collision starts ((h/r)² = 0.49 with h the height, r the distance; the two pairs
    take 2(1 + e)(h/r)² = 1.18 of the fall speed, more than all of it), and the droplet
    rests above the row. Bound: it must not come within 0.3 l0 of the row's centre line
    (measured lowest point 0.48 l0; where 2(1 + e)(h/r)² = 1, h = 0.43 l0, the impulses
    just cancel a fall, so any rest height is near that, far above 0)."""
    assert _drop_onto_gap(None) < -2.0  # through all three rows
    assert _drop_onto_gap(0.7) > 0.3
