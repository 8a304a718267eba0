"""The wheel: ``python -m build`` makes an sdist and a wheel, and the wheel works anywhere.

Built once per session (module fixture) from a copy of the sources, so that the build's
``build/`` and ``*.egg-info`` stay out of the checkout, and offline: ``--no-isolation`` builds
with this environment's setuptools, where an isolated build would first download one into a
fresh environment. ``python -m build`` makes the sdist, then the wheel from the unpacked sdist,
so the wheel test checks the sdist too.

* fast: the wheel's file list holds every module of ``biped_mj/``, the MJCF (``models/``) and
  the shipped networks with their selection records and the PID settings (``checkpoints/``),
  each byte for byte, under ``biped_mj/`` and nowhere else;
* slow (CI skips it; it compiles the numba kernels afresh in the new environment): the wheel
  installed into a fresh virtual environment without its dependencies, which come from this
  environment (a ``.pth`` file naming this environment's site-packages, not the checkout),
  runs from a folder outside the repository: ``biped-mj demo``, and ``biped-mj eval --pipeline
  nn+pid`` with the shipped network and PID by name, whose rows are those of the same
  evaluation run from the checkout.
"""

from __future__ import annotations

import csv
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import tarfile
import time
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: what the build reads: the project file, its readme, the package and the two mapped folders
SOURCES = ("pyproject.toml", "README.md", "biped_mj", "models", "checkpoints")


def _build():
    """The ``build`` module: skipped where it is not installed, a failure under CI."""
    if os.environ.get("CI"):
        import build

        return build
    return pytest.importorskip("build")


def _data_files() -> dict[str, Path]:
    """{name in the wheel: file in the checkout} of the package data and the modules."""
    out = {p.relative_to(REPO).as_posix(): p for p in (REPO / "biped_mj").rglob("*.py")
           if "__pycache__" not in p.parts}  # fmt: skip
    out.update({f"biped_mj/models/{p.name}": p for p in (REPO / "models").glob("*.xml")})
    ck = REPO / "checkpoints"
    for pattern in ("*.pt", "*.json", "README.md"):
        for p in [*ck.glob(pattern), *ck.glob(f"candidates/{pattern}")]:
            out[f"biped_mj/checkpoints/{p.relative_to(ck).as_posix()}"] = p
    return out


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> dict[str, Path]:
    """{"sdist": ..., "wheel": ...}, built from a copy of the sources."""
    _build()
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:
        p = REPO / name
        if p.is_dir():
            shutil.copytree(p, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))  # fmt: skip
        else:
            shutil.copy2(p, src / name)
    out = tmp_path_factory.mktemp("dist")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out),
                        str(src)], capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    print(f"built the sdist and the wheel in {time.perf_counter() - t0:.1f} s")
    (sdist,), (wheel,) = out.glob("*.tar.gz"), out.glob("*.whl")
    return {"sdist": sdist, "wheel": wheel}


def test_the_wheel_carries_the_mjcf_and_the_shipped_networks(dist) -> None:
    with zipfile.ZipFile(dist["wheel"]) as z:
        names = set(z.namelist())
        expected = _data_files()
        missing = sorted(set(expected) - names)
        assert not missing, f"not in the wheel: {missing}"
        for name, path in expected.items():
            assert z.read(name) == path.read_bytes(), name
        dist_info = next(n.split("/")[0] for n in names if n.endswith(".dist-info/RECORD"))
        entry_points = z.read(f"{dist_info}/entry_points.txt").decode()
    assert "biped-mj = biped_mj.cli:main" in entry_points
    for name in ("models/scene.xml", "checkpoints/position.pt", "checkpoints/pid.json"):
        assert f"biped_mj/{name}" in names
    # the package only: no top-level models/ or checkpoints/ beside it (site-packages/models)
    assert {n.split("/")[0] for n in names} == {"biped_mj", dist_info}
    with tarfile.open(dist["sdist"]) as t:  # the sdist carries the folders the wheel maps
        members = {m.split("/", 1)[1] for m in t.getnames() if "/" in m}
    data = {p.relative_to(REPO).as_posix() for n, p in expected.items()
            if not n.endswith(".py")}  # fmt: skip
    assert {"models/scene.xml", "checkpoints/position.pt"} <= data <= members


@pytest.fixture(scope="module")
def venv(dist, tmp_path_factory) -> Path:
    """A fresh virtual environment holding the wheel, its dependencies those of this one;
    returns its ``bin`` folder."""
    venv = tmp_path_factory.mktemp("env") / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=300)  # fmt: skip
    py = venv / "bin" / "python"
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install",
                        "--no-deps", "--no-index", "--no-compile", "--quiet", str(dist["wheel"])],
                       capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_path("
                              "'purelib'))"], capture_output=True, text=True, check=True,
                             timeout=60).stdout.strip()  # fmt: skip
    # the dependencies: this environment's site-packages, after the new one's own. Not the
    # checkout: a plain path line, so the editable install's finder there is not run.
    ours = [p for p in [sysconfig.get_path("purelib"), sysconfig.get_path("platlib"),
                        *site.getsitepackages()] if Path(p).is_dir()]  # fmt: skip
    assert not any(Path(p).resolve() == REPO for p in ours)
    Path(purelib, "biped_mj_test_deps.pth").write_text("\n".join(dict.fromkeys(ours)) + "\n")
    return venv / "bin"


def _run(argv: list[str], cwd: Path, status: int = 0) -> subprocess.CompletedProcess[str]:
    """``argv`` in ``cwd`` (outside the checkout), without the checkout on any path."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.update(MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), PYTHONNOUSERSITE="1")
    r = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == status, f"{argv}: {r.stdout[-2000:]}{r.stderr[-3000:]}"
    return r


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(ln for ln in f if not ln.startswith("#")))


WHERE = """
import biped_mj, biped_mj.files as f
from biped_mj.control.pipelines import LoadedNet, recorded_pid
from biped_mj.physics.model import build_model
net = LoadedNet.load("position")
assert net.epoch > 0 and recorded_pid("position") is not None
build_model()
for p in (biped_mj.__file__, f.package_data("models"), net.path):
    print(p)
print(f.repository_root())
"""


def test_the_installed_wheel_finds_its_data_outside_the_repository(venv, tmp_path) -> None:
    """The package, its MJCF and a shipped network by name all come from the new
    environment; a name that is no shipped network is one line listing them, exit 2."""
    root = venv.parent.resolve()
    out = _run([str(venv / "python"), "-c", WHERE], tmp_path).stdout.split()
    *paths, checkout = out
    assert len(paths) == 3 and checkout == "None", out  # no checkout around it
    for p in paths:
        assert Path(p).resolve().is_relative_to(root / "lib"), p
    bad = _run([str(venv / "biped-mj"), "eval", "--pipeline", "nn+pid", "--checkpoint",
                "positon", "--grid", "sub16_val", "--out", "x.csv"], tmp_path, status=2)
    err = bad.stderr.strip()
    assert len(err.splitlines()) == 1 and "--checkpoint positon" in err
    assert "position, torque" in err and not (tmp_path / "x.csv").exists()


@pytest.mark.slow
def test_the_installed_wheel_runs_outside_the_repository(venv, tmp_path) -> None:
    """``biped-mj demo``, and ``eval --pipeline nn+pid`` of the shipped network and PID by
    name: the rows of the same evaluation run from the checkout."""
    t0 = time.perf_counter()
    demo = _run([str(venv / "biped-mj"), "demo", "--seconds", "1", "--out", "out", "--width",
                 "160", "--height", "120", "--fps", "10"], tmp_path)  # fmt: skip
    assert "verdict:" in demo.stdout and "mean forward speed" in demo.stdout
    for name in ("walk.mp4", "walk.rrd"):
        assert (tmp_path / "out" / name).stat().st_size > 1000
    print(f"demo: {time.perf_counter() - t0:.1f} s")

    t1 = time.perf_counter()
    short = ["--pipeline", "nn+pid", "--grid", "sub16_val", "--seconds", "1", "--physics",
             "fast", "--threads", "1"]  # fmt: skip
    ev = _run([str(venv / "biped-mj"), "eval", *short, "--checkpoint", "position",
               "--pid-json", "pid", "--out", "x.csv"], tmp_path)  # fmt: skip
    loaded = Path(ev.stdout.split(":", 1)[1].split("(epoch")[0].strip())  # "nn+pid: PATH (..."
    assert loaded.name == "position.pt" and loaded.resolve().is_relative_to(venv.parent.resolve())
    rows = _rows(tmp_path / "x.csv")
    assert len(rows) == 4 and all(float(r["min_height"]) > 0.6 for r in rows)
    print(f"eval: {time.perf_counter() - t1:.1f} s")

    from biped_mj.cli import main  # the same evaluation from the checkout

    ck = REPO / "checkpoints"
    here = tmp_path / "here.csv"
    assert main(["eval", *short, "--checkpoint", str(ck / "position.pt"), "--pid-json",
                 str(ck / "pid.json"), "--out", str(here)]) == 0  # fmt: skip
    assert rows == _rows(here)
