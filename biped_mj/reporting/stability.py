"""Tables 11 and 12 from the stability experiments' result files (``cog-zmp``, ``stability``).

:func:`table11` and :func:`table12` gather the per-controller results of
:mod:`biped_mj.experiments.stability` into one self-describing table document each (rows,
protocol, the paper's statements); :func:`biped_mj.reporting.markdown.table11` and
:func:`~biped_mj.reporting.markdown.table12` render it. Nothing here simulates: the apex
jitter and the direct simulation's decay are recomputed from the stored data with the
experiment's own definitions (:func:`~biped_mj.experiments.stability.jitter`,
:func:`~biped_mj.experiments.stability.fit_decay`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from biped_mj.experiments.stability import fit_decay, jitter
from biped_mj.reporting.paper import TABLE11_TEXT, TABLE12_TEXT
from biped_mj.reporting.sources import CONTROLLERS

#: Table 12's rows keep every this-many-th sample of the limit cycle (Fig. 15)
CYCLE_EVERY = 10


def table11(docs: Sequence[dict[str, Any]], inputs: Sequence[str], note: str = "",
            no_agreement: Sequence[str] = ()) -> dict[str, Any]:  # fmt: skip
    """Table 11's document from ``cog-zmp`` results (one per controller, rows per grid), the
    controllers in the paper's order; ``no_agreement``: controllers whose ZMP-agreement
    columns are left out (inputs made before a fix of those columns)."""
    rows = []
    order = {c: i for i, c in enumerate(CONTROLLERS)}
    docs = sorted(docs, key=lambda d: order.get(d["controller"], len(order)))
    drop = set(no_agreement)
    for d in docs:
        for r in d["rows"]:
            row = {k: r[k] for k in ("controller", "grid", "n", "walks", "shares", "std",
                                     "agreement")}  # fmt: skip
            if r["controller"] in drop:
                row["agreement"] = {k: None for k in row["agreement"]}
            rows.append(row)
    phys = {json.dumps(d["physics"], sort_keys=True) for d in docs}
    protocol = {"grids": sorted({r["grid"] for r in rows}), "physics": [json.loads(p) for p in
                phys], "seconds": sorted({d["seconds"] for d in docs}),
                "pipelines": {d["controller"]: d.get("pipeline") for d in docs},
                "inputs": list(inputs), "note": note,
                "agreement_left_out_for": sorted(drop),
                "shares": "mean over the walking configurations of the share of physics steps "
                          "(from t = 0 to the end) in which the point lies in [min, max] of "
                          "the feet's x; COG projected along gravity"}  # fmt: skip
    return {"table": "11", "paper": TABLE11_TEXT, "protocol": protocol, "rows": rows}


def table12(docs: Sequence[dict[str, Any]], inputs: Sequence[str],
            note: str = "") -> dict[str, Any]:  # fmt: skip
    """Table 12's document from ``stability`` results (one per controller): the limit cycle,
    the eigenvalues and their sensitivity to the step, the apex jitter (the noise floor) and
    the direct simulation's decay per stride, and Fig. 15's trajectory (every
    :data:`CYCLE_EVERY`-th sample)."""
    rows = []
    for d in docs:
        c = d["config"]
        sens = {str(p["delta"]): p["moduli"][0] for p in d["per_delta"]}
        jit = jitter(d["settle"]["apex_h"], d["settings"]["confirm"])
        val = d["validation"]
        size = max(abs(v) for v in val["direction"])
        dec = fit_decay(size, val["deviation_per_apex"], d["settings"]["tol"])
        row = {"controller": d["controller"], "u0": c["u0"], "ramp_deg": c["ramp_deg"],
               "settled": d["settle"]["settled"], "strides": d["settle"]["strides"],
               "apexes": d["settle"]["apexes"], "fixed_point": d["fixed_point"],
               "period_apexes": d["settings"].get("period", 1),
               "section_leg": d["settings"].get("leg", "right"),
               "fixed_point_residual_norm": d["fixed_point_residual_norm"],
               "delta": d["delta"], "jacobian": d["jacobian"], "eigenvalues": d["eigenvalues"],
               "moduli": d["moduli"], "largest_modulus_per_delta": sens,
               "per_delta": d["per_delta"],
               "jitter": jit, "validation_perturbation": size,
               "validation_decay_per_stride": dec,
               "validation_deviation_per_apex": d["validation"]["deviation_per_apex"],
               "stride_period_s": d["settle"]["stride_period_s"]}  # fmt: skip
        cyc = d.get("cycle") or {}
        row["trajectory"] = {k: list(cyc[k][::CYCLE_EVERY]) for k in ("t", "x2", "x1_dot",
                             "x2_dot") if k in cyc}  # fmt: skip
        rows.append(row)
    protocol = {"physics": [d["physics"] for d in docs][:1], "section": docs[0]["section"],
                "settings": docs[0]["settings"], "inputs": list(inputs),
                "pipelines": {d["controller"]: d.get("pipeline") for d in docs},
                "note": note}  # fmt: skip
    return {"table": "12", "paper": TABLE12_TEXT, "protocol": protocol, "rows": rows}
