"""Table 10's limit read every way: the CPG's torque statistics, the readings, their table."""

from __future__ import annotations

import json

import numpy as np
import pytest

from biped_mj.experiments import robustness as rb
from biped_mj.physics.config import PhysicsMode, RunConfig

FAST = PhysicsMode.named("fast")


@pytest.fixture(scope="module")
def stats():
    cfgs = [RunConfig(u0=4.5), RunConfig(u0=8.74), RunConfig(u0=3.0, ramp_deg=-7.0)]
    return rb.cpg_torque_statistics(cfgs, physics=FAST, seconds=1.5)


def test_statistics_are_consistent(stats):
    assert stats.peak.shape == (3, 6) and stats.hist.shape[:2] == (3, 6)
    assert np.all(stats.peak >= stats.peak_late) and np.all(stats.peak > 1.0)
    # every physics step of a run is one sample per joint; the late histogram is a subset
    assert np.all(stats.hist.sum(axis=2) >= stats.hist_late.sum(axis=2))
    assert stats.success[0] and np.all(stats.hist_late[0].sum(axis=1) == 1000)  # 1 s of 5e-4 s
    assert not stats.success[1]  # u0 = 8.74 falls early: no samples after the transient
    assert np.all(stats.hist[1].sum(axis=1) < 3000) and np.all(stats.hist_late[1] == 0)
    # the peak lies in the histogram's last occupied bin
    last = np.array([[np.flatnonzero(h)[-1] for h in row] for row in stats.hist])
    np.testing.assert_array_equal(last, np.floor(stats.peak / rb.HIST_STEP).astype(int))


def test_readings_cross_every_choice(stats):
    dec = np.abs(np.random.default_rng(0).normal(0, 50, (2, 100, 6)))
    readings = rb.limit_readings(stats, dec, 0.25)
    names = {r["name"] for r in readings}
    assert len(names) == len(readings) == 2 * (2 * 4 + 4)  # (patterns x stats + decimated) x 2
    by = {r["name"]: r for r in readings}
    per, one = by["physics-all-peak-per_joint"], by["physics-all-peak-one"]
    np.testing.assert_allclose(per["statistic_nm"], stats.peak.max(axis=0), rtol=1e-6)
    assert one["limits"] == [max(per["limits"])] * 6
    np.testing.assert_allclose(per["limits"], 0.25 * np.array(per["statistic_nm"]), rtol=1e-6)
    p99, p999 = by["physics-all-p99-per_joint"], by["physics-all-p99.9-per_joint"]
    assert all(a <= b <= c + 1e-9 for a, b, c in zip(p99["statistic_nm"], p999["statistic_nm"],
                                                     per["statistic_nm"], strict=True))
    np.testing.assert_allclose(by["decimated-successful-peak-per_joint"]["statistic_nm"],
                               dec.reshape(-1, 6).max(axis=0), rtol=1e-6)  # fmt: skip
    with pytest.raises(ValueError, match="fraction"):
        rb.limit_readings(stats, None, 1.5)


def test_readings_table_ranks_by_the_paper(tmp_path, stats):
    from biped_mj.cli import main
    from biped_mj.experiments.grid import SweepSettings

    readings = rb.limit_readings(stats, None, 0.25)[:2]
    path = tmp_path / "readings.json"
    path.write_text(json.dumps({"grid": "x", "physics": FAST.to_dict(), "readings": readings}))
    ctrls = {"cpg": rb.ControllerSpec("cpg", "cpg")}
    levels = [r["limits"] for r in readings]
    cells = rb.table_cells("10", ["cpg"], ["sub32_train", "sub32_val"], levels, None)
    rb.run_cells(cells, ctrls, SweepSettings(seconds=0.2, nthread=1), FAST, None, None,
                 tmp_path / "root", tmp_path / "parts", log=str)  # fmt: skip
    out = tmp_path / "t.md"
    assert main(["torque-limits-table", "--readings", str(path), "--root",
                 str(tmp_path / "root"), "--out", str(out)]) == 0  # fmt: skip
    doc = json.loads(out.with_suffix(".json").read_text())
    rms = [r["rms_pts"] for r in doc["rows"]]
    assert len(rms) == 2 and rms == sorted(rms)
    assert set(doc["rows"][0]["grids"]) == {"sub32_train", "sub32_val"}
    assert "| reading | limits Tr1..Tr6 (N m) |" in out.read_text()
    # the chosen reading's limits file, from the readings file (no simulation)
    best = doc["rows"][0]["name"]
    lim_path = tmp_path / "lim.json"
    assert main(["torque-limits", "--from-readings", str(path), "--reading", best, "--out",
                 str(lim_path)]) == 0  # fmt: skip
    lim = json.loads(lim_path.read_text())
    assert lim["reading"] == best and lim["limits"] == doc["rows"][0]["limits"]
    assert lim["joints"] == ["Tr1", "Tr2", "Tr3", "Tr4", "Tr5", "Tr6"]
    assert main(["torque-limits", "--from-readings", str(path), "--reading", "nope", "--out",
                 str(lim_path)]) == 2  # fmt: skip


def test_torque_limits_simulates_and_writes_every_reading(tmp_path):
    from biped_mj.cli import main

    out, every = tmp_path / "l.json", tmp_path / "r.json"
    assert main(["torque-limits", "--grid", "sub32_train", "--seconds", "0.3", "--physics",
                 "fast", "--threads", "1", "--readings", str(every), "--out", str(out)]) == 0
    doc, lim = json.loads(every.read_text()), json.loads(out.read_text())
    from biped_mj.experiments.grid import grid_configs

    assert lim["reading"] == rb.DEFAULT_READING
    assert doc["configs"] == len(grid_configs("sub32_train")) == lim["source"]["configs"]
    by = {r["name"]: r for r in doc["readings"]}
    assert lim["limits"] == by[rb.DEFAULT_READING]["limits"]
    assert lim["source"]["grid"] == "sub32_train" and lim["source"]["physics"]["mode"] == "fast"
