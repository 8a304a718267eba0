"""The tutorial notebook, docs/tutorial.ipynb: it runs (shrunk), and its committed copy reads well.

The notebook's sizes are the cell tagged ``parameters``; the test runs it with a cell of smaller
sizes injected after that one (papermill's convention), in a kernel of this interpreter (a
kernel spec written to a temporary folder, so a fresh ``make test`` venv needs nothing
installed), from ``docs/`` as Jupyter would. The committed copy must keep its outputs (it is
read on GitHub) and name no absolute path of the machine that ran it.

Re-execute the committed copy at its own sizes and save it with its outputs::

    .venv/bin/python tests/test_tutorial.py
"""

from __future__ import annotations

import json
import re
import sys
import tempfile
import time
from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parents[1] / "docs" / "tutorial.ipynb"
#: the sizes of the shrunk run: a few configurations, seconds and epochs
SMALL = {"SECONDS": 2.0, "VIDEO_SECONDS": 0.4, "VIDEO_SIZE": (160, 90), "GRID": "sub16_train",
         "PHYSICS": "fast", "DATA_SECONDS": 1.0, "EPOCHS": 3}  # fmt: skip
#: what an absolute path of a machine looks like in a saved notebook
#: (spelled from parts, so that this file itself names no such path: test_no_machine_paths)
ABSOLUTE = tuple(f"/{d}/" for d in ("work", "home", "tmp", "root", "Users", "usr", "opt")) + (
    "site-" + "packages", "C:" + "\\")
MAX_BYTES = 3_000_000
KERNEL = "biped-mj-tutorial"


def read_notebook(path: Path = NOTEBOOK):
    import nbformat

    return nbformat.read(path, as_version=4)


def parameters_cell(nb) -> int:
    """The index of the one cell tagged ``parameters``."""
    found = [i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", [])]
    assert len(found) == 1, f"{len(found)} cells tagged 'parameters'"
    return found[0]


def with_parameters(nb, **values):
    """``nb`` with a cell setting ``values`` inserted after its parameter cell; every name must
    be one that the parameter cell assigns."""
    import nbformat

    i = parameters_cell(nb)
    names = set(re.findall(r"^([A-Z_][A-Z0-9_]*)\s*=", nb.cells[i].source, re.MULTILINE))
    unknown = sorted(set(values) - names)
    assert not unknown, f"not in the parameter cell: {unknown}"
    cell = nbformat.v4.new_code_cell("\n".join(f"{k} = {v!r}" for k, v in values.items()))
    cell.metadata["tags"] = ["injected-parameters"]
    nb.cells.insert(i + 1, cell)
    return nb


def execute(nb, folder: Path, cwd: Path = NOTEBOOK.parent, timeout: int = 600):
    """Run every cell of ``nb`` in a kernel of this interpreter, started in ``cwd``; the kernel
    spec is written under ``folder``. Raises on the first cell that fails."""
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager
    from nbclient import NotebookClient

    spec = folder / "kernels" / KERNEL
    spec.mkdir(parents=True, exist_ok=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (ipykernel)", "language": "python"}))  # fmt: skip
    km = KernelManager(kernel_name=KERNEL,
                       kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(spec.parent)]))
    client = NotebookClient(nb, km=km, timeout=timeout, record_timing=False,
                            resources={"metadata": {"path": str(cwd)}})  # fmt: skip
    try:
        client.execute()
    finally:  # a kernel manager given to the client is the caller's to shut down
        if km.has_kernel:
            km.shutdown_kernel(now=True)
    return nb


def outputs(nb, kind: str | None = None):
    """(cell, output) pairs of the code cells; of one MIME type ``kind`` only when given."""
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        for out in cell.get("outputs", []):
            if kind is None or kind in out.get("data", {}):
                yield cell, out


def cell_with(nb, text: str):
    cells = [c for c in nb.cells if c.cell_type == "code" and text in c.source]
    assert len(cells) == 1, f"{len(cells)} code cells contain {text!r}"
    return cells[0]


def check_outputs(nb) -> None:
    """What a run of the notebook shows: no error, the pictures, the video, the success map."""
    errors = [o for _, o in outputs(nb) if o.output_type == "error"]
    assert not errors, errors[0]
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.get("execution_count") for c in code), "a code cell did not run"
    settings = ("parameters", "injected-parameters")
    shown = [c for c in code if not set(settings) & set(c.metadata.get("tags", []))]
    assert all(c.get("outputs") for c in shown), "a code cell shows nothing"
    # the frames of section 1 (mediapy.show_images: HTML with embedded PNGs), the gait plot,
    # the success map, the comparison map and the loss curve (PNG files, shown)
    frames = [o for c, o in outputs(nb, "text/html") if "show_images(" in c.source]
    assert frames and "<img" in frames[0]["data"]["text/html"]
    pngs = [c for c, _ in outputs(nb, "image/png")]
    assert len(pngs) >= 4
    for text in ("gait_plot(", "success_map(", "comparison_map(", "loss.png"):
        assert cell_with(nb, text) in pngs, f"the cell with {text!r} shows no image"
    video = [o for c, o in outputs(nb, "text/html") if "show_video" in c.source]
    assert video and "<video" in video[0]["data"]["text/html"]
    text = "".join(o.get("text", "") for _, o in outputs(nb) if o.output_type == "stream")
    for expected in ("walk (", "NN + PID walks on", "trained", "wrote"):
        assert expected in text


def test_tutorial_runs_shrunk(tmp_path) -> None:
    pytest.importorskip("nbclient")
    out = tmp_path / "out"
    nb = with_parameters(read_notebook(), **SMALL, OUT=str(out))
    t0 = time.perf_counter()
    execute(nb, tmp_path, timeout=300)
    wall = time.perf_counter() - t0
    import nbformat

    nbformat.write(nb, tmp_path / "executed.ipynb")  # to read when a check below fails
    check_outputs(nb)
    for name in ("gait.png", "walk.mp4", "map.png", "compare_map.png", "compare.rrd",
                 "data/torque.h5", "loss.png"):
        assert (out / name).is_file(), name
    assert list((out / "run_torque").glob("ckpt_epoch*.pt"))
    print(f"the shrunk tutorial ran in {wall:.1f} s")


def test_committed_tutorial_has_outputs_and_no_absolute_path() -> None:
    pytest.importorskip("nbformat")
    raw = NOTEBOOK.read_text()
    assert len(raw.encode()) < MAX_BYTES, f"{NOTEBOOK.name}: {len(raw.encode())} bytes"
    text = re.sub(r"[A-Za-z0-9+/=]{100,}", "", raw)  # the embedded images and video (base64)
    for marker in ABSOLUTE:
        assert marker not in text, f"{NOTEBOOK.name} names an absolute path ({marker!r})"
    nb = read_notebook()
    check_outputs(nb)
    streams = [o for _, o in outputs(nb) if o.output_type == "stream"]
    assert all(o.name == "stdout" for o in streams), "the committed copy shows stderr output"
    assert not any("injected-parameters" in c.metadata.get("tags", []) for c in nb.cells)
    parameters_cell(nb)


if __name__ == "__main__":  # re-execute the committed notebook at its own sizes, in place
    import nbformat

    nb = read_notebook()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        execute(nb, Path(folder))
    nbformat.write(nb, NOTEBOOK)
    print(f"executed {NOTEBOOK.name} in {time.perf_counter() - t0:.0f} s; "
          f"{NOTEBOOK.stat().st_size / 1e6:.2f} MB")
