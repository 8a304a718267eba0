"""``biped-mj tune-pid`` (eq. 26) on a tiny position data set of real CPG patterns.

Three training patterns of 0.3 s are recorded from MuJoCo rollouts of the CPG (limb angles at
100 Hz, as in ``position.h5``); the search tracks two of them for 0.3 s at 100 Hz with the
reference held, six CMA-ES evaluations. What is checked: the report, its consistency with a
re-run of the PID on the same patterns, the atomic write, and the refusal of bad inputs.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import biped_mj
from biped_mj.cli import main
from biped_mj.control.cpg import CPG, CPGParams
from biped_mj.control.pid import DEFAULT_PID, pid_settings_from_doc
from biped_mj.experiments.pid_data import pid_success
from biped_mj.experiments.simulate import simulate
from biped_mj.learning.dataset_files import SplitData, read_dataset, write_dataset
from biped_mj.learning.names import ANGLES, PID_INPUTS, POSITION_INPUTS, TORQUES
from biped_mj.learning.scaling import MinMaxScaling
from biped_mj.physics.config import RunConfig, make_engine
from biped_mj.physics.params import BodyParams, Options

CONFIGS = [RunConfig(u0=4.5, ramp_deg=0.0), RunConfig(u0=5.5, ramp_deg=1.0),
           RunConfig(u0=6.0, ramp_deg=-1.0)]  # fmt: skip
T = 30  # 0.3 s at 100 Hz
SECONDS = 0.3


def _record() -> tuple[np.ndarray, np.ndarray]:
    """(theta (3, T, 4) rad, torque (3, T, 6) N m) of the CPG at t = 0, 0.01, ... (MuJoCo)."""
    cpg = CPG(CPGParams(), n=len(CONFIGS), u0=np.array([c.u0 for c in CONFIGS]))
    cpg.physics_rate = True
    theta = np.full((len(CONFIGS), T, 4), np.nan)
    torque = np.full((len(CONFIGS), T, 6), np.nan)

    def observer(step, obs, u, engine):
        if step % 100 == 0 and step // 100 < T:
            theta[engine.ids, step // 100] = obs.theta
            torque[engine.ids, step // 100] = u

    simulate(make_engine("mujoco", CONFIGS, nthread=1), cpg, T * 0.01, observer=observer,
             stop_failed=False)  # fmt: skip
    assert np.isfinite(theta).all() and np.isfinite(torque).all()
    return theta, torque


def _write(path, scenario, x, y, in_names, out_names, in_units, out_units):
    cols = {"u0": np.array([c.u0 for c in CONFIGS]),
            "ramp_deg": np.array([c.ramp_deg for c in CONFIGS])}  # fmt: skip
    s_in = MinMaxScaling.fit(x, in_names)
    s_out = MinMaxScaling.fit(y, out_names)
    meta = {"cpg_params": CPGParams().to_dict(), "body": BodyParams().__dict__,
            "options": Options().__dict__, "seconds": SECONDS}  # fmt: skip
    return write_dataset(path, scenario, {"train": SplitData(x, y, cols)}, in_names, out_names,
                         in_units, out_units, s_in, s_out, meta=meta, command="test")  # fmt: skip


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("pid_data")
    theta, torque = _record()
    n = len(CONFIGS)
    u0 = np.array([c.u0 for c in CONFIGS])[:, None]
    ramp = np.array([c.ramp_deg for c in CONFIGS])[:, None]
    xp = np.stack([np.broadcast_to(u0, (n, T)), np.broadcast_to(ramp, (n, T)),
                   np.ones((n, T))], axis=2)  # fmt: skip
    position = _write(root / "position.h5", "position", xp, theta, POSITION_INPUTS, ANGLES,
                      ["1", "deg", "1"], ["rad"] * 4)  # fmt: skip
    pid = _write(root / "pid.h5", "pid", np.concatenate([theta, theta], axis=2), torque,
                 PID_INPUTS, TORQUES, ["rad"] * 8, ["N m"] * 6)  # fmt: skip
    return {"position": position, "pid": pid}


def _args(data_path, out, *extra):
    return ["tune-pid", "--data", str(data_path), "--out", str(out), "--patterns", "2",
            "--seconds", str(SECONDS), "--rates", "100", "--references", "hold",
            "--evaluations", "6", *extra]  # fmt: skip


def test_tune_pid_report(data, tmp_path, capsys) -> None:
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = out_dir / "pid_tuning.json"
    out.write_text("an older report")  # replaced as a whole
    assert main(_args(data["position"], out)) == 0
    # written atomically: the file replaced, no temporary file left beside it
    assert sorted(p.name for p in out_dir.iterdir()) == ["pid_tuning.json"]
    report = json.loads(out.read_text())
    fields = {"patterns", "torque_limit", "seconds", "paper_gains", "chosen", "tuned"}
    assert fields <= set(report) <= fields | {"provenance", "physics"}
    assert report["physics"] == {"mode": "exact", "integrator": "RK4", "dt": 1e-4}
    if "provenance" in report:
        prov = report["provenance"]
        assert {"version", "git_commit", "command", "created"} <= set(prov)
        assert prov["version"] == biped_mj.__version__
    assert report["patterns"] == 2 and report["seconds"] == SECONDS
    assert report["torque_limit"] is None
    assert set(report["paper_gains"]) == {"100Hz_hold"}
    paper = report["paper_gains"]["100Hz_hold"]
    assert report["chosen"] == {"rate_hz": 100.0, "reference": "hold"}
    tuned = report["tuned"]
    assert set(tuned) == {"kp", "ki", "kd", "walks"}
    assert 0 <= paper <= tuned["walks"] <= report["patterns"]
    gains = (tuned["kp"], tuned["ki"], tuned["kd"])
    assert all(math.isfinite(g) and g >= 0 for g in gains)
    if tuned["walks"] == paper:  # nothing beat the paper's gains: they are kept
        assert gains == (DEFAULT_PID["kp"], DEFAULT_PID["ki"], DEFAULT_PID["kd"])
    # stdout ends with the report itself and the file written
    *_, shown, wrote = capsys.readouterr().out.strip().splitlines()
    assert json.loads(shown) == report and wrote == f"wrote {out}"

    # the report's walks are those of its gains on the same two patterns (first and last)
    _, refs, cols = read_dataset(data["position"]).physical("train")
    pick = [0, len(refs) - 1]
    cfgs = [RunConfig(u0=float(cols["u0"][i]), ramp_deg=float(cols["ramp_deg"][i])) for i in pick]
    settings = pid_settings_from_doc(report)
    assert (settings["kp"], settings["ki"], settings["kd"]) == gains
    assert settings["rate_hz"] == 100.0 and settings["reference"] == "hold"
    ok = pid_success(refs[pick], cfgs, BodyParams(), Options(), settings, SECONDS)
    assert int(ok.sum()) == tuned["walks"]


def test_tune_pid_bad_inputs(data, tmp_path, capsys) -> None:
    out = tmp_path / "report.json"
    # a data set of another scenario
    assert main(_args(data["pid"], out)) == 2
    err = capsys.readouterr().err
    assert "position data set" in err and "'pid'" in err and len(err.strip().splitlines()) == 1
    # no such data set
    assert main(_args(tmp_path / "missing.h5", out)) == 2
    assert "missing.h5" in capsys.readouterr().err
    # an output path that cannot be written (a directory)
    (tmp_path / "a_dir").mkdir()
    assert main(_args(data["position"], tmp_path / "a_dir")) == 2
    assert "a_dir" in capsys.readouterr().err
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["a_dir"]
    assert list((tmp_path / "a_dir").iterdir()) == []


#: a per-joint limit (Tr1..Tr6, N m) that the PID's torques reach on these patterns
LIMITS = [60.0, 50.0, 40.0, 30.0, 20.0, 20.0]


def test_tune_pid_under_a_per_joint_limit(data, tmp_path, capsys) -> None:
    """Six limits (or a limits JSON): the search runs under them, and the report records
    them, so --pid-json consumers (pid_settings_from_doc) apply the same clip."""
    from biped_mj.experiments.pid_data import run_pid

    out = tmp_path / "pid_limit.json"
    assert main(_args(data["position"], out, "--torque-limit", ",".join(map(str, LIMITS)))) == 0
    report = json.loads(out.read_text())
    assert report["torque_limit"] == LIMITS
    settings = pid_settings_from_doc(report)
    assert settings["torque_limit"] == LIMITS
    # the walks reported are those of the tuned gains UNDER the limit (none of the search's
    # simulations ran without it)
    _, refs, cols = read_dataset(data["position"]).physical("train")
    pick = [0, len(refs) - 1]
    cfgs = [RunConfig(u0=float(cols["u0"][i]), ramp_deg=float(cols["ramp_deg"][i])) for i in pick]
    res, buf = run_pid(refs[pick], cfgs, BodyParams(), Options(), settings, SECONDS, record=True)
    assert int(res.success.success.sum()) == report["tuned"]["walks"]
    tr = np.abs(buf[..., 8:14]).reshape(-1, 6)
    assert np.all(tr <= np.array(LIMITS) + 1e-4)  # never over the limit, joint by joint
    assert np.isclose(tr[:, 0].max(), LIMITS[0])  # and the limit binds (Tr1 saturates)

    # the same limit from a limits JSON (`biped-mj torque-limits`), recorded with its source
    limits = tmp_path / "limits.json"
    limits.write_text(json.dumps({"limits": LIMITS, "fraction": 0.25}))
    out2 = tmp_path / "pid_limit2.json"
    assert main(_args(data["position"], out2, "--limits", str(limits))) == 0
    report2 = json.loads(out2.read_text())
    assert report2["torque_limit"] == LIMITS and report2["torque_limit_source"] == str(limits)
    assert report2["tuned"] == report["tuned"]  # the same search
    # one value for every joint is recorded as a number
    out3 = tmp_path / "pid_limit3.json"
    assert main(_args(data["position"], out3, "--torque-limit", "50", "--evaluations", "1")) == 0
    assert json.loads(out3.read_text())["torque_limit"] == 50.0
    capsys.readouterr()


@pytest.mark.parametrize(("extra", "fragments"), [
    (["--torque-limit", "1,2"], ("--torque-limit", "six")),
    (["--torque-limit", "1,2,3,4,5,-6"], ("--torque-limit", "-6")),
    (["--torque-limit", "x"], ("--torque-limit", "'x'")),
    (["--torque-limit", "5", "--limits", "LIMITS"], ("--torque-limit", "--limits", "not both")),
    (["--limits", "BAD"], ("--limits", "no six positive 'limits'")),
    (["--limits", "MISSING"], ("--limits", "missing.json", "no such file")),
])  # fmt: skip
def test_tune_pid_bad_limits(data, tmp_path, capsys, extra, fragments) -> None:
    (tmp_path / "limits.json").write_text(json.dumps({"limits": LIMITS}))
    (tmp_path / "bad.json").write_text(json.dumps({"limits": [1, 2, 3]}))
    files = {"LIMITS": "limits.json", "BAD": "bad.json", "MISSING": "missing.json"}
    extra = [str(tmp_path / files[a]) if a in files else a for a in extra]
    out = tmp_path / "report.json"
    try:
        rc = main(_args(data["position"], out, *extra))
    except SystemExit as e:  # argparse's refusal of a bad --torque-limit
        rc = e.code
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    for f in fragments:
        assert f in err, (f, err)
    assert not out.exists()
