"""Peer runner: the Martin & Moyce dam break with OpenFOAM v1912 interFoam (VOF, MULES).

    python run_scripts/peers/interfoam_dam_break.py OUTDIR --cells-per-a N --ranks {1,2} [--end 0.35] [--walls slip] [--rho-air R]

Writes a complete case into OUTDIR/case (dictionaries generated here from the damBreak
tutorial's, /usr/share/doc/openfoam-examples/.../interFoam/laminar/damBreak), runs blockMesh,
setFields, [decomposePar, mpirun -n 2 interFoam -parallel, reconstructPar] or interFoam, and
writes OUTDIR/front.csv and OUTDIR/result.json (see the brief's field list; ``status`` is "ok"
or "failed: <one line>", and a failure still writes result.json and exits non-zero).

Notes
-----
- Environment: Debian's binaries need no etc/bashrc (sourcing it is broken in the package:
  it calls $WM_PROJECT_DIR/bin/foamEtcFile, which is not installed); they only need
  WM_PROJECT_DIR=/usr/share/openfoam to find etc/controlDict, which this script sets when
  it is unset. As root, OMPI_ALLOW_RUN_AS_ROOT(_CONFIRM)=1 are set for mpirun.
- Geometry: a = 0.216 m column, 2a high, at the left wall (x = 0) on the floor (y = 0) of a
  tank 4a wide. ONE uniform block of square cells dx = a/N: nx = 4N, and the tank height is
  the nearest multiple of dx to 0.6 m, ny = round(0.6/dx) (N = 24: 67 cells, 0.603 m; N = 48:
  133, 0.5985 m; N = 96: 267, 0.60075 m). One cell thick (dz = dx), front/back empty. The
  column's edges x = a, y = 2a fall on cell faces, so setFields gives a sharp step.
  Cells: N = 24: 6 432; N = 48: 25 536; N = 96: 102 528.
- Boundaries as the tutorial: walls noSlip (``--walls slip``: free slip) / fixedFluxPressure / zeroGradient alpha; the
  top is "atmosphere": p_rgh totalPressure p0 0, U pressureInletOutletVelocity,
  alpha inletOutlet (inlet 0).
- Physics: water rho 1000, nu 1e-6; air rho 1 (``--rho-air``), nu 1.48e-5; sigma 0.07; g = (0 -9.81 0);
  laminar. Numerics as the tutorial (Euler; div(rhoPhi,U) linearUpwind, div(phi,alpha)
  vanLeer, div(phirb,alpha) linear; MULES nAlphaCorr 2, nAlphaSubCycles 1, cAlpha 1,
  MULESCorr yes, nLimiterIter 5; PIMPLE nOuterCorrectors 1, nCorrectors 3,
  momentumPredictor no; the tutorial's linear solvers), except maxCo = maxAlphaCo = 0.5
  (the tutorial has 1). Initial deltaT 0.001 s as the tutorial (adjusted from step 1).
- Output restriction: the controlDict's own writeInterval is the end time (so all fields
  are written once, at the end); alpha.water alone is written every 0.005 s, in ASCII, by
  a ``writeObjects`` function object with writeControl adjustableRunTime, which also makes
  the adjustable time step land on the write times exactly.
- Front: along the first cell row (centres y = dx/2), ``front.vof_front`` at alpha 0.5, 0.1
  and 0.9, for t = 0 (setFields) and every written time. blockMesh numbers the cells of a
  single hex block x fastest, then y, so the centres are computed arithmetically
  ((i + 1/2) dx); ``--verify-centres`` checks that against ``postProcess -func
  writeCellCentres`` (checked at N = 4 and N = 24: max difference ~1e-17 m).
- With 2 ranks: decomposePar method simple, n (2 1 1) (two halves in x, equal cell counts),
  then reconstructPar -fields '(alpha.water)' (timed separately, ``reconstruct_wall_s``).
- Timings: ``wall_s`` sums blockMesh + setFields + decomposePar + interFoam +
  reconstructPar (writing the dictionaries and the front extraction are not included);
  ``solver_wall_s`` is interFoam (or the mpirun) alone; ``time_steps`` counts the
  "Time = " lines of log.interFoam. The write times cap the step: with writes every
  0.005 s the step is at most 0.0025 s early on (two steps per interval) until maxCo binds.
- Measured (this 2-core VM, shared with other jobs, load average 2.5-5 during the runs):
  a/24, 1 rank, to 0.35 s: 6 432 cells, 300 steps, wall 9-12 s (interFoam CPU 5.2-5.5 s);
  a/24, 2 ranks: same 300 steps, fronts within 2e-5 m of 1 rank, wall 46 s (the 2 ranks
  compete with the other jobs for the 2 cores: not a speed-up measurement);
  a/48, 1 rank: 25 536 cells, 602 steps, wall 119 s (CPU 55 s). Runs are deterministic
  (two a/24 serial runs gave identical front.csv).
- Against /work/shared/reference/dam_break_interfoam_front.csv (a/96), RMS of Z over
  T in [0.3, 3]: a/24: 0.028 (alpha 0.5), 0.021 (0.1), 0.052 (0.9); a/48: 0.021, 0.016,
  0.029. a/24 vs a/48 differ by only 0.008 (alpha 0.5), and Z(T = 2.5) trails the reference
  by 0.038 (a/24) and 0.030 (a/48): less grid dependence between a/24 and a/48 than the
  reference README's "about 0.02 per halving", and a/48 further from the a/96 reference
  than that would predict. Near T = 3 the front reaches the right wall, where vof_front
  returns the last cell centre, 4a - dx/2 (Z = 3.979 at a/24, 3.995 at a/96).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from front import A, vof_front  # noqa: E402

TOOL = "OpenFOAM interFoam v1912"
METHOD = "VOF (MULES), laminar"
H_TARGET = 0.6
WRITE_DT = 0.005
LEVELS = (0.5, 0.1, 0.9)

SETTINGS = {
    "maxCo": 0.5,
    "maxAlphaCo": 0.5,
    "maxDeltaT": 1.0,
    "deltaT0_s": 0.001,
    "nOuterCorrectors": 1,
    "nCorrectors": 3,
    "nNonOrthogonalCorrectors": 0,
    "momentumPredictor": "no",
    "nAlphaCorr": 2,
    "nAlphaSubCycles": 1,
    "cAlpha": 1,
    "MULESCorr": "yes",
    "nLimiterIter": 5,
    "ddt": "Euler",
    "div(rhoPhi,U)": "Gauss linearUpwind grad(U)",
    "div(phi,alpha)": "Gauss vanLeer",
    "div(phirb,alpha)": "Gauss linear",
    "turbulence": "laminar",
    "rho_water": 1000.0, "nu_water": 1e-6, "rho_air": 1.0, "nu_air": 1.48e-5, "sigma": 0.07,
    "g": [0.0, -9.81, 0.0],
    "write_interval_s": WRITE_DT,
    "written_fields": ["alpha.water"],
}


class Failure(Exception):
    pass


# --------------------------------------------------------------------------- case files

def _header(cls, obj, location=None):
    loc = f'    location    "{location}";\n' if location else ""
    return (
        "FoamFile\n{\n    version     2.0;\n    format      ascii;\n"
        f"    class       {cls};\n{loc}    object      {obj};\n}}\n\n"
    )


def _write(case, rel, cls, body):
    p = case / rel
    p.parent.mkdir(parents=True, exist_ok=True)
    loc = str(Path(rel).parent)
    p.write_text(_header(cls, Path(rel).name, loc if loc not in ("", ".") else None) + body)


def geometry(n):
    dx = A / n
    nx = 4 * n
    ny = int(round(H_TARGET / dx))
    return dx, nx, ny, ny * dx


def write_case(case, n, end, ranks, wall="noSlip"):
    dx, nx, ny, H = geometry(n)
    L = nx * dx
    s = SETTINGS
    _write(case, "system/blockMeshDict", "dictionary", f"""\
scale 1;
// uniform square cells dx = a/{n} = {dx!r} m; height = {ny} dx = {H!r} m (nearest multiple of dx to 0.6 m)
vertices
(
    (0 0 0) ({L!r} 0 0) ({L!r} {H!r} 0) (0 {H!r} 0)
    (0 0 {dx!r}) ({L!r} 0 {dx!r}) ({L!r} {H!r} {dx!r}) (0 {H!r} {dx!r})
);
blocks ( hex (0 1 2 3 4 5 6 7) ({nx} {ny} 1) simpleGrading (1 1 1) );
edges ();
boundary
(
    leftWall    {{ type wall;  faces ((0 4 7 3)); }}
    rightWall   {{ type wall;  faces ((1 2 6 5)); }}
    lowerWall   {{ type wall;  faces ((0 1 5 4)); }}
    atmosphere  {{ type patch; faces ((3 7 6 2)); }}
    frontAndBack {{ type empty; faces ((0 3 2 1) (4 5 6 7)); }}
);
mergePatchPairs ();
""")
    _write(case, "system/setFieldsDict", "dictionary", f"""\
defaultFieldValues ( volScalarFieldValue alpha.water 0 );
regions
(
    boxToCell
    {{
        box (0 0 -1) ({A!r} {2 * A!r} 1);
        fieldValues ( volScalarFieldValue alpha.water 1 );
    }}
);
""")
    _write(case, "system/controlDict", "dictionary", f"""\
application     interFoam;
startFrom       startTime;
startTime       0;
stopAt          endTime;
endTime         {end!r};
deltaT          {s['deltaT0_s']!r};
// all fields only once, at the end; alpha.water every {WRITE_DT} s by writeAlpha below
writeControl    adjustableRunTime;
writeInterval   {end!r};
purgeWrite      0;
writeFormat     ascii;
writePrecision  8;
writeCompression off;
timeFormat      general;
timePrecision   6;
runTimeModifiable no;
adjustTimeStep  yes;
maxCo           {s['maxCo']};
maxAlphaCo      {s['maxAlphaCo']};
maxDeltaT       {s['maxDeltaT']};

functions
{{
    writeAlpha
    {{
        type            writeObjects;
        libs            ("libutilityFunctionObjects.so");
        objects         (alpha.water);
        writeOption     anyWrite;
        writeControl    adjustableRunTime;
        writeInterval   {WRITE_DT};
    }}
}}
""")
    _write(case, "system/fvSchemes", "dictionary", f"""\
ddtSchemes {{ default {s['ddt']}; }}
gradSchemes {{ default Gauss linear; }}
divSchemes
{{
    div(rhoPhi,U)  {s['div(rhoPhi,U)']};
    div(phi,alpha)  {s['div(phi,alpha)']};
    div(phirb,alpha) {s['div(phirb,alpha)']};
    div(((rho*nuEff)*dev2(T(grad(U))))) Gauss linear;
}}
laplacianSchemes {{ default Gauss linear corrected; }}
interpolationSchemes {{ default linear; }}
snGradSchemes {{ default corrected; }}
""")
    _write(case, "system/fvSolution", "dictionary", f"""\
solvers
{{
    "alpha.water.*"
    {{
        nAlphaCorr      {s['nAlphaCorr']};
        nAlphaSubCycles {s['nAlphaSubCycles']};
        cAlpha          {s['cAlpha']};
        MULESCorr       {s['MULESCorr']};
        nLimiterIter    {s['nLimiterIter']};
        solver          smoothSolver;
        smoother        symGaussSeidel;
        tolerance       1e-8;
        relTol          0;
    }}
    "pcorr.*"
    {{
        solver          PCG;
        preconditioner  DIC;
        tolerance       1e-5;
        relTol          0;
    }}
    p_rgh
    {{
        solver          PCG;
        preconditioner  DIC;
        tolerance       1e-07;
        relTol          0.05;
    }}
    p_rghFinal
    {{
        $p_rgh;
        relTol          0;
    }}
    U
    {{
        solver          smoothSolver;
        smoother        symGaussSeidel;
        tolerance       1e-06;
        relTol          0;
    }}
}}
PIMPLE
{{
    momentumPredictor   {s['momentumPredictor']};
    nOuterCorrectors    {s['nOuterCorrectors']};
    nCorrectors         {s['nCorrectors']};
    nNonOrthogonalCorrectors {s['nNonOrthogonalCorrectors']};
}}
relaxationFactors {{ equations {{ ".*" 1; }} }}
""")
    _write(case, "system/decomposeParDict", "dictionary", f"""\
numberOfSubdomains {ranks};
method          simple;
coeffs {{ n ({ranks} 1 1); }}
""")
    _write(case, "constant/transportProperties", "dictionary", f"""\
phases (water air);
water {{ transportModel Newtonian; nu {s['nu_water']!r}; rho {s['rho_water']!r}; }}
air   {{ transportModel Newtonian; nu {s['nu_air']!r}; rho {s['rho_air']!r}; }}
sigma {s['sigma']!r};
""")
    _write(case, "constant/g", "uniformDimensionedVectorField",
           "dimensions [0 1 -2 0 0 0 0];\nvalue ({} {} {});\n".format(*s["g"]))
    _write(case, "constant/turbulenceProperties", "dictionary", "simulationType laminar;\n")
    walls = ("leftWall", "rightWall", "lowerWall")

    def bf(wall, atmosphere):
        lines = [f"    {w} {{ {wall} }}" for w in walls]
        lines += [f"    atmosphere {{ {atmosphere} }}", "    frontAndBack { type empty; }"]
        return "boundaryField\n{\n" + "\n".join(lines) + "\n}\n"

    _write(case, "0/alpha.water", "volScalarField",
           "dimensions [0 0 0 0 0 0 0];\ninternalField uniform 0;\n"
           + bf("type zeroGradient;",
                "type inletOutlet; inletValue uniform 0; value uniform 0;"))
    _write(case, "0/U", "volVectorField",
           "dimensions [0 1 -1 0 0 0 0];\ninternalField uniform (0 0 0);\n"
           + bf(f"type {wall};", "type pressureInletOutletVelocity; value uniform (0 0 0);"))
    _write(case, "0/p_rgh", "volScalarField",
           "dimensions [1 -1 -2 0 0 0 0];\ninternalField uniform 0;\n"
           + bf("type fixedFluxPressure; value uniform 0;",
                "type totalPressure; p0 uniform 0; value uniform 0;"))
    return dx, nx, ny, H


# --------------------------------------------------------------------------- running

def foam_env():
    env = dict(os.environ)
    env.setdefault("WM_PROJECT_DIR", "/usr/share/openfoam")
    if os.geteuid() == 0:
        env["OMPI_ALLOW_RUN_AS_ROOT"] = "1"
        env["OMPI_ALLOW_RUN_AS_ROOT_CONFIRM"] = "1"
    return env


def run_tool(case, name, argv, env, timings):
    """Run argv in case with its output in case/log.<name>; time it; raise Failure on error."""
    exe = shutil.which(argv[0])
    if exe is None:
        raise Failure(f"{argv[0]} not found on PATH (install OpenFOAM v1912: run_scripts/peers/install.sh)")
    log = case / f"log.{name}"
    env = {**env, "PWD": str(case)}
    t0 = time.perf_counter()
    with open(log, "w") as fh:
        rc = subprocess.run(argv, cwd=case, env=env, stdout=fh, stderr=subprocess.STDOUT).returncode
    timings[name] = time.perf_counter() - t0
    if rc != 0:
        text = log.read_text(errors="replace")
        m = re.search(r"FOAM FATAL[^\n]*\n+\s*([^\n]+)", text)
        why = m.group(1).strip() if m else (text.strip().splitlines() or ["(no output)"])[-1]
        raise Failure(f"{name} exited {rc}: {why[:200]} (see {log})")


def read_internal_scalar(path, ncells):
    """internalField of an ASCII volScalarField (uniform or nonuniform List<scalar>)."""
    text = path.read_text()
    i = text.index("internalField")
    head = text[i + len("internalField"): i + 200].split()
    if head[0] == "uniform":
        return np.full(ncells, float(head[1].rstrip(";")))
    j = text.index("(", i)
    k = text.index(")", j)
    vals = np.array(text[j + 1:k].split(), float)
    if vals.size != ncells:
        raise Failure(f"{path}: {vals.size} values, expected {ncells}")
    return vals


def cell_centres(dx, nx, ny):
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))   # x fastest in the flattened order
    return ((i.ravel() + 0.5) * dx, (j.ravel() + 0.5) * dx)


def verify_centres(case, env, dx, nx, ny):
    timings = {}
    run_tool(case, "writeCellCentres", ["postProcess", "-func", "writeCellCentres", "-time", "0"],
             env, timings)
    n = nx * ny
    xo, yo = read_internal_scalar(case / "0" / "Cx", n), read_internal_scalar(case / "0" / "Cy", n)
    xa, ya = cell_centres(dx, nx, ny)
    err = max(np.abs(xo - xa).max(), np.abs(yo - ya).max())
    for f in ("C", "Cx", "Cy", "Cz"):
        (case / "0" / f).unlink(missing_ok=True)
    if err > 1e-9 * dx:
        raise Failure(f"cell centres differ from the arithmetic ones by {err:.3g} m")
    return float(err)


def time_dirs(case):
    out = []
    for p in case.iterdir():
        if p.is_dir():
            try:
                out.append((float(p.name), p))
            except ValueError:
                pass
    return sorted(out)


def fronts(case, dx, nx, ny):
    xc = (np.arange(nx) + 0.5) * dx
    rows = []
    for t, d in time_dirs(case):
        f = d / "alpha.water"
        if not f.exists():
            continue
        row = read_internal_scalar(f, nx * ny)[:nx]          # j = 0: centres y = dx/2
        rows.append((t, *(vof_front(xc, row, lev) for lev in LEVELS)))
    return rows


def count_steps(log):
    if not log.exists():
        return None
    return sum(1 for line in log.read_text(errors="replace").splitlines() if line.startswith("Time = "))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("outdir", type=Path)
    ap.add_argument("--cells-per-a", type=int, required=True, dest="n")
    ap.add_argument("--ranks", type=int, choices=(1, 2), default=1)
    ap.add_argument("--end", type=float, default=0.35)
    # the reference's physics one piece at a time (docs/results/dam_break_band.md, "The
    # grid solver's own physics"): free-slip walls, a lighter air
    ap.add_argument("--walls", choices=("noSlip", "slip"), default="noSlip")
    ap.add_argument("--rho-air", type=float, default=1.0, dest="rho_air")
    ap.add_argument("--verify-centres", action="store_true",
                    help="check the arithmetic cell centres against postProcess writeCellCentres")
    args = ap.parse_args(argv)

    out = args.outdir.resolve()
    case = out / "case"
    if case.exists():
        shutil.rmtree(case)
    case.mkdir(parents=True)
    env = foam_env()
    SETTINGS["rho_air"], SETTINGS["walls"] = args.rho_air, args.walls
    dx, nx, ny, H = write_case(case, args.n, args.end, args.ranks, args.walls)
    ncells = nx * ny
    if args.ranks == 1:
        solver_cmd = ["interFoam"]
    else:
        solver_cmd = ["mpirun", "-n", str(args.ranks), "-x", "WM_PROJECT_DIR", "interFoam", "-parallel"]
    timings = {}
    result = {
        "tool": TOOL, "method": METHOD, "resolution": f"a/{args.n}", "spacing_m": dx,
        "workers": args.ranks, "worker_kind": "ranks", "size": ncells, "size_kind": "cells",
        "end_time_s": args.end, "wall_s": None, "solver_wall_s": None, "time_steps": None,
        "status": "ok", "command": shlex.join(solver_cmd),
        "settings": {**SETTINGS, "nx": nx, "ny": ny, "tank_height_m": H, "dz_m": dx,
                     "decomposition": (f"simple ({args.ranks} 1 1)" if args.ranks > 1 else None)},
    }
    rc = 0
    try:
        for tool in ["blockMesh", "setFields", "interFoam"] + (
                ["decomposePar", "reconstructPar", "mpirun"] if args.ranks > 1 else []):
            if shutil.which(tool) is None:
                raise Failure(f"{tool} not found on PATH (install OpenFOAM v1912 and Open MPI: "
                              "run_scripts/peers/install.sh)")
        run_tool(case, "blockMesh", ["blockMesh"], env, timings)
        if args.verify_centres:
            result["centre_check_max_err_m"] = verify_centres(case, env, dx, nx, ny)
        run_tool(case, "setFields", ["setFields"], env, timings)
        if args.ranks > 1:
            run_tool(case, "decomposePar", ["decomposePar", "-force"], env, timings)
        run_tool(case, "interFoam", solver_cmd, env, timings)
        if args.ranks > 1:
            run_tool(case, "reconstructPar", ["reconstructPar", "-fields", "(alpha.water)"], env, timings)
            for p in case.glob("processor*"):
                shutil.rmtree(p)
        text = (case / "log.interFoam").read_text(errors="replace")
        if not re.search(r"^End\s*$", text, re.M):
            raise Failure(f"interFoam did not reach the end time (see {case / 'log.interFoam'})")
    except Failure as e:
        result["status"] = f"failed: {e}"
        print(f"interfoam_dam_break: {e}", file=sys.stderr)
        rc = 1
    result["timings_s"] = timings
    if "interFoam" in timings:
        result["solver_wall_s"] = timings["interFoam"]
    if "reconstructPar" in timings:
        result["reconstruct_wall_s"] = timings["reconstructPar"]
    result["wall_s"] = sum(float(timings[k]) for k in
                           ("blockMesh", "setFields", "decomposePar", "interFoam", "reconstructPar")
                           if k in timings) + 0.0
    result["time_steps"] = count_steps(case / "log.interFoam")

    rows = fronts(case, dx, nx, ny) if "setFields" in timings else []
    with open(out / "front.csv", "w") as fh:
        fh.write("t_s,x_m,x_alpha01_m,x_alpha09_m\n")
        for t, x5, x1, x9 in rows:
            fh.write(f"{t:.6g},{x5:.6f},{x1:.6f},{x9:.6f}\n")
    if rc == 0 and rows and rows[-1][0] < args.end - 1e-9:
        result["status"] = f"failed: last written time {rows[-1][0]} < end {args.end}"
        print(f"interfoam_dam_break: {result['status']}", file=sys.stderr)
        rc = 1
    result["written_times"] = len(rows)
    (out / "result.json").write_text(json.dumps(result, indent=2) + "\n")
    if rc == 0:
        print(f"{TOOL} a/{args.n} ranks={args.ranks}: {ncells} cells, {result['time_steps']} steps, "
              f"solver {result['solver_wall_s']:.1f} s, total {result['wall_s']:.1f} s; "
              f"front at t={rows[-1][0]:g}: {rows[-1][1]:.4f} m -> {out}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
