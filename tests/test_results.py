"""Success tables against the CPG on the same configurations (biped_mj.reporting.results)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from biped_mj.errors import BipedError
from biped_mj.reporting.paper import paper_cell
from biped_mj.reporting.sources import compare, split_of

#: the paper's Table 2 (CPG) and Table 5's cell L2 0.5, M 199, as printed (train, val, test %)
PAPER_CPG = {"train": 32.1, "val": 21.67, "test": 15.91}
TABLE5_L2_05_M199 = (53.06, 31.22, 33.55)


def _row(u0, ramp, ok, **kw):
    return {"u0": u0, "ramp_deg": ramp, "success": int(ok), "roughness": 0.0, **kw}


def test_split_of_labels() -> None:
    assert split_of("val") == "val" and split_of("sub2_val") == "val"
    assert split_of("train") == "train" and split_of("my-test.csv") == "test"
    assert split_of("two") is None and split_of("validation") is None


def test_compare_counts_and_ratio() -> None:
    net = [_row(2, 0, 1), _row(3, 0, 1), _row(4, 1, 0), _row(5, -1, 0)]
    cpg = [_row(5, -1, 1), _row(4, 1, 0), _row(3, 0, 1), _row(2, 0, 0), _row(9, 9, 1)]
    c = compare(net, cpg, "x")
    assert (c.n, c.walks, c.cpg_walks, c.both, c.only_net, c.only_cpg) == (4, 2, 2, 1, 1, 1)
    assert c.ratio == 1.0 and c.rate == 0.5
    # a blank field (NaN, as in CSVs without a torque limit) means the default
    assert compare([_row(2, 0, 1, torque_limit=float("inf"))],
                   [_row(2, 0, 0, torque_limit=float("nan"))]).cpg_walks == 0  # fmt: skip
    # a different roughness is a different configuration
    with pytest.raises(ValueError, match="u0=2"):
        compare([_row(2, 0, 1, roughness=0.01)], cpg, "x")


def _csv(path, rows, seconds=10.0) -> None:
    lines = [f"# seconds: {seconds}", "u0,ramp_deg,roughness,success,reason"]
    lines += [f"{u},{r},0,{int(ok)},{'ok' if ok else 'low_hip'}" for u, r, ok in rows]
    path.write_text("\n".join(lines) + "\n")


def _run(tmp_path, pipeline, l2, batch_size, epoch=7):
    import json

    import torch

    run = tmp_path / f"{pipeline.replace('+', '')}_run"
    (run / "eval").mkdir(parents=True)
    sel = {"epoch": epoch, "pipeline": pipeline, "seconds": 10.0, "mse": {"val": 0.25},
           "scores": {"sub2_val": {}, "sub2_test": {}, "my-configs": {}}}  # fmt: skip
    (run / "selected.json").write_text(json.dumps(sel))
    torch.save({"train_config": {"l2": l2, "batch_size": batch_size},
                "metadata": {"arch": "c1"}}, run / "selected.pt")  # fmt: skip
    _csv(run / "eval" / f"sub2_val_epoch{epoch:06d}.csv",
         [(4.5, 0, 1), (5, 1, 1), (6, -1, 0), (7, 2, 1)])  # fmt: skip
    _csv(run / "eval" / f"sub2_test_epoch{epoch:06d}.csv", [(4.5, 0, 0), (5, 1, 1)])
    cpg = tmp_path / "grids"
    cpg.mkdir(exist_ok=True)
    _csv(cpg / "cpg_mujoco_val.csv", [(7, 2, 0), (6, -1, 1), (5, 1, 1), (4.5, 0, 0), (9, 9, 1)])
    _csv(cpg / "cpg_mujoco_test.csv", [(5, 1, 1), (4.5, 0, 1)])
    return run, cpg


def test_summarise_run_against_the_cpg_and_the_paper(tmp_path) -> None:
    """A run's selected checkpoint read against the CPG's same configurations and the paper
    cell of its (L2, M): the counts, rates and ratios are computed from the files."""
    from biped_mj.reporting.markdown import results_table
    from biped_mj.reporting.results import summarise_run

    run, cpg = _run(tmp_path, "torque", 0.5, 199)
    rows = summarise_run(run, cpg)
    by = {r["split"]: r for r in rows}
    assert [r["set"] for r in rows] == ["sub2_val", "sub2_test"]  # "my-configs": no split
    v, t = by["val"], by["test"]
    assert (v["n"], v["walks"], v["cpg_walks"], v["only_net"], v["only_cpg"]) == (4, 3, 2, 2, 1)
    assert v["rate"] == pytest.approx(0.75) and v["ratio"] == pytest.approx(1.5)
    assert (t["n"], t["walks"], t["cpg_walks"]) == (2, 1, 2) and t["ratio"] == 0.5
    for split, r in by.items():  # the paper's cell of (L2 0.5, M 199), per split
        want = TABLE5_L2_05_M199[("train", "val", "test").index(split)]
        assert r["paper"] == want
        assert r["paper_ratio"] == pytest.approx(want / PAPER_CPG[split])
        assert r["epoch"] == 7 and r["arch"] == "c1" and r["pipeline"] == "torque"
    assert v["mse"] == 0.25 and t["mse"] is None
    md = results_table(rows)
    assert "3/4 (75.00 %)" in md and "2/4 (50.00 %)" in md and "| 1.50 |" in md
    assert "31.22 %" in md
    # CPG results simulated for another duration are not comparable
    _csv(cpg / "cpg_mujoco_val.csv", [(7, 2, 0)], seconds=5.0)
    with pytest.raises(BipedError, match="not comparable"):
        summarise_run(run, cpg)


def test_paper_cell_lookup_normalises_the_training_config(tmp_path) -> None:
    from biped_mj.reporting.results import summarise_run

    # the checkpoint's config holds L2 and M as whatever training stored (e.g. M as a float)
    assert paper_cell("nn+pid", 0.05, 40.0) == (68.87, 56.22, 38.39)  # Table 7, as printed
    assert paper_cell("torque", "0.5", 199) == paper_cell("torque", 0.5, 199) is not None
    assert paper_cell("nn+nn", None, None) == (75.4, 68.0, 55.48)  # Table 8, roughness 0
    assert paper_cell("torque", None, 199) is None and paper_cell("cpg", 0.5, 199) is None
    assert paper_cell("torque", 0.0005, 40) is None  # not in the paper's Table 5
    # a run whose (L2, M) the paper has no cell for: no paper column, the rest computed
    run, cpg = _run(tmp_path, "nn+pid", 0.0005, 3)
    rows = summarise_run(run, cpg)
    assert [r["paper"] for r in rows] == [None, None]
    assert [r["paper_ratio"] for r in rows] == [None, None]
    assert rows[0]["walks"] == 3 and rows[0]["pipeline"] == "nn+pid"


def _results_file(path, cpg_csv, flip: int | None, job: dict) -> None:
    """A results file holding the CPG's own rows (one verdict flipped), with a job header."""
    lines = [ln for ln in open(cpg_csv) if not ln.startswith("#")]
    rows = lines[1:]
    if flip is not None:
        cols = lines[0].strip().split(",")
        i = cols.index("success")
        cells = rows[flip].rstrip("\n").split(",")
        cells[i] = "0" if cells[i] == "1" else "1"
        rows[flip] = ",".join(cells) + "\n"
    path.write_text(f"# job: {json.dumps(job)}\n# seconds: 10.0\n" + lines[0] + "".join(rows))


def test_compare_files_beside_the_cpg(tmp_path):
    from biped_mj.reporting.results import compare_files

    cpg = Path(__file__).resolve().parents[1] / "docs" / "results"
    same, flipped = tmp_path / "same.csv", tmp_path / "flipped.csv"
    job = {"set": "val", "physics": {"mode": "fast"}, "options": {"ankle_flight": "removed"}}
    _results_file(same, cpg / "cpg_mujoco_val.csv", None, job)
    _results_file(flipped, cpg / "cpg_mujoco_val.csv", 0, {"set": "val"})
    text = compare_files([("a", same), ("b", flipped)], cpg)
    a, b = text.splitlines()[2:]
    assert "| a | val | 900 | 193 (21.44 %) | 193 (21.44 %) | 1.00 | 0 / 0 | fast | removed |" == a
    assert "| 194 (21.56 %) | 193 (21.44 %) | 1.01 | 1 / 0 | exact (not recorded) |" in b
    with pytest.raises(BipedError, match="no results file"):
        compare_files([("c", tmp_path / "none.csv")], cpg)
    maps = tmp_path / "maps"
    maps.mkdir()
    compare_files([("b", flipped)], cpg, maps=maps)
    assert [p.name for p in maps.iterdir()] == ["b.png"]
    assert (maps / "b.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_results_files_option_refuses_bad_pairs(tmp_path, capsys):
    from biped_mj.cli import main

    assert main(["results", "--files", "nolabel", "--cpg", str(tmp_path)]) == 2
    assert "LABEL=CSV" in capsys.readouterr().err
    assert main(["results", "--cpg", str(tmp_path)]) == 2


def test_results_json_table_feeds_the_report(tmp_path) -> None:
    """`biped-mj results RUN --json F --table T` writes rows the report reads as measurements:
    the architecture and dropout from the checkpoint, the counts from the eval files."""
    import json

    import torch

    from biped_mj.cli import main
    from biped_mj.reporting.sources import Sources

    run, cpg = _run(tmp_path, "torque", 0.5, 40)
    torch.save({"train_config": {"l2": 0.5, "batch_size": 40}, "metadata": {"arch": "c3"},
                "net_config": {"dropout": 0.2, "initial": "learned"}},
               run / "selected.pt")  # fmt: skip
    out = tmp_path / "res" / "table3_architectures.json"
    out.parent.mkdir()
    assert main(["results", str(run), "--cpg", str(cpg), "--json", str(out),
                 "--table", "Table 3"]) == 0  # fmt: skip
    doc = json.loads(out.read_text())
    assert doc["table"] == "Table 3" and doc["provenance"]["package"].startswith("biped-mj")
    val = next(r for r in doc["rows"] if r["grid"] == "sub2_val")
    assert (val["walks"], val["configs"], val["cpg_walks"]) == (3, 4, 2)
    assert val["condition"] == {"architecture": "c3", "l2": 0.5, "M": 40, "dropout": 0.2,
                                "initial_state": "learned"}  # fmt: skip
    ms = Sources(out.parent).table_rows(out.name)
    assert {(m.split, m.walks, m.cond()["architecture"]) for m in ms} == {
        ("val", 3, "c3"),
        ("test", 1, "c3"),
    }
    assert main(["results", str(run), "--cpg", str(cpg), "--json", str(out)]) == 2  # no --table


def test_results_against_another_cpg_preset(tmp_path, capsys) -> None:
    """Table 13: `--cpg-preset wide` compares with cpg_wide_<split>.csv, drops the paper's
    Table 5/7 cell (trained on Taga's CPG) and records the preset in the JSON condition."""
    import json

    from biped_mj.cli import main
    from biped_mj.reporting.results import summarise_run
    from biped_mj.reporting.sources import cpg_file

    run, cpg = _run(tmp_path, "torque", 0.5, 199)
    assert cpg_file(cpg, "val").name == "cpg_mujoco_val.csv"
    assert cpg_file(cpg, "val", "wide").name == "cpg_wide_val.csv"
    with pytest.raises(BipedError, match="cpg_wide_val.csv.*--cpg-preset wide"):
        summarise_run(run, cpg, cpg_preset="wide")
    _csv(cpg / "cpg_wide_val.csv", [(7, 2, 1), (6, -1, 1), (5, 1, 1), (4.5, 0, 1)])
    _csv(cpg / "cpg_wide_test.csv", [(5, 1, 0), (4.5, 0, 0)])
    taga = {r["split"]: r for r in summarise_run(run, cpg)}
    wide = {r["split"]: r for r in summarise_run(run, cpg, cpg_preset="wide")}
    assert (taga["val"]["cpg_walks"], wide["val"]["cpg_walks"]) == (2, 4)
    assert (taga["test"]["cpg_walks"], wide["test"]["cpg_walks"]) == (2, 0)
    assert taga["val"]["paper"] is not None and wide["val"]["paper"] is None
    out = tmp_path / "t13.json"
    assert main(["results", str(run), "--cpg", str(cpg), "--cpg-preset", "wide",
                 "--json", str(out), "--table", "Table 13"]) == 0  # fmt: skip
    rows = json.loads(out.read_text())["rows"]
    assert {r["condition"]["cpg_preset"] for r in rows} == {"wide"}
    assert [r["cpg_walks"] for r in rows] == [4, 0]
    capsys.readouterr()
    assert main(["results", str(run), "--cpg", str(cpg), "--cpg-preset", "../x"]) == 2
    assert "--cpg-preset" in capsys.readouterr().err
