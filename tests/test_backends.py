"""The chunk backends: a local 2-CPU Ray runs real MuJoCo chunks bit-identically to the local
backend, retries a task that fails once, reports one that always fails only after the others
finished (and were handed on), and a missing Ray is a one-line BipedError.

Ray is optional (``pip install 'biped-mj[ray]'``, which ``make test`` installs): without it the
Ray tests are skipped, except under CI (``CI`` set), where a missing Ray fails them.
"""

from __future__ import annotations

import builtins
import os
import secrets
import shutil
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from biped_mj.control.cpg import CPG
from biped_mj.errors import BipedError
from biped_mj.experiments.backends import MISSING_RAY, run_chunks_local, run_chunks_ray
from biped_mj.experiments.simulate import simulate
from biped_mj.physics.config import RunConfig, make_engine
from biped_mj.physics.params import DT

SECONDS = 0.05
#: three chunks of two (u0, ramp_deg) configurations
CHUNKS = [[(3.0, -7.0), (6.5, 0.0)], [(10.0, 7.0), (4.2, 3.5)], [(8.0, -2.0), (5.0, 5.0)]]


def run_pairs(pairs: list[tuple[float, float]]) -> dict:
    """A real chunk: one MuJoCo batch (one thread) of the CPG for SECONDS, as a grid runs it."""
    cfgs = [RunConfig(u0=float(u), ramp_deg=float(r)) for u, r in pairs]
    eng = make_engine("mujoco", cfgs, None, None, DT, nthread=1)
    cpg = CPG(n=len(cfgs), u0=np.array([c.u0 for c in cfgs]))
    cpg.physics_rate = True
    res = simulate(eng, cpg, SECONDS)
    obs = eng.observe()
    return {"records": res.success.to_records(), "ids": eng.ids.tolist(), "q": obs.q.tolist(),
            "qd": obs.qd.tolist()}  # fmt: skip


def flaky(payload: tuple[list, str, str]) -> dict:
    """``run_pairs`` that fails on its first attempt (``once``: raises; ``crash``: its worker
    process dies) or on every one (``always``); each attempt appends to ``<marker>.attempts``."""
    pairs, mode, marker = payload
    with open(marker + ".attempts", "a") as f:
        f.write(f"{os.getpid()}\n")
    if mode == "always":
        raise ValueError(f"chunk {marker} always fails")
    if mode == "once" and not os.path.exists(marker):
        Path(marker).touch()
        raise RuntimeError("the first attempt fails")
    if mode == "crash" and not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return run_pairs(pairs)


def bits(x):
    """Every float as its 8 bytes: equality of ``bits`` is bit-identity (NaN included)."""
    if isinstance(x, float):
        return struct.pack("<d", x).hex()
    if isinstance(x, dict):
        return {k: bits(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [bits(v) for v in x]
    return x


def _ray():
    """The ray module: skipped where it is not installed, a failure under CI."""
    if os.environ.get("CI"):
        import ray

        return ray
    return pytest.importorskip("ray")


@pytest.fixture
def by_value():
    """Workers cannot import this test module: send its functions by value."""
    ray = _ray()
    module = sys.modules[__name__]
    ray.cloudpickle.register_pickle_by_value(module)
    yield ray
    ray.cloudpickle.unregister_pickle_by_value(module)


def test_missing_ray_is_one_biped_error(monkeypatch):
    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(BipedError) as e:
        run_chunks_ray([(0, CHUNKS[0])], run_pairs, lambda i, r: None)
    assert str(e.value) == MISSING_RAY == "--backend ray needs Ray: pip install 'biped-mj[ray]'"
    assert "\n" not in str(e.value)
    assert e.value.__cause__ is None and e.value.__suppress_context__


def test_local_use_does_not_import_ray():
    code = ("import sys, biped_mj.cli, biped_mj.experiments.backends, biped_mj.experiments.grid; "
            "print('ray' in sys.modules)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_local_backend_runs_in_order():
    seen, prog = [], []
    run_chunks_local([(5, 2), (1, 3)], lambda x: x * x, lambda i, r: seen.append((i, r)),
                     progress=lambda d, t: prog.append((d, t)))  # fmt: skip
    assert seen == [(5, 4), (1, 9)] and prog == [(1, 2), (2, 2)]
    with pytest.raises(BipedError, match="unique"):
        run_chunks_local([(0, 1), (0, 2)], abs, lambda i, r: None)
    with pytest.raises(ZeroDivisionError):  # propagates unchanged, the finished one handed on
        seen.clear()
        run_chunks_local([(0, 1), (1, 0)], lambda x: 1 / x, lambda i, r: seen.append(i))
    assert seen == [0]


def test_ray_matches_local_bit_for_bit_retries_and_reports(tmp_path, by_value):
    ray = by_value
    local: dict[int, dict] = {}
    run_chunks_local(list(enumerate(CHUNKS)), run_pairs, local.__setitem__)
    assert sorted(local) == [0, 1, 2]
    assert all(r["records"] and len(r["q"]) == 2 for r in local.values())

    once, crash, always = (str(tmp_path / k) for k in ("once", "crash", "always"))
    tasks = [(i, (pairs, "never", str(tmp_path / f"c{i}"))) for i, pairs in enumerate(CHUNKS)]
    tasks += [
        (3, (CHUNKS[1], "once", once)),
        (4, (CHUNKS[0], "always", always)),
        (5, (CHUNKS[2], "crash", crash)),
    ]
    got: list[tuple[int, dict]] = []
    prog: list[tuple[int, int]] = []
    lines: list[str] = []
    t0 = time.perf_counter()
    with pytest.raises(RuntimeError) as e:
        run_chunks_ray(tasks, flaky, lambda i, r: got.append((i, r)), address=None, num_cpus=2,
                       max_retries=2, progress=lambda d, t: prog.append((d, t)),
                       log=lines.append)  # fmt: skip
    print(f"ray run: {time.perf_counter() - t0:.1f} s")
    assert not ray.is_initialized()  # the Ray it started is shut down
    # the failure: after retries, reported with its index, raised once the others finished
    assert not isinstance(e.value, BipedError)
    assert "indices [4]" in str(e.value) and "always fails" in str(e.value)
    assert any("task 4 failed after 2 retries" in ln and "ValueError" in ln for ln in lines)
    assert len(Path(always + ".attempts").read_text().splitlines()) == 3  # 1 + 2 retries
    # every other index handed on exactly once, in completion order, before the raise
    assert sorted(i for i, _ in got) == [0, 1, 2, 3, 5]
    assert prog == [(k, 6) for k in range(1, 7)]
    # the flaky tasks were retried and succeeded (a raise, a dead worker)
    for marker in (once, crash):
        assert Path(marker).exists()
        assert len(Path(marker + ".attempts").read_text().splitlines()) == 2
    # Ray's results are the local ones, bit for bit
    results = dict(got)
    for i in range(3):
        assert bits(results[i]) == bits(local[i])
    assert bits(results[3]) == bits(local[1]) and bits(results[5]) == bits(local[2])


def test_ray_leaves_an_initialised_ray_running(by_value):
    """A Ray this process already started is used and left running."""
    ray = by_value
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        got = {}
        run_chunks_ray(list(enumerate(CHUNKS[:2])), run_pairs, got.__setitem__, log=print)
        assert ray.is_initialized() and sorted(got) == [0, 1]
        local = {}
        run_chunks_local(list(enumerate(CHUNKS[:2])), run_pairs, local.__setitem__)
        assert bits(got) == bits(local)

        def disk_full(i, r):  # the caller's part write fails: that error, at once
            raise OSError(28, "No space left on device")

        with pytest.raises(OSError, match="No space"):
            run_chunks_ray(list(enumerate(CHUNKS)), run_pairs, disk_full, log=print)
        assert ray.is_initialized()
    finally:
        ray.shutdown()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_ray_address_where_nothing_listens_is_one_line(tmp_path):
    """``--ray-address`` on a closed port: one line naming the address, exit 2, at once
    (``ray.init`` alone retried for minutes, printing its warnings). A separate process, so
    that a hang fails the test at its timeout rather than holding the suite."""
    _ray()
    address = f"127.0.0.1:{_free_port()}"  # bound, then released: nothing listens
    cfg = tmp_path / "c.csv"
    cfg.write_text("u0,ramp_deg\n4.5,0\n")
    argv = ["grid", "--configs", str(cfg), "--seconds", "0.05", "--backend", "ray",
            "--ray-address", address, "--out", str(tmp_path / "g.csv")]  # fmt: skip
    code = "import sys; from biped_mj.cli import main; sys.exit(main(sys.argv[1:]))"
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True,
                         env=env, timeout=120)  # fmt: skip
    print(f"refused in {time.perf_counter() - t0:.1f} s")
    assert out.returncode == 2, out.stderr[-3000:]
    assert out.stderr.strip() == (f"biped-mj grid: error: cannot connect to the Ray cluster at "
                                  f"'{address}': Connection refused (a TCP connection to "
                                  f"{address}, 5 s timeout)")  # fmt: skip
    assert not (tmp_path / "g.csv").exists()


def test_the_probe_lets_a_listening_address_through():
    from biped_mj.experiments.backends import probe_address

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        for address in (f"127.0.0.1:{port}", f"ray://127.0.0.1:{port}", "auto", "head"):
            probe_address(address, timeout=5)  # no error: ray.init takes it from here
    with pytest.raises(BipedError, match=f"'ray://127.0.0.1:{port}': Connection refused"):
        probe_address(f"ray://127.0.0.1:{port}", timeout=5)


#: a driver process as a user's run is one: Ray reads RAY_AUTH_MODE when it is imported
DRIVER = """
import json, sys
sys.path.insert(0, sys.argv[1])
import ray
import test_backends as tb
from biped_mj.experiments.backends import run_chunks_ray
ray.cloudpickle.register_pickle_by_value(tb)
got, lines = {}, []
run_chunks_ray(list(enumerate(tb.CHUNKS)), tb.run_pairs, got.__setitem__, address=sys.argv[2],
               log=lines.append)
print(json.dumps({"got": tb.bits(got), "lines": lines, "initialized": ray.is_initialized()}))
"""


@pytest.mark.slow
def test_ray_cluster_by_address(tmp_path):
    """``ray start --head`` with token authentication on a loopback address (127.0.0.2: Ray
    replaces 127.0.0.1 by the machine's address), two driver runs connect by HOST:PORT: the
    cluster keeps running after the first, and both get the local results bit for bit."""
    import json

    _ray()
    ray_cli = Path(sys.executable).with_name("ray")
    if not ray_cli.exists():
        ray_cli = Path(shutil.which("ray") or "ray")
    host, port = "127.0.0.2", _free_port()
    address = f"{host}:{port}"
    env = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    env.pop("RAY_ADDRESS", None)
    with open(tmp_path / "head.log", "w") as head_log:
        head = subprocess.Popen(
            [str(ray_cli), "start", "--head", "--block", f"--node-ip-address={host}",
             f"--port={port}", "--num-cpus=2", "--include-dashboard=false",
             "--disable-usage-stats"],
            stdout=head_log, stderr=subprocess.STDOUT, env=env,
        )  # fmt: skip
    try:
        local = {}
        run_chunks_local(list(enumerate(CHUNKS)), run_pairs, local.__setitem__)
        deadline = time.time() + 60
        while True:  # the head's GCS port opens after a few seconds
            with socket.socket() as s:
                if s.connect_ex((host, port)) == 0:
                    break
            assert head.poll() is None and time.time() < deadline, (
                (tmp_path / "head.log").read_text()[-2000:])  # fmt: skip
            time.sleep(0.5)
        for run in range(2):
            out = subprocess.run([sys.executable, "-c", DRIVER, str(Path(__file__).parent),
                                  address], env=env, capture_output=True, text=True,
                                 timeout=180)  # fmt: skip
            assert out.returncode == 0, f"driver run {run}: {out.stderr[-3000:]}"
            doc = json.loads(out.stdout.strip().splitlines()[-1])
            assert f"ray: connected to {address}" in doc["lines"]
            assert not doc["initialized"] and head.poll() is None  # disconnected, still up
            assert doc["got"] == json.loads(json.dumps(bits({str(k): v for k, v in
                                                             local.items()})))  # fmt: skip
    finally:
        head.terminate()  # `ray start --block` stops the processes it started on SIGTERM
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait()


def test_grid_on_ray_writes_the_local_file(tmp_path):
    """`biped-mj grid --backend ray` and a local run of the same task size: the same rows,
    and a resume folder that either backend can pick up."""
    _ray()
    from biped_mj.cli import main

    cfg = tmp_path / "c.csv"
    cfg.write_text("u0,ramp_deg\n4.5,0\n2,5\n6,-3\n1,0\n")
    common = ["grid", "--configs", str(cfg), "--seconds", "0.2", "--chunk", "2",
              "--task-size", "2", "--threads", "1"]  # fmt: skip
    assert main([*common, "--backend", "ray", "--out", str(tmp_path / "ray.csv")]) == 0
    assert main([*common, "--out", str(tmp_path / "local.csv")]) == 0

    def rows(name):
        return [ln for ln in (tmp_path / name).read_text().splitlines() if not ln.startswith("#")]

    assert rows("ray.csv") == rows("local.csv") and len(rows("ray.csv")) == 5
