"""How often the two engines' success verdicts agree on the same configurations.

    python benchmarks/engine_verdicts.py out/grids/cpg_mujoco_train.csv \
        out/grids/cpg_reference_sub2_train.csv ...

Pairs of results files (MuJoCo first, reference second), matched on (u0, ramp_deg) to 1e-4
(older CSVs hold 6 significant digits); prints per
pair the success rate of each engine on the common configurations and the fraction of equal
verdicts, and a cross table of the disagreements' reasons.
"""

from __future__ import annotations

import sys
from collections import Counter

from biped_mj.experiments.grid import read_results


def _key(r: dict) -> tuple[int, int]:
    """(u0, ramp) on a 1e-3 lattice: robust to files that kept 6 significant digits."""
    return int(round(r["u0"] * 1000)), int(round(r["ramp_deg"] * 1000))


def main(paths: list[str]) -> None:
    if len(paths) % 2:
        raise SystemExit("give pairs of files: mujoco.csv reference.csv ...")
    for a, b in zip(paths[::2], paths[1::2], strict=True):
        ra = {_key(r): r for r in read_results(a)}
        rb = {_key(r): r for r in read_results(b)}
        keys = sorted(set(ra) & set(rb))
        if not keys:
            print(f"{a} / {b}: no common configurations")
            continue
        sa = sum(ra[k]["success"] for k in keys)
        sb = sum(rb[k]["success"] for k in keys)
        same = sum(ra[k]["success"] == rb[k]["success"] for k in keys)
        dis = Counter((ra[k]["reason"], rb[k]["reason"]) for k in keys
                      if ra[k]["success"] != rb[k]["success"])  # fmt: skip
        print(f"{b}: {len(keys)} common configurations; MuJoCo walks {sa} "
              f"({100 * sa / len(keys):.2f} %), reference {sb} ({100 * sb / len(keys):.2f} %); "
              f"verdicts agree on {same} ({100 * same / len(keys):.2f} %)")
        for (x, y), n in dis.most_common():
            print(f"    mujoco {x:15s} reference {y:15s} {n}")


if __name__ == "__main__":
    main(sys.argv[1:])
