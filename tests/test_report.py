"""``biped-mj report``: built from the committed results alone, deterministic, tolerant of
missing results ("not run"), strict about malformed ones; the README's numbers match the files."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from biped_mj.errors import BipedError
from biped_mj.reporting import claims, paper, report, verdicts
from biped_mj.reporting.sources import Measured, Sources

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
STATUSES = {"reproduced", "exceeds", "short", "differs", "holds", "does not hold", "not run",
            "not compared"}


def _build(res: Path, tmp: Path) -> tuple[str, dict[str, bytes], dict[str, str]]:
    out = tmp / "report.md"
    done = report.write(res, out, tmp / "figs")
    figs = {Path(p).name: Path(p).read_bytes() for p in done["figures"]}
    return out.read_text(), figs, done["status"]


def _copy_results(tmp: Path, pattern: str = "*") -> Path:
    dst = tmp / "results"
    dst.mkdir()
    for p in RESULTS.glob(pattern):
        if p.is_file():
            shutil.copy(p, dst / p.name)
    return dst


def test_committed_report_is_up_to_date():
    """docs/report.md, its figures and the README block are what the committed results give."""
    stale = report.check(RESULTS, ROOT / "docs" / "report.md", ROOT / "docs" / "figures" /
                         "report", ROOT / "README.md")  # fmt: skip
    assert stale == [], f"run `biped-mj report --readme README.md`: stale {stale}"


def test_builds_deterministically(tmp_path):
    a = _build(RESULTS, tmp_path / "a")
    b = _build(RESULTS, tmp_path / "b")
    assert a[0] == b[0]
    assert a[1] == b[1] and len(a[1]) >= 4
    text, _, status = a
    assert set(status) == set(paper.ORDER)
    assert {v for s in status.values() for v in s.split(", ")} <= STATUSES
    assert "Today:" in text and "Tolerance" in text
    for item in paper.ORDER:  # every item in the top table, with a status that is not blank
        assert re.search(rf"\| \[{re.escape(item)}\]\(#[^)]*\) \|.*\| \*\*[a-z ,]+\*\* \|", text)
    # today's statuses of the committed results
    assert status["Table 2"] == "differs" and status["Table 4"] == "holds"
    assert status["Table 3"] == "does not hold" and status["Fig. 14"] == "exceeds"
    assert status["Remark 1"] == "does not hold" and status["Table 13"] == "does not hold"
    assert status["Fig. 10"] == "holds"
    # the summary line counts every verdict: cells and statements
    assert re.search(r"Today: cells: \d+ reproduced, \d+ exceeds, \d+ short, \d+ differs; "
                     r"the paper's statements: \d+ hold, \d+ do not hold; items: 0 not run",
                     text)


def test_missing_results_show_as_not_run(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    text, figs, status = _build(empty, tmp_path / "e")
    assert set(status.values()) == {"not run"}
    assert "not run" in text and list(figs) == ["headline.png"]
    assert text.count("| not run |") >= 4  # the headline table's cells
    # only the CPG: the networks are not run, the CPG's table is judged
    part = _copy_results(tmp_path, "cpg_mujoco_*.csv")
    _, _, status = _build(part, tmp_path / "p")
    assert status["Table 2"] == "differs"
    assert status["Table 5"] == "not run" and status["Fig. 14"] == "not run"


def test_a_changed_result_changes_the_report(tmp_path):
    res = _copy_results(tmp_path)
    before, _, _ = _build(res, tmp_path / "a")
    path = res / "cpg_mujoco_val.csv"
    lines = path.read_text().splitlines(keepends=True)
    i = next(i for i, ln in enumerate(lines) if not ln.startswith("#") and ",0,low_hip," in ln)
    lines[i] = lines[i].replace(",0,low_hip,", ",1,ok,")
    path.write_text("".join(lines))
    after, _, _ = _build(res, tmp_path / "b")
    assert before != after
    assert "193/900 (21.44 %)" in before and "194/900 (21.56 %)" in after


def _table(res: Path, name: str, rows: list[dict], **extra) -> None:
    doc = {"table": name.split("_")[0], "paper": {}, "protocol": {
        "grid": "train", "physics": "exact", "seconds": 10, "seeds": [0],
        "checkpoints": {"torque": "checkpoints/torque.pt"}},
        "command": f"biped-mj make {name}", "provenance": {"git": "abc"}, "rows": rows}
    doc.update(extra)
    (res / name).write_text(json.dumps(doc))


def _rows(controller: str, values, **cond) -> list[dict]:
    return [{"controller": controller, "grid": s, "condition": dict(cond), "success_pct": v,
             "walks": round(v * 10), "configs": 1000} for s, v in zip(paper.SPLITS, values,
                                                                      strict=True)]  # fmt: skip


def test_fixture_tables_of_the_new_shape(tmp_path):
    res = _copy_results(tmp_path, "cpg_mujoco_*.csv")
    # Table 10: the paper's own numbers (within tolerance) except one cell far off
    rows = _rows("cpg", (26.0, 18.78, 15.59)) + _rows("nn+pid", (92.26, 83.11, 40.0), l2=0.05)
    _table(res, "table10_torque_limit.json", rows)
    # Tables 6 and 8 / Fig. 12: two roughness levels
    rows = []
    for r, i in ((0.0, 0), (0.01, 4)):
        rows += _rows("cpg", paper._CPG_ROUGH[i], roughness=r)
        rows += _rows("torque", paper._T6_NN[i], roughness=r)
        rows += _rows("nn+pid", paper._T8_PID[i], roughness=r)
        rows += _rows("nn+nn", paper.TABLE8_NN_VALUES[i], roughness=r)
    _table(res, "table6_8_rough.json", rows)
    # Table 9: a network below the CPG -> differs
    rows = (_rows("cpg", (20, 15, 10), mass_scale=1.1) + _rows("torque", (19, 16, 11),
            mass_scale=1.1) + _rows("nn+pid", (50, 40, 35), mass_scale=1.1)
            + _rows("nn+nn", (55, 45, 30), mass_scale=1.1))  # fmt: skip
    _table(res, "table9_mass.json", rows)
    # Table 11: statements hold; Table 12: statements hold, with a trajectory for Fig. 15
    shares = {"cpg": (80, 70), "torque": (60, 55), "nn+pid": (58, 40), "nn+nn": (57, 41)}
    _table(res, "table11_cog_zmp.json", [
        {"controller": c, "grid": s, "cog_share_pct": v[0], "zmp_share_pct": v[1]}
        for c, v in shares.items() for s in paper.SPLITS])
    traj = {"x2": [1.0, 1.02, 1.01, 1.0], "x1_dot": [1.0, 1.1, 0.9, 1.0],
            "x2_dot": [0.0, 0.1, -0.1, 0.0]}  # fmt: skip
    _table(res, "table12_stability.json", [
        {"controller": "cpg", "eigenvalues": [[0.1, 0.05], [0.2, 0]], "trajectory": traj},
        {"controller": "torque", "eigenvalues": ["0.7+0.1j", "0.5"]},
        {"controller": "nn+pid", "moduli": [0.4, 0.3]}])
    # Table 13 and Remark 1: keys partly missing (no walks/configs, no condition)
    _table(res, "table13_wide.json", [{"controller": "cpg", "grid": "train", "success_pct": 40},
                                      {"controller": "torque", "grid": "train",
                                       "success_pct": 45}])  # fmt: skip
    _table(res, "remark1_dropout.json", [
        {"controller": "torque", "grid": "val", "success_pct": 30.0, "dropout": 0.0},
        {"controller": "torque", "grid": "val", "success_pct": 29.0, "dropout": 0.1},
        {"controller": "nn+pid", "grid": "val", "success_pct": 60.0, "dropout": 0.0},
        {"controller": "nn+pid", "grid": "val", "success_pct": 62.0, "dropout": 0.2}])
    _table(res, "table3_architectures.json", [
        {"controller": "torque", "grid": "test", "configuration": 1, "success_pct": 30,
         "mse": 0.01},
        {"controller": "torque", "grid": "test", "configuration": 2, "success_pct": 20,
         "mse": 0.005}])
    text, figs, status = _build(res, tmp_path / "o")
    assert status["Table 10"] == "short"  # a network below the paper's, the CPG within
    assert "-28.39 pts" in text  # NN + PID test: 40 vs 68.39 %
    assert status["Table 6"] == "reproduced" and status["Table 8"] == "reproduced"
    assert status["Fig. 12"] == "reproduced" and "fig12_roughness.png" in figs
    assert status["Table 9"] == "does not hold" and "does not hold" in text
    assert status["Table 11"] == "holds"
    assert status["Table 12"] == "holds" and "table12_eigenvalues.png" in figs
    assert status["Fig. 15"] == "holds" and "fig15_limit_cycles.png" in figs
    assert status["Table 13"] == "holds"
    assert status["Remark 1"] == "holds"
    assert status["Table 3"] == "holds"
    assert "biped-mj make table10_torque_limit.json" in text  # the command
    assert '"physics": "exact"' in text  # the protocol


def test_malformed_results_name_the_file(tmp_path):
    res = tmp_path / "r"
    res.mkdir()
    (res / "table9_mass.json").write_text("{not json")
    with pytest.raises(BipedError, match="table9_mass.json"):
        report.build(res, tmp_path / "f", "f")
    (res / "table9_mass.json").write_text(json.dumps({"rows": {"a": 1}}))
    with pytest.raises(BipedError, match="table9_mass.json.*'rows' list"):
        report.build(res, tmp_path / "f", "f")
    (res / "table9_mass.json").write_text(json.dumps({"rows": [{"success_pct": "many"}]}))
    with pytest.raises(BipedError, match="table9_mass.json: row 0"):
        report.build(res, tmp_path / "f", "f")


def test_cli_errors_are_one_line(tmp_path, capsys):
    from biped_mj.cli import main

    res = tmp_path / "r"
    res.mkdir()
    (res / "table5_torque.json").write_text("[1, 2]")
    rc = main(["report", "--results", str(res), "--out", str(tmp_path / "o.md")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "table5_torque.json" in err
    rc = main(["report", "--results", str(tmp_path / "nope"), "--out", str(tmp_path / "o.md")])
    assert rc == 2 and "does not exist" in capsys.readouterr().err
    readme = tmp_path / "README.md"
    readme.write_text("# no markers\n")
    rc = main(["report", "--results", str(tmp_path / "r2"), "--out", str(tmp_path / "o.md"),
               "--readme", str(readme)])  # fmt: skip
    assert rc == 2
    assert not (tmp_path / "o.md").exists()


def test_readme_block_replaces_only_the_block():
    text = "head\n" + report.BEGIN + "\nold\n" + report.END + "\ntail\n"
    new = report.replace_block(text, report.BEGIN + "\nnew\n" + report.END)
    assert new == "head\n" + report.BEGIN + "\nnew\n" + report.END + "\ntail\n"
    with pytest.raises(BipedError, match="results:begin"):
        report.replace_block("no markers", "x")


def test_tolerance():
    assert verdicts.tolerance_pts(30.0, 1240) == 3.0
    assert verdicts.tolerance_pts(20.0, 225) == pytest.approx(5.333, abs=1e-3)
    assert verdicts.tolerance_pts(50.0, None) == 3.0


def test_a_cell_run_two_ways_judges_the_preferred_variant_and_lists_the_other():
    cell = next(c for c in paper.TABLE5 if c.split == "val" and c.cond() == {"l2": 0.0,
                                                                               "M": 199})
    zero = Measured("torque", "sub2_val", 0.0, 0, 225, {"l2": 0.0, "M": 199},
                           source="a_zero.json")
    learned = Measured("torque", "sub2_val", 29.33, 66, 225,
                              {"l2": 0.0, "M": 199, "initial_state": "learned"},
                              source="b_learned.json")
    small = Measured("torque", "sub4_val", 30.0, 24, 80, dict(learned.condition),
                            source="c_learned_sub4.json")
    # without a preference the tie on grid size goes to the first source (zero state)
    assert verdicts.compare_cells((cell,), [zero, learned])[0].ours is zero
    liked = verdicts.compare_cells((cell,), [zero, learned],
                                 prefer=lambda m: m.cond().get("initial_state") == "learned")
    assert liked[0].ours is learned
    sec = report._section_numeric("Table 5", [zero, learned, small], [],
                                  prefer=lambda m: m.cond().get("initial_state") == "learned",
                                  unjudged=True)
    text = "\n".join(sec.lines)
    assert "0/225 (0.00 %)" in text and "another variant of this cell; not judged" in text
    assert "24/80" not in text  # a smaller grid of the judged variant is not another row


def test_paper_numbers_as_printed():
    """Spot checks of the paper's numbers against its text (typed from the PDF, not from the
    module), and Table 2's counts against its own percentages."""
    assert [paper.cpg_pct(s) for s in paper.SPLITS] == [32.1, 21.67, 15.91]
    assert paper.paper_cell("torque", 0.5, 199) == (53.06, 31.22, 33.55)
    assert paper.paper_cell("nn+pid", 0.05, 199) == (71.69, 64.67, 55.16)
    assert paper.paper_cell("nn+nn", None, None) == (75.4, 68.0, 55.48)
    t10 = {(c.controller, c.split): c.pct for c in paper.TABLE10 if c.controller != "torque"}
    assert t10[("cpg", "train")] == 26.77 and t10[("nn+pid", "val")] == 83.11
    for s, (w, n) in paper.TABLE2_COUNTS.items():  # Table 2's counts give its percentages
        assert round(100 * w / n, 2) == pytest.approx(paper.cpg_pct(s), abs=0.006)


def test_every_claim_has_one_check():
    """Each of the paper's statements has a registered check, and each check a statement."""
    keys = [c.key for item in paper.ITEMS.values() for c in item.claims]
    assert len(keys) == len(set(keys))
    assert set(keys) == set(claims.CLAIMS)
    assert claims.check({}, "no-such-claim") == (None, "no checker")
    with pytest.raises(ValueError, match="two checks"):
        claims.claim("t9_nn_beat_cpg")(lambda ctx: (None, ""))


# ------------------------------------------------------------ hand-written numbers in the docs

DOCS = [ROOT / "README.md", ROOT / "docs" / "results.md", ROOT / "checkpoints" / "README.md",
        *sorted(RESULTS.glob("*.md"))]


def test_hand_written_counts_are_consistent():
    """Every 'walks/n (rate %)' written in the docs has the rate its counts give."""
    bad = []
    for doc in DOCS:
        for m in re.finditer(r"\b(\d+)/(\d+) \((\d+(?:\.\d+)?) %\)", doc.read_text()):
            w, n, p = int(m[1]), int(m[2]), float(m[3])
            if n and abs(100 * w / n - p) > 0.006:
                bad.append(f"{doc.name}: {m[0]}")
    assert bad == []


def test_results_narrative_tables_are_generated_and_current():
    """docs/results.md keeps its prose by hand and its tables of result files as generated
    blocks (biped_mj.reporting.blocks), rebuilt from the committed files; the percentages it
    still types as the paper's are the paper's."""
    from biped_mj.reporting.blocks import BLOCK, render_file

    text, rebuilt = render_file(ROOT / "docs" / "results.md", Sources(RESULTS, "docs/results"))
    assert len(BLOCK.findall(text)) >= 8
    assert rebuilt == text, "run `biped-mj report --readme README.md --docs docs/results.md`"
    known = {c.pct for item in paper.ITEMS.values() for c in item.cells}
    typed = [float(x) for x in re.findall(r"paper (\d+(?:\.\d+)?) %", text)]
    assert typed and all(v in known for v in typed)


def test_a_generated_block_follows_its_files(tmp_path):
    from biped_mj.reporting.blocks import render

    res = _copy_results(tmp_path, "cpg_*.csv")
    doc = "intro\n<!-- generated: cpg-presets -->\nold\n<!-- /generated -->\nend\n"
    src = Sources(res, "docs/results")
    out = render(doc, src)
    assert out.startswith("intro\n<!-- generated: cpg-presets -->\n| grid | Taga (default)")
    assert "| val | 193/900 (21.44 %) | 404/900 (44.89 %) |" in out and out.endswith("end\n")
    assert render(out, src) == out
    with pytest.raises(BipedError, match="unknown generated block 'nope'"):
        render("<!-- generated: nope -->\nx\n<!-- /generated -->", src)


def test_checkpoint_readme_matches_the_selection_records():
    text = (ROOT / "checkpoints" / "README.md").read_text()
    rows = re.findall(r"^\| `(\w+)\.pt` \|.*\| (\d+) \| ([\d.]+) / ([\d.]+) / ([\d.]+) % \| "
                      r"([\d.]+) / ([\d.]+) / ([\d.]+) % \|$", text, re.M)  # fmt: skip
    assert len(rows) == 2  # torque.pt and position.pt (pid_replacement.pt: "see below")
    src = Sources(RESULTS)
    for name, epoch, *rates in rows:
        rec = json.loads((ROOT / "checkpoints" / f"{name}.json").read_text())
        assert int(epoch) == rec["epoch"]
        for s, v in zip(("sub2_train", "sub2_val", "sub2_test"), rates[:3], strict=True):
            assert float(v) == pytest.approx(100 * rec["scores"][s]["rate"], abs=0.006)
        for s, v in zip(("sub2_train", "sub2_val", "sub2_test"), rates[3:], strict=True):
            w, n = src.cpg_on(s)
            assert float(v) == pytest.approx(100 * w / n, abs=0.006)


def test_table13_same_configurations_and_fig10(tmp_path):
    """Table 13 is judged on the wide CPG's walks on each network's own configurations; Fig.
    10 on the boundary / interior MSE ratio of its per-pattern file."""
    res = _copy_results(tmp_path, "cpg_mujoco_*.csv")
    row = {"condition": {"cpg_preset": "wide"}, "configs": 225, "cpg_walks": 100}
    _table(res, "table13_wide.json", [
        dict(row, controller="torque", grid="sub2_val", walks=130),
        dict(row, controller="nn+pid", grid="sub2_val", walks=180)])
    fig10 = {"figure": "Fig. 10", "checkpoint": {"path": "checkpoints/torque.pt", "epoch": 50},
             "command": "biped-mj mse checkpoints/torque.pt", "provenance": {"git": "abc"},
             "splits": {"train": {"patterns": 3, "mean": 0.002, "mse": [0.001, 0.002, 0.003],
                                  "u0": [4, 5, 6], "ramp_deg": [0, 0, 0],
                                  "boundary": [True, False, True], "outer_share": 1.5}}}
    (res / "fig10_torque_mse.json").write_text(json.dumps(fig10))
    text, figs, status = _build(res, tmp_path / "a")
    assert status["Table 13"] == "holds" and "holds in all 2 comparisons" in text
    assert status["Fig. 10"] == "holds" and "fig10_torque_mse.png" in figs
    assert "train x1.50" in text
    _table(res, "table13_wide.json", [dict(row, controller="nn+nn", grid="sub2_val", walks=90)])
    fig10["splits"]["train"]["outer_share"] = 0.8
    (res / "fig10_torque_mse.json").write_text(json.dumps(fig10))
    text, _, status = _build(res, tmp_path / "b")
    assert status["Table 13"] == "does not hold" and status["Fig. 10"] == "does not hold"
    assert "NN + NN 90 vs wide CPG 100 of 225 (sub2_val)" in text


@pytest.mark.parametrize("name, render", [("table11_cog_zmp", "table11"),
                                          ("table12_stability", "table12")])
def test_committed_stability_tables_render_from_their_json(name, render):
    """Tables 11 and 12's Markdown is what the reporting layer renders from their JSON rows."""
    from biped_mj.reporting import markdown

    doc = json.loads((RESULTS / f"{name}.json").read_text())
    assert getattr(markdown, render)(doc) == (RESULTS / f"{name}.md").read_text()
