"""The study tool (mps_petsc.study): study-file validation, the metrics on constructed
inputs, and one tiny study that runs end to end (dam break, 50 steps, 1 rank)."""

import csv
import json
import math
import subprocess
import sys
import types

import numpy as np
import pytest

h5py = pytest.importorskip("h5py")
pytest.importorskip("matplotlib")
yaml = pytest.importorskip("yaml")

from mps_petsc import post, study  # noqa: E402
from mps_petsc.post.plot import martin_moyce  # noqa: E402
from mps_petsc.study import metrics as study_metrics  # noqa: E402
from mps_petsc.study import report as study_report  # noqa: E402

from conftest import CASES, ROOT, _run  # noqa: E402

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DAM = str(CASES / "dam_break.yaml")


def _coarse_case(tmp_path, spacing=0.024):
    """The dam break at a coarser spacing (162 fluid particles): a second resolution
    that costs almost nothing."""
    data = yaml.safe_load((CASES / "dam_break.yaml").read_text())
    data["name"] = "dam_break_coarse"
    data["particles"]["spacing"] = spacing
    path = tmp_path / "dam_break_coarse.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def _write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


# --------------------------------------------------------------------- validation


BAD_STUDIES = [
    ("cases: [{dam}]\nfoo: 1\n", "foo: unknown key"),
    ("metric: front_rms\n", "cases: missing required key"),
    ("cases: [nowhere/none.yaml]\n", "cases: case file 'nowhere/none.yaml' not found"),
    ("cases: [{dam}]\nranks: [0]\n", "ranks: expected a list of positive integers"),
    ("cases: [{dam}]\nmetric: speed\n", "metric: unknown metric 'speed'"),
    ("cases: [{dam}]\nmetric: {{name: hydrostatic, settle: 0.2}}\n", "metric.settle: unknown parameter"),
    ("cases: [{dam}]\nvariants: {{v: [scheme.laplacian]}}\n", "variants.v: 'scheme.laplacian' is not key.path=value"),
    ("cases: [{dam}]\nvariants: {{v: [output.dir=x]}}\n", "output.dir is set by the study"),
    ("cases: [{dam}]\nsolvers: {{s: ppe_ksp_type cg}}\n", "solvers.s: PETSc options start with '-'"),
    ("cases: [{dam}]\nsolvers: {{two words: -ksp_type cg}}\n", "solvers.two words: a name is"),
    ("cases: [{dam}]\ngroups: [{{metric: none}}]\n", "groups[0].name: each group needs a name"),
    ("cases: [{dam}]\ntimeout_s: -1\n", "timeout_s: expected a positive number"),
    ("cases: [{dam}\n", "does not parse as YAML"),
    # checked against the case schema (in a child interpreter): names the variant and the key
    ("cases: [{dam}]\nvariants: {{bad: [scheme.laplacian=nope]}}\n", "variants.bad: "),
    # a case at another spacing: {case, name, overrides}
    ("cases: [{dam}, {{case: {dam}, overrides: [particles.spacing=0.024]}}]\n", "cases: two cases with the same name"),
    ("cases: [{{case: {dam}, spacing: 0.024}}]\n", "cases[0].spacing: unknown key"),
    ("cases: [{{name: x}}]\n", "cases[0].case: missing required key"),
    ("cases: [{{case: {dam}, name: two words}}]\n", "cases[0].name: a name is"),
    # ensembles (module mps_petsc.study.ensemble)
    ("cases: [{dam}]\nensemble: {{members: 1}}\n", "ensemble.members: expected an integer >= 2"),
    ("cases: [{dam}]\nensemble: {{members: 3, jitter: -1}}\n", "ensemble.jitter: expected a number >= 0"),
    ("cases: [{dam}]\nensemble: {{members: 3, jitter: 0}}\n", "ensemble: an ensemble needs a perturbation"),
    ("cases: [{dam}]\nensemble: {{members: 3, jitter: 0, ksp_rtol: [1.0e-8, 1.0e-8]}}\n", "an ensemble needs a perturbation"),
    ("cases: [{dam}]\nensemble: {{members: 3, ksp_rtol: [2]}}\n", "ensemble.ksp_rtol: expected a list of tolerances"),
    ("cases: [{dam}]\nensemble: {{members: 3, spread: 1}}\n", "ensemble.spread: unknown key"),
]


@pytest.mark.parametrize("text,expected", BAD_STUDIES)
def test_bad_study_is_one_line_and_exit_2(tmp_path, capsys, text, expected):
    path = _write(tmp_path, text.format(dam=DAM))
    assert study.main([path, "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mps_petsc.study: ")
    assert expected in err
    if "variants.bad" in expected:
        assert "scheme.laplacian: unknown value 'nope'" in err


@pytest.mark.parametrize("path", sorted((ROOT / "studies").glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_study_files_are_valid(path, tmp_path, monkeypatch, capsys):
    """Every study in studies/ passes the study check, each case with each variant's
    overrides through the case schema (a renamed key would fail here, not an hour into
    a study)."""
    monkeypatch.chdir(ROOT)  # the study files name their cases from the repository root
    assert study.main([str(path), "--dry-run", "--out", str(tmp_path)]) == 0, capsys.readouterr().err
    assert "valid" in capsys.readouterr().out


def test_missing_study_file(tmp_path, capsys):
    assert study.main([str(tmp_path / "none.yaml")]) == 2
    assert "no such study file" in capsys.readouterr().err


def test_dry_run_lists_the_matrix_and_runs_nothing(tmp_path, capsys):
    path = _write(tmp_path, f"""
name: dry
output: {tmp_path / 'out'}
cases: [{DAM}, {_coarse_case(tmp_path)}]
variants: {{a: [], b: {{scheme.laplacian: high_order_renormalised}}}}
solvers: {{cg: -ppe_ksp_type cg, gm: [-ppe_ksp_type, gmres]}}
ranks: [1, 2]
""")
    assert study.main([path, "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "valid, 16 runs" in out
    assert "scheme.laplacian=high_order_renormalised" in out and "-n 2" in out
    assert not (tmp_path / "out").exists()


def test_study_process_stays_free_of_mpi(tmp_path):
    """Initialising MPI here would make every child mpirun exit 1 silently."""
    path = _write(tmp_path, f"cases: [{DAM}]\nmetric: front_rms\n")
    code = ("import sys; from mps_petsc import study; from mps_petsc.study import report as study_report; "
            f"assert study.main([{path!r}, '--dry-run']) == 0; "
            "study_report.plot_error_vs_time; "
            "print(sorted(m for m in ('mpi4py', 'petsc4py') if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "[]"


# ------------------------------------------------------------------------ metrics


def _fake_run(outdir, case, **run_json):
    outdir.mkdir(parents=True, exist_ok=True)
    (outdir / "run.json").write_text(json.dumps({"status": "finished", "case": case, **run_json}))
    return outdir


def test_front_rms_of_the_experiment_itself_is_zero(tmp_path):
    case = yaml.safe_load((CASES / "dam_break.yaml").read_text())
    a, g = 0.216, 9.81
    T, Z = martin_moyce()
    out = _fake_run(tmp_path / "run", case)
    with open(out / "diagnostics.csv", "w") as fh:
        fh.write("step,time,dt,ksp_iterations,ksp_reason,wall_s,n_fluid,front_x\n")
        for i, (t, z) in enumerate(zip(T / math.sqrt(2 * g / a), Z)):
            fh.write(f"{i},{t!r},0.001,5,2,0.1,648,{z * a!r}\n")
    r = study_metrics.METRICS["front_rms"].evaluate(out)
    assert r.error == pytest.approx(0.0, abs=1e-12)
    shifted = study_metrics.METRICS["front_rms"].evaluate(out, shift=0.175)
    assert shifted.error > 0.01


def test_observed_order_of_second_order_errors_is_two():
    h = [0.01, 0.04, 0.02, 0.005]
    p = study_metrics.observed_orders(h, [3.0 * x**2 for x in h])
    assert math.isnan(p[1])  # the coarsest
    assert p[0] == pytest.approx(2.0) and p[2] == pytest.approx(2.0) and p[3] == pytest.approx(2.0)
    assert math.isnan(study_metrics.observed_orders([0.02, 0.01], [0.1, 0.0])[1])


def test_cd_metrics(tmp_path):
    r = study_metrics.cd_literature(_fake_run(tmp_path / "a", {}, mean_cd=2.15 * 1.1))
    assert r.error == pytest.approx(0.1) and r.value == pytest.approx(2.365)
    r = study_metrics.cd_literature(_fake_run(tmp_path / "b", {}))
    assert math.isnan(r.error) and "mean_cd" in r.note
    errs = study_metrics.relative_to_finest([0.02, 0.01, 0.005], [2.5, 2.2, 2.1])
    assert errs == pytest.approx([0.4, 0.1, 0.0])


def test_one_case_file_at_several_spacings(tmp_path):
    """A case entry {case, name, overrides}: its own overrides come first in every run
    of it (so a variant may still override them), its name labels the runs, and the
    spacing the metrics see is the resolved one."""
    path = _write(tmp_path, f"""
name: res
output: {tmp_path / 'out'}
cases:
  - {DAM}
  - {{case: {DAM}, name: dam_break_l0_024, overrides: [particles.spacing=0.024, time.dt=2.0e-3]}}
variants: {{a: [], b: [time.dt=5.0e-4]}}
""")
    runs = study.plan(study.load_study(path))
    by = {(r.case, r.variant): r for r in runs}
    assert sorted(by) == [("dam_break", "a"), ("dam_break", "b"), ("dam_break_l0_024", "a"), ("dam_break_l0_024", "b")]
    assert by["dam_break_l0_024", "b"].overrides == ["particles.spacing=0.024", "time.dt=2.0e-3", "time.dt=5.0e-4"]
    assert by["dam_break_l0_024", "a"].spacing == 0.024 and by["dam_break", "a"].spacing == 0.012
    assert by["dam_break_l0_024", "a"].outdir.name.startswith("dam_break_l0_024__a__")


def test_cd_finest_through_the_report(tmp_path):
    """The study machinery without a solver: fake run dirs with mean_cd, then the rows,
    the error against the finest resolution and the three files."""
    coarse = _coarse_case(tmp_path)
    path = _write(tmp_path, f"name: cd\noutput: {tmp_path / 'out'}\ncases: [{DAM}, {coarse}]\n"
                            "metric: cd_finest\n")
    s = study.load_study(path)
    runs = study.plan(s)
    for r, cd in zip(runs, (2.0, 2.6)):  # l0 = 0.012 (finest), 0.024
        _fake_run(r.outdir, {}, mean_cd=cd, n_particles=10, steps=5, wall_s=1.0 + cd, ranks=1)
        r.row = study_report.collect(r, {"exit_code": 0, "elapsed_s": 2.0, "timed_out": False,
                                         "load_before": 0.0})
    study_report.finish(s, runs)
    rows = list(csv.DictReader(open(tmp_path / "out" / "study.csv")))
    by_case = {row["case"]: row for row in rows}
    assert float(by_case["dam_break"]["error"]) == 0.0
    assert float(by_case["dam_break_coarse"]["error"]) == pytest.approx(0.6)
    assert float(by_case["dam_break_coarse"]["value"]) == pytest.approx(2.6)


def test_unused_petsc_options_become_a_note(tmp_path):
    """The solver's warning line names the options nobody read; the row's note says so."""
    path = _write(tmp_path, f"name: u\noutput: {tmp_path / 'out'}\ncases: [{DAM}]\nmetric: none\n")
    (run,) = study.plan(study.load_study(path))
    _fake_run(run.outdir, {}, n_particles=10, steps=5, wall_s=1.0, ranks=1)
    (run.outdir / "study.log").write_text("$ mpirun ...\n[mps] dam_break: ...\n"
                                          "mps_petsc: warning: unused PETSc options: -ppe_ksp_rtoll -foo\n")
    row = study_report.collect(run, {"exit_code": 0, "elapsed_s": 1.0, "timed_out": False, "load_before": 0.0})
    assert row["note"] == "unused PETSc options: -ppe_ksp_rtoll -foo"


def test_l2_exact_is_nan_without_the_module(monkeypatch, tmp_path):
    monkeypatch.delattr(post, "exact", raising=False)
    monkeypatch.setitem(sys.modules, "mps_petsc.post.exact", None)  # import fails
    r = study_metrics.l2_exact(tmp_path)
    assert math.isnan(r.error) and "not available" in r.note
    fake = types.SimpleNamespace(error=lambda outdir: {"l2": 0.25, "linf": 1.0})
    monkeypatch.setattr(post, "exact", fake, raising=False)
    monkeypatch.setitem(sys.modules, "mps_petsc.post.exact", fake)
    assert study_metrics.l2_exact(tmp_path).error == 0.25


def _tank_h5(path, errors, l0=0.01, n=5, times=None, permute=False):
    """A still-water particles.h5: n x n fluid particles, bottom-row pressures
    rho g (h - y) (1 + e) at snapshot k >= 1 for e in ``errors``."""
    rho, g, h = 1000.0, 9.81, n * l0
    case = {"particles": {"spacing": l0}, "physics": {"density": rho, "gravity": [0.0, -g]},
            "geometry": [{"type": "fluid_block", "min": [0.0, 0.0], "max": [h, h]}]}
    xy = np.array([[(i + 0.5) * l0, (j + 0.5) * l0] for j in range(n) for i in range(n)])
    ids = np.arange(len(xy))
    if permute:
        ids, xy = ids[::-1], xy[::-1]
    exact = rho * g * (h - xy[:, 1])
    times = times or [0.1 * k for k in range(len(errors) + 1)]
    with h5py.File(path, "w") as f:
        f.attrs["case"] = yaml.safe_dump(case)
        for k, e in enumerate([0.0] + list(errors)):
            grp = f.create_group(f"snapshots/{k}")
            grp.attrs["time"], grp.attrs["step"] = times[k], 10 * k
            grp["id"], grp["position"] = ids, xy
            grp["velocity"] = np.zeros_like(xy)
            grp["pressure"] = exact * (1.0 + e)
            grp["kind"] = np.zeros(len(xy), np.int8)
    return path


def test_hydrostatic_metric(tmp_path):
    _tank_h5(tmp_path / "particles.h5", [0.5, -0.02, 0.04])  # t = 0.1, 0.2, 0.3
    last = study_metrics.hydrostatic(tmp_path)
    assert last.error == pytest.approx(0.04) and last.value == pytest.approx(0.04)
    settled = study_metrics.hydrostatic(tmp_path, settle_time=0.2)
    assert settled.error == pytest.approx(0.03)
    assert math.isnan(study_metrics.hydrostatic(tmp_path / "none").error)


def test_pressure_difference_by_particle_id(tmp_path):
    for d in "abcd":
        (tmp_path / d).mkdir()
    _tank_h5(tmp_path / "a" / "particles.h5", [0.1])
    _tank_h5(tmp_path / "b" / "particles.h5", [0.1], permute=True)  # same, in another order
    _tank_h5(tmp_path / "c" / "particles.h5", [0.2])
    _tank_h5(tmp_path / "d" / "particles.h5", [0.1], times=[0.0, 0.5])
    assert study_metrics.max_pressure_difference(tmp_path / "a", tmp_path / "b")[:2] == (0.0, 0.0)
    d, rel, _ = study_metrics.max_pressure_difference(tmp_path / "a", tmp_path / "c")
    assert d == pytest.approx(1000 * 9.81 * 0.045 * 0.1) and rel == pytest.approx(0.1 / 1.1)
    d, _, note = study_metrics.max_pressure_difference(tmp_path / "a", tmp_path / "d")
    assert math.isnan(d) and "0.5 s" in note


# ------------------------------------------------------------------- end to end


def test_tiny_study_end_to_end(tmp_path):
    """Two resolutions (12 and 24 mm) in one group; in another, one case under the same
    solver twice (pressure difference 0) and under a solver held to one CG iteration
    (diverges: a failed row, not a failed study). 50 steps, 1 rank."""
    out = tmp_path / "out"
    path = _write(tmp_path, f"""
name: tiny
output: {out}
overrides: [time.end=0.05, diagnostics.progress_seconds=60]
ranks: [1]
metric: front_rms
groups:
  - name: resolutions
    cases: [{DAM}, {_coarse_case(tmp_path)}]
  - name: solvers
    cases: [{DAM}]
    solvers:
      cg_hypre: -ppe_ksp_type cg -ppe_pc_type hypre
      cg_hypre_again: [-ppe_ksp_type, cg, -ppe_pc_type, hypre]
      one_iteration: -ppe_ksp_type cg -ppe_pc_type none -ppe_ksp_max_it 1
""")
    p = _run([sys.executable, "-m", "mps_petsc.study", path], ROOT, 240)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    with open(out / "study.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        assert reader.fieldnames == study_report.COLUMNS
        rows = list(reader)
    assert len(rows) == 5
    ok = [r for r in rows if r["solver"] != "one_iteration"]
    for r in ok:
        assert r["status"] == "finished" and r["exit_code"] == "0", r
        for col in ("wall_s", "elapsed_s", "ksp_mean", "error", "spacing"):
            assert math.isfinite(float(r[col])) and float(r[col]) > 0, (col, r)
        assert int(r["particles"]) > 0 and int(r["steps"]) == 50
    res = {r["case"]: r for r in rows if r["group"] == "resolutions"}
    assert math.isfinite(float(res["dam_break"]["order"])) and res["dam_break_coarse"]["order"] == ""
    sol = {r["solver"]: r for r in rows if r["group"] == "solvers"}
    assert float(sol["cg_hypre"]["dp_max"]) == 0.0
    assert float(sol["cg_hypre_again"]["dp_max"]) == 0.0  # the same run twice, bit for bit
    bad = sol["one_iteration"]
    assert bad["status"] == "failed" and bad["exit_code"] == "3" and "diverged" in bad["reason"]
    md = (out / "study.md").read_text()
    assert "## Group `resolutions`" in md and "## Group `solvers`" in md
    assert "| case | l0 (m) | variant | solver | ranks |" in md and "order p" in md and "max ΔP (Pa)" in md
    assert "Runs that did not finish" in md and "one_iteration" in md
    png = (out / "error_vs_time.png").read_bytes()
    assert png.startswith(PNG_SIGNATURE) and len(png) > 5000


def test_reason_of_a_crashed_run_comes_from_its_log():
    log = ("$ mpirun -n 2 ...\n[rank 0/2] fatal error, aborting all ranks:\nTraceback ...\n"
           "petsc4py.PETSc.Error: error code 83\n[0] KSPSolve() at ./src/ksp/ksp/interface/itfunc.c:1071\n"
           "[0] Running KSP of preonly doesn't make sense with nonzero initial guess\n")
    assert study_report._log_reason(log) == "Running KSP of preonly doesn't make sense with nonzero initial guess"
    assert study_report._log_reason("mps_petsc: c.yaml: time.end: must be > 0\n") == "c.yaml: time.end: must be > 0"


# ---------------------------------------------------------------------- ensembles


def test_ensemble_dry_run_gives_each_member_its_perturbation(tmp_path, capsys):
    path = _write(tmp_path, f"""
name: ens
output: {tmp_path / 'out'}
cases: [{DAM}]
ensemble: {{members: 3, jitter: 1.0e-6, seed: 5, ksp_rtol: [1.0e-8, 1.0e-9]}}
""")
    assert study.main([path, "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "valid, 3 runs" in out
    for k, (seed, rtol) in enumerate([(5, "1e-08"), (6, "1e-09"), (7, "1e-08")]):
        line = next(ln for ln in out.splitlines() if f"__m{k:02d}" in ln and "mpirun" in ln)
        assert f"particles.jitter=1e-06 particles.seed={seed} " in line and line.endswith(f"-ppe_ksp_rtol {rtol}")


def _member(group, k, outdir, **row):
    base = {"status": "finished", "reason": "", "time": 1.0, "cd_window": math.nan, "cd_all": math.nan}
    return types.SimpleNamespace(group=group, case="sq", variant="v", solver="s", ranks=2, member=k,
                                 outdir=outdir, row={**base, **row})


def test_ensemble_summary_counts_survivors_and_spreads(tmp_path):
    """Four members, two of which stop: the fraction, the sorted failure times, the
    quantities that stopped them with their counts, and C_d's mean and sample deviation over the survivors
    (1.0 and 3.0: mean 2, std sqrt(2)) and over all four (mean 2.5)."""
    from mps_petsc.study import ensemble

    g = types.SimpleNamespace(name="g", ensemble={"members": 4, "jitter": 1e-6, "seed": 1, "ksp_rtol": None})
    runs = [_member(g, 0, tmp_path, cd_window=1.0, cd_all=1.5),
            _member(g, 1, tmp_path, status="failed", time=0.5, cd_window=2.0, cd_all=2.0,
                    reason="step 5000, t = 0.5 s: velocity blow-up: speed 20 m/s > 12 m/s (particle ids [3])"),
            _member(g, 2, tmp_path, cd_window=3.0, cd_all=2.5),
            _member(g, 3, tmp_path, status="failed", time=0.25, cd_window=4.0, cd_all=3.0,
                    reason="step 2500, t = 0.25 s: velocity blow-up: speed 14 m/s > 12 m/s (particle ids [9])")]
    (c,) = ensemble.summarise(runs)
    assert (c["members"], c["survived"], c["fraction"]) == (4, 2, 0.5)
    assert c["failure_times"] == [0.25, 0.5] and c["reasons"] == [("velocity blow-up", 2)]  # by quantity
    s = c["cd_window_survivors"]
    assert (s["n"], s["mean"], s["min"], s["max"]) == (2, 2.0, 1.0, 3.0)
    assert s["std"] == pytest.approx(math.sqrt(2.0), rel=1e-12)
    assert c["cd_window_all"]["mean"] == 2.5 and c["cd_all_survivors"]["mean"] == 2.0


def test_tiny_ensemble_end_to_end(tmp_path):
    """The square (546) for 20 steps, 2 members on 1 rank: both finish, each row has a
    finite C_d over all steps, and ensemble.md/.csv/_cd.png are written."""
    out = tmp_path / "out"
    path = _write(tmp_path, f"""
name: tiny_ensemble
output: {out}
overrides: [time.end=0.002, diagnostics.progress_seconds=60, output.every=1.0]
cases: [{CASES / 'square_546.yaml'}]
ensemble: {{members: 2, jitter: 1.0e-6}}
""")
    p = _run([sys.executable, "-m", "mps_petsc.study", path], ROOT, 240)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    with open(out / "ensemble.csv", newline="") as fh:
        (row,) = list(csv.DictReader(fh))
    assert (row["members"], row["survived"]) == ("2", "2")
    assert math.isfinite(float(row["cd_all_mean"]))
    with open(out / "study.csv", newline="") as fh:
        members = [r["member"] for r in csv.DictReader(fh)]
    assert members == ["0", "1"]
    assert "| square_546 | default | default | 1 | 2/2 |" in (out / "ensemble.md").read_text()
    assert (out / "ensemble_cd.png").read_bytes().startswith(PNG_SIGNATURE)


def test_group_runs_one_group_and_report_merges(tmp_path):
    """--group runs one group's runs only, and the tables also hold what the other groups
    finished before; --report runs nothing and rewrites the tables from what is there; an
    unknown group is a one-line error. The dam break, 10 steps, 1 rank."""
    out = tmp_path / "out"
    path = _write(tmp_path, f"""
name: grouped
output: {out}
overrides: [time.end=0.01, diagnostics.progress_seconds=60]
cases: [{DAM}]
groups:
  - {{name: a}}
  - {{name: b, variants: {{hl: [scheme.laplacian=high_order]}}}}
""")

    def rows():
        with open(out / "study.csv", newline="") as fh:
            return sorted(r["group"] for r in csv.DictReader(fh))

    p = _run([sys.executable, "-m", "mps_petsc.study", path, "--group", "a"], ROOT, 240)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert rows() == ["a"] and not (out / "runs" / "b").exists()
    p = _run([sys.executable, "-m", "mps_petsc.study", path, "--group", "b"], ROOT, 240)
    assert p.returncode == 0 and rows() == ["a", "b"]  # a's run read back, not run again
    assert "0 of 2 runs" not in p.stdout and "1 of 2 runs" in p.stdout
    (out / "study.csv").unlink()
    p = _run([sys.executable, "-m", "mps_petsc.study", path, "--report"], ROOT, 240)
    assert p.returncode == 0 and "0 of 2 runs" in p.stdout and rows() == ["a", "b"]
    p = _run([sys.executable, "-m", "mps_petsc.study", path, "--group", "c"], ROOT, 60)
    assert p.returncode == 2 and "--group: no group named c" in p.stderr


def test_report_files_replaced_whole_with_two_writers(tmp_path):
    """mps_petsc.study.atomic: two processes rewriting the same report file (two study
    groups side by side, as the study docs suggest) each put a whole file in place and
    neither fails (a shared scratch name made one die with FileNotFoundError); no
    scratch file is left behind."""
    import subprocess
    import sys

    target = tmp_path / "ensemble.md"
    script = ("import sys; from pathlib import Path; from mps_petsc.study.atomic import write_atomically\n"
              "for k in range(300):\n"
              "    write_atomically(Path(sys.argv[1]), lambda p: p.write_text(sys.argv[2] * 2000))\n")
    procs = [subprocess.Popen([sys.executable, "-c", script, str(target), tag]) for tag in "ab"]
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    text = target.read_text()
    assert text in ("a" * 2000, "b" * 2000)
    assert sorted(q.name for q in tmp_path.iterdir()) == ["ensemble.md"]
