"""The drag reading of mps_petsc.analysis: C_d by interval over run.json's window."""

import json

import numpy as np
import pytest

from mps_petsc import analysis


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


def test_drag_cli_rejects_a_run_without_drag(tmp_path, capsys):
    (tmp_path / "run.json").write_text(json.dumps({}))
    (tmp_path / "diagnostics.csv").write_text("step,time,dt\n0,0.0,0.01\n1,0.01,0.01\n")
    assert analysis.main(["drag", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no cd column" in err and len(err.strip().splitlines()) == 1
