"""PySPH 1.0b2 runner for the dam-break work-precision benchmark (cases/dam_break.yaml).

Run with PySPH's own python (its venv has numpy but no scipy):

    PYSPH_PY run_scripts/peers/pysph_dam_break.py OUTDIR --scheme {wcsph,sisph} \
        --dx DX --threads {1,2} [--end 0.35]

Case: a water column a = 0.216 m wide and 2a high at the left wall (x = 0) of a tank
4a wide, floor y = 0, walls 0.6 m high with an open top, g = 9.81, rho 1000. Fluid
particles at ((i + 0.5) dx, (j + 0.5) dx) exactly filling the column; wall particles in
``WALL_LAYERS`` layers outside the faces, at -(k + 0.5) dx (and 4a + (k + 0.5) dx).

Schemes, as PySPH's stock ``pysph/examples/dam_break_2d.py`` sets them (inviscid,
nu = 0, with the example's artificial viscosity; c0 = 10 sqrt(2 g 2a), hdx 1.3):
- wcsph: WCSPHScheme, WendlandQuintic, PECIntegrator, adaptive time step, n_damp 50,
  gamma 7, alpha 0.1, beta 0, hg_correction, but update_h=False (the stock
  update_h=True crashed at the wall impact on this machine).
- sisph: SISPHScheme (alpha 0.05, GTVF, symmetric, hg_correction, pref rho c0^2),
  QuinticSpline, fixed dt = 0.125 h / vref. (The stock example means this dt but a
  second ``configure_solver`` call there drops it, so the stock run uses the Solver's
  default 1e-3 s; here it is passed.)
The stock example also gives the particle arrays the module-level h and m of its
dx = 0.03 whatever --dx is; here h = hdx dx and m = rho dx^2 of the chosen dx.

The driver (this script without --_child/--post) runs, each in a child process:
1. an untimed warm-up with the same options and --max-steps 2, no output, which fills
   PySPH's compile cache (~/.pysph) for exactly this code;
2. the timed run (wall_s = PySPH's Solver.solve(), outputs included, setup and the
   cached-module load excluded), output every 0.005 s of x, y only;
3. the post-processing with the project's python (scipy): ``--post OUTDIR`` reads the
   .npz files with numpy alone and writes front.csv with front.py's particle_front.
Then it writes OUTDIR/result.json, and exits non-zero with a one-line error on failure.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import shlex
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))

A = 0.216                 # column width (m)
H_COL = 2 * A             # column height
TANK_W = 4 * A            # tank width
WALL_H = 0.6              # tank wall height (open top)
G = 9.81
RHO = 1000.0
WALL_LAYERS = 4           # both kernels' support is <= 4 dx at hdx 1.3 (the example's 4)
OUT_EVERY = 0.005
HDX = 1.3
GAMMA = 7.0
VREF = math.sqrt(2 * G * H_COL)
C0 = 10.0 * VREF
FNAME = "dam_break"
PYSPH_SUB = "pysph_output"


# --------------------------------------------------------------------------- settings
def scheme_settings(scheme, dx):
    h = HDX * dx
    common = dict(
        rho0=RHO, c0=C0, c0_rule="10*sqrt(2*g*2a)", vref=VREF, hdx=HDX, h=h,
        gravity=[0.0, -G], viscosity="inviscid (nu = 0) with the scheme's artificial "
        "viscosity, as the stock example", nu=0.0, wall_layers=WALL_LAYERS,
        wall_height_m=WALL_H, open_top=True, fluid_lattice="square, centres (i+0.5)dx",
        wall_particles="outside the faces at -(k+0.5)dx and 4a+(k+0.5)dx",
        particle_mass="rho*dx^2", output_every_s=OUT_EVERY, output_arrays=["x", "y"],
        nnps="ll (PySPH default)",
    )
    if scheme == "wcsph":
        common.update(
            scheme="WCSPHScheme", kernel="WendlandQuintic", integrator="PECIntegrator",
            gamma=GAMMA, alpha=0.1, beta=0.0, hg_correction=True, update_h=False,
            adaptive_timestep=True, dt_initial=0.125 * h / C0, n_damp=50, fixed_h=False,
            boundary="dummy wall particles with continuity + TaitEOSHGCorrection",
        )
    else:
        common.update(
            scheme="SISPHScheme", kernel="QuinticSpline", integrator="SISPHIntegrator",
            alpha=0.05, pref=RHO * C0 ** 2, internal_flow=False, hg_correction=True,
            gtvf=True, symmetric=True, adaptive_timestep=False, dt=0.125 * h / VREF,
            dt_rule="0.125*h/vref", tolerance=0.05, omega=0.5, rho_cutoff=0.8,
            boundary="SISPH solid walls (SetWallVelocityNew, SetPressureSolid)",
        )
    return common


def method_name(scheme):
    return "WCSPH (Wendland quintic, PEC, no update_h)" if scheme == "wcsph" else "SISPH"


def lattice(dx):
    nx, ny = int(round(A / dx)), int(round(H_COL / dx))
    if abs(nx * dx - A) > 1e-9 or abs(ny * dx - H_COL) > 1e-9:
        raise SystemExit("error: dx=%g does not divide a=%g and 2a=%g" % (dx, A, H_COL))
    return nx, ny


# --------------------------------------------------------------------------- PySPH run
def make_particles(dx):
    import numpy as np

    nx, ny = lattice(dx)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    xf, yf = ((i + 0.5) * dx).ravel(), ((j + 0.5) * dx).ravel()
    nw, nwall = int(round(TANK_W / dx)), int(round(WALL_H / dx))
    k = np.arange(WALL_LAYERS)
    xs, ys = [], []
    # floor: under the whole tank, corners included
    xi = np.arange(-WALL_LAYERS, nw + WALL_LAYERS)
    X, K = np.meshgrid((xi + 0.5) * dx, -(k + 0.5) * dx, indexing="ij")
    xs.append(X.ravel()); ys.append(K.ravel())
    # side walls from the floor up to WALL_H
    yj = (np.arange(nwall) + 0.5) * dx
    for xw in (-(k + 0.5) * dx, TANK_W + (k + 0.5) * dx):
        X, Y = np.meshgrid(xw, yj, indexing="ij")
        xs.append(X.ravel()); ys.append(Y.ravel())
    return xf, yf, np.concatenate(xs), np.concatenate(ys)


def run_pysph(opts):
    """The PySPH run itself, in this (child) process; writes OUTDIR/pysph_run.json."""
    import numpy as np
    from pysph.base.kernels import QuinticSpline, WendlandQuintic
    from pysph.base.utils import get_particle_array
    from pysph.solver.application import Application

    S = scheme_settings(opts.scheme, opts.dx)
    dx, h = opts.dx, S["h"]
    state = {"t": 0.0, "count": 0}

    class DamBreak(Application):
        def create_scheme(self):
            if opts.scheme == "wcsph":
                from pysph.sph.scheme import WCSPHScheme
                return WCSPHScheme(
                    ["fluid"], ["boundary"], dim=2, rho0=RHO, c0=C0, h0=h, hdx=HDX,
                    gy=-G, alpha=S["alpha"], beta=S["beta"], gamma=GAMMA,
                    hg_correction=True, update_h=False)
            from pysph.sph.isph.sisph import SISPHScheme
            return SISPHScheme(
                fluids=["fluid"], solids=["boundary"], dim=2, nu=0.0, c0=C0, rho0=RHO,
                alpha=S["alpha"], gy=-G, pref=S["pref"], internal_flow=False,
                hg_correction=True, gtvf=True, symmetric=True)

        def configure_scheme(self):
            times = np.arange(1, int(round(opts.end / OUT_EVERY)) + 1) * OUT_EVERY
            kw = dict(tf=opts.end, output_at_times=list(times[times < opts.end - 1e-12]),
                      pfreq=10 ** 9)
            if opts.scheme == "wcsph":
                from pysph.sph.integrator import PECIntegrator
                self.scheme.configure(h0=h, hdx=HDX)
                kw.update(integrator_cls=PECIntegrator, kernel=WendlandQuintic(dim=2),
                          adaptive_timestep=True, n_damp=S["n_damp"], fixed_h=False,
                          dt=S["dt_initial"])
            else:
                kw.update(kernel=QuinticSpline(dim=2), dt=S["dt"],
                          adaptive_timestep=False)
            self.scheme.configure_solver(**kw)

        def create_particles(self):
            xf, yf, xb, yb = make_particles(dx)
            m = RHO * dx * dx
            fluid = get_particle_array(name="fluid", x=xf, y=yf, h=h, m=m, rho=RHO)
            boundary = get_particle_array(name="boundary", x=xb, y=yb, h=h, m=m, rho=RHO)
            self.scheme.setup_properties([fluid, boundary])
            fluid.set_output_arrays(["x", "y"])
            boundary.set_output_arrays(["x", "y"])
            return [fluid, boundary]

        def post_step(self, solver):
            state["t"], state["count"] = solver.t, solver.count
            if solver.count % 10 == 0:
                fl = self.particles[0]
                x, y = fl.get("x", only_real_particles=True), fl.get("y", only_real_particles=True)
                if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
                    raise FloatingPointError("non-finite fluid positions")
                if x.min() < -0.5 or x.max() > TANK_W + 0.5 or y.min() < -0.5:
                    raise FloatingPointError("fluid particles left the tank")

    outdir = os.path.abspath(opts.outdir)
    pdir = os.path.join(outdir, "warmup" if opts._child == "warmup" else PYSPH_SUB)
    argv = ["-d", pdir, "-q", "--openmp" if opts.threads > 1 else "--no-openmp"]
    if opts._child == "warmup":
        argv += ["--max-steps", "2", "--disable-output"]
    app = DamBreak(fname=FNAME)
    info = {"pysph_argv": argv, "scheme": opts.scheme, "dx": dx}
    t0 = time.time()
    app.setup(argv)
    info["setup_s"] = time.time() - t0
    info.update(compiled_modules(app, t0))
    solver = app.solver
    info["solver"] = {k: _plain(getattr(solver, k, None)) for k in (  # dt: at setup
        "dt", "tf", "cfl", "adaptive_timestep", "n_damp", "fixed_h", "pfreq")}
    info["solver"]["kernel"] = type(solver.kernel).__name__
    info["solver"]["integrator"] = type(solver.integrator).__name__
    info["scheme_update_h"] = getattr(app.scheme, "update_h", None)
    info["n_fluid"] = int(app.particles[0].get_number_of_particles())
    info["n_wall"] = int(app.particles[1].get_number_of_particles())
    status = "ok"
    info["loadavg_before"] = os.getloadavg()[0]
    t1, c1 = time.time(), time.process_time()
    try:
        solver.solve(show_progress=False)
    except Exception as exc:  # noqa: BLE001 -- any solver failure is a failed run
        status = "failed: %s: %s at t=%.4f s (step %d)" % (
            type(exc).__name__, str(exc).splitlines()[0] if str(exc) else "",
            state["t"], state["count"])
    info["wall_s"] = time.time() - t1
    info["cpu_s"] = time.process_time() - c1
    info["loadavg_after"] = os.getloadavg()[0]
    info["time_steps"] = int(solver.count)
    info["t_reached"] = float(solver.t)
    if status == "ok" and opts._child == "timed" and solver.t < opts.end - 1e-9:
        status = "failed: stopped at t=%.4f s (step %d)" % (solver.t, solver.count)
    info["status"] = status
    name = "warmup.json" if opts._child == "warmup" else "pysph_run.json"
    with open(os.path.join(outdir, name), "w") as f:
        json.dump(info, f, indent=1)
    if status != "ok":
        print(status, file=sys.stderr)
        return 1
    return 0


def _plain(v):
    return v if isinstance(v, (int, float, bool, str, type(None))) else str(v)


def compiled_modules(app, t_start):
    """Each generated extension of the solver: its file, whether it was built in this
    process (mtime after t_start) and whether it is an OpenMP build."""
    from compyle.config import get_config

    mods = []
    for ae in app.solver.acceleration_evals:
        m = sys.modules.get(type(ae.c_acceleration_eval).__module__)
        so = getattr(m, "__file__", None)
        if not so or any(d["so"] == so for d in mods):
            continue
        pyx = os.path.splitext(os.path.splitext(so)[0])[0] + ".pyx"
        with open(so, "rb") as f:
            gomp = b"GOMP_" in f.read()
        prange = None
        if os.path.exists(pyx):
            with open(pyx) as f:
                prange = "from cython.parallel import parallel, prange" in f.read()
        mods.append(dict(so=so, built_now=os.path.getmtime(so) >= t_start,
                         links_gomp=gomp, pyx_uses_prange=prange))
    try:
        from pysph.base.omp_threads import get_number_of_threads
        nthreads = int(get_number_of_threads())
    except Exception:  # noqa: BLE001
        nthreads = None
    return {"use_openmp": bool(get_config().use_openmp), "omp_max_threads": nthreads,
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"), "modules": mods}


# --------------------------------------------------------------------------- post
def run_spacing(outdir):
    """The run's dx, from OUTDIR/result.json (or pysph_run.json if the driver is
    still running), so that ``--post OUTDIR`` alone uses the spacing of the run."""
    for name, key in (("result.json", "spacing_m"), ("pysph_run.json", "dx")):
        try:
            with open(os.path.join(outdir, name)) as f:
                return float(json.load(f)[key])
        except (OSError, KeyError, ValueError, TypeError):
            continue
    raise SystemExit("error: --post %s: no result.json/pysph_run.json to take dx "
                     "from; pass --dx" % outdir)


def post(outdir, dx):
    """Front per output (project python: needs scipy); writes front.csv, front.json."""
    import numpy as np

    sys.path.insert(0, HERE)
    from front import particle_front

    rows = []
    for fn in glob.glob(os.path.join(outdir, PYSPH_SUB, FNAME + "_*.npz")):
        with np.load(fn, allow_pickle=True) as d:
            t = float(d["solver_data"].item()["t"])
            fl = d["particles"].item()["fluid"]["arrays"]
            x, y = np.asarray(fl["x"], float), np.asarray(fl["y"], float)
        rows.append((t, particle_front(x, y, dx), x.size))
    rows.sort()
    with open(os.path.join(outdir, "front.csv"), "w") as f:
        f.write("t_s,x_m\n")
        for t, xf, _ in rows:
            f.write("%.6f,%.6f\n" % (t, xf))
    info = {"n_outputs": len(rows), "t_last": rows[-1][0] if rows else None,
            "front_t0": rows[0][1] if rows else None,
            "n_fluid_outputs": sorted({n for _, _, n in rows})}
    with open(os.path.join(outdir, "front.json"), "w") as f:
        json.dump(info, f)
    print("front.csv: %d outputs, t0 front %s, last t %s" % (
        len(rows), info["front_t0"], info["t_last"]))
    return 0 if rows else 1


# --------------------------------------------------------------------------- driver
def child(opts, kind, log):
    cmd = [sys.executable, os.path.abspath(__file__), opts.outdir, "--scheme", opts.scheme,
           "--dx", repr(opts.dx), "--threads", str(opts.threads), "--end", repr(opts.end),
           "--_child", kind]
    env = dict(os.environ, OMP_NUM_THREADS=str(opts.threads))
    with open(log, "w") as f:
        try:
            p = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env=env,
                               timeout=opts.timeout)
            return p.returncode
        except subprocess.TimeoutExpired:
            return "timeout"


def last_line(path):
    try:
        with open(path, errors="replace") as f:
            lines = [s.strip() for s in f if s.strip()]
        return lines[-1][:300] if lines else ""
    except OSError:
        return ""


def driver(opts, command):
    import shutil

    outdir = os.path.abspath(opts.outdir)
    os.makedirs(outdir, exist_ok=True)
    for sub in (PYSPH_SUB, "warmup"):
        shutil.rmtree(os.path.join(outdir, sub), ignore_errors=True)
    for name in ("front.csv", "front.json", "result.json", "pysph_run.json", "warmup.json"):
        if os.path.exists(os.path.join(outdir, name)):
            os.remove(os.path.join(outdir, name))
    nx, ny = lattice(opts.dx)
    n_all = sum(len(v) for v in make_particles(opts.dx)[::2])
    S = scheme_settings(opts.scheme, opts.dx)
    S["openmp"] = opts.threads > 1
    S["OMP_NUM_THREADS"] = opts.threads
    res = {"tool": "PySPH 1.0b2", "method": method_name(opts.scheme),
           "resolution": "dx=%gmm" % (opts.dx * 1e3), "spacing_m": opts.dx,
           "workers": opts.threads, "worker_kind": "threads", "size": n_all,
           "size_kind": "particles", "n_fluid": nx * ny, "end_time_s": opts.end,
           "wall_s": None, "time_steps": None, "status": None, "command": command,
           "settings": S}

    def finish(status):
        res["status"] = status
        with open(os.path.join(outdir, "result.json"), "w") as f:
            json.dump(res, f, indent=1)
        if status != "ok":
            print("pysph_dam_break: %s" % status, file=sys.stderr)
            return 1
        print("pysph_dam_break: ok, %s steps, %.1f s" % (res["time_steps"], res["wall_s"]))
        return 0

    # 1. untimed warm-up compile
    t0 = time.time()
    rc = child(opts, "warmup", os.path.join(outdir, "warmup.log"))
    S["warmup"] = {"what": "untimed child run with the same options, --max-steps 2, "
                   "--disable-output, to build/load ~/.pysph's cached extension before "
                   "the timed run", "wall_s": round(time.time() - t0, 2), "rc": rc}
    if rc != 0:
        return finish("failed: warm-up run: rc=%s: %s" % (
            rc, last_line(os.path.join(outdir, "warmup.log"))))
    # 2. timed run
    log = os.path.join(outdir, "pysph.log")
    rc = child(opts, "timed", log)
    run_json = os.path.join(outdir, "pysph_run.json")
    info = {}
    if os.path.exists(run_json):
        with open(run_json) as f:
            info = json.load(f)
        res["wall_s"] = info["wall_s"]
        res["time_steps"] = info["time_steps"]
        res["size"] = info["n_fluid"] + info["n_wall"]
        res["n_fluid"] = info["n_fluid"]
        S["n_wall"] = info["n_wall"]
        S["setup_s"] = round(info["setup_s"], 3)
        S["cpu_s"] = round(info["cpu_s"], 3)
        S["cpu_s_scope"] = "process CPU time (all threads) of the same solve"
        S["loadavg_1min"] = [info["loadavg_before"], info["loadavg_after"]]
        S["solver"] = info["solver"]          # its dt: the dt at setup (initial)
        if info["time_steps"]:
            S["mean_dt_s"] = info["t_reached"] / info["time_steps"]
        S["compile"] = {k: info[k] for k in ("use_openmp", "omp_max_threads",
                                              "OMP_NUM_THREADS", "modules")}
        S["pysph_argv"] = info["pysph_argv"]
        S["wall_s_scope"] = "PySPH Solver.solve() incl. output writes; setup excluded"
        status = info["status"]
    elif rc == "timeout":
        status = "failed: timed out after %s s" % opts.timeout
    else:
        status = "failed: rc=%s: %s" % (rc, last_line(log))
    if status == "ok":
        mods = info.get("modules", [])
        if any(m["built_now"] for m in mods):
            status = "failed: timed run compiled its extension (cache not warm)"
        elif opts.threads > 1 and not (info.get("use_openmp") and mods and all(
                m["links_gomp"] and m["pyx_uses_prange"] for m in mods)):
            status = "failed: --threads %d but the extension is not an OpenMP build" % (
                opts.threads)
    # 3. front, with the project's python (also for a failed run: up to where it got)
    prc = subprocess.run([opts.post_python, os.path.abspath(__file__), "--post", outdir,
                          "--dx", repr(opts.dx)], capture_output=True, text=True)
    fj = os.path.join(outdir, "front.json")
    if os.path.exists(fj):
        with open(fj) as f:
            S["front"] = json.load(f)
        if status != "ok" and S["front"].get("t_last") is not None and \
                "t=" not in status:
            status += " (last output t=%.3f s)" % S["front"]["t_last"]
    if prc.returncode != 0 and status == "ok":
        status = "failed: post-processing: %s" % (
            (prc.stderr.strip().splitlines() or ["rc=%d" % prc.returncode])[-1])
    return finish(status)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("outdir", nargs="?")
    p.add_argument("--scheme", choices=["wcsph", "sisph"], default="wcsph")
    p.add_argument("--dx", type=float, default=None,
                   help="particle spacing (m), default 0.012; with --post, default: "
                   "the spacing_m of OUTDIR/result.json")
    p.add_argument("--threads", type=int, choices=[1, 2], default=1)
    p.add_argument("--end", type=float, default=0.35)
    p.add_argument("--timeout", type=float, default=None,
                   help="wall-clock limit (s) of the timed run; none by default")
    p.add_argument("--post", metavar="OUTDIR",
                   help="only compute front.csv from OUTDIR (the project's python)")
    p.add_argument("--post-python", default=os.path.join(REPO, ".venv", "bin", "python"))
    p.add_argument("--_child", choices=["warmup", "timed"], help=argparse.SUPPRESS)
    opts = p.parse_args(argv)
    if opts.post:
        outdir = os.path.abspath(opts.post)
        dx = opts.dx if opts.dx is not None else run_spacing(outdir)
        return post(outdir, dx)
    if opts.dx is None:
        opts.dx = 0.012
    if not opts.outdir:
        p.error("OUTDIR is required")
    if opts._child:
        return run_pysph(opts)
    command = " ".join(shlex.quote(s) for s in [sys.executable, sys.argv[0]] + argv)
    return driver(opts, command)


if __name__ == "__main__":
    sys.exit(main())
