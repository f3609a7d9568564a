"""What leads a dam-break front: the fluid's connected body, and the pieces ahead of it,
at each snapshot of a run in the reference's window (a diagnosis script,
docs/results/dam_break_band.md, "What leads the finest fronts").

    python run_scripts/dam_break_tip.py RUN_DIR L0 [RUN_DIR L0 ...]

The run's front (diagnostics.FrontPosition) is the furthest fluid particle with at least
two fluid neighbours within r_e, + l0/2. Here, from each snapshot's positions (not the
step's r*, so approximate): the same rule at r_e = 3.1 l0 (``rule``); the same rule over
the fluid less than max(l0, 2.25 mm) above the floor (``floor row``: the reference's front is
read along its first cell row, 2.25 mm high, and a particle code's first row sits l0/2 up); the
first row's mean x-velocity within 40 l0 of the furthest particle against that of the fluid 3–8 l0
up there (``u row 1, rows 3–8``); the body, the largest
set of fluid particles joined by links shorter than 1.5 l0 (the lattice's diagonal is
1.41 l0), its furthest particle + l0/2 (``body``); and the pieces ahead of the body: how many
particles, the largest piece, their heights above the floor (l0) and mean x-velocity. Beside
them the reference's fronts at that time (interFoam, α = 0.5 and 0.1, interpolated), all as
Z = x/a. A rule front ahead of the body by more than the band's width is set by fragments.
"""
from __future__ import annotations

import os
import sys

import numpy as np
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

sys.path.insert(0, os.getcwd())

from mps_petsc.particles import FLUID  # noqa: E402
from mps_petsc.post.results import load  # noqa: E402

from dam_break_band import A, G, REFERENCE, WINDOW  # noqa: E402  (the band table's column, reference, window)

CELL = 0.00225  # m: the reference's cell, a/96 (its front is read along the first cell row)
T_END = WINDOW[1]  # the window's end in T = t sqrt(2g/a) (issue 16), t = 0.315 s
LINK, RATIO = 1.5, 3.1  # in l0: the body's link length; the least-squares preset's r_e


def tip(path: str, l0: float, ref) -> None:
    run = load(path)
    start = run.snapshot(0, ["kind", "position"])  # the fluid's lowest row starts l0/2 above the floor
    floor = start["position"][start["kind"] == FLUID][:, 1].min() - 0.5 * l0
    print(f"{path} (l0 = {l0 * 1e3:g} mm)")
    print("| t (s) | T | rule | floor row | body | ref α=0.5, 0.1 | u row 1, rows 3–8 (m/s) | ahead of body | largest piece | heights (l0) | u (m/s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for k, t in enumerate(run.times):
        if k == 0 or t * np.sqrt(2 * G / A) > T_END + 0.3:
            continue
        s = run.snapshot(k, ["kind", "position", "velocity"])
        fluid = s["kind"] == FLUID
        x, u = s["position"][fluid], s["velocity"][fluid]
        tree = cKDTree(x)
        counts = np.array([len(v) - 1 for v in tree.query_ball_point(x, RATIO * l0)])
        rule = (x[counts >= 2, 0].max() + 0.5 * l0) / A
        height = (x[:, 1] - floor) / l0
        low = (counts >= 2) & (height < max(1.0, CELL / l0))
        floor_row = (x[low, 0].max() + 0.5 * l0) / A if low.any() else float("nan")
        near = x[:, 0] > x[:, 0].max() - 40 * l0
        row1, rows38 = near & (height < 1), near & (height >= 3) & (height < 8)
        mean_u = lambda m: f"{u[m, 0].mean():.2f}" if m.any() else "–"  # noqa: E731
        links = tree.sparse_distance_matrix(tree, LINK * l0, output_type="coo_matrix")
        _, label = connected_components(links, directed=False)
        sizes = np.bincount(label)
        body_x = x[label == np.argmax(sizes), 0].max()
        ahead = x[:, 0] > body_x
        T = t * np.sqrt(2 * G / A)
        z5, z1 = np.interp(t, ref["t_s"], ref["Z"]), np.interp(t, ref["t_s"], ref["Z_alpha01"])
        cells = ["–", "–", "–"]
        if ahead.any():
            pieces = np.bincount(label[ahead])
            h = (x[ahead, 1] - floor) / l0
            cells = [f"{pieces.max()}", f"{h.min():.1f}–{h.max():.1f} (median {np.median(h):.1f})",
                     f"{u[ahead, 0].mean():.2f}"]
        print(f"| {t:.3f} | {T:.2f} | {rule:.4f} | {floor_row:.4f} | {(body_x + 0.5 * l0) / A:.4f} | {z5:.4f}, {z1:.4f} | "
              f"{mean_u(row1)}, {mean_u(rows38)} | "
              f"{int(ahead.sum())} | " + " | ".join(cells) + " |")


def main(args) -> None:
    if len(args) < 2 or len(args) % 2:
        sys.exit("usage: python run_scripts/dam_break_tip.py RUN_DIR L0 [RUN_DIR L0 ...]")
    ref = np.genfromtxt(REFERENCE, delimiter=",", names=True)
    for path, l0 in zip(args[::2], args[1::2]):
        tip(path, float(l0), ref)


if __name__ == "__main__":
    main(sys.argv[1:])
