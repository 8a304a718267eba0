"""``biped-mj reproduce``: a committed results file against a rerun of the same job."""

from __future__ import annotations

import json

import pytest

from biped_mj.cli import main


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The shipped torque network on sub8_val (fast), run twice, and once on sub8_test."""
    d = tmp_path_factory.mktemp("reproduce")
    for name, grid in (("a", "sub8_val"), ("b", "sub8_val"), ("c", "sub8_test")):
        assert main(["eval", "--pipeline", "torque", "--checkpoint", "torque",
                     "--grid", grid, "--physics", "fast", "--threads", "1",
                     "--out", str(d / f"{name}.csv")]) == 0  # fmt: skip
    return d


def test_a_rerun_is_bit_equal_and_a_flipped_verdict_is_counted(runs, tmp_path, capsys):
    out = tmp_path / "rep.md"
    assert main(["reproduce", "--pair", str(runs / "a.csv"), str(runs / "b.csv"),
                 "--out", str(out)]) == 0  # fmt: skip
    row = json.loads(out.with_suffix(".json").read_text())["rows"][0]
    n = row["configs"]
    assert n > 0 and row["bit_equal_rows"] == n and row["verdicts_agree"] == n
    assert row["walks"]["committed"] == row["walks"]["rerun"]
    assert row["mean_speed_abs_diff"] == {"median": 0.0, "max": 0.0}
    assert "| torque | sub8_val | fast |" in out.read_text()
    # one configuration's verdict flipped in a copy: counted once, that row no longer equal
    lines = (runs / "b.csv").read_text().splitlines(keepends=True)
    head = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if not ln.startswith("#")]
    cols = body[0].rstrip("\n").split(",")
    i = cols.index("success")
    first = body[1].rstrip("\n").split(",")
    first[i] = "0" if first[i] == "1" else "1"
    body[1] = ",".join(first) + "\n"
    (tmp_path / "flip.csv").write_text("".join(head + body))
    assert main(["reproduce", "--pair", str(runs / "a.csv"), str(tmp_path / "flip.csv"),
                 "--out", str(out)]) == 0  # fmt: skip
    row = json.loads(out.with_suffix(".json").read_text())["rows"][0]
    assert row["verdicts_agree"] == n - 1 and row["bit_equal_rows"] == n - 1
    assert abs(row["walks"]["committed"] - row["walks"]["rerun"]) == 1


def test_other_jobs_and_missing_files_are_refused_in_one_line(runs, tmp_path, capsys):
    out = tmp_path / "rep.md"
    assert main(["reproduce", "--pair", str(runs / "a.csv"), str(runs / "c.csv"),
                 "--out", str(out)]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a rerun" in err and "set" in err
    assert main(["reproduce", "--pair", str(runs / "a.csv"), str(tmp_path / "none.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "none.csv: no such results file" in err
    assert not out.exists() and not out.with_suffix(".json").exists()
