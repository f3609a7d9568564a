"""A grid solver's SPHERIC Test 6: the moving square in OpenFOAM v1912 (overPimpleDyMFoam).

    python run_scripts/spheric_test6_openfoam.py OUTDIR --cells-per-d N [--re 100]
           [--frame {box,body}] [--ranks {1,2}] [--end 7] [--max-co 0.5]
           [--upstream 6 --downstream 14]
    python run_scripts/spheric_test6_openfoam.py report OUTDIR [OUTDIR ...]
           [--mps RUNDIR ...] [--figure PNG]

A benchmark, not a test: it checks the reference value the project's Test 6 runs are
held to (mean C_D over t = 3-7 of 1.87 at Re = 100, docs/spheric-test6.md) with an
independent method on the same problem. It writes a complete case into OUTDIR/case,
meshes it, runs it, and writes OUTDIR/cd.csv (t, cd, cd_p, cd_v) and OUTDIR/result.json
(the means over t = 3-7, the start-up peak, the settings, wall times).

The problem is the test's (docs/spheric-test6.md): a closed 10 x 5 box of fluid at rest,
rho = 1, nu = 1/Re, no-slip walls, no gravity; the square (D = 1, centre starting at
(1.5, 2.5)) moves along +x by the test's table (cases/data/spheric_test6_motion.dat,
columns t, acceleration, velocity, x). C_D = 2 F_x' / (rho U^2 D) with F_x' the fluid's
force on the square opposing its motion, per unit span (the mesh is one cell thick).

How it is built
---------------
Two frames: ``--frame box`` (the default) is the test as defined, described below;
``--frame body`` is a fixed-mesh channel in the square's frame (write_channel_case), the
box without its end walls. Measured on the development machine (docs/results/
spheric_test6.md): at Re = 100 the channel gives 2.169, 2.031, 1.991, 1.988 at
D/h = 10, 20, 40, 60 and the box 2.06-2.07 at D/h = 20-40.

- Overset (chimera) meshes, as in the v1912 tutorial incompressible/overPimpleDyMFoam/
  simpleRotor: a uniform background block covering the box, and a body block of the same
  cell size, (x_c +- 1) x (y_c +- 1) around the square, from which subsetMesh removes the
  square's own cells; the faces it exposes become the wall patch ``hole``. The body block
  moves rigidly (multiSolidBodyMotionSolver, tabulated6DoFMotion reading the test's x(t)
  as a translation table, linear between its 901 rows); inverseDistance interpolation
  couples the two meshes; the background cells the square covers are holes.
  The body block's edge lies 0.5 D from the square and, at t = 0, 0.5 D from the box's
  left wall; it never touches a wall.
- Cells: square, size D/N in both meshes (N = --cells-per-d), one cell thick, front and
  back empty. N = 20: 20 000 background + 1 200 body cells; N = 40: 80 000 + 4 800.
- Numerics: laminar, backward (second order) in time, Gauss linear gradients,
  linearUpwind for div(phi,U), linear Laplacians; PIMPLE with a momentum predictor,
  one outer and three pressure corrections, ddtCorr on, oversetAdjustPhi on (the box is
  closed, so the fluxes across the holes' fringe must balance); pressure fixed at a point
  in the box's right bottom corner (pRefPoint), which changes no force; maxCo --max-co.
- Force: the ``forces`` function object on ``hole`` every step (pressure and viscous
  parts; rhoInf = 1). The peak is the largest C_D for t <= 1, raw and after a centred
  moving average over 0.1 time units, as the project's report does.

Environment as run_scripts/peers/interfoam_dam_break.py: Debian's binaries need only
WM_PROJECT_DIR=/usr/share/openfoam (set when unset); as root OMPI_ALLOW_RUN_AS_ROOT(_CONFIRM).
Install: apt-get install openfoam (run_scripts/peers/install.sh does it).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from mps_petsc.post.plot import CD_REFERENCES, moving_average

ROOT = Path(__file__).resolve().parents[1]
MOTION = ROOT / "cases" / "data" / "spheric_test6_motion.dat"
BOX = (10.0, 5.0)
CENTRE = (1.5, 2.5)
SIDE = 1.0
MARGIN = 0.5  # body block's extent beyond the square, in D
UPSTREAM, DOWNSTREAM = 6.0, 14.0  # the body-frame channel's ends from the square's centre, in D

HEADER = """FoamFile
{{
    version     2.0;
    format      ascii;
    class       {cls};
    object      {obj};
}}
"""


def foam_file(path: Path, cls: str, obj: str, body: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(HEADER.format(cls=cls, obj=obj) + body)


def motion_table() -> np.ndarray:
    """The test's table: rows (t, acceleration, velocity, x of the centre)."""
    rows = [line.split() for line in MOTION.read_text().splitlines()]
    data = [r for r in rows if len(r) == 4 and not r[0].startswith(("#", "variables"))]
    return np.array(data, dtype=float)


def write_control(case: Path, application: str, libs: str, patch: str, cofr, h: float,
                  end: float, max_co: float) -> None:
    """controlDict: adjustable step at --max-co (at most max_co h / 2), fields written at
    the end only, and the forces on ``patch`` every step."""
    foam_file(case / "system/controlDict", "dictionary", "controlDict", f"""
{libs}
application     {application};
startFrom       startTime;
startTime       0;
stopAt          endTime;
endTime         {end};
deltaT          {0.25 * max_co * h};
writeControl    adjustable;
writeInterval   {end};
purgeWrite      0;
writeFormat     binary;
writePrecision  10;
writeCompression off;
timeFormat      general;
timePrecision   8;
runTimeModifiable false;
adjustTimeStep  yes;
maxCo           {max_co};
maxDeltaT       {0.5 * max_co * h};
functions
{{
    forces
    {{
        type            forces;
        libs            (forces);
        writeControl    timeStep;
        writeInterval   1;
        patches         ({patch});
        rho             rhoInf;
        rhoInf          1;
        CofR            ({cofr[0]} {cofr[1]} 0);
        log             false;
    }}
}}
""")


def write_schemes(case: Path, extra: str) -> None:
    """fvSchemes of both frames: second order in time and space (linearUpwind for the
    convection); ``extra`` adds the overset interpolation."""
    foam_file(case / "system/fvSchemes", "dictionary", "fvSchemes", f"""
ddtSchemes {{ default backward; }}
gradSchemes {{ default Gauss linear; }}
divSchemes
{{
    default none;
    div(phi,U) Gauss linearUpwind grad(U);
    div((nuEff*dev2(T(grad(U))))) Gauss linear;
}}
laplacianSchemes {{ default Gauss linear corrected; }}
interpolationSchemes {{ default linear; }}
snGradSchemes {{ default corrected; }}
{extra}""")


def write_overset_case(case: Path, n: int, re_number: float, end: float, max_co: float, ranks: int) -> None:
    h = SIDE / n
    nx, ny = round(BOX[0] / h), round(BOX[1] / h)
    nb = round((SIDE + 2 * MARGIN) / h)
    x0, y0 = CENTRE[0] - SIDE / 2 - MARGIN, CENTRE[1] - SIDE / 2 - MARGIN
    x1, y1 = x0 + SIDE + 2 * MARGIN, y0 + SIDE + 2 * MARGIN
    z = h
    v = [(0, 0, 0), (BOX[0], 0, 0), (BOX[0], BOX[1], 0), (0, BOX[1], 0),
         (0, 0, z), (BOX[0], 0, z), (BOX[0], BOX[1], z), (0, BOX[1], z),
         (x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0),
         (x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)]
    verts = "\n".join(f"    ({a:.12g} {b:.12g} {c:.12g})" for a, b, c in v)
    foam_file(case / "system/blockMeshDict", "dictionary", "blockMeshDict", f"""
scale 1;
vertices
(
{verts}
);
blocks
(
    hex (0 1 2 3 4 5 6 7) ({nx} {ny} 1) simpleGrading (1 1 1)
    hex (8 9 10 11 12 13 14 15) movingZone ({nb} {nb} 1) simpleGrading (1 1 1)
);
edges ();
boundary
(
    overset
    {{
        type overset;
        faces ((8 12 15 11) (10 14 13 9) (11 15 14 10) (9 13 12 8));
    }}
    walls
    {{
        type wall;
        faces ((3 7 6 2) (1 5 4 0) (0 4 7 3) (2 6 5 1));
    }}
    hole
    {{
        type wall;
        faces ();
    }}
    frontAndBack
    {{
        type empty;
        faces ((0 3 2 1) (4 5 6 7) (8 11 10 9) (12 13 14 15));
    }}
);
""")
    sx0, sy0 = CENTRE[0] - SIDE / 2, CENTRE[1] - SIDE / 2
    foam_file(case / "system/topoSetDict", "dictionary", "topoSetDict", f"""
actions
(
    {{ name c0; type cellSet; action new; source regionToCell; insidePoints (({BOX[0] - h / 2} {h / 2} {z / 2})); }}
    {{ name c1; type cellSet; action new; source cellToCell; set c0; }}
    {{ name c1; type cellSet; action invert; }}
    {{ name box; type cellSet; action new; source cellToCell; set c1; }}
    {{ name box; type cellSet; action subset; source boxToCell;
       box ({sx0 + 1e-9} {sy0 + 1e-9} -100) ({sx0 + SIDE - 1e-9} {sy0 + SIDE - 1e-9} 100); }}
    {{ name box; type cellSet; action invert; }}
);
""")
    foam_file(case / "system/setFieldsDict", "dictionary", "setFieldsDict", """
defaultFieldValues (volScalarFieldValue zoneID 123);
regions
(
    cellToCell { set c0; fieldValues (volScalarFieldValue zoneID 0); }
    cellToCell { set c1; fieldValues (volScalarFieldValue zoneID 1); }
);
""")
    table = motion_table()
    rows = "\n".join(f"    ({t:.9g} (({x - CENTRE[0]:.9g} 0 0) (0 0 0)))" for t, _, _, x in table)
    (case / "constant").mkdir(parents=True, exist_ok=True)
    (case / "constant/motion.dat").write_text(f"(\n{rows}\n)\n")
    foam_file(case / "constant/dynamicMeshDict", "dictionary", "dynamicMeshDict", """
dynamicFvMesh   dynamicOversetFvMesh;
solver          multiSolidBodyMotionSolver;
multiSolidBodyMotionSolverCoeffs
{
    movingZone
    {
        solidBodyMotionFunction tabulated6DoFMotion;
        tabulated6DoFMotionCoeffs
        {
            CofG             (0 0 0);
            timeDataFileName "<constant>/motion.dat";
        }
    }
}
""")
    foam_file(case / "constant/transportProperties", "dictionary", "transportProperties",
              f"\ntransportModel Newtonian;\nnu [0 2 -1 0 0 0 0] {1.0 / re_number:.12g};\n")
    foam_file(case / "constant/turbulenceProperties", "dictionary", "turbulenceProperties",
              "\nsimulationType laminar;\n")
    overset = f"""oversetInterpolation
{{
    method              inverseDistance;
    searchBox           (0 0 0) ({BOX[0]} {BOX[1]} {z});
    searchBoxDivisions  ({nx // 2} {ny // 2} 1);
}}
fluxRequired {{ default no; pcorr; p; }}
"""
    write_control(case, "overPimpleDyMFoam", "libs (overset fvMotionSolvers);", "hole", CENTRE, h, end, max_co)
    write_schemes(case, overset)
    foam_file(case / "system/fvSolution", "dictionary", "fvSolution", f"""
solvers
{{
    p {{ solver PBiCGStab; preconditioner DILU; tolerance 1e-8; relTol 0.01; }}
    pFinal {{ $p; relTol 0; }}
    pcorr {{ $p; relTol 0; }}
    pcorrFinal {{ $pcorr; }}
    U {{ solver PBiCGStab; preconditioner DILU; tolerance 1e-9; relTol 0; }}
    UFinal {{ $U; }}
}}
PIMPLE
{{
    momentumPredictor   yes;
    correctPhi          no;
    nOuterCorrectors    1;
    nCorrectors         3;
    nNonOrthogonalCorrectors 0;
    ddtCorr             true;
    oversetAdjustPhi    true;
    pRefPoint           ({BOX[0] - h / 2} {h / 2} {z / 2});
    pRefValue           0;
}}
relaxationFactors {{ equations {{ ".*" 1; }} }}
""")
    foam_file(case / "system/decomposeParDict", "dictionary", "decomposeParDict",
              f"\nnumberOfSubdomains {ranks};\nmethod scotch;\n")
    constraint = '    frontAndBack { type empty; }\n    overset { type overset; value $internalField; }\n'
    foam_file(case / "0/U", "volVectorField", "U", f"""
dimensions [0 1 -1 0 0 0 0];
internalField uniform (0 0 0);
boundaryField
{{
    walls {{ type noSlip; }}
    hole {{ type movingWallVelocity; value uniform (0 0 0); }}
{constraint}}}
""")
    foam_file(case / "0/p", "volScalarField", "p", f"""
dimensions [0 2 -2 0 0 0 0];
internalField uniform 0;
boundaryField
{{
    walls {{ type zeroGradient; }}
    hole {{ type zeroGradient; }}
{constraint}}}
""")
    foam_file(case / "0/pointDisplacement", "pointVectorField", "pointDisplacement", """
dimensions [0 1 0 0 0 0 0];
internalField uniform (0 0 0);
boundaryField
{
    walls { type uniformFixedValue; uniformValue (0 0 0); }
    frontAndBack { type empty; }
    overset { patchType overset; type zeroGradient; }
    hole { type zeroGradient; }
}
""")
    foam_file(case / "0/zoneID", "volScalarField", "zoneID", f"""
dimensions [0 0 0 0 0 0 0];
internalField uniform 0;
boundaryField
{{
    walls {{ type zeroGradient; }}
    hole {{ type zeroGradient; }}
{constraint}}}
""")


def write_channel_case(case: Path, n: int, re_number: float, end: float, max_co: float, ranks: int,
                       upstream: float = UPSTREAM, downstream: float = DOWNSTREAM) -> None:
    """The same square in the frame that moves with it (``--frame body``): a fixed mesh
    of a channel of the box's height, the square fixed at x = 0, y = 2.5, the fluid
    entering at x = +upstream with -U(t) and leaving at x = -downstream (p = 0), the
    channel's walls sliding at -U(t) (no-slip in the box's frame). It is the box without
    its end walls; the frame's acceleration a(t) is left out of the momentum equation,
    which changes the pressure by rho a x only, so the force differs from the box
    frame's by rho a V: C_D(box frame) = C_D(this frame) - 2 a V / (U^2 D) with V = D^2,
    applied in main(). Nothing of it acts in t = 3-7, where a = 0."""
    h = SIDE / n
    xs = [-downstream, -SIDE / 2, SIDE / 2, upstream]
    ys = [0.0, CENTRE[1] - SIDE / 2, CENTRE[1] + SIDE / 2, BOX[1]]
    nxs = [round((b - a) / h) for a, b in zip(xs, xs[1:])]
    nys = [round((b - a) / h) for a, b in zip(ys, ys[1:])]
    index = {}
    verts = []
    for k, z in enumerate((0.0, h)):
        for j, y in enumerate(ys):
            for i, x in enumerate(xs):
                index[i, j, k] = len(verts)
                verts.append(f"    ({x:.12g} {y:.12g} {z:.12g})")
    blocks = []
    for j in range(3):
        for i in range(3):
            if i == 1 and j == 1:
                continue  # the square
            c = [index[i, j, 0], index[i + 1, j, 0], index[i + 1, j + 1, 0], index[i, j + 1, 0]]
            c += [index[i, j, 1], index[i + 1, j, 1], index[i + 1, j + 1, 1], index[i, j + 1, 1]]
            blocks.append(f"    hex ({' '.join(map(str, c))}) ({nxs[i]} {nys[j]} 1) simpleGrading (1 1 1)")

    def face(a, b):  # the quad between vertices a and b (k = 0) and their k = 1 twins
        return f"({index[a + (0,)]} {index[b + (0,)]} {index[b + (1,)]} {index[a + (1,)]})"

    square = [face((1, 1), (2, 1)), face((2, 1), (2, 2)), face((2, 2), (1, 2)), face((1, 2), (1, 1))]
    bottom = [face((i + 1, 0), (i, 0)) for i in range(3)]
    top = [face((i, 3), (i + 1, 3)) for i in range(3)]
    inlet = [face((3, j), (3, j + 1)) for j in range(3)]
    outlet = [face((0, j + 1), (0, j)) for j in range(3)]
    empty = []
    for j in range(3):
        for i in range(3):
            if i == 1 and j == 1:
                continue
            empty.append(f"({index[i, j, 0]} {index[i, j + 1, 0]} {index[i + 1, j + 1, 0]} {index[i + 1, j, 0]})")
            empty.append(f"({index[i, j, 1]} {index[i + 1, j, 1]} {index[i + 1, j + 1, 1]} {index[i, j + 1, 1]})")
    nl = chr(10)
    foam_file(case / "system/blockMeshDict", "dictionary", "blockMeshDict", f"""
scale 1;
vertices
(
{nl.join(verts)}
);
blocks
(
{nl.join(blocks)}
);
edges ();
boundary
(
    square {{ type wall; faces ({' '.join(square)}); }}
    walls {{ type wall; faces ({' '.join(bottom + top)}); }}
    inlet {{ type patch; faces ({' '.join(inlet)}); }}
    outlet {{ type patch; faces ({' '.join(outlet)}); }}
    frontAndBack {{ type empty; faces ({' '.join(empty)}); }}
);
""")
    table = motion_table()
    stream = " ".join(f"({t:.9g} ({-u:.9g} 0 0))" for t, _, u, _ in table)
    foam_file(case / "0/U", "volVectorField", "U", f"""
dimensions [0 1 -1 0 0 0 0];
internalField uniform (0 0 0);
boundaryField
{{
    square {{ type noSlip; }}
    walls {{ type uniformFixedValue; uniformValue table ({stream}); }}
    inlet {{ type uniformFixedValue; uniformValue table ({stream}); }}
    outlet {{ type inletOutlet; inletValue uniform (0 0 0); value uniform (0 0 0); }}
    frontAndBack {{ type empty; }}
}}
""")
    foam_file(case / "0/p", "volScalarField", "p", """
dimensions [0 2 -2 0 0 0 0];
internalField uniform 0;
boundaryField
{
    square { type zeroGradient; }
    walls { type zeroGradient; }
    inlet { type zeroGradient; }
    outlet { type fixedValue; value uniform 0; }
    frontAndBack { type empty; }
}
""")
    foam_file(case / "constant/transportProperties", "dictionary", "transportProperties",
              f"\ntransportModel Newtonian;\nnu [0 2 -1 0 0 0 0] {1.0 / re_number:.12g};\n")
    foam_file(case / "constant/turbulenceProperties", "dictionary", "turbulenceProperties",
              "\nsimulationType laminar;\n")
    write_control(case, "pimpleFoam", "", "square", (0.0, CENTRE[1]), h, end, max_co)
    write_schemes(case, "")
    foam_file(case / "system/fvSolution", "dictionary", "fvSolution", """
solvers
{
    p { solver GAMG; smoother GaussSeidel; tolerance 1e-8; relTol 0.01; }
    pFinal { $p; relTol 0; }
    U { solver smoothSolver; smoother symGaussSeidel; tolerance 1e-9; relTol 0; }
    UFinal { $U; }
}
PIMPLE
{
    momentumPredictor   yes;
    nOuterCorrectors    1;
    nCorrectors         3;
    nNonOrthogonalCorrectors 0;
}
relaxationFactors { equations { ".*" 1; } }
""")
    foam_file(case / "system/decomposeParDict", "dictionary", "decomposeParDict",
              f"\nnumberOfSubdomains {ranks};\nmethod scotch;\n")


def run(case: Path, args: list[str], log: str, env: dict) -> float:
    start = time.perf_counter()
    with open(case / f"log.{log}", "w") as out:
        env = dict(env, PWD=str(case))  # OpenFOAM warns when PWD is not its cwd
        proc = subprocess.run(args, cwd=case, stdout=out, stderr=subprocess.STDOUT, env=env)
    if proc.returncode != 0:
        tail = (case / f"log.{log}").read_text().strip().splitlines()[-12:]
        raise RuntimeError(f"{log} failed (exit {proc.returncode}): " + " | ".join(tail))
    return time.perf_counter() - start


def read_forces(case: Path) -> np.ndarray:
    """Rows (t, total_x, pressure_x, viscous_x) per unit span from forces/*/force.dat."""
    files = sorted((case / "postProcessing/forces").glob("*/force*.dat"))
    rows = []
    for f in files:
        for line in f.read_text().splitlines():
            if line.startswith("#") or not line.strip():
                continue
            nums = [float(x) for x in re.findall(r"[-+0-9.eE]+", line)]
            rows.append((nums[0], nums[1], nums[4], nums[7]))
    data = np.array(rows)
    _, keep = np.unique(data[:, 0], return_index=True)
    return data[keep]


def window_mean(t: np.ndarray, y: np.ndarray, lo: float, hi: float) -> float | None:
    """Mean of y over lo < t <= hi, each row weighted by the step that ends at it (the
    force of a step is written at its end; the step adapts to the Courant number).
    Windows that partition an interval give means that average to the interval's: the
    raw C_D carries spikes of +-15 (the overset holes opening and closing), and a rule
    that counted a boundary row twice would move a 1-unit mean by ~0.1."""
    steps = np.diff(t, prepend=0.0)
    sel = (t > lo) & (t <= hi)
    if sel.sum() < 2:
        return None
    return float(np.sum(y[sel] * steps[sel]) / np.sum(steps[sel]))


def figure(curves, mps_runs, path: Path, ref: dict) -> None:
    """C_D(t) after the 0.1 moving average: one panel per frame, the reference's peak and
    plateau marked, and any mps_petsc runs given (their diagnostics.csv) in grey."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mps_petsc.post import results

    frames = [f for f in ("box", "body") if any(c[0] == f for c in curves)]
    fig, axes = plt.subplots(1, len(frames), figsize=(6.5 * len(frames), 4.5), squeeze=False)
    titles = {"box": "the box, overset meshes (the test as defined)",
              "body": "a channel in the square's frame (no end walls)"}
    for ax, frame in zip(axes[0], frames):
        for run_dir in mps_runs:
            run = results.load(run_dir)
            t, cd = run.diagnostics["time"].astype(float), run.diagnostics["cd"].astype(float)
            ax.plot(t, moving_average(t, cd, 0.1), color="0.6", lw=0.8,
                    label=f"mps_petsc {run_dir.name}")
        for f, label, t, y in curves:
            if f == frame:
                ax.plot(t, y, lw=1, label=label)
        ax.plot(*ref["peak"], "k*", ms=9, label="reference start-up peak")
        ax.hlines(ref["mean"], *ref["window"], colors="k", linestyles="--", label="reference mean 3–7 (1.87)")
        ax.set_xlabel("t (D/U)")
        ax.set_ylabel("C_D, 0.1 moving average")
        ax.set_ylim(0, 12)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"OpenFOAM v1912: {titles[frame]}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def report(argv: list[str]) -> int:
    """A Markdown table of finished runs (their result.json), with the mean over t = 3-7
    and in its four unit intervals, and a picture of C_D(t) after the 0.1 moving average."""
    p = argparse.ArgumentParser(prog="spheric_test6_openfoam.py report")
    p.add_argument("dirs", nargs="+", type=Path)
    p.add_argument("--figure", type=Path)
    p.add_argument("--mps", nargs="*", type=Path, default=[], help="mps_petsc run directories to draw beside")
    a = p.parse_args(argv)
    ref = CD_REFERENCES["spheric_test6_re100"]
    print("| frame | Re | D/h | max Co | cells | steps | solver wall s | ranks | mean C_D 3–7 | pressure | viscous "
          "| means over 3–4, 4–5, 5–6, 6–7 | peak raw (t) | peak, 0.1-average (t) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    curves = []
    for d in a.dirs:
        r = json.loads((d / "result.json").read_text())
        t, cd, cd_p, cd_v = np.loadtxt(d / "cd.csv", delimiter=",", skiprows=1).T
        parts = [f"{window_mean(t, cd, lo, lo + 1):.3f}" for lo in (3, 4, 5, 6)]
        means = [window_mean(t, y, 3.0, 7.0) for y in (cd, cd_p, cd_v)]
        print(f"| {r.get('frame', 'box')} | {r['re']:g} | {r['cells_per_d']} | {r['max_co']:g} | {r['cells']} | {r['time_steps']} "
              f"| {r['wall_s'].get('solver', float('nan')):.0f} | {r['ranks']} | {means[0]:.3f} "
              f"| {means[1]:.3f} | {means[2]:.3f} | {', '.join(parts)} "
              f"| {r['peak_raw'][0]:.2f} ({r['peak_raw'][1]:.3f}) "
              f"| {r['peak_0.1_average'][0]:.2f} ({r['peak_0.1_average'][1]:.3f}) |")
        frame = r.get("frame", "box")
        curves.append((frame, f"Re {r['re']:g}, D/h = {r['cells_per_d']}, Co {r['max_co']:g}", t,
                       moving_average(t, cd, 0.1)))
    if a.figure:
        figure(curves, a.mps, a.figure, ref)
    return 0


def main() -> int:
    if sys.argv[1:2] == ["report"]:
        return report(sys.argv[2:])
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("outdir", type=Path)
    p.add_argument("--cells-per-d", type=int, required=True)
    p.add_argument("--re", type=float, default=100.0)
    p.add_argument("--ranks", type=int, default=1)
    p.add_argument("--end", type=float, default=7.0)
    p.add_argument("--max-co", type=float, default=0.5)
    p.add_argument("--frame", choices=("box", "body"), default="box",
                   help="box: the test as defined, overset meshes; body: a channel in the square's frame")
    p.add_argument("--upstream", type=float, default=UPSTREAM, help="body frame: inlet's distance ahead of the centre")
    p.add_argument("--downstream", type=float, default=DOWNSTREAM, help="body frame: outlet's distance behind it")
    a = p.parse_args()
    env = dict(os.environ)
    env.setdefault("WM_PROJECT_DIR", "/usr/share/openfoam")
    env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    case = a.outdir / "case"
    if case.exists():
        shutil.rmtree(case)
    walls = {}
    if a.frame == "box":
        write_overset_case(case, a.cells_per_d, a.re, a.end, a.max_co, a.ranks)
        application = "overPimpleDyMFoam"
        walls["mesh"] = run(case, ["blockMesh"], "blockMesh", env)
        walls["mesh"] += run(case, ["topoSet"], "topoSet", env)
        walls["mesh"] += run(case, ["subsetMesh", "box", "-patch", "hole", "-overwrite"], "subsetMesh", env)
        walls["mesh"] += run(case, ["topoSet"], "topoSet2", env)
        walls["mesh"] += run(case, ["setFields"], "setFields", env)
    else:
        write_channel_case(case, a.cells_per_d, a.re, a.end, a.max_co, a.ranks, a.upstream, a.downstream)
        application = "pimpleFoam"
        walls["mesh"] = run(case, ["blockMesh"], "blockMesh", env)
    solver = [application]
    if a.ranks > 1:
        walls["decompose"] = run(case, ["decomposePar"], "decomposePar", env)
        solver = ["mpirun", "-n", str(a.ranks), "--bind-to", "none", application, "-parallel"]
    status = "ok"
    try:
        walls["solver"] = run(case, solver, application, env)
    except RuntimeError as err:
        status = f"failed: {err}"
    found = re.search(r"(?:nCells : |cells: *)(\d+)", (case / f"log.{application}").read_text()) \
        or re.search(r"nCells: (\d+)", (case / "log.blockMesh").read_text())
    cells = int(found.group(1)) if found else None
    forces = read_forces(case)
    t = forces[:, 0]
    span = SIDE / a.cells_per_d
    # The body moves along +x, so the force opposing it is -F_x.
    cd, cd_p, cd_v = (-2.0 * forces[:, k] / span for k in (1, 2, 3))
    if a.frame == "body":  # the frame's acceleration, left out of the equations there
        table = motion_table()
        cd_p = cd_p - 2.0 * np.interp(t, table[:, 0], table[:, 1]) * SIDE**2 / SIDE
        cd = cd_p + cd_v
    np.savetxt(a.outdir / "cd.csv", np.column_stack([t, cd, cd_p, cd_v]), delimiter=",",
               header="t,cd,cd_p,cd_v", comments="", fmt="%.8g")
    early = t <= 1.0
    smooth = moving_average(t, cd, 0.1)
    result = {
        "tool": "OpenFOAM v1912 " + ("overPimpleDyMFoam (overset, inverseDistance)" if a.frame == "box"
                                     else "pimpleFoam in the square's frame"),
        "frame": a.frame, "channel": [a.downstream, a.upstream] if a.frame == "body" else None,
        "re": a.re, "cells_per_d": a.cells_per_d, "ranks": a.ranks, "max_co": a.max_co,
        "cells": cells, "time_steps": int(len(t)), "t_end": float(t[-1]), "status": status,
        "mean_cd_3_7": window_mean(t, cd, 3.0, 7.0), "mean_cd_pressure_3_7": window_mean(t, cd_p, 3.0, 7.0),
        "mean_cd_viscous_3_7": window_mean(t, cd_v, 3.0, 7.0),
        "peak_raw": [float(cd[early].max()), float(t[early][np.argmax(cd[early])])],
        "peak_0.1_average": [float(smooth[early].max()), float(t[early][np.argmax(smooth[early])])],
        "wall_s": walls,
    }
    (a.outdir / "result.json").write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))
    return 0 if status == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())
