"""The drag reading of mps_petsc.post.analysis: C_d by interval over run.json's window."""

import json

import numpy as np
import pytest

from mps_petsc.post import analysis


def write_run(d, times, cd, window):
    (d / "run.json").write_text(json.dumps({"cd_window": window}))
    rows = ["step,time,dt,cd"] + [f"{k},{t!r},0.01,{c!r}" for k, (t, c) in enumerate(zip(times, cd))]
    (d / "diagnostics.csv").write_text("\n".join(rows) + "\n")


def test_drag_intervals_are_the_means_of_their_samples(tmp_path):
    times = np.round(np.arange(0, 101) * 0.01, 10)
    cd = np.where(times < 0.5, 1.0, 3.0) + np.where(np.arange(101) % 2 == 0, 0.5, -0.5)
    write_run(tmp_path, times, cd, [0.2, None])
    rows, whole = analysis.drag(str(tmp_path), 0.1)
    assert [r.start for r in rows] == pytest.approx([0.2 + 0.1 * k for k in range(8)])
    assert [r.end for r in rows] == pytest.approx([0.3 + 0.1 * k for k in range(8)])
    # 10 samples per interval, alternating ±0.5 about the level: mean = level, std = 0.5;
    # the last interval is closed and holds t = 0.9 … 1.0, 11 samples, six of them +0.5
    assert [r.samples for r in rows] == [10] * 7 + [11]
    assert [r.mean_cd for r in rows] == pytest.approx([1.0, 1.0, 1.0, 3.0, 3.0, 3.0, 3.0, 3.0 + 0.5 / 11])
    assert [r.std_cd for r in rows[:7]] == pytest.approx([0.5] * 7)
    assert sum(r.samples for r in rows) == whole.samples  # every sample in one interval
    window = cd[times >= 0.2 - 1e-12]  # t = 0.2 … 1.0, 81 samples
    assert whole.samples == 81 and whole.mean_cd == pytest.approx(window.mean())


def test_drag_last_interval_may_be_shorter(tmp_path):
    times = np.round(np.arange(0, 101) * 0.01, 10)
    write_run(tmp_path, times, np.ones(101), [0.2, None])
    rows, whole = analysis.drag(str(tmp_path), 0.3)  # 0.2–0.5, 0.5–0.8, 0.8–1.0
    assert [r.end for r in rows] == pytest.approx([0.5, 0.8, 1.0])
    assert [r.samples for r in rows] == [30, 30, 21] and whole.samples == 81


def test_drag_mean_interval_and_shedding_periods(tmp_path, capsys):
    """A lift sin(2π t / 0.5) over a 6 s window holds 12 periods: found from the
    crossings (to 1 %, the hysteresis rule on a clean sine) and St = L/(T|V|) follows;
    C_d = 2 + noise gets an interval that covers 2 and is the batch means' t-interval."""
    t = np.round(np.arange(0, 6001) * 1e-3, 10)
    rng = np.random.default_rng(1)
    cd = 2.0 + 0.3 * rng.normal(size=len(t))
    fy = np.sin(2 * np.pi * t / 0.5)
    (tmp_path / "run.json").write_text(json.dumps({"cd_window": [0.0, None],
        "case": {"diagnostics": {"drag": {"length": 0.1, "velocity": [-1.0, 0.0]}}}}))
    rows = ["step,time,dt,fy,cd"] + [f"{k},{a!r},0.001,{b!r},{c!r}" for k, (a, b, c) in enumerate(zip(t, fy, cd))]
    (tmp_path / "diagnostics.csv").write_text("\n".join(rows) + "\n")
    m = analysis.drag_mean(str(tmp_path))
    assert m.period_s == pytest.approx(0.5, rel=0.01) and m.periods == pytest.approx(12.0, rel=0.01)
    assert m.strouhal == pytest.approx(0.1 / 0.5, rel=0.01)
    assert abs(m.mean_cd - 2.0) <= m.half_width_95 and m.half_width_95 < 0.05
    assert analysis.main(["drag", str(tmp_path), "1.0"]) == 0
    assert "the window covers 12.0 periods" in capsys.readouterr().out


def test_drag_cli_rejects_a_run_without_drag(tmp_path, capsys):
    (tmp_path / "run.json").write_text(json.dumps({}))
    (tmp_path / "diagnostics.csv").write_text("step,time,dt\n0,0.0,0.01\n1,0.01,0.01\n")
    assert analysis.main(["drag", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no cd column" in err and len(err.strip().splitlines()) == 1


def write_square_snapshots(path, cp_of, times, fluid=(), motion=lambda t: (0.0, 0.0)):
    """particles.h5 holding a 4 × 4 square body (l0 = 0.1, centre (1, 1) at t = 0, moved
    by ``motion(t)``, flow along −x) whose pressure is hydrostatic plus q·cp_of(dx, dy),
    one snapshot per time, and the fluid particles ``fluid``: (dx, dy, cp) about the
    body's centre."""
    import h5py
    import yaml

    l0, rho, g, speed, h = 0.1, 1000.0, 9.81, 2.0, 1.5
    case = {"particles": {"spacing": l0}, "physics": {"density": rho, "gravity": [0.0, -g]},
            "geometry": [{"type": "fluid_block", "min": [0.0, 0.0], "max": [3.0, h]},
                         {"type": "square_body", "center": [1.0, 1.0], "side": 4 * l0, "name": "sq"}],
            "diagnostics": {"drag": {"body": "sq", "velocity": [-speed, 0.0], "length": 4 * l0,
                                     "average_from": 0.2}}}
    off = (np.arange(4) - 1.5) * l0
    body0 = np.array([(1.0 + a, 1.0 + b) for a in off for b in off])
    q = 0.5 * rho * speed**2
    with h5py.File(path / "particles.h5", "w") as f:
        f.attrs["case"] = yaml.safe_dump(case)
        for k, t in enumerate(times):
            s = f.create_group(f"snapshots/{k}")
            s.attrs["time"] = t
            body = body0 + motion(t)
            pos = np.vstack([body, [(1.0 + a, 1.0 + b) for a, b, _ in fluid] + np.asarray(motion(t))]) if fluid else body
            d = body0 - (1.0, 1.0)
            cp = np.array([cp_of(dx, dy) for dx, dy in d]) if t >= 0.2 else np.full(len(body), 50.0)
            cp = np.concatenate([cp, [c for _, _, c in fluid]])
            kinds = np.full(len(pos), analysis.FLUID, dtype=np.int8)
            kinds[:len(body)] = analysis.BODY
            s["kind"] = kinds
            s["position"] = pos
            s["pressure"] = rho * g * (h - pos[:, 1]) + q * cp


@pytest.mark.parametrize("motion", [lambda t: (0.0, 0.0), lambda t: (-2.0 * t, 0.1 * t * t)],
                         ids=["at_rest", "moving"])
def test_body_pressure_face_means_and_shares(tmp_path, motion):
    """Upstream (+x) face C_p = 1, downstream −1, the middle of the ±y faces −0.5: the
    y faces' means hold their corners (one of each), and the shares sum to 2. Fluid in
    front of the upstream face (the face at dx = 0.2): row 1 at 0.04 and 0.07 out (C_p 2
    and 4), row 2 at 0.15 out (C_p 3); one particle beside the face's span and one
    3 l0 out are in neither row; no fluid faces the other faces, so their rows are nan.
    The same when body and fluid move together (a prescribed motion): faces and rows
    are found about the moving centre."""
    def cp_of(dx, dy):
        if dx > 0.1:
            return 1.0
        if dx < -0.1:
            return -1.0
        return -0.5 if abs(dy) > 0.1 else 7.0  # the inner 2 × 2 is not on the ring

    fluid = [(0.24, 0.05, 2.0), (0.27, -0.15, 4.0), (0.35, 0.0, 3.0), (0.25, 0.25, 99.0), (0.55, 0.0, 99.0)]
    write_square_snapshots(tmp_path, cp_of, [0.0, 0.1, 0.2, 0.3], fluid, motion)
    rows, used = analysis.body_pressure(str(tmp_path))
    assert used == 2  # the snapshots before average_from (t < 0.2) are left out
    by = {r.face: r for r in rows}
    assert set(by) == {"upstream", "downstream", "+y", "-y"}
    assert by["upstream"].mean_cp == pytest.approx(1.0) and by["downstream"].mean_cp == pytest.approx(-1.0)
    assert by["+y"].mean_cp == pytest.approx(-0.25) and by["-y"].mean_cp == pytest.approx(-0.25)
    assert by["upstream"].std_cp == pytest.approx(0.0, abs=1e-12)
    assert by["upstream"].cd_share == pytest.approx(1.0) and by["downstream"].cd_share == pytest.approx(1.0)
    assert by["+y"].cd_share == pytest.approx(0.0, abs=1e-12)
    assert sum(r.cd_share for r in rows) == pytest.approx(2.0)
    assert by["upstream"].fluid_cp == pytest.approx((3.0, 3.0))
    assert all(np.isnan(by[f].fluid_cp).all() for f in ("downstream", "+y", "-y"))


def test_body_pressure_needs_a_drag_body(tmp_path):
    import h5py

    with h5py.File(tmp_path / "particles.h5", "w") as f:
        f.attrs["case"] = "particles: {spacing: 0.1}\ngeometry: []\ndiagnostics: {}\n"
    with pytest.raises(ValueError, match="no diagnostics.drag"):
        analysis.body_pressure(str(tmp_path))
