"""``biped-mj seeds``: each shipped network beside its protocol's other training seeds."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from biped_mj.reporting import seeds

POINTS = [(3.0, 0.0), (4.0, 1.0), (5.0, -1.0), (6.0, 2.0), (7.0, 0.0)]


def _csv(path: Path, verdicts: list[int]) -> None:
    lines = ["# seconds: 10.0", "u0,ramp_deg,roughness,success,reason"]
    lines += [f"{u},{r},0,{ok},{'ok' if ok else 'low_hip'}" for (u, r), ok in
              zip(POINTS, verdicts, strict=True)]  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def _record(path: Path, epoch: int, walks: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"epoch": epoch, "checkpoint": f"runs/x/ckpt_{epoch}.pt",
                                "scores": {"sub2_val": {"walks": walks, "n": 225}}}))


@pytest.fixture
def tree(tmp_path):
    res, ck = tmp_path / "results", tmp_path / "checkpoints"
    for s in ("train", "val", "test"):
        _csv(res / f"cpg_mujoco_{s}_fast.csv", [1, 0, 0, 0, 0])  # the CPG walks once
        _csv(res / f"torque_{s}_full_fast.csv", [1, 1, 1, 1, 0])  # seed 0: 4 of 5
        _csv(res / "seeds" / f"torque_s1_{s}_fast.csv", [1, 1, 1, 0, 0])  # 3
        _csv(res / "seeds" / f"torque_s2_{s}_fast.csv", [1, 0, 0, 0, 0])  # 1: far below
    _record(ck / "torque.json", 50, 107)
    _record(res / "seeds" / "selected_torque_s1.json", 100, 90)
    _record(res / "seeds" / "selected_torque_s2.json", 150, 40)
    return res, ck


def test_seed_statistics_and_the_paper(tree):
    res, ck = tree
    doc = seeds.summarise(res, ck)
    net = doc["networks"]["torque"]
    assert [x["seed"] for x in net["seeds"]] == [0, 1, 2]
    assert [x["selection"]["epoch"] for x in net["seeds"]] == [50, 100, 150]
    g = net["seeds"][1]["grids"]["val"]
    assert (g["walks"], g["n"], g["cpg_walks"], g["ratio"]) == (3, 5, 1, 3.0)
    assert g["cpg_physics"] == "fast"
    st = net["stats"]["val"]
    assert st["mean_pct"] == pytest.approx(100 * 8 / 15)
    assert st["sd_pct"] == pytest.approx(30.5505, abs=1e-4)  # sample std of 80, 60, 20 %
    assert (st["min_pct"], st["max_pct"]) == (20.0, 80.0)
    assert (st["min_ratio"], st["max_ratio"]) == (1.0, 4.0)
    assert st["paper_pct"] == 31.22 and st["paper_below_min_pct"] is False
    assert st["paper_ratio"] == pytest.approx(31.22 / 21.67)
    # seed 2 is more than a tolerance below the shipped network: said plainly
    assert any("seed 2 walks 60.00 points below the shipped network on val" in w
               for w in net["warnings"])  # fmt: skip
    assert not any("seed 1" in w for w in net["warnings"])
    # the other networks have no files here: no seeds on the grids, no statistics
    assert doc["networks"]["position"]["stats"] == {}


def test_cli_writes_the_table_and_the_report_shows_the_spread(tree, capsys):
    from biped_mj.cli import main
    from biped_mj.reporting.report import build

    res, ck = tree
    out = res / "seeds.md"
    assert main(["seeds", "--results", str(res), "--checkpoints", str(ck), "--out",
                 str(out)]) == 0  # fmt: skip
    md = out.read_text()
    assert "| 0 (shipped) | 50 | 107/225 | 4/5 (80.00 %, x4.00)" in md
    assert "| paper below the seed minimum | | | **no** (success)" in md
    assert "the CPG's verdicts: the fast mode" in md
    back = json.loads(out.with_suffix(".json").read_text())
    assert back["networks"]["torque"]["stats"]["test"]["seeds"] == 3
    rep = build(res, res / "figs", "figs")
    text = "\n".join(rep.headline)
    assert "Training seeds" in text and "| torque NN (`torque.pt`) | 3 |" in text
    assert "53.33 +- 30.55 % [20.00 - 80.00]" in text
    assert main(["seeds", "--results", str(res), "--out", str(res / "x.txt")]) == 2
    assert "--out must end in .md" in capsys.readouterr().err
