"""Success tables against the CPG on the same configurations (biped_mj.experiments.results)."""

from __future__ import annotations

import pytest

from biped_mj.experiments.results import PAPER_CPG, compare, paper_cell, split_of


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


def test_paper_cells() -> None:
    assert paper_cell("torque", 0.5, 199) == (53.06, 31.22, 33.55)
    assert paper_cell("nn+pid", 0.05, 199) == (71.69, 64.67, 55.16)
    assert paper_cell("torque", 0.0005, 40) is None  # not in the paper's Table 5
    assert PAPER_CPG["val"] == 21.67
