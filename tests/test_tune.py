"""tune-cpg: a tiny CMA-ES search writes a preset with provenance and resumes."""

from __future__ import annotations

import json

from biped_mj.cli import main
from biped_mj.control.cpg import CPGParams


def test_tiny_search_and_resume(tmp_path):
    out = tmp_path / "wide.json"
    base = ["tune-cpg", "--out", str(out), "--popsize", "2", "--seconds", "0.1", "--u0", "4.5",
            "--ramps=0"]  # fmt: skip
    assert main(base + ["--generations", "1"]) == 0
    doc = json.loads(out.read_text())
    assert set(doc) == {"cpg", "provenance"}
    assert doc["provenance"]["settings"]["popsize"] == 2
    assert len(doc["provenance"]["history"]) == 2  # the start point + one generation
    CPGParams.load(out)  # loadable as a preset file
    assert main(base + ["--generations", "2"]) == 0  # resumes: one more generation
    assert len(json.loads(out.read_text())["provenance"]["history"]) == 3
    assert main(base + ["--generations", "2", "--popsize", "3"]) == 2  # other settings: refused


def test_wide_preset_is_shipped_and_differs_from_taga():
    from biped_mj.control.cpg import PRESET_DIR, preset

    if not (PRESET_DIR / "wide.json").exists():
        import pytest

        pytest.skip("no wide preset yet")
    wide = preset("wide")
    assert wide != CPGParams()
    assert "provenance" in json.loads((PRESET_DIR / "wide.json").read_text())
