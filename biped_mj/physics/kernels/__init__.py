"""The compiled kernels that the physics step loop runs besides its own rules.

:mod:`biped_mj.physics.fused_step` runs, inside one numba call, the CPG's step and the success
test's per-check criteria. numba binds the functions a compiled function calls when it
compiles it (a kernel handed in as an argument instead is compiled anew in every process, its
type being the function object), so the loop must import them by name; they live here, below
the controllers and the experiments that own the concepts, so that the physics layer imports
nothing above it:

* :mod:`.cpg`: the CPG's block step (RK4 of the Matsuoka neurons, torques, ankle gate), its
  scratch arrays, its block size and the layout of its constants;
* :mod:`.success`: the success test's per-check judge, its failure codes and the layout of
  its per-simulation state.

``biped_mj.control.cpg`` and ``biped_mj.experiments.success`` import them from here (each rule
has this one home). These modules import only ``biped_mj.physics.params``, numpy and numba
(``tests/test_layers.py`` holds them to it).
"""
