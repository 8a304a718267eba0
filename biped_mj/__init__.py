"""biped-mj: Taga's planar point-foot biped in MuJoCo, its CPG and LSTM controllers."""

import os

# MKL (torch's CPU BLAS) in its conditional-numerical-reproducibility mode, on the CPU's own
# code branch: deterministic reductions and static scheduling. Without it MKL's kernels on
# some CPUs (measured here on an AMD EPYC) round a row of a network step differently with
# its place in the batch, so that the same configuration's verdict could change with how a
# sweep packed it, and with the machine's load. MKL reads this at its first call, so it
# applies when biped_mj is imported before torch has computed anything; set MKL_CBWR
# yourself to choose another branch (docs/architecture.md, "Determinism").
os.environ.setdefault("MKL_CBWR", "AUTO")

__version__ = "0.1.0"
