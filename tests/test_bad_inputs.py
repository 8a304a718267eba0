"""Bad input through ``biped_mj.cli.main``: ONE line on stderr naming the bad value, exit status
2, and no output file (nor a half-written one); a bug inside keeps its traceback.

Every case runs in a temporary working directory whose whole tree is compared before and
after the command. The commands are given tiny simulations (0.01 s) in case a check fails to
fire. Tests run as root, where permission bits do not block writes: an unwritable output is a
path whose parent is a regular FILE (``blocker.txt/out.csv``), and ``os.access`` is
monkeypatched for the "not writable" branch of :func:`biped_mj.files.check_writable`.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from biped_mj.cli import main, make_parser
from biped_mj.cli.registry import COMMANDS
from biped_mj.errors import BipedError

TINY = ["--seconds", "0.01"]


@pytest.fixture
def w(tmp_path, monkeypatch):
    """A working directory with a regular file to block paths, output-named directories, a
    junk checkpoint and data file, a valid configuration CSV and a short trajectory."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "blocker.txt").write_text("a regular file\n")
    for name in ("d.csv", "d.npz", "d.mp4", "d.rrd"):
        (tmp_path / name).mkdir()
    (tmp_path / "ck.pt").write_bytes(b"not a checkpoint")
    (tmp_path / "data.h5").write_bytes(b"not a data set")
    (tmp_path / "cfg.csv").write_text("u0,ramp_deg\n5.0,0.0\n")
    return tmp_path


def snapshot(root: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(root.rglob("*"))}  # fmt: skip


def run(argv: list[str], capsys) -> tuple[int, str]:
    """(exit status, stderr) of ``main(argv)``; argparse's own refusals exit with 2 too."""
    try:
        rc = main(argv)
    except SystemExit as e:
        rc = e.code
    return rc, capsys.readouterr().err


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    assert "Traceback" not in err
    return lines[0]


def refused(argv: list[str], root: Path, capsys, *fragments: str) -> str:
    """Run ``argv``: exit 2, one line holding every fragment, the tree unchanged."""
    before = snapshot(root)
    rc, err = run(argv, capsys)
    line = one_line(err)
    assert rc == 2, (rc, err)
    for f in fragments:
        assert f in line, (f, line)
    assert snapshot(root) == before, "a file appeared or changed"
    return line


# ----------------------------------------------------------------------------- 1. CSV rows


@pytest.mark.parametrize(("row", "count"), [("5.0", "1 field"), ("5.0,1,2", "3 field")])
def test_configs_csv_row_with_missing_or_extra_fields(w, capsys, row, count):
    (w / "bad.csv").write_text(f"u0,ramp_deg\n4.5,0\n{row}\n")
    refused(["grid", "--configs", "bad.csv", *TINY, "--out", "out.csv"], w, capsys,
            "bad.csv, line 3", count)  # fmt: skip
    (w / "blank.csv").write_text("u0,ramp_deg\n4.5,\n")  # u0 and ramp_deg are required
    refused(["grid", "--configs", "blank.csv", *TINY, "--out", "out.csv"], w, capsys,
            "blank.csv, line 2", "ramp_deg")  # fmt: skip


# ----------------------------------------------------------------------------- 2. directories


DIRECTORY_CASES = {
    "grid --configs": ["grid", "--configs", "d.csv", *TINY, "--out", "out.csv"],
    "grid --out": ["grid", "--configs", "cfg.csv", *TINY, "--out", "d.csv"],
    "eval --configs": ["eval", "--pipeline", "torque", "--checkpoint", "ck.pt", "--configs",
                       "d.csv", *TINY, "--out", "out.csv"],
    "eval --out": ["eval", "--pipeline", "torque", "--checkpoint", "ck.pt", "--configs",
                   "cfg.csv", *TINY, "--out", "d.csv"],
    "rollout --out": ["rollout", *TINY, "--out", "d.npz"],
    "video --out": ["video", *TINY, "--out", "d.mp4"],
    "rerun -o": ["rerun", "ck.pt", "-o", "d.rrd"],
}  # fmt: skip


@pytest.mark.parametrize("case", DIRECTORY_CASES)
def test_directory_as_configs_or_out(w, capsys, case):
    argv = DIRECTORY_CASES[case]
    bad = argv[argv.index(case.split()[1]) + 1]
    refused(argv, w, capsys, bad, "directory")


# ----------------------------------------------------------------------------- 3. rerun files


def test_rerun_refuses_what_is_not_a_trajectory(w, capsys):
    np.savez(w / "good.npz", t=np.zeros(3), x=np.zeros((3, 14)))
    data = (w / "good.npz").read_bytes()
    (w / "good.npz").unlink()
    (w / "truncated.npz").write_bytes(data[: len(data) // 2])
    (w / "text.npz").write_text("t,x\n0,1\n")
    np.save(w / "single.npy", np.zeros(3))
    for name in ("truncated.npz", "text.npz", "single.npy"):
        line = refused(["rerun", name, "-o", "out.rrd"], w, capsys, name,
                       "not a biped-mj trajectory")  # fmt: skip
        assert "allow_pickle" not in line  # numpy's words, not ours
    np.savez(w / "partial.npz", t=np.zeros(3))  # named arrays, but not a rollout's
    refused(["rerun", "partial.npz", "-o", "out.rrd"], w, capsys, "partial.npz", "missing")


# ----------------------------------------------------------------------------- 4. writability


BLOCKED = "blocker.txt/out"
UNWRITABLE_CASES = {
    "rollout --out": ["rollout", *TINY, "--out", f"{BLOCKED}.npz"],
    "rollout --plot": ["rollout", *TINY, "--out", "o.npz", "--plot", f"{BLOCKED}.png"],
    "grid --out": ["grid", "--configs", "cfg.csv", *TINY, "--out", f"{BLOCKED}.csv"],
    "grid --map": ["grid", "--configs", "cfg.csv", *TINY, "--out", "o.csv", "--map",
                   f"{BLOCKED}.png"],
    "eval --out": ["eval", "--pipeline", "torque", "--checkpoint", "ck.pt", "--configs",
                   "cfg.csv", *TINY, "--out", f"{BLOCKED}.csv"],
    "eval --map": ["eval", "--pipeline", "torque", "--checkpoint", "ck.pt", "--configs",
                   "cfg.csv", *TINY, "--out", "o.csv", "--map", f"{BLOCKED}.png"],
    "eval --plot": ["eval", "--pipeline", "torque", "--checkpoint", "ck.pt", "--select",
                    "--plot", f"{BLOCKED}.png"],
    "video -o": ["video", *TINY, "-o", f"{BLOCKED}.mp4"],
    "rerun -o": ["rerun", "ck.pt", "-o", f"{BLOCKED}.rrd"],
    "demo --out": ["demo", *TINY, "--out", BLOCKED],
    "tune-cpg --out": ["tune-cpg", "--out", f"{BLOCKED}.json", "--seconds", "0.01",
                       "--generations", "1", "--popsize", "2", "--u0", "4.5", "--ramps=0"],
    "tune-pid --out": ["tune-pid", "--data", "data.h5", "--out", f"{BLOCKED}.json"],
    "results --out": ["results", "no_run", "--out", f"{BLOCKED}.md"],
    "datasets build --out": ["datasets", "build", "--out", BLOCKED, *TINY, "--configs-train",
                             "cfg.csv", "--configs-val", "cfg.csv", "--configs-test", "cfg.csv"],
    "train --out": ["train", "--scenario", "torque", "--data", "data.h5", "--out", BLOCKED],
}  # fmt: skip


@pytest.mark.parametrize("case", UNWRITABLE_CASES)
def test_unwritable_output_refused_before_any_work(w, capsys, case):
    refused(UNWRITABLE_CASES[case], w, capsys, BLOCKED, "blocker.txt is not a directory")


def test_output_folder_without_write_permission(w, capsys, monkeypatch):
    real = os.access

    def access(path, mode, *a, **k):  # root passes every permission check: pretend
        if Path(path).resolve() == (w / "ro").resolve() and mode & os.W_OK:
            return False
        return real(path, mode, *a, **k)

    (w / "ro").mkdir()
    monkeypatch.setattr("biped_mj.files.os.access", access)
    refused(["rollout", *TINY, "--out", "ro/x.npz"], w, capsys, "ro/x.npz", "not writable")
    refused(["grid", "--configs", "cfg.csv", *TINY, "--out", "ro/sub/x.csv"], w, capsys,
            "ro/sub/x.csv", "not writable")  # fmt: skip
    refused(["demo", *TINY, "--out", "ro/demo"], w, capsys, "ro/demo", "not writable")


# ----------------------------------------------------------------------------- 5. one line


def test_model_and_data_set_errors_are_one_line(w, capsys):
    line = refused(["rollout", "--set", "M=0", *TINY, "-o", "x.npz"], w, capsys)
    assert re.search(r"\bM\b", line) and "0" in line
    line = refused(["grid", "--configs", "cfg.csv", "--set", "M=0", *TINY, "--out", "o.csv"],
                   w, capsys)  # no o.csv, and no o.csv.parts/ either  # fmt: skip
    assert re.search(r"\bM\b", line)
    refused(["datasets", "info", str(w)], w, capsys, str(w), "directory")
    refused(["datasets", "info", "cfg.csv"], w, capsys, "cfg.csv", "not an HDF5")


ROBUSTNESS_CASES = {
    "limit of two values": (["grid", "--configs", "cfg.csv", *TINY, "--out", "o.csv",
                             "--torque-limit", "1,2"], ("--torque-limit", "six")),
    "negative joint limit": (["eval", "--pipeline", "torque", "--checkpoint", "ck.pt",
                              "--configs", "cfg.csv", *TINY, "--out", "o.csv",
                              "--torque-limit", "1,2,3,4,5,-6"], ("--torque-limit", "-6")),
    "negative terrain seed": (["grid", "--configs", "cfg.csv", *TINY, "--out", "o.csv",
                               "--terrain-seed", "-1"], ("--terrain-seed", "-1")),
    "bad roughness levels": (["robustness", "--table", "6_8", "--levels", "0,x", "--list"],
                             ("--levels", "0,x")),
    "bad seeds": (["robustness", "--table", "6_8", "--seeds", "-1", "--list"],
                  ("--seeds", "-1")),
    "unknown controller": (["robustness", "--table", "9", "--controllers", "cpg,mpc", "--list"],
                           ("--controllers", "mpc")),
    "bad grid": (["robustness", "--table", "9", "--grids", "sub2_x", "--list"],
                 ("--grids", "sub2_x")),
    "table 10 without limits": (["robustness", "--table", "10", "--list"], ("--levels",)),
    "limits file without limits": (["robustness", "--table", "10", "--limits", "cfg.csv",
                                    "--list"], ("--limits", "cfg.csv")),
    "limits on table 9": (["robustness", "--table", "9", "--limits", "x.json", "--list"],
                          ("--limits", "table 10")),
    "torque-limits fraction": (["torque-limits", "--fraction", "2", "--out", "l.json"],
                               ("--fraction", "2")),
    "torque-limits no readings": (["torque-limits", "--from-readings", "none.json", "--out",
                                   "l.json"], ("none.json",)),
    "torque-limits bad reading": (["torque-limits", "--from-readings", "cfg.csv", "--out",
                                   "l.json"], ("--from-readings", "cfg.csv")),
    "terrain reading": (["grid", "--configs", "cfg.csv", *TINY, "--out", "o.csv", "--option",
                         "terrain=spline"], ("terrain", "spline")),
    "clip without limits": (["datasets", "clip", "data.h5", "--limits", "cfg.csv", "--out",
                             "c.h5"], ("--limits", "cfg.csv")),
}  # fmt: skip


@pytest.mark.parametrize("case", ROBUSTNESS_CASES)
def test_robustness_options_refused(w, capsys, case):
    argv, fragments = ROBUSTNESS_CASES[case]
    refused(argv, w, capsys, *fragments)


# ----------------------------------------------------------------------------- 6. shared options


#: one valid command line for every command taking a shared option (--seconds, --threads,
#: --chunk), the option left out: the shared validators must refuse its bad values on each
SHARED_OPTION_CASES = {
    "grid": ["grid", "--configs", "cfg.csv", "--out", "o.csv"],
    "eval": ["eval", "--pipeline", "torque", "--checkpoint", "ck.pt", "--configs", "cfg.csv",
             "--out", "o.csv"],
    "robustness": ["robustness", "--table", "9", "--controllers", "cpg", "--list"],
    "torque-limits": ["torque-limits", "--grid", "sub8_val", "--out", "l.json"],
    "cog-zmp": ["cog-zmp", "--grids", "sub8_val", "--out", "c.json"],
    "tune-cpg": ["tune-cpg", "--out", "o.json", "--generations", "1", "--popsize", "2",
                 "--u0", "4.5", "--ramps=0"],
    "tune-pid": ["tune-pid", "--data", "data.h5", "--out", "p.json"],
    "datasets build": ["datasets", "build", "--out", "dd", "--configs-train", "cfg.csv",
                       "--configs-val", "cfg.csv", "--configs-test", "cfg.csv"],
    "train": ["train", "--scenario", "torque", "--data", "data.h5", "--out", "run"],
    "rollout": ["rollout", "--out", "x.npz"],
    "video": ["video", "--out", "x.mp4"],
    "demo": ["demo", "--out", "demo"],
    "view": ["view"],
}  # fmt: skip
#: the commands of each shared option
TAKES = {
    "--seconds": [c for c in SHARED_OPTION_CASES if c != "train"],
    "--threads": ["grid", "eval", "robustness", "torque-limits", "cog-zmp", "tune-cpg", "train"],
    "--chunk": ["grid", "eval", "robustness", "datasets build"],
}
BAD_VALUES = {
    "--seconds": [("-1", "must be > 0"), ("0", "must be > 0"), ("nan", "must be finite"),
                  ("inf", "must be finite"), ("ten", "not a number")],
    "--threads": [("-1", "must be >= 0"), ("1.5", "not an integer"), ("all", "not an integer")],
    "--chunk": [("0", "must be >= 1"), ("-3", "must be >= 1"), ("2.5", "not an integer")],
}  # fmt: skip
SHARED_BAD = [(opt, cmd, value, why) for opt, cmds in TAKES.items() for cmd in cmds
              for value, why in BAD_VALUES[opt]]  # fmt: skip


@pytest.mark.parametrize(("option", "command", "value", "why"), SHARED_BAD,
                         ids=[f"{c} {o} {v}" for o, c, v, _ in SHARED_BAD])  # fmt: skip
def test_shared_option_bad_value_refused(w, capsys, option, command, value, why):
    argv = SHARED_OPTION_CASES[command]
    refused([*argv, f"{option}={value}"], w, capsys, option, repr(value), why)


def test_every_shared_option_declared_once_with_its_validator():
    """Each command's --seconds, --threads and --chunk: the shared validator, one --threads
    default, and every command that takes the option is tested above."""
    from biped_mj.cli.common import THREADS_DEFAULT, nonneg_int, positive_float, positive_int

    types = {"--seconds": positive_float, "--threads": nonneg_int, "--chunk": positive_int}
    seen: dict[str, list[str]] = {o: [] for o in types}
    sub = next(a for a in make_parser()._actions if a.dest == "command")
    parsers = dict(sub.choices)
    parsers.update({f"datasets {k}": v for k, v in next(
        a for a in parsers.pop("datasets")._actions if a.dest == "action").choices.items()})
    for name, parser in parsers.items():
        for action in parser._actions:
            for opt in set(action.option_strings) & set(types):
                assert action.type is types[opt], (name, opt, action.type)
                if opt == "--threads":
                    assert action.default == THREADS_DEFAULT == 0, (name, action.default)
                seen[opt].append(name)
    assert {o: sorted(c) for o, c in seen.items()} == {o: sorted(c) for o, c in TAKES.items()}


def test_task_size_and_terrain_seed_refused(w, capsys):
    argv = SHARED_OPTION_CASES["grid"]
    refused([*argv, "--task-size", "0"], w, capsys, "--task-size", "'0'", "must be >= 1")
    refused([*argv, "--terrain-seed", "1.5"], w, capsys, "--terrain-seed", "not an integer")
    refused(["rollout", "--terrain-seed", "-2", "-o", "x.npz"], w, capsys, "--terrain-seed",
            "'-2'", "must be >= 0")  # fmt: skip


# ----------------------------------------------------------------------------- 7. JSON files


def test_corrupt_resume_chunk_and_pid_json_named(w, capsys):
    parts = w / "o.csv.parts"
    parts.mkdir()
    (parts / "done_00000.json").write_text('{"indices": [0], "rows": [')  # cut off by hand
    refused(["grid", "--configs", "cfg.csv", *TINY, "--out", "o.csv"], w, capsys,
            "done_00000.json", "--no-resume")  # fmt: skip
    (parts / "done_00000.json").write_text('{"indices": [0], "rows": []}')  # wrong content
    refused(["grid", "--configs", "cfg.csv", *TINY, "--out", "o.csv"], w, capsys,
            "done_00000.json", "no valid result rows")  # fmt: skip
    (parts / "manifest.json").write_text("{")
    refused(["grid", "--configs", "cfg.csv", *TINY, "--out", "o.csv"], w, capsys,
            "manifest.json", "not valid JSON")  # fmt: skip

    (w / "pid.json").write_text('{"kp": 1,')
    refused(["rollout", "--controller", "nn+pid", "--checkpoint", "ck.pt", "--pid-json",
             "pid.json", *TINY, "-o", "x.npz"], w, capsys, "pid.json", "not valid JSON")
    (w / "pid.json").write_text(json.dumps({"tuned": {"kp": 1.0}}))  # a cut-down report
    refused(["eval", "--pipeline", "nn+pid", "--checkpoint", "ck.pt", "--pid-json", "pid.json",
             "--configs", "cfg.csv", *TINY, "--out", "o2.csv"], w, capsys, "pid.json", "ki")


# ----------------------------------------------------------------------------- 8. SIGTERM


def test_sigterm_while_writing_a_video_leaves_no_temp_file(tmp_path):
    out = tmp_path / "walk.mp4"
    code = "import sys; from biped_mj.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "video", "--seconds", "0.3", "--fps", "300", "--width",
         "320", "--height", "240", "-o", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    seen = False
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            if any(tmp_path.glob(".walk.mp4.*")):  # the atomic write's temporary file
                seen = True
                proc.send_signal(signal.SIGTERM)
                break
            time.sleep(0.005)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert seen, f"the video's temporary file never appeared (exit {proc.returncode}): {err}"
    assert proc.returncode == 143, err
    assert one_line(err) == "terminated"
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_ctrl_c_in_a_grid_says_a_rerun_resumes(tmp_path):
    """Ctrl-C (SIGINT) mid-grid: exit 130, the message on a line of its own (not glued onto a
    progress bar), saying that the finished chunks are kept and a rerun resumes; it does."""
    (tmp_path / "cfg.csv").write_text("u0,ramp_deg\n" + "".join(
        f"{u},0\n" for u in (4.0, 4.5, 5.0, 5.5, 6.0, 6.5)))  # fmt: skip
    code = "import sys; from biped_mj.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "grid", "--configs", "cfg.csv", "--out", "o.csv",
            "--seconds", "3", "--chunk", "1", "--threads", "1"]  # fmt: skip
    proc = subprocess.Popen(argv, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True,  # Ctrl-C's default, even under a shell that ignores it
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    parts = tmp_path / "o.csv.parts"
    deadline = time.monotonic() + 240
    seen = False
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            if any(parts.glob("done_*.json")):  # a finished configuration was kept
                seen = True
                proc.send_signal(signal.SIGINT)
                break
            time.sleep(0.01)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert seen, f"no finished chunk appeared (exit {proc.returncode}): {err}"
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert err.endswith("\ninterrupted; its finished chunks (o.csv.parts/) are kept: rerunning "
                        "the same command resumes from them\n"), err  # fmt: skip
    kept = len(list(parts.glob("done_*.json")))
    assert kept >= 1 and not (tmp_path / "o.csv").exists()
    done = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "6 configurations" in done.stdout and (tmp_path / "o.csv").is_file()
    assert not parts.exists()  # the parts go once the results are written


def test_ctrl_c_wrapped_by_a_c_call_is_still_an_interrupt():
    """A Ctrl-C that lands in a C call which wraps it (numba's dispatch turns it into a
    SystemError) still ends the command as interrupted, not with a traceback."""
    from biped_mj import cli

    # the premise: Python's own SIGINT handler (a shell that starts pytest in the background
    # hands it SIGINT ignored, and the command then leaves Ctrl-C to that disposition)
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _ctrl_c_checks(cli)
    finally:
        signal.signal(signal.SIGINT, inherited)


def _ctrl_c_checks(cli) -> None:
    def wrapping_call():
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)  # the handler runs here
        except KeyboardInterrupt as e:
            raise SystemError("returned a result with an exception set") from e

    with pytest.raises(KeyboardInterrupt) as caught, cli._sigterm_raises():
        wrapping_call()
    assert isinstance(caught.value.__cause__, SystemError)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    with pytest.raises(SystemError), cli._sigterm_raises():  # no signal: a bug stays one
        raise SystemError("a bug")


def test_datasets_build_offers_no_physics_mode(w, capsys):
    """The data sets are recorded in the exact mode: build neither offers nor takes --physics."""
    sub = next(a for a in make_parser()._actions if a.dest == "command")
    build = next(a for a in sub.choices["datasets"]._actions if a.dest == "action")
    help_text = build.choices["build"].format_help()
    for flag in ("--physics", "--integrator", "--dt "):
        assert flag not in help_text
    assert "exact mode" in help_text
    refused(["datasets", "build", "--out", "dd", "--physics", "fast"], w, capsys,
            "unrecognized arguments: --physics fast")  # fmt: skip


# ----------------------------------------------------------------------------- 9. hidden failures


def _results_run(root: Path) -> tuple[Path, Path]:
    """A run directory as `biped-mj eval --select` leaves it, and a CPG grid folder."""

    def csv(path: Path, rows) -> None:
        lines = ["# seconds: 10.0", "u0,ramp_deg,roughness,success,reason"]
        lines += [f"{u},{r},0,{int(ok)},{'ok' if ok else 'low_hip'}" for u, r, ok in rows]
        path.write_text("\n".join(lines) + "\n")

    run = root / "run"
    (run / "eval").mkdir(parents=True)
    sel = {"epoch": 3, "pipeline": "torque", "seconds": 10.0, "scores": {"val": {}}}
    (run / "selected.json").write_text(json.dumps(sel))
    csv(run / "eval" / "val_epoch000003.csv", [(4.5, 0, 1), (5, 1, 0)])
    grids = root / "grids"
    grids.mkdir()
    csv(grids / "cpg_mujoco_val.csv", [(4.5, 0, 1), (5, 1, 1)])
    return run, grids


def test_results_checkpoint_errors_surface(w, capsys):
    run_dir, grids = _results_run(w)
    argv = ["results", str(run_dir), "--cpg", str(grids), "--out", "table.md"]
    # a missing selected.pt costs only the paper column, with a note
    rc, err = run(argv, capsys)
    assert rc == 0 and "note:" in err and "selected.pt" in err, err
    assert "1/2 (50.00 %)" in (w / "table.md").read_text()
    (w / "table.md").unlink()
    # an unreadable one is an error naming it, not a silently blank column
    (run_dir / "selected.pt").write_bytes(b"not a checkpoint")
    refused(argv, w, capsys, "selected.pt", "not a readable checkpoint")


def test_network_without_scaling_refused(tmp_path):
    from biped_mj.control.network import NetworkController
    from biped_mj.control.pipelines import LoadedNet
    from biped_mj.learning.nets import architecture, build
    from biped_mj.learning.training import save_checkpoint

    cfg = architecture("c1", 3, 2)
    net = build(cfg)
    md = {"input_names": ["a", "b", "c"], "output_names": ["u1", "u2"]}
    path = save_checkpoint(tmp_path / "unscaled.pt", net, cfg, None, md)
    for make in (lambda: NetworkController(path), lambda: LoadedNet.load(path)):
        with pytest.raises(BipedError, match=re.escape(str(path)) + ".*scaling_in"):
            make()
    with pytest.raises(BipedError, match="scaling_in or scaling_out"):
        NetworkController(net, md)
    ctrl = NetworkController(path, unscaled=True)  # explicitly physical units: allowed
    ctrl.reset(2)
    assert ctrl(np.zeros((2, 3))).shape == (2, 2)


@pytest.fixture
def patched_rollout(monkeypatch):
    make_parser()  # registers every command
    add_args, _ = COMMANDS["rollout"]

    def patch(exc: BaseException) -> None:
        def boom(args) -> int:
            raise exc

        monkeypatch.setitem(COMMANDS, "rollout", (add_args, boom))

    return patch


def test_bug_keeps_its_traceback(patched_rollout):
    patched_rollout(ValueError("operands could not be broadcast together\nshapes (3,) (4,)"))
    with pytest.raises(ValueError, match="broadcast"):  # not turned into exit status 2
        main(["rollout"])


def test_bad_input_is_one_line_exit_2(patched_rollout, capsys):
    patched_rollout(BipedError("u0 must be finite,\ngot nan"))
    rc, err = run(["rollout"], capsys)
    assert rc == 2
    assert one_line(err) == "biped-mj rollout: error: u0 must be finite, got nan"


# ----------------------------------------------------------------------------- 10. overwrite


def test_outputs_are_replaced_once_the_command_succeeded(w, capsys):
    import biped_mj.cli

    assert "REPLACES its output files" in biped_mj.cli.__doc__
    for u0 in ("4.5", "6"):  # an existing output is replaced, not refused
        rc, err = run(["rollout", *TINY, "--u0", u0, "-o", "x.npz"], capsys)
        assert rc == 0, err
        with np.load(w / "x.npz") as z:
            assert json.loads(str(z["meta"]))["u0"] == float(u0)
    # a failed command leaves the old file as it was
    refused(["rollout", *TINY, "--set", "M=0", "-o", "x.npz"], w, capsys)
    assert sorted(p.name for p in w.iterdir() if p.name.startswith(".")) == []


def test_datasets_build_force_discards_only_a_build_of_other_settings(w, capsys):
    base = ["datasets", "build", "--out", "dd", "--no-pid"]
    base += [a for s in ("train", "val", "test") for a in (f"--configs-{s}", "cfg.csv")]
    line = refused_keeping(base + ["--seconds", "0.01"], capsys)  # nothing walks in 0.01 s
    assert "walks on none" in line and "dd/.build" in line
    chunk = w / "dd" / ".build" / "train_0000.npz"
    stamp = chunk.stat().st_mtime_ns
    refused_keeping(base + ["--seconds", "0.01", "--force"], capsys)  # same settings: resumed
    assert chunk.stat().st_mtime_ns == stamp
    refused(base + ["--seconds", "0.02"], w, capsys, "dd/.build", "other settings", "--force",
            "seconds: 0.01 (saved) vs 0.02 (now)")  # fmt: skip
    refused_keeping(base + ["--seconds", "0.02", "--force"], capsys)  # other settings: discarded
    assert json.loads((w / "dd" / ".build" / "manifest.json").read_text())["seconds"] == 0.02
    assert sorted(p.name for p in (w / "dd").iterdir()) == [".build"]  # no data set file


def refused_keeping(argv: list[str], capsys) -> str:
    """Exit 2 with one line, where the command may keep resumable pieces."""
    rc, err = run(argv, capsys)
    assert rc == 2, (rc, err)
    return one_line(err)
