"""Channel names of the data sets and networks, in the paper's vocabulary (one home).

Angles are absolute limb angles (rad, from +x clockwise), torques Tr1..Tr6 in N m, velocities
x1'..x14' of the maximal coordinates in m/s or rad/s (see :mod:`biped_mj.physics.params`).
"""

from __future__ import annotations

TORQUE_INPUTS = (
    [f"Feed{i}" for i in range(1, 13)]
    + [f"theta{i}" for i in range(1, 5)]
    + [f"x{i}_dot" for i in range(1, 15)]
    + ["u0", "bias"]
)
ANGLE_RATE = {5, 8, 11, 14}
TORQUE_INPUT_UNITS = (
    ["1"] * 12 + ["rad"] * 4 + [("rad/s" if i in ANGLE_RATE else "m/s") for i in range(1, 15)]
    + ["1", "1"]
)  # fmt: skip
TORQUES = [f"Tr{i}" for i in range(1, 7)]
ANGLES = [f"theta{i}" for i in range(1, 5)]
POSITION_INPUTS = ["u0", "ramp_deg", "bias"]
PID_INPUTS = [f"theta{i}_ref" for i in range(1, 5)] + ANGLES

#: the three data sets / training scenarios
SCENARIOS = ("torque", "position", "pid")

#: network architectures (the paper's Table 3 configurations #1-#5, Table 4's feed-forward
#: ablations), layer types and weight initialisations of :mod:`biped_mj.learning.nets`
ARCHITECTURE_NAMES = ("c1", "c2", "c3", "c4", "c5", "ffn3", "ffn5")
LAYER_TYPES = ("lstm", "tanh")
INITS = ("pytorch", "matlab")
#: the LSTM state a sequence starts from (:class:`biped_mj.learning.nets.NetConfig`)
INITIAL_STATES = ("zero", "learned")
