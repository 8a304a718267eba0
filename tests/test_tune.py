"""tune-cpg: a tiny CMA-ES search writes a preset with provenance and resumes."""

from __future__ import annotations

import json
from pathlib import Path

from biped_mj.cli import main
from biped_mj.control.cpg import CPGParams


def test_tiny_search_and_resume(tmp_path, capsys):
    out = tmp_path / "my_cpg.json"
    base = ["tune-cpg", "--out", str(out), "--popsize", "2", "--seconds", "0.1", "--u0", "4.5",
            "--ramps=0"]  # fmt: skip
    assert main(base + ["--generations", "1"]) == 0
    text = capsys.readouterr().out  # both files it writes are named
    assert f"wrote {out} (use it as --cpg-preset {out}) and {out}.state.pkl" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my_cpg.json", "my_cpg.json.state.pkl"]
    doc = json.loads(out.read_text())
    assert set(doc) == {"cpg", "provenance"}
    assert doc["provenance"]["settings"]["popsize"] == 2
    assert len(doc["provenance"]["history"]) == 2  # the start point + one generation
    CPGParams.load(out)  # loadable as a preset file
    assert main(base + ["--generations", "2"]) == 0  # resumes: one more generation
    assert len(json.loads(out.read_text())["provenance"]["history"]) == 3
    capsys.readouterr()
    assert main(base + ["--generations", "2", "--popsize", "3"]) == 2  # other settings: refused
    err = capsys.readouterr().err
    assert "popsize: 2 (saved) vs 3 (now)" in err and "--no-resume" in err and len(err) < 400


def test_tuned_preset_file_drives_a_rollout(tmp_path, capsys, monkeypatch):
    """What tune-cpg wrote is a --cpg-preset: the rollout runs those parameters (issue 31)."""
    import numpy as np

    monkeypatch.chdir(tmp_path)
    tuned = CPGParams().with_overrides({"p_hf": 21.0, "a1": 1.7})
    tuned.save("my_cpg.json", {"method": "by hand"})  # the tune-cpg output's format
    assert main(["rollout", "--cpg-preset", "my_cpg.json", "--seconds", "0.02",
                 "-o", "t.npz"]) == 0  # fmt: skip
    with np.load("t.npz") as z:
        meta = json.loads(str(z["meta"]))
    assert meta["cpg"] == tuned.with_overrides({"u0": 4.5}).to_dict() != CPGParams().to_dict()
    capsys.readouterr()
    for bad, why in (("wide.json", "no such file"), ("widee", "unknown CPG preset")):
        assert main(["rollout", "--cpg-preset", bad, "--seconds", "0.02", "-o", "u.npz"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--cpg-preset" in err and bad in err and why in err
        assert "taga, wide" in err  # the shipped names
    assert not Path("u.npz").exists()


def test_wide_preset_is_shipped_and_differs_from_taga():
    """The shipped preset loads, and its provenance describes the search that made it."""
    import datetime
    import math
    from importlib.resources import files

    from biped_mj.control.cpg import PRESET_DIR, preset

    path = PRESET_DIR / "wide.json"
    assert path.is_file()  # shipped in the package (pyproject package-data)
    assert (files("biped_mj.control") / "presets" / "wide.json").is_file()
    wide = preset("wide")
    assert wide == CPGParams.load(path) != CPGParams()
    doc = json.loads(path.read_text())
    assert set(doc) == {"cpg", "provenance"}
    prov = doc["provenance"]
    settings, history, start = prov["settings"], prov["history"], prov["start"]
    # only the searched parameters moved, from Taga's values, within the log-space bound
    taga, tuned = CPGParams().to_dict(), wide.to_dict()
    moved = {k for k in tuned if tuned[k] != taga[k]}
    assert moved and moved <= set(settings["free"]) == set(start)
    assert all(start[k] == taga[k] for k in start)
    for k in settings["free"]:
        assert abs(math.log(tuned[k] / start[k])) <= settings["bound"] + 1e-9, k
    # the history: the start point and one entry per generation; the score is its best
    assert [h["generation"] for h in history] == list(range(settings["generations"] + 1))
    assert prov["score"] == max(h["best"] for h in history)
    upper = 1.0 + settings["survival_weight"]  # success rate + w x survival fraction
    for h in history:
        assert 0.0 <= h["rate"] <= 1.0 and 0.0 <= h["best"] <= upper
        assert h["best"] >= h["rate"]  # the survival term is >= 0
    assert history[0]["best"] < prov["score"]  # the search improved on Taga's parameters
    assert "CMA-ES" in prov["method"] and prov["package_version"]
    created = datetime.datetime.fromisoformat(prov["created"])
    assert created.tzinfo is not None
