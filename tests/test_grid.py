"""The paper's grids and the resumable grid runner (biped_mj.experiments.grid, ``biped-mj grid``).

Every simulation here is a fraction of a second of a handful of configurations, so the file
runs in well under a minute on two loaded cores. The verdicts of such short runs are mostly
``slow`` (0.3 s is too short to average 0.6 m/s from standing); what is checked is the
machinery: one row per configuration, determinism, independence from the batch composition,
isolation of a diverging simulation, resume, the files and the command line.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from biped_mj.cli import main
from biped_mj.control.cpg import CPG, CPGParams
from biped_mj.experiments import grid as grid_mod
from biped_mj.experiments.grid import (
    PAPER_GRIDS,
    RESULT_COLUMNS,
    GridResult,
    GridSpec,
    SweepSettings,
    cpg_factory,
    grid_configs,
    grid_points,
    read_results,
    run_grid,
    write_results,
)
from biped_mj.experiments.success import SuccessCriteria
from biped_mj.physics.config import CONFIG_COLUMNS, PhysicsMode, RunConfig, make_engine
from biped_mj.viz.maps import success_map

CONFIGS = [RunConfig(u0=4.0, ramp_deg=0.0), RunConfig(u0=6.0, ramp_deg=2.0),
           RunConfig(u0=8.0, ramp_deg=-3.0), RunConfig(u0=3.0, ramp_deg=7.0)]  # fmt: skip
SECONDS = 0.3
METRICS = ("mean_speed", "min_height", "max_jump", "t_fail")


def _same(a, b, tol: float = 0.0) -> bool:
    """Equal values, NaN equal to NaN, floats within tol."""
    if isinstance(a, float) or isinstance(b, float):
        a, b = float(a), float(b)
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return a == b or abs(a - b) <= tol
    return a == b


def _assert_rows_equal(r1, r2, tol: float = 0.0) -> None:
    assert len(r1) == len(r2)
    for a, b in zip(r1, r2, strict=True):
        assert a.keys() == b.keys()
        bad = {k: (a[k], b[k]) for k in a if not _same(a[k], b[k], tol)}
        assert not bad, bad


EXACT = PhysicsMode()


def _sweep(**kw) -> SweepSettings:
    return SweepSettings(**{"seconds": SECONDS, "chunk": 2, **kw})


@pytest.fixture(scope="module")
def tiny() -> GridResult:
    return run_grid(CONFIGS, cpg_factory(), _sweep(), EXACT, progress=False)


# --------------------------------------------------------------------------- grids
def test_paper_grid_sizes_and_values():
    sizes = {"train": 1240, "val": 900, "test": 930}
    for name, n in sizes.items():
        pts = grid_points(name)
        assert pts.shape == (n, 2), name
    spec = PAPER_GRIDS["train"]
    assert (spec.n_u0, spec.n_ramp) == (40, 31)
    pts = grid_points("train")
    u = np.linspace(3.0, 10.0, 40)
    r = np.linspace(-7.0, 7.0, 31)
    # u0-major: row i * 31 + j is (u[i], r[j]); endpoints included
    np.testing.assert_array_equal(pts[:, 0], np.repeat(u, 31))
    np.testing.assert_array_equal(pts[:, 1], np.tile(r, 40))
    assert pts[0].tolist() == [3.0, -7.0] and pts[-1].tolist() == [10.0, 7.0]
    assert pts[31].tolist() == [u[1], -7.0]
    others = {"val": (2, 11, 30, -8, 8, 30), "test": (1, 12, 31, -9, 9, 30)}
    for name, (u_lo, u_hi, nu, r_lo, r_hi, nr) in others.items():
        p = grid_points(name)  # nothing coincides: the full rectangle remains
        np.testing.assert_array_equal(p[:, 0], np.repeat(np.linspace(u_lo, u_hi, nu), nr))
        np.testing.assert_array_equal(p[:, 1], np.tile(np.linspace(r_lo, r_hi, nr), nu))
    with pytest.raises(ValueError, match="unknown grid"):
        grid_points("nope")


def test_grid_configs():
    cfgs = grid_configs("val", roughness=0.01, mass_scale=1.5)
    assert len(cfgs) == 900
    assert all(c.roughness == 0.01 and c.mass_scale == 1.5 for c in cfgs)
    assert (cfgs[0].u0, cfgs[0].ramp_deg) == (2.0, -8.0)
    assert (cfgs[-1].u0, cfgs[-1].ramp_deg) == (11.0, 8.0)


def test_coincidence_removal(monkeypatch):
    """A grid that shares points with train loses exactly the shared (u0, ramp) pairs."""
    # u0: step 7/13 = 3 train steps, so its first 14 values (3..10) are train values, the other
    # 13 (beyond 10) are not; ramps: step 14/15 = 2 train steps, the first 16 (-7..7) coincide
    spec = GridSpec("overlap", (3.0, 17.0), 27, (-7.0, 21.0), 31, exclude=("train",))
    monkeypatch.setitem(PAPER_GRIDS, "overlap", spec)
    pts = grid_points("overlap")
    assert len(pts) == 27 * 31 - 14 * 16
    u, r = spec.values()
    kept = {(float(a), float(b)) for a, b in pts}
    train = {(float(a), float(b)) for a, b in grid_points("train")}
    for a in u:
        for b in r:
            shared = any(abs(a - ta) < 1e-9 and abs(b - tb) < 1e-9 for ta, tb in train)
            assert ((float(a), float(b)) in kept) != shared
    # the order of what remains is still u0-major
    assert np.all(np.diff(pts[:, 0]) >= 0)
    # shared u0 values alone (ramps elsewhere) remove nothing
    shifted = GridSpec("shifted", (3.0, 10.0), 14, (-6.9, 7.1), 16, exclude=("train",))
    monkeypatch.setitem(PAPER_GRIDS, "shifted", shifted)
    assert len(grid_points("shifted")) == 14 * 16


ISCLOSE_BUG = (
    "grid_points' np.isclose keeps the default rtol=1e-5, so tol=1e-9 is really "
    "1e-4 at u0 = 10 (biped_mj/experiments/grid.py, grid_points)"
)


def test_coincidence_tolerance_is_absolute(monkeypatch):
    spec = GridSpec("near", (10.00005, 10.00005), 1, (7.0, 7.0), 1, exclude=("train",))
    monkeypatch.setitem(PAPER_GRIDS, "near", spec)
    assert len(grid_points("near")) == 1  # 5e-5 from a train point: not a coincidence at 1e-9


# --------------------------------------------------------------------------- runner
def test_run_grid_rows(tiny):
    assert len(tiny.rows) == len(CONFIGS)
    assert tiny.configs == CONFIGS
    for cfg, row in zip(CONFIGS, tiny.rows, strict=True):
        assert set(RESULT_COLUMNS) <= set(row)
        assert {k: row[k] for k in CONFIG_COLUMNS} == cfg.to_dict()
        assert row["success"] in (0, 1)
        assert row["reason"] in ("ok", "slow", "low_hip", "jump", "foot_above_hip", "nonfinite",
                                 "unstable", "diverged")  # fmt: skip
        assert math.isfinite(row["mean_speed"]) and row["min_height"] > 0.6
    # nothing fails in 0.3 s: every simulation ran every step
    assert tiny.sim_steps == len(CONFIGS) * round(SECONDS / 1e-4)
    assert tiny.wall_seconds > 0
    assert tiny.success.dtype == bool and 0.0 <= tiny.rate <= 1.0


def test_run_grid_deterministic(tiny):
    again = run_grid(CONFIGS, cpg_factory(), _sweep(), EXACT, progress=False)
    _assert_rows_equal(tiny.rows, again.rows)


def test_run_grid_independent_of_batch_composition(tiny):
    """Chunk 1 (each simulation alone) and 4 (all together) give the chunk-2 results."""
    for chunk in (1, 4):
        other = run_grid(CONFIGS, cpg_factory(), _sweep(chunk=chunk), EXACT, progress=False)
        for a, b in zip(tiny.rows, other.rows, strict=True):
            assert a["success"] == b["success"] and a["reason"] == b["reason"]
            for k in METRICS:
                assert _same(a[k], b[k], 1e-12), (chunk, k, a[k], b[k])


def test_early_exit_counts_only_simulated_steps():
    crit = SuccessCriteria(min_hip_height=1.03)  # every one of them sinks below it by ~0.2 s
    res = run_grid(CONFIGS, cpg_factory(), _sweep(chunk=4), EXACT, criteria=crit,
                   progress=False)  # fmt: skip
    nsteps = round(SECONDS / 1e-4)
    expect = 0
    for row in res.rows:
        if row["reason"] in ("ok", "slow"):
            expect += nsteps
        else:
            assert row["t_fail"] < SECONDS
            expect += round(row["t_fail"] / 1e-4)
    assert res.sim_steps == expect < len(CONFIGS) * nsteps


def test_run_grid_reference_engine():
    res = run_grid(CONFIGS[:2], cpg_factory(), _sweep(engine="reference", seconds=0.03), EXACT,
                   progress=False)  # fmt: skip
    assert len(res.rows) == 2
    assert res.sim_steps == 2 * 300
    assert all(set(RESULT_COLUMNS) <= set(r) for r in res.rows)
    assert all(r["reason"] == "slow" and r["min_height"] > 1.0 for r in res.rows)


def test_run_grid_argument_errors():
    with pytest.raises(ValueError, match="no configurations"):
        run_grid([], cpg_factory(), _sweep(), EXACT, progress=False)
    for bad, what in (({"chunk": 0}, "chunk"), ({"nthread": -1}, "threads"),
                      ({"seconds": math.nan}, "seconds"), ({"task_size": 0}, "task size"),
                      ({"backend": "mpi"}, "backend"), ({"engine": "ode"}, "engine"),
                      ({"engine": "reference", "backend": "ray"}, "locally")):  # fmt: skip
        with pytest.raises(ValueError, match=what):
            _sweep(**bad)
    with pytest.raises(ValueError, match="exact mode"):
        run_grid(CONFIGS, cpg_factory(), _sweep(engine="reference"), PhysicsMode.named("fast"),
                 progress=False)  # fmt: skip


def test_sweep_settings_parts_dir():
    assert _sweep().parts_dir("out/r.csv") == Path("out/r.csv.parts")
    assert _sweep(resume=False).parts_dir("out/r.csv") is None


# --------------------------------------------------------------------------- divergence
ISO = [RunConfig(u0=5.0, ramp_deg=1.0), RunConfig(u0=6.0), RunConfig(u0=7.0, ramp_deg=-2.0)]
ISO_SECONDS = 0.2


def _iso_run(configs, spoil=None):
    """simulate() the configs on one MujocoEngine; ``spoil(engine, cpg)`` damages sim 1."""
    from biped_mj.experiments.simulate import simulate

    eng = make_engine("mujoco", configs)
    cpg = CPG(n=len(configs), u0=np.array([c.u0 for c in configs]))
    cpg.physics_rate = True
    if spoil is not None:
        spoil(eng, cpg)
    return simulate(eng, cpg, ISO_SECONDS, record_every=100)


@pytest.fixture(scope="module")
def iso_clean():
    return _iso_run([ISO[0], ISO[2]])


def _nan_qvel(eng, cpg):
    eng.qvel[1, 2] = np.nan


def _huge_qvel(eng, cpg):
    eng.qvel[1, 0] = 1e6


def _nan_torque_mid_run(eng, cpg):
    step = cpg.step
    count = [0]

    def spoiled(*a, **k):
        tr = step(*a, **k)
        count[0] += 1
        if count[0] == 50:  # after 5 ms: MuJoCo rejects the control and reports it
            tr[list(eng.ids).index(1)] = np.nan
        return tr

    cpg.step = spoiled


@pytest.mark.parametrize(
    "spoil, reason",
    [(_nan_qvel, "nonfinite"), (_huge_qvel, "unstable"), (_nan_torque_mid_run, "diverged")],
    ids=["nan-qvel", "huge-qvel", "nan-torque"],
)
def test_diverging_simulation_is_isolated(iso_clean, spoil, reason):
    res = _iso_run(ISO, spoil)
    s, c = res.success, iso_clean.success
    assert s.reason[1] == reason and not s.success[1]
    assert s.t_fail[1] < 0.01
    if reason == "diverged":
        assert 1 in res.reasons  # the engine's own message
    for mine, theirs in ((0, 0), (2, 1)):
        assert s.reason[mine] == c.reason[theirs]
        for k in ("mean_speed", "min_height", "max_jump"):
            assert abs(getattr(s, k)[mine] - getattr(c, k)[theirs]) <= 1e-12, k
    q, qc = res.recording.arrays()["q"], iso_clean.recording.arrays()["q"]
    np.testing.assert_allclose(q[:, [0, 2]], qc, rtol=0, atol=1e-12)
    assert np.isnan(q[-1, 1]).all()  # the failed one is not recorded any more


# --------------------------------------------------------------------------- resume
def test_resume_skips_finished_configurations(tmp_path, monkeypatch, tiny):
    parts = tmp_path / "out.csv.parts"
    first = run_grid(CONFIGS, cpg_factory(), _sweep(), EXACT, parts_dir=parts, progress=False)
    _assert_rows_equal(first.rows, tiny.rows)
    done = sorted(p.name for p in parts.glob("done_*.json"))
    assert done and (parts / "manifest.json").exists()
    saved = {}
    for name in done:
        doc = json.loads((parts / name).read_text())
        saved.update(zip(doc["indices"], doc["rows"], strict=True))
    assert sorted(saved) == list(range(len(CONFIGS)))  # every configuration, once
    lost = json.loads((parts / done[-1]).read_text())["indices"]
    (parts / done[-1]).unlink()
    calls = []
    real = grid_mod._sweep_configs

    def counting(cfgs, *a, **k):
        calls.append(len(cfgs))
        return real(cfgs, *a, **k)

    monkeypatch.setattr(grid_mod, "_sweep_configs", counting)
    again = run_grid(CONFIGS, cpg_factory(), _sweep(), EXACT, parts_dir=parts, progress=False)
    assert calls == [len(lost)]  # only the configurations of the deleted file ran again
    _assert_rows_equal(again.rows, first.rows)
    assert 0 < again.sim_steps <= len(lost) * round(SECONDS / 1e-4)  # only what ran now
    calls.clear()
    third = run_grid(CONFIGS, cpg_factory(), _sweep(), EXACT, parts_dir=parts, progress=False)
    assert calls == [] and third.sim_steps == 0
    _assert_rows_equal(third.rows, first.rows)


def test_resume_refuses_parts_of_another_job(tmp_path, monkeypatch):
    parts = tmp_path / "parts"
    run_grid(CONFIGS[:2], cpg_factory(), _sweep(seconds=0.05), EXACT, parts_dir=parts,
             progress=False)  # fmt: skip
    monkeypatch.setattr(grid_mod, "simulate", lambda *a, **k: pytest.fail("simulated"))
    monkeypatch.setattr(grid_mod, "_sweep_configs", lambda *a, **k: pytest.fail("simulated"))
    cases = [({"seconds": 0.06}, "seconds: 0.05 (saved) vs 0.06 (now)"),
             ({"chunk": 1}, "chunk: 2 (saved) vs 1 (now)"),
             ({"configs": CONFIGS[:3]}, "n: 2 (saved) vs 3 (now), configs_sha256: "),
             ({"configs": [CONFIGS[1], CONFIGS[0]]}, "configs_sha256: "),
             ({"engine": "reference"}, 'engine: "mujoco" (saved) vs "reference" (now)')]
    for kw, named in cases:
        args = {"configs": CONFIGS[:2], "seconds": 0.05, "chunk": 2, **kw}
        with pytest.raises(ValueError, match="another job") as e:
            run_grid(args.pop("configs"), cpg_factory(), _sweep(**args), EXACT, parts_dir=parts,
                     progress=False)  # fmt: skip
        # the field that differs and the ways out, not the whole manifest
        assert named in str(e.value) and "--no-resume" in str(e.value), str(e.value)
        assert len(str(e.value)) < 400, str(e.value)
    described = cpg_factory()
    described.description = {"controller": "cpg", "p_af": 10.0}
    with pytest.raises(ValueError, match="another job"):
        run_grid(CONFIGS[:2], described, _sweep(seconds=0.05), EXACT, parts_dir=parts,
                 progress=False)  # fmt: skip


def test_resume_refuses_parts_of_other_cpg_params(tmp_path, monkeypatch):
    parts = tmp_path / "parts"
    run_grid(CONFIGS[:2], cpg_factory(), _sweep(seconds=0.05), EXACT, parts_dir=parts,
             progress=False)  # fmt: skip
    monkeypatch.setattr(grid_mod, "simulate", lambda *a, **k: pytest.fail("simulated"))
    monkeypatch.setattr(grid_mod, "_sweep_configs", lambda *a, **k: pytest.fail("simulated"))
    with pytest.raises(ValueError, match=r"controller.p_af: 100.0 \(saved\) vs 10.0 \(now\)"):
        run_grid(CONFIGS[:2], cpg_factory(CPGParams(p_af=10.0)), _sweep(seconds=0.05), EXACT,
                 parts_dir=parts, progress=False)  # fmt: skip


# --------------------------------------------------------------------------- files
def test_write_read_csv_round_trip(tmp_path, tiny):
    path = tmp_path / "res.csv"
    write_results(path, tiny, {"engine": "mujoco", "seconds": SECONDS})
    text = path.read_text().splitlines()
    assert text[0] == '# engine: "mujoco"' and text[1] == f"# seconds: {SECONDS}"
    assert text[2].split(",") == list(RESULT_COLUMNS)
    back = read_results(path)
    assert len(back) == len(tiny.rows)
    for a, b in zip(back, tiny.rows, strict=True):
        assert list(a) == list(RESULT_COLUMNS)
        assert a["reason"] == b["reason"] and a["success"] == b["success"]
        assert a["terrain_seed"] == b["terrain_seed"] and isinstance(a["terrain_seed"], int)
        assert a["torque_limit"] == math.inf
        for k in ("u0", "ramp_deg", "roughness", "mass_scale") + METRICS:
            assert _same(a[k], float(b[k]), 1e-5 * max(1.0, abs(b[k]))), k  # 6 digits


def test_write_h5_round_trip(tmp_path, tiny):
    h5py = pytest.importorskip("h5py")
    path = tmp_path / "res.h5"
    write_results(path, tiny, {"engine": "mujoco"})
    with h5py.File(path) as f:
        assert json.loads(f.attrs["engine"]) == "mujoco"
        assert set(f) == set(RESULT_COLUMNS)
        reasons = [r.decode() if isinstance(r, bytes) else r for r in f["reason"][:]]
        assert reasons == [r["reason"] for r in tiny.rows]
        for col in set(RESULT_COLUMNS) - {"reason"}:
            vals = f[col][:]
            assert len(vals) == len(tiny.rows)
            for v, r in zip(vals, tiny.rows, strict=True):
                assert _same(float(v), float(r[col])), col


def test_write_results_leaves_no_partial_file(tmp_path, tiny, monkeypatch):
    with pytest.raises(ValueError, match=r"\.csv or \.h5"):
        write_results(tmp_path / "res.txt", tiny, {})
    assert list(tmp_path.iterdir()) == []
    # a CSV write that fails half way: no file, no temporary left over, an old file untouched
    old = tmp_path / "res.csv"
    old.write_text("old\n")
    calls = [0]
    real = grid_mod._fmt

    def failing(v):
        calls[0] += 1
        if calls[0] > 15:
            raise RuntimeError("disk full")
        return real(v)

    monkeypatch.setattr(grid_mod, "_fmt", failing)
    with pytest.raises(RuntimeError):
        write_results(old, tiny, {"a": 1})
    with pytest.raises(RuntimeError):
        write_results(tmp_path / "new.csv", tiny, {"a": 1})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res.csv"]
    assert old.read_text() == "old\n"
    monkeypatch.undo()
    pytest.importorskip("h5py")
    bad = GridResult(tiny.configs, [dict(tiny.rows[0], mean_speed="garbage")], 0.0, 0)
    with pytest.raises(ValueError):
        write_results(tmp_path / "res.h5", bad, {})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res.csv"]


def test_success_map_png(tmp_path, tiny):
    rows = [dict(r, success=i % 2) for i, r in enumerate(tiny.rows)]
    path = tmp_path / "map.png"
    success_map(rows, path, title="tiny")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["map.png"]


# --------------------------------------------------------------------------- command line
def _configs_csv(path: Path, header=("u0", "ramp_deg"), rows=((5.0, 0.0), (7.0, -1.5))) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return path


def test_cli_grid(tmp_path, capsys):
    cfg = _configs_csv(tmp_path / "cfg.csv")
    out, png = tmp_path / "out.csv", tmp_path / "m.png"
    rc = main(["grid", "--configs", str(cfg), "--seconds", "0.2", "--out", str(out),
               "--map", str(png)])  # fmt: skip
    assert rc == 0
    rows = read_results(out)
    assert [(r["u0"], r["ramp_deg"]) for r in rows] == [(5.0, 0.0), (7.0, -1.5)]
    assert all(r["reason"] in ("ok", "slow") and r["min_height"] > 0.6 for r in rows)
    assert png.read_bytes()[:4] == b"\x89PNG"
    header = [ln for ln in out.read_text().splitlines() if ln.startswith("# ")]
    assert any(ln.startswith("# seconds: 0.2") for ln in header)
    assert not (tmp_path / "out.csv.parts").exists()  # removed once the file is written
    assert "2 configurations" in capsys.readouterr().out


@pytest.mark.parametrize(
    "case", ["bad-out", "bad-map", "bad-column", "missing-column", "bad-value", "no-file"]
)
def test_cli_grid_errors(tmp_path, case, capsys):
    good = _configs_csv(tmp_path / "cfg.csv")
    cfg, out, extra = good, tmp_path / "out.csv", []
    if case == "bad-out":
        out = tmp_path / "out.txt"
    elif case == "bad-map":
        extra = ["--map", str(tmp_path / "m.jpg")]
    elif case == "bad-column":
        cfg = _configs_csv(tmp_path / "bad.csv", ("u0", "ramp_deg", "speed"), ((5, 0, 1),))
    elif case == "missing-column":
        cfg = _configs_csv(tmp_path / "bad.csv", ("u0",), ((5,),))
    elif case == "bad-value":
        cfg = _configs_csv(tmp_path / "bad.csv", rows=((5.0, 45.0),))  # ramp beyond 30 deg
    elif case == "no-file":
        cfg = tmp_path / "missing.csv"
    before = set(tmp_path.iterdir())
    rc = main(["grid", "--configs", str(cfg), "--seconds", "0.2", "--out", str(out), *extra])
    assert rc == 2
    assert set(tmp_path.iterdir()) == before  # no results, no map, no parts folder
    err = capsys.readouterr().err
    assert "error" in err and len(err.strip().splitlines()) == 1


def test_sub_grids_take_every_kth_point() -> None:
    from biped_mj.experiments.grid import PAPER_GRIDS, grid_points

    full = grid_points("val")
    quarter = grid_points("sub2_val")
    assert len(quarter) == 15 * 15
    u, r = PAPER_GRIDS["val"].values()
    assert set(np.round(quarter[:, 0], 9)) == set(np.round(u[::2], 9))
    assert set(np.round(quarter[:, 1], 9)) == set(np.round(r[::2], 9))
    # a sub-grid is a subset of its grid, and sub1 is the grid itself
    keys = {tuple(p) for p in np.round(full, 9)}
    assert all(tuple(p) in keys for p in np.round(quarter, 9))
    assert np.array_equal(grid_points("sub1_test"), grid_points("test"))
    with pytest.raises(ValueError, match="sub0_val"):
        grid_points("sub0_val")
