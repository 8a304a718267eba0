"""Re-run result files against the committed ones they repeat (``biped-mj reproduce``).

A result file records the job that made it (controller, checkpoint, configurations, physics)
and the commit of the code; a rerun of the same job with later code is compared
configuration by configuration: the walks of each, how many verdicts (walk or not) agree,
how many rows are bit-equal (every number the same) and how far the mean speeds moved. The
success test's verdict is a threshold on a chaotic system: a change in the last bits of the
arithmetic can flip the configurations that sit on the edge of walking, and nothing else.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.experiments.grid import read_header, read_results
from biped_mj.files import shown_path
from biped_mj.reporting.sources import config_key


def _job_without_cell(header: dict[str, Any]) -> dict[str, Any]:
    job = dict(header.get("job") or {})
    job.pop("cell", None)
    ctrl = job.get("controller")
    if isinstance(ctrl, dict) and isinstance(ctrl.get("checkpoint"), dict):
        ckpt = dict(ctrl["checkpoint"])
        ckpt.pop("path", None)  # the same network under another path is the same job
        job["controller"] = {**ctrl, "checkpoint": ckpt}
    return job


def compare_pair(committed: str | Path, rerun: str | Path) -> dict[str, Any]:
    """One committed results file against its rerun (both written by the sweeps).

    Raises:
        BipedError: a file is missing, or the two are not the same job (controller, network,
            configurations, seconds, physics, body and options), which would make the
            comparison meaningless.
    """
    committed, rerun = Path(committed), Path(rerun)
    for p in (committed, rerun):
        if not p.is_file():
            raise BipedError(f"{p}: no such results file")
    ha, hb = read_header(committed), read_header(rerun)
    ja, jb = _job_without_cell(ha), _job_without_cell(hb)
    if ja != jb:
        keys = sorted(k for k in set(ja) | set(jb) if ja.get(k) != jb.get(k))
        raise BipedError(f"{rerun} is not a rerun of {committed}: the jobs differ in "
                         f"{', '.join(keys)}")  # fmt: skip
    a = {config_key(r): r for r in read_results(committed)}
    b = {config_key(r): r for r in read_results(rerun)}
    common = [k for k in a if k in b]
    if not common:
        raise BipedError(f"{committed} and {rerun} share no configuration")
    numeric = [c for c, v in a[common[0]].items() if isinstance(v, (int, float))]

    def equal(x: Any, y: Any) -> bool:
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            return True
        return x == y

    bit_equal = sum(all(equal(a[k][c], b[k][c]) for c in numeric) for k in common)
    agree = sum(int(a[k]["success"]) == int(b[k]["success"]) for k in common)
    dv = np.array([abs(float(a[k]["mean_speed"]) - float(b[k]["mean_speed"])) for k in common])
    return {"committed": shown_path(committed), "rerun": shown_path(rerun),
            "committed_commit": ha.get("git_commit"), "rerun_commit": hb.get("git_commit"),
            "controller": (ja.get("controller") or {}).get("controller", ja.get("pipeline")),
            "set": ja.get("set"), "physics": (ja.get("physics") or {}).get("mode"),
            "configs": len(common),
            "walks": {"committed": sum(int(a[k]["success"]) for k in common),
                      "rerun": sum(int(b[k]["success"]) for k in common)},
            "verdicts_agree": agree, "verdict_agreement_pct": round(100 * agree / len(common), 2),
            "bit_equal_rows": bit_equal,
            "mean_speed_abs_diff": {"median": float(np.median(dv)),
                                    "max": float(dv.max())}}  # fmt: skip


def compare(pairs: Sequence[tuple[str | Path, str | Path]]) -> list[dict[str, Any]]:
    """:func:`compare_pair` of every (committed, rerun) pair, in order."""
    return [compare_pair(c, r) for c, r in pairs]


def markdown(rows: Sequence[dict[str, Any]], command: str) -> str:
    """The comparison as a Markdown page: one table row per pair."""
    out = ["# Committed results against a rerun with today's code", "",
           f"Command: `{command}`.", "",
           "Each row: a committed results file and the same job run again (same controller, "
           "network, configurations, seconds, physics, body and options); walks of each, the "
           "configurations whose verdict (walks or not) agrees, the rows whose every number is "
           "the same, and how far the mean speed moved (m/s).", "",
           "| controller | grid | physics | configs | walks committed | walks rerun | verdicts "
           "agree | bit-equal rows | mean speed diff median / max | committed at | rerun at |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        d = r["mean_speed_abs_diff"]
        out.append(f"| {r['controller']} | {r['set']} | {r['physics']} | {r['configs']} | "
                   f"{r['walks']['committed']} | {r['walks']['rerun']} | {r['verdicts_agree']} "
                   f"({r['verdict_agreement_pct']:.2f} %) | {r['bit_equal_rows']} | "
                   f"{d['median']:.1e} / {d['max']:.1e} | {str(r['committed_commit'])[:7]} | "
                   f"{str(r['rerun_commit'])[:7]} |")  # fmt: skip
    out += ["", "Files: " + "; ".join(f"`{r['committed']}` vs `{r['rerun']}`" for r in rows), ""]
    return "\n".join(out)
