"""Generated tables inside hand-written documents (``docs/results.md``).

A narrative page keeps its prose by hand but not its numbers: a table of result files sits
between two markers that say how to rebuild it,

    <!-- generated: files torque_d4/sub2_val_exact.csv torque_d4/sub2_test_exact.csv -->
    ...
    <!-- /generated -->

and ``biped-mj report --docs docs/results.md`` rewrites every such block from the result
files (``--check`` says whether they are current). The kinds (file paths relative to the
results folder):

* ``cpg-grids``: Table 2 (the CPG on the paper's grids, both engines, their agreement, the
  paper's counts);
* ``cpg-presets``: Taga's CPG beside the wide preset on the three grids;
* ``files F1 F2 ...``: each results CSV beside the CPG on the same configurations;
* ``scores R1.json ...``: each selection record's scores beside the CPG on the same
  configurations and the paper's cell.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

from biped_mj.errors import BipedError
from biped_mj.reporting import paper
from biped_mj.reporting.paper import SPLITS
from biped_mj.reporting.sources import Sources, compare, config_key, split_of

BLOCK = re.compile(r"(<!-- generated: (?P<spec>[^>]*?) -->\n)(?P<body>.*?)(<!-- /generated -->)",
                   re.S)  # fmt: skip


def _count(w: int, n: int) -> str:
    return f"{w}/{n} ({100.0 * w / n:.2f} %)" if n else "-"


def _rows(src: Sources, name: str) -> list[dict]:
    got = src.csv(name)
    if got is None:
        raise BipedError(f"generated block: no results file {src.root / name}")
    return got[1]


def _cpg_grids(src: Sources, args: list[str]) -> list[str]:
    out = ["| grid | configurations | MuJoCo walks | reference walks | verdicts agree | paper |",
           "|---|---|---|---|---|---|"]
    for s in SPLITS:
        mj, ref = _rows(src, f"cpg_mujoco_{s}.csv"), _rows(src, f"cpg_reference_{s}.csv")
        a = {config_key(r): bool(r["success"]) for r in mj}
        same = sum(a.get(config_key(r)) == bool(r["success"]) for r in ref)
        u = sorted({r["u0"] for r in mj})
        rr = sorted({r["ramp_deg"] for r in mj})
        pw, pn = paper.TABLE2_COUNTS[s]
        out.append(f"| {s} [{u[0]:g}, {u[-1]:g}] x [{rr[0]:g}, {rr[-1]:g}] | {len(mj)} | "
                   f"{sum(a.values())} ({100 * sum(a.values()) / len(mj):.2f} %) | "
                   f"{sum(bool(r['success']) for r in ref)} "
                   f"({100 * sum(bool(r['success']) for r in ref) / len(ref):.2f} %) | "
                   f"{100 * same / len(ref):.2f} % ({same}) | {pw} ({paper.cpg_pct(s):g} %) |")
    return out


def _cpg_presets(src: Sources, args: list[str]) -> list[str]:
    out = ["| grid | Taga (default) | wide |", "|---|---|---|"]
    for s in SPLITS:
        t, w = _rows(src, f"cpg_mujoco_{s}.csv"), _rows(src, f"cpg_wide_{s}.csv")
        out.append(f"| {s} | {_count(sum(bool(r['success']) for r in t), len(t))} | "
                   f"{_count(sum(bool(r['success']) for r in w), len(w))} |")
    return out


def _files(src: Sources, args: list[str]) -> list[str]:
    if not args:
        raise BipedError("generated block 'files' needs at least one results file")
    out = ["| result | set | walks | CPG, same configurations | ratio | network only / CPG only "
           "| physics |", "|---|---|---|---|---|---|---|"]
    for name in args:
        header, rows = src.csv(name) or (None, None)
        if rows is None:
            raise BipedError(f"generated block: no results file {src.root / name}")
        job = header.get("job") or {}
        grid = str(job.get("set") or header.get("grid", {}).get("name", ""))
        split = split_of(grid) or split_of(name)
        cpg = _rows(src, f"cpg_mujoco_{split}.csv")
        c = compare(rows, cpg, name)
        mode = (job.get("physics") or {}).get("mode", "exact")
        ratio = f"{c.walks / c.cpg_walks:.2f}" if c.cpg_walks else "-"
        out.append(f"| `{name}` | {grid or split} | {_count(c.walks, c.n)} | "
                   f"{_count(c.cpg_walks, c.n)} | {ratio} | {c.only_net} / {c.only_cpg} | "
                   f"{mode} |")
    return out


def _scores(src: Sources, args: list[str]) -> list[str]:
    if not args:
        raise BipedError("generated block 'scores' needs at least one selection record")
    out = ["| record | set | walks | CPG, same configurations | ratio | paper (ratio) |",
           "|---|---|---|---|---|---|"]
    for name in args:
        rec = src.json(name, "selection record")
        if not isinstance(rec, dict) or not isinstance(rec.get("scores"), dict):
            raise BipedError(f"generated block: {src.root / name} is not a selection record")
        pipeline = rec.get("pipeline", "?")
        for label, sc in rec["scores"].items():
            split = split_of(label)
            cpg = src.cpg_on(label)
            ratio = f"{sc['walks'] / cpg[0]:.2f}" if cpg and cpg[0] else "-"
            cell = paper.SELECTED.get(pipeline)
            p = ""
            if cell is not None and split is not None:
                pct, _ = paper.selected_pct(pipeline, split)
                p = f"{pct:g} % ({pct / paper.cpg_pct(split):.2f})"
            out.append(f"| `{name}` | {label} | {_count(sc['walks'], sc['n'])} | "
                       f"{'-' if cpg is None else _count(*cpg)} | {ratio} | {p} |")
    return out


RENDERERS: dict[str, Callable[[Sources, list[str]], list[str]]] = {
    "cpg-grids": _cpg_grids, "cpg-presets": _cpg_presets, "files": _files, "scores": _scores,
}  # fmt: skip


def render(text: str, src: Sources, name: str = "document") -> str:
    """``text`` with every generated block rebuilt from the result files of ``src``."""

    def one(m: re.Match) -> str:
        kind, *args = m["spec"].split()
        fn = RENDERERS.get(kind)
        if fn is None:
            raise BipedError(f"{name}: unknown generated block {kind!r} (known: "
                             f"{', '.join(RENDERERS)})")  # fmt: skip
        body = "\n".join(fn(src, args)) + "\n"
        return m.group(1) + body + m.group(4)

    return BLOCK.sub(one, text)


def render_file(path: str | Path, src: Sources) -> tuple[str, str]:
    """(the file's text, the text with its blocks rebuilt)."""
    path = Path(path)
    if not path.is_file():
        raise BipedError(f"--docs {path}: no such file")
    text = path.read_text()
    return text, render(text, src, str(path))
