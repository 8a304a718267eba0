"""``biped-mj rollout`` through ``biped_mj.cli.main``: the traj.npz it writes and its errors.

Every run is 0.05 s of simulated time recorded every 10 physics steps (T = 51 frames, 1 ms
apart), in a temporary directory that is also the working directory, so that a stray file
(a half-written npz, MUJOCO_LOG.TXT) would be seen.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from biped_mj import __version__
from biped_mj.cli import main
from biped_mj.physics.geometry import q_to_x
from biped_mj.physics.params import BodyParams, initial_q

T = 51
SHORT = ["--seconds", "0.05", "--every", "10"]
TORQUES = [10.0, -10.0, 5.0, -5.0, 0.0, 0.0]


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def rollout(workdir, *args: str) -> tuple[dict[str, np.ndarray], dict]:
    out = workdir / "traj.npz"
    rc = main(["rollout", *SHORT, "--out", str(out), *args])
    assert rc == 0
    assert sorted(p.name for p in workdir.iterdir()) == ["traj.npz"]
    with np.load(out) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("meta")))
    return arrays, meta


def check_common(arrays: dict[str, np.ndarray], body: BodyParams) -> None:
    assert arrays["t"].shape == (T,)
    np.testing.assert_allclose(arrays["t"], np.arange(T) * 1e-3, rtol=0, atol=1e-12)
    shapes = {"x": (T, 14), "xd": (T, 14), "q": (T, 6), "qd": (T, 6), "torque": (T, 6),
              "ground_force": (T, 4), "contact": (T, 2)}  # fmt: skip
    for name, shape in shapes.items():
        assert arrays[name].shape == shape, name
        assert arrays[name].dtype == np.float64, name
    for name in ("x", "xd", "q", "qd", "ground_force"):
        assert np.all(np.isfinite(arrays[name])), name
    # the torque row is the torque applied over the following step: none after the last frame
    assert np.all(np.isfinite(arrays["torque"][:-1]))
    # x, xd are the maximal coordinates of q, qd (with the lengths used)
    x, xd = q_to_x(arrays["q"], arrays["qd"], body)
    np.testing.assert_allclose(arrays["x"], x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(arrays["xd"], xd, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(arrays["x"][:, [0, 1, 4, 7, 10, 13]], arrays["q"])
    # the run starts in the paper's initial state and the right foot lands at about 27 ms
    np.testing.assert_allclose(arrays["q"][0], initial_q(), rtol=0, atol=1e-12)
    assert arrays["contact"][-1, 0] == 1.0 and arrays["ground_force"][-1, 1] > 0


def check_meta(meta: dict, engine: str, controller: str) -> None:
    assert meta["engine"] == engine
    assert meta["controller"] == controller
    assert meta["version"] == __version__ and meta["package"] == "biped-mj"
    assert set(meta["body"]) == {"M", "m1", "m2", "l1", "l2", "g", "b1", "b2", "bk", "kk",
                                 "kg", "bg"}  # fmt: skip
    assert set(meta["options"]) == {"ground_moment", "knee", "ankle_gate", "ankle_flight",
                                    "feedback", "stabilization", "terrain",
                                    "terrain_contact"}  # fmt: skip
    assert meta["seconds"] == 0.05 and meta["every"] == 10 and meta["dt"] == 1e-4
    assert meta["success"]["reason"] in ("slow", "ok")  # 0.05 s: too short to walk 0.6 m/s


@pytest.mark.parametrize("engine", ["mujoco", "reference"])
def test_rollout_cpg(workdir, engine, capsys):
    arrays, meta = rollout(workdir, "--engine", engine, "--u0", "6")
    check_common(arrays, BodyParams())
    assert arrays["cpg_u"].shape == arrays["cpg_v"].shape == (T, 12)
    assert np.all(arrays["cpg_u"][0] == 0) and np.all(arrays["cpg_v"][0] == 0)
    assert np.abs(arrays["cpg_u"][-1]).max() > 0.1  # the neurons moved
    check_meta(meta, engine, "cpg")
    assert meta["u0"] == 6.0 and meta["cpg"]["u0"] == 6.0
    assert meta["body"] == {k: float(v) for k, v in BodyParams().__dict__.items()}
    assert meta["options"] == {"ground_moment": True, "knee": "spring", "ankle_gate": "step",
                               "ankle_flight": "removed", "feedback": "symmetric",
                               "stabilization": 500.0, "terrain": "linear",
                               "terrain_contact": "anchor"}  # fmt: skip
    assert meta["torques"] is None
    assert meta["integrator"] == ("RK4" if engine == "mujoco" else "RK4 (reference)")
    out = capsys.readouterr().out
    assert f"wrote {workdir / 'traj.npz'} ({T} frames)" in out


def test_rollout_engines_agree(tmp_path, monkeypatch):
    """The two engines' files describe the same motion (measured: 2.5e-5 rad, 2e-6 m)."""
    runs = {}
    for engine in ("mujoco", "reference"):
        d = tmp_path / engine
        d.mkdir()
        monkeypatch.chdir(d)
        runs[engine] = rollout(d, "--engine", engine, "--u0", "6")[0]
    d = np.abs(runs["mujoco"]["q"] - runs["reference"]["q"])
    assert d[:, :2].max() < 1e-5 and d[:, 2:].max() < 1e-4


@pytest.mark.parametrize("engine", ["mujoco", "reference"])
def test_rollout_constant_torques(workdir, engine):
    arrays, meta = rollout(workdir, "--engine", engine, "--controller", "constant",
                           "--torques", "10,-10,5,-5,0,0")  # fmt: skip
    check_common(arrays, BodyParams())
    assert "cpg_u" not in arrays and "cpg_v" not in arrays
    np.testing.assert_array_equal(arrays["torque"][:-1], np.tile(TORQUES, (T - 1, 1)))
    check_meta(meta, engine, "constant")
    assert meta["torques"] == TORQUES
    assert meta["cpg"] is None


def test_rollout_zero_controller(workdir):
    arrays, meta = rollout(workdir, "--engine", "mujoco", "--controller", "zero")
    np.testing.assert_array_equal(arrays["torque"][:-1], 0.0)
    assert meta["controller"] == "zero" and meta["torques"] is None


@pytest.mark.parametrize("engine", ["mujoco", "reference"])
def test_rollout_overrides_recorded(workdir, engine):
    arrays, meta = rollout(workdir, "--engine", engine, "--set", "p_af=10", "--set", "a3=1.5",
                           "--set", "kg=10000", "--set", "l2=0.55", "--option", "knee=printed",
                           "--ramp", "-2.8", "--u0", "4.5")  # fmt: skip
    assert meta["cpg"]["p_af"] == 10.0
    assert meta["cpg"]["a3"] == 1.5
    assert meta["body"]["kg"] == 10000.0
    assert meta["body"]["l2"] == 0.55
    assert meta["options"]["knee"] == "printed"
    assert meta["ramp_deg"] == -2.8 and meta["u0"] == 4.5 and meta["cpg"]["u0"] == 4.5
    # the untouched values stay the defaults
    assert meta["cpg"]["p_ae"] == 75.0 and meta["body"]["l1"] == 0.5
    assert meta["options"]["ground_moment"] is True
    # and the run used them: x is built with l2 = 0.55 (the foot 5 cm higher)
    body = BodyParams(l2=0.55)
    x, _ = q_to_x(arrays["q"], arrays["qd"], body)
    np.testing.assert_allclose(arrays["x"], x, rtol=0, atol=1e-12)
    assert arrays["contact"][:, 0].max() == 0.0  # shorter shank: no touchdown in 0.05 s


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--engine", "nope"], "--engine"),
        (["--u0", "nan"], "--u0"),
        (["--u0", "abc"], "--u0"),
        (["--ramp", "45"], "ramp"),
        (["--set", "nope=1"], "nope"),
        (["--set", "kg"], "NAME=VALUE"),
        (["--set", "kg=inf"], "finite"),
        (["--option", "knee=bent"], "knee"),
        (["--option", "nope=1"], "nope"),
        (["--controller", "constant", "--torques", "10,-10,5,-5,0"], "6"),
        (["--controller", "constant", "--torques", "10,-10,5,-5,0,x"], "torques"),
        (["--controller", "nope"], "--controller"),
        (["--seconds", "0"], "--seconds"),
        (["--seconds", "1000"], "seconds"),
        (["--every", "0"], "every"),
        (["--mass-scale", "-1"], "--mass-scale"),
        (["--roughness", "-0.1"], "roughness"),
        (["--out", "traj.txt"], ".npz"),
    ],
)
def test_bad_arguments_exit_2_without_writing(workdir, capsys, args, fragment):
    argv = ["rollout", "--seconds", "0.05", "--out", str(workdir / "traj.npz"), *args]
    if "--seconds" in args:
        argv = ["rollout", "--out", str(workdir / "traj.npz"), *args]
    if "--out" in args:
        argv = ["rollout", "--seconds", "0.05", *args]
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse's own checks (types, choices)
        rc = e.code
    assert rc == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.count("\n") == 0 and err.startswith("biped-mj"), err
    assert "error" in err and fragment in err, err
    assert "Traceback" not in captured.err
    assert list(workdir.iterdir()) == []  # no npz, no temp file


def test_plot_alone_writes_only_the_png_and_names_it(workdir, capsys):
    """``--plot`` without ``-o`` writes the PNG only; every file written is named."""
    assert main(["rollout", *SHORT, "--plot", "gait.png"]) == 0
    assert sorted(p.name for p in workdir.iterdir()) == ["gait.png"]
    assert capsys.readouterr().out.rstrip().endswith("; wrote gait.png")
    assert main(["rollout", *SHORT, "--plot", "g2.png", "-o", "t.npz"]) == 0
    assert sorted(p.name for p in workdir.iterdir()) == ["g2.png", "gait.png", "t.npz"]
    assert capsys.readouterr().out.rstrip().endswith(f"; wrote t.npz ({T} frames) and g2.png")
    assert main(["rollout", *SHORT]) == 0  # nothing asked for: the trajectory, by default
    assert (workdir / "traj.npz").is_file()
    assert capsys.readouterr().out.rstrip().endswith(f"; wrote traj.npz ({T} frames)")


def test_help_says_what_the_reference_engine_costs(capsys):
    with pytest.raises(SystemExit):
        main(["rollout", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "the NumPy reference is slow: about 8 s of CPU per simulated second" in text


def test_rerun_command_is_one_that_works_here(tmp_path, monkeypatch):
    """The printed viewer command: `rerun` when the PATH's rerun is this environment's, else
    the environment's own (relative to the working folder when inside it)."""
    import sys

    from biped_mj.cli.common import rerun_command

    env = tmp_path / "venv" / "bin"
    env.mkdir(parents=True)
    (env / "rerun").write_text("#!/bin/sh\n")
    (env / "rerun").chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(env / "python"))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PATH", str(tmp_path / "nowhere"))
    assert rerun_command("out/walk.rrd") == "venv/bin/rerun out/walk.rrd"
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")  # outside the environment: its full path
    assert rerun_command("a b.rrd") == f"{env / 'rerun'} 'a b.rrd'"
    monkeypatch.setenv("PATH", str(env))  # activated: the plain name works
    assert rerun_command("walk.rrd") == "rerun walk.rrd"


def test_top_level_help_and_every_command_help(capsys):
    """`biped-mj --help` and each command's --help print (a docstring's "%" once broke it)."""
    from biped_mj.cli import main
    from biped_mj.cli.registry import COMMANDS

    for argv in [["--help"]] + [[name, "--help"] for name in COMMANDS]:
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 0, argv
        assert "usage: biped-mj" in capsys.readouterr().out
