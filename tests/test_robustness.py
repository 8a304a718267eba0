"""Rough-terrain readings, six-joint torque limits and the robustness tables' cell runner."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from biped_mj.errors import BipedError
from biped_mj.experiments import robustness as rb
from biped_mj.physics.config import RunConfig, read_configs_csv
from biped_mj.physics.model import ACT
from biped_mj.physics.mujoco_engine import MujocoEngine
from biped_mj.physics.params import Options
from biped_mj.physics.step_kernel import height_at
from biped_mj.physics.terrain import (
    CELL,
    N_CELLS,
    X_START,
    Terrain,
    height,
    terrain_table,
    unit_heights,
)
from biped_mj.reporting import robustness as summaries
from biped_mj.reporting.paper import paper_numbers

# ----------------------------------------------------------------------------- terrain readings


@pytest.fixture(scope="module")
def table():
    return terrain_table([Terrain(0.01, 0), Terrain(0.02, 3)])


@pytest.mark.parametrize("reading", ["step", "linear"])
def test_height_of_one_position_matches_batched(table, reading):
    """The compiled step's height (one simulation, one position) is the batched height."""
    x = np.linspace(X_START - 1.0, X_START + N_CELLS * CELL + 1.0, 4001)
    xs = np.stack([x, x + 0.0371])
    h = height(table, xs, reading)
    for b in range(2):
        want = [height_at(table, b, False, reading == "linear", float(v)) for v in xs[b, ::37]]
        np.testing.assert_array_equal(h[b, ::37], want)
    assert np.all(h[:, 0] == 0.0) and np.all(h[:, -1] == 0.0)  # flat outside the span
    assert np.all(height(table, np.full((2, 1), np.nan), reading) == 0.0)


def test_linear_reading_passes_through_the_cell_centres_without_steps(table):
    k = np.arange(0, N_CELLS)
    centres = X_START + (k + 0.5) * CELL
    np.testing.assert_allclose(height(table, np.stack([centres, centres]), "linear")[0],
                               0.01 * unit_heights(0), atol=1e-15)  # fmt: skip
    # the step reading jumps at the edges, the linear one only moves by slope * dx
    x = np.linspace(0.0, 10.0, 200001)
    dx = x[1] - x[0]
    step = np.abs(np.diff(height(table[:1], x[None], "step")[0])).max()
    lin = np.abs(np.diff(height(table[:1], x[None], "linear")[0])).max()
    slope = np.abs(np.diff(0.01 * unit_heights(0))).max() / CELL
    assert step > 0.01  # a wall of more than 1 cm somewhere
    assert lin <= slope * dx * (1 + 1e-9)


def test_unknown_reading_refused(table):
    with pytest.raises(BipedError, match="reading"):
        height(table, np.zeros((2, 1)), "spline")
    with pytest.raises(BipedError, match="terrain"):
        Options(terrain="spline")
    with pytest.raises(BipedError, match="terrain_contact"):
        Options(terrain_contact="hip")


def _engine_on_cell_edge(contact: str) -> tuple[MujocoEngine, np.ndarray, np.ndarray]:
    """An engine on a step terrain whose cell 50 is 2 cm above cell 51; returns it, feet p
    (1, 2, 2) with the right foot 1 cm high just past the edge, on the lower cell, and
    anchors with the right one on the high cell (where it touched down)."""
    eng = MujocoEngine(1, options=Options(terrain="step", terrain_contact=contact),
                       terrains=[Terrain(0.01, 0)])  # fmt: skip
    edge = X_START + 51 * CELL
    eng.table[0, 1 + 50] = 0.02
    eng.table[0, 1 + 51] = 0.0
    p = np.array([[[edge + 0.005, 0.01], [edge - 0.5, 0.5]]])
    anchor = np.array([[[edge - 0.005, 0.0199], [edge - 0.5, 0.5]]])
    return eng, p, anchor


def test_anchor_contact_keeps_a_sliding_stance_foot_on_its_cell():
    eng, p, anchor = _engine_on_cell_edge("foot")
    assert not eng._below(p, anchor)[0, 0]  # under the foot: the lower cell, 1 cm below it
    eng, p, anchor = _engine_on_cell_edge("anchor")
    assert eng._below(p, anchor)[0, 0]  # under its anchor: the high cell, 1 cm above it
    assert Options().terrain == "linear" and Options().terrain_contact == "anchor"


# ----------------------------------------------------------------------------- torque limits


def test_six_joint_torque_limits_clip_each_joint(tmp_path):
    lim = (10.0, 20.0, 30.0, 40.0, 5.0, 6.0)
    cfg = RunConfig(torque_limit=lim)
    assert cfg.torque_limit == lim
    eng = MujocoEngine(2, torque_limit=np.array([lim, (np.inf,) * 6]),
                       options=Options(ankle_flight="applied"))  # no ankle gate here
    eng.step(np.full((2, 6), 100.0))
    np.testing.assert_array_equal(eng.ctrl[0, ACT["torque"]], lim)
    np.testing.assert_array_equal(eng.ctrl[1, ACT["torque"]], 100.0)
    path = tmp_path / "c.csv"
    path.write_text("u0,ramp_deg,torque_limit\n4.5,0,10;20;30;40;5;6\n4.5,0,7\n")
    got = read_configs_csv(path)
    assert got[0].torque_limit == lim and got[1].torque_limit == 7.0
    with pytest.raises(BipedError, match="six"):
        RunConfig(torque_limit=(1.0, 2.0))
    with pytest.raises(BipedError, match="> 0"):
        RunConfig(torque_limit=(1.0, 2.0, 3.0, 4.0, 5.0, -1.0))


def test_torque_limit_option_takes_one_or_six():
    from biped_mj.cli.common import parse_torque_limits
    from biped_mj.errors import UsageError

    assert parse_torque_limits("30") == 30.0
    assert parse_torque_limits("inf") == math.inf
    assert parse_torque_limits("1,2,3,4,5,6") == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    for bad in ("1,2", "1,2,3,4,5,x", "0", "-3"):
        with pytest.raises(UsageError):
            parse_torque_limits(bad)


def test_nn_pid_column_takes_a_tune_pid_report(tmp_path):
    """NAME=nn+pid:CKPT:PID.json reads a tune-pid report (Table 10's nn+pid_limit: the gains
    searched under the limit, which the report records) as its PID settings."""
    import argparse

    from biped_mj.cli.robustness import _controllers
    from biped_mj.control.pid import pid_settings_from_doc
    from biped_mj.errors import UsageError

    six = [150.0, 166.3, 24.6, 25.3, 148.2, 150.9]
    report = {"tuned": {"kp": 4500.0, "ki": 0.0, "kd": 600.0, "walks": 3}, "patterns": 4,
              "chosen": {"rate_hz": 100.0, "reference": "hold"}, "torque_limit": six}
    path = tmp_path / "pid.json"
    path.write_text(json.dumps(report))
    ck = tmp_path / "position.pt"
    ck.write_bytes(b"")  # only its existence is checked here
    args = argparse.Namespace(checkpoints=str(tmp_path), controllers="lim",
                              controller=[f"lim=nn+pid:{ck}:{path}"])  # fmt: skip
    _, specs = _controllers(args)
    assert specs["lim"].pid == pid_settings_from_doc(report)
    assert specs["lim"].pid["torque_limit"] == six and specs["lim"].pid["kd"] == 600.0
    report["tuned"]["kp"] = -1.0
    path.write_text(json.dumps(report))
    with pytest.raises(UsageError, match="pid.json"):
        _controllers(args)


# ----------------------------------------------------------------------------- cells


def test_table_cells_flat_level_has_one_seed():
    cells = rb.table_cells("6_8", ["cpg", "torque"], ["sub4_val"], [0.0, 0.01], [0, 1, 2])
    assert len(cells) == 2 * 1 + 2 * 3
    assert [c.level for c in cells[:2]] == [0.0, 0.0]  # level by level
    assert {c.seed for c in cells if c.level == 0.0} == {0}
    c = cells[-1]
    assert c.path("R").as_posix() == "R/6_8/torque/sub4_val_r0.01_s2.csv"
    assert {cf.terrain_seed for cf in c.configs()} == {2}
    mass = rb.table_cells("9", ["cpg"], ["sub4_val"], [1.1], [0, 1])
    assert len(mass) == 1 and mass[0].path("R").name == "sub4_val_m1.1.csv"
    tl = rb.Cell("10", "cpg", "sub4_val", (1.0, 2.0, 3.0, 4.0, 5.0, 6.0))
    assert tl.condition() == {"torque_limit": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]}
    assert tl.configs()[0].torque_limit == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)


def _res(ctrl, seed, walks, n=10, r=0.01):
    return summaries.CellResult(ctrl, "sub4_val", {"roughness": r}, seed, walks, n)


def test_summary_rows_mean_spread_and_cpg_ratio():
    rows = summaries.summary_rows([_res("cpg", 0, 2), _res("cpg", 1, 4), _res("torque", 0, 3),
                            _res("torque", 1, 9), _res("nn+pid", 0, 5)])  # fmt: skip
    by = {r["controller"]: r for r in rows}
    assert by["cpg"]["success_pct"] == 30.0 and by["cpg"]["spread_pct"] == pytest.approx(14.142,
                                                                                        abs=1e-3)
    assert by["torque"]["success_pct"] == 60.0 and by["torque"]["cpg_ratio"] == 2.0
    assert by["torque"]["walks"] == 6.0
    assert by["nn+pid"]["cpg_ratio"] is None  # other seeds than the CPG's: no ratio
    assert "spread_pct" not in by["nn+pid"]


def test_run_cells_resumes_cell_by_cell_and_summarises(tmp_path):
    from biped_mj.experiments.grid import SweepSettings
    from biped_mj.physics.config import PhysicsMode

    sweep, fast = SweepSettings(seconds=0.05, nthread=1), PhysicsMode.named("fast")
    ctrls = {"cpg": rb.ControllerSpec("cpg", "cpg")}
    cells = rb.table_cells("6_8", ["cpg"], ["sub8_val", "sub8_test"], [0.0, 0.01], [0, 1])
    root = tmp_path / "res"
    ran = rb.run_cells(cells, ctrls, sweep, fast, None, None, root, tmp_path / "parts", log=str)
    assert len(ran) == len(cells) == 6
    again = rb.run_cells(cells, ctrls, sweep, fast, None, None, root, tmp_path / "parts",
                         log=str)  # fmt: skip
    assert again == []
    cells[1].path(root).unlink()  # one cell lost: only it runs again
    assert rb.run_cells(cells, ctrls, sweep, fast, None, None, root, tmp_path / "parts",
                        log=str) == [cells[1]]  # fmt: skip
    other = SweepSettings(seconds=0.06, nthread=1)
    assert len(rb.run_cells(cells[:1], ctrls, other, fast, None, None, root, tmp_path / "parts",
                            log=str)) == 1  # another job: not complete  # fmt: skip
    rb.run_cells(cells, ctrls, sweep, fast, None, None, root, tmp_path / "parts", log=str)
    ex_cells = rb.table_cells("6_8", ["cpg"], ["sub16_val"], [0.01], [1])
    rb.run_cells(ex_cells, ctrls, sweep, PhysicsMode(), None, None, tmp_path / "ex",
                 tmp_path / "parts", log=str)  # fmt: skip
    doc = summaries.summarise(root, "6_8", "cmd", tmp_path / "s.json", tmp_path / "s.md",
                              figure=tmp_path / "f.png", confirm_root=tmp_path / "ex")
    (conf,) = doc["confirmation"]
    assert conf["grid"] == "sub16_val" and conf["compared_with"] == "sub8_val"
    assert conf["configs"] == len(ex_cells[0].configs()) and set(conf["walks"]) == {"fast",
                                                                                   "exact"}
    back = json.loads((tmp_path / "s.json").read_text())
    assert back["table"] == "6_8" and back["protocol"]["physics"] == "fast"
    assert back["protocol"]["seeds"] == [0, 1] and back["protocol"]["seconds"] == 0.05
    assert {r["grid"] for r in doc["rows"]} == {"sub8_val", "sub8_test"}
    rough = [r for r in doc["rows"] if r["condition"] == {"roughness": 0.01}]
    assert all(r["seeds"] == [0, 1] and "spread_pct" in r for r in rough)
    assert (tmp_path / "f.png").stat().st_size > 1000
    assert "[32.1]" not in (tmp_path / "s.md").read_text()  # sub8_val: the paper's val numbers
    assert "[21.67]" in (tmp_path / "s.md").read_text()


def test_paper_numbers_of_the_robustness_tables():
    t6 = paper_numbers("6_8")
    assert t6["cpg"]["train"]["0.01"] == 17.42 and t6["nn+nn"]["test"]["0.03"] == 17.2
    assert t6["torque"]["val"]["0"] == 31.22 and "Table 8" in t6["page"]
    t10 = paper_numbers("10")
    assert t10["torque_l2-0.05"]["test"]["limit"] == 26.67
    assert t10["nn+pid_limit"]["train"]["limit"] == 92.26 and t10["cpg"]["val"]["limit"] == 18.78
    assert t10["pid_gains_limited"] == [4500, 0, 600]
    assert "t9_nn_beat_cpg" in paper_numbers("9")["claims"]
