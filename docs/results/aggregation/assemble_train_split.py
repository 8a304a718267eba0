"""How the demo's training data were made: torque.h5's train split from the finished chunks of
a running ``biped-mj datasets build`` (read-only), assembled as
:func:`biped_mj.experiments.datasets.build` assembles it (``torque_split``, min/max fitted on
the split, ``write_dataset``). The val and test chunks did not exist yet, so the file has the
train split only.

    python docs/results/aggregation/assemble_train_split.py data/.build \\
        out/torque_train.h5
"""

import json
import sys
from pathlib import Path

import numpy as np

from biped_mj.experiments.datasets import _chunks, _pattern_columns, _read_part, torque_split
from biped_mj.learning.dataset_files import SplitData, write_dataset
from biped_mj.learning.decimate import design
from biped_mj.learning.names import TORQUE_INPUT_UNITS, TORQUE_INPUTS, TORQUES
from biped_mj.learning.scaling import MinMaxScaling
from biped_mj.physics.config import RunConfig

work, out = Path(sys.argv[1]), Path(sys.argv[2])
m = json.loads((work / "manifest.json").read_text())
cfgs = [RunConfig(u0=c["u0"], ramp_deg=c["ramp_deg"]) for c in m["grids"]["train"]]
recs, table = [], []
for ci, cc in enumerate(_chunks(cfgs, m["chunk"])):
    rec, t = _read_part(work / f"train_{ci:04d}.npz", len(cc))
    recs.append(rec)
    table += t
data = {"rec": np.concatenate(recs), "table": table, "walked": [r for r in table if r["success"]]}
x, y = torque_split(data)
sd = SplitData(x, y, patterns=_pattern_columns(data["walked"]))
s_in, s_out = MinMaxScaling.fit(x, TORQUE_INPUTS), MinMaxScaling.fit(y, TORQUES)
meta = {"cpg_params": m["cpg"], "body": m["body"], "options": m["options"],
        "filter": design().to_attrs(), "seconds": m["seconds"], "assembled_from": str(work),
        "chunks": len(recs),
        "table2": {"train": {"configurations": len(table), "patterns": len(data["walked"])}}}
write_dataset(out, "torque", {"train": sd}, TORQUE_INPUTS, TORQUES, TORQUE_INPUT_UNITS,
              ["N m"] * 6, s_in, s_out, meta=meta, command=" ".join(sys.argv), overwrite=True)
print(out, x.shape, "of", len(table), "configurations")
