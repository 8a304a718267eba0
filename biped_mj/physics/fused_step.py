"""The physics step loop in one compiled call: stretches of steps without a Python round trip.

:class:`~biped_mj.physics.mujoco_engine.MujocoEngine` advances its active simulations by
``nstep`` physics steps in one numba call (:func:`run_serial`, or :func:`run_parallel` on
several threads). Per block of :data:`~biped_mj.physics.kernels.cpg.BLOCK` rows, so that the
rows and the CPG's neuron-major scratch stay in cache, every step is, per simulation and in
this order:

1. the step-start work of :func:`biped_mj.physics.step_kernel.prepare` (anchors, gates, held
   factors into ctrl and mocap; the CPG's feedback at the predicted midpoint);
2. the CPG's step (:func:`biped_mj.physics.kernels.cpg.step_block`) or the held torque;
3. :func:`~biped_mj.physics.step_kernel.apply_torques` (torque limit, the ankle gate D4);
4. MuJoCo's own step on the simulation's state row: the row into a scratch ``mjData``,
   ``mj_step`` with that simulation's model, the row back, with its warning counters loaded
   before and stored after, as ``mujoco.batch.Batch.step`` does (the rows are the Batch's
   own ``state``; the models are ``Batch.get_model(i)``, so the fields a Batch expands per
   simulation are those it would use). Where the rows a worker steps in a call all have the
   same components that a step neither reads from the controls nor changes (applied forces,
   mocap orientations; bit for bit) and no warnings, the scratch takes one row's whole
   state (``mj_setState``) at the call's start and then, per step, only the time, qpos,
   qvel, warm start, ctrl and mocap positions of the row (the first four back after the
   step): the same mjData as a whole ``mj_setState`` / ``mj_getState`` per step (0.24 us of
   a 2.9 us step in the fast mode), without the copies of what every row has alike; else
   (and for a step that warns, after which MuJoCo has reset the mjData) the whole state.
   A simulation whose counters are above zero after its step has *diverged*: it is not
   stepped again (status :data:`DIVERGED`), as the one-step engine drops it.

Each rule has one home (the row functions of ``step_kernel``, the CPG's
:func:`~biped_mj.physics.kernels.cpg.step_block` and the success test's
:func:`~biped_mj.physics.kernels.success.judge`); this module only orders them. numba
binds the kernels a compiled function calls when it compiles it (a kernel handed in as an
argument is compiled anew in every process, its type being the function object), so the loop
imports them by name, from :mod:`biped_mj.physics.kernels`, below the CPG controller and the
success monitor that call them too: the physics layer imports nothing above it. A sweep also hands
in its success test (:class:`Checks`): every ``check_every`` steps of the global count (and
where a simulation reaches its end) the rows are judged in the loop, and the call returns at
the first such boundary where a simulation failed, ended or diverged, so that Python refills
the slot at the same step as before.

**One simulation on its own mjData.** :func:`run_data` is the same step, in the same order,
for the one simulation of a dm_control suite Physics (:mod:`biped_mj.suite.taga_biped`): on
that mjData's own arrays viewed as one row, ``mj_step`` on the mjData itself (no state copies),
the fall check (:func:`judge_row`, as a sweep's) every 1 ms, and, for MuJoCo's viewer, a
preparation without the step (``prepare_only``). It is the suite's whole step, so one call
advances a control step of 20-100 physics steps.

**Bit-identity.** Every simulation's arithmetic is that of a batch of its own: MuJoCo reads
only its state row, its model and the loaded counters (the scratch ``mjData`` carries nothing
from one simulation to the next, as in a Batch), and the kernels are row-wise. Results are
therefore the same bits for any thread count, any block or worker assignment and any packing
of configurations into batches (``tests/test_fused_step.py``), and the same as the former
one-step loop over ``Batch.step`` (same tests).

**Stage timers.** The loop's calls run with MuJoCo's stage timers off
(:func:`stage_timers_off`): the Python bindings install a time callback whose clock reads cost
18 % of a fast-mode step, and the timers feed only ``mjData.timer`` (profiling), which no row
keeps. The physics is the same bits with them on or off.

**Errors.** MuJoCo's warnings (NaN or huge values in ctrl, qpos, qvel, qacc) are counters in
``mjData`` and print once, as under a Batch. ``mju_error`` is different: called outside the
Python bindings (which install a handler per call) it prints the message, writes
``MUJOCO_LOG.TXT`` and exits the process. For this model ``mj_step`` has no run-time error
path: there are no contacts (``mjDSBL_CONTACT``), no limits, equalities or other
constraints, so its arena use is fixed by the model and the same on every step (an arena
overflow would show on the first step of any simulation, with a Batch as here); this is
checked once, when the engine is made (:func:`check_model`), with the state layout, and the
state signature is a constant. Numerical trouble only ever raises warnings, which end that
simulation alone.
"""

from __future__ import annotations

import ctypes
import glob
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import NamedTuple

import mujoco
import mujoco.batch
import numpy as np
from numba import carray, njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic

from biped_mj.physics.kernels.cpg import BLOCK, cpg_scratch, idle_params, step_block
from biped_mj.physics.kernels.success import judge, monitor_arrays
from biped_mj.physics.step_kernel import apply_row, height_at, observe_row, prepare_row

#: Row status after a call: still running; failed or ended at a check; diverged (MuJoCo).
RUNNING, OVER, DIVERGED = 0, 1, 2
#: The state a step reads and writes: what ``mujoco.batch.Batch`` keeps per simulation.
SPEC = int(mujoco.mjtState.mjSTATE_INTEGRATION)
NWARNING = int(mujoco.mjtWarning.mjNWARNING)


def _library() -> ctypes.CDLL:
    """The MuJoCo library the bindings loaded (the same file, so the same process image)."""
    here = os.path.dirname(mujoco.__file__)
    exact = os.path.join(here, f"libmujoco.so.{mujoco.__version__}")
    names = [exact] if os.path.exists(exact) else sorted(glob.glob(f"{here}/libmujoco*"))
    if not names:
        raise ImportError(f"no MuJoCo shared library next to {mujoco.__file__}")
    return ctypes.CDLL(names[0])


_LIB = _library()
_u64 = ctypes.c_uint64
# pointers travel as integers, so the compiled code holds no address of this process (it is
# cached on disk); numba passes each ctypes function's address at every call
MJ_STEP = _LIB.mj_step
MJ_STEP.argtypes, MJ_STEP.restype = [_u64, _u64], None
SET_STATE = _LIB.mj_setState
SET_STATE.argtypes, SET_STATE.restype = [_u64, _u64, _u64, ctypes.c_int], None
GET_STATE = _LIB.mj_getState
GET_STATE.argtypes, GET_STATE.restype = [_u64, _u64, _u64, ctypes.c_int], None

#: MuJoCo's global time callback. The Python bindings install one (a clock read) that
#: ``mj_step`` calls at each of its stage timers; :func:`stage_timers_off` removes it for the
#: loop's calls.
_MJCB_TIME = ctypes.c_void_p.in_dll(_LIB, "mjcb_time")
_TIMERS_LOCK = threading.Lock()
_timers_users = 0
_timers_saved: int | None = None


@contextmanager
def stage_timers_off() -> Iterator[None]:
    """MuJoCo's stage timers off (``mjcb_time`` NULL) for the body, restored after.

    The timers only fill ``mjData.timer`` (profiling: no state, nothing a Batch keeps in its
    rows, nothing the physics reads), but the bindings' clock costs 18 % of a fast-mode step
    of this model (measured: 3.3 against 4.0-4.1 us per step in a Batch of 640, one thread).
    ``mjcb_time`` is process-global, so nested and concurrent users (engines stepped from
    several Python threads) share one switch: the first turns it off, the last restores it.
    """
    global _timers_users, _timers_saved
    with _TIMERS_LOCK:
        if _timers_users == 0:
            _timers_saved = _MJCB_TIME.value
            _MJCB_TIME.value = None
        _timers_users += 1
    try:
        yield
    finally:
        with _TIMERS_LOCK:
            _timers_users -= 1
            if _timers_users == 0:
                _MJCB_TIME.value = _timers_saved


def time_callback() -> int | None:
    """The address of MuJoCo's time callback now (None: no stage timers)."""
    return _MJCB_TIME.value


_S = mujoco.mjtState
#: the state components in the order of the rows (mj_getState concatenates them so)
_COMPONENTS = sorted((int(v) for k, v in _S.__members__.items()
                      if int(v) & SPEC and bin(int(v)).count("1") == 1))  # fmt: skip
#: what the copy path loads into the scratch mjData before a step (the first four: what a
#: step changes, saved after it); the components a step changes besides these must be empty
#: for it, the others (applied forces, mocap orientations, ...) are the same in every row
COPY_IN = (int(_S.mjSTATE_TIME), int(_S.mjSTATE_QPOS), int(_S.mjSTATE_QVEL),
           int(_S.mjSTATE_WARMSTART), int(_S.mjSTATE_CTRL), int(_S.mjSTATE_MOCAP_POS))
COPY_OUT = 4
_STEPPED = (int(_S.mjSTATE_ACT), int(_S.mjSTATE_HISTORY), int(_S.mjSTATE_PLUGIN),
            int(getattr(_S, "mjSTATE_PLASTIC", 0)))


@intrinsic
def _voidptr(typingctx, addr):
    """An integer address as a ``void*`` (for ``numba.carray``)."""
    sig = types.voidptr(addr)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


def check_model(model: mujoco.MjModel, nstate: int) -> None:
    """Refuse a model whose ``mj_step`` could raise ``mju_error`` at run time (see the module
    docstring) or whose state rows differ from the loop's assumptions."""
    if mujoco.mj_stateSize(model, SPEC) != nstate:
        raise ValueError(f"state rows of {nstate} numbers, mjSTATE_INTEGRATION has "
                         f"{mujoco.mj_stateSize(model, SPEC)}")  # fmt: skip
    if not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT and model.ngeom:
        raise ValueError("the fused step loop needs a model without contacts")
    if (model.neq or model.nflex or model.jnt_limited.any() or model.tendon_limited.any()
            or model.dof_frictionloss.any() or model.tendon_frictionloss.any()):  # fmt: skip
        raise ValueError("the fused step loop needs a model without constraints")


def _time_offset(d: mujoco.MjData) -> int | None:
    """The byte offset of ``time`` in the mjData struct (the one state field that is not an
    array, so has no address of its own in the bindings), found by reading the struct for a
    value written there and checked with a second; None if it is not found so."""
    keep = d.time
    try:
        d.time = 0.12345678901234567
        want = np.float64(d.time).view(np.uint64)
        for k in range(0, 1 << 22, 512):  # time precedes the struct's hundreds of pointers
            words = np.frombuffer(ctypes.string_at(d._address + k, 512), dtype=np.uint64)
            hit = np.flatnonzero(words == want)
            if hit.size:
                off = k + 8 * int(hit[0])
                d.time = -9876.54321
                ok = ctypes.c_double.from_address(d._address + off).value == d.time
                return off if ok else None
        return None
    finally:
        d.time = keep


def copy_layout(model: mujoco.MjModel, data: list[mujoco.MjData]) -> tuple:
    """The copy path of the loop (see :func:`_prime`): (ok, the rows' segments of
    :data:`COPY_IN` (k, 2) = [offset, length], the rows' segments of the components that are
    the same in every row, the addresses of the COPY_IN fields in each scratch mjData
    (nworker, k)); ``ok`` is False where the model's state is not of that form (a component
    that a step changes besides those copied back)."""
    off, seg = 0, {}
    for c in _COMPONENTS:
        n = mujoco.mj_stateSize(model, c)
        seg[c] = (off, n)
        off += n
    fields = {int(_S.mjSTATE_QPOS): "qpos", int(_S.mjSTATE_QVEL): "qvel",
              int(_S.mjSTATE_WARMSTART): "qacc_warmstart", int(_S.mjSTATE_CTRL): "ctrl",
              int(_S.mjSTATE_MOCAP_POS): "mocap_pos"}  # fmt: skip
    times = [_time_offset(d) for d in data]
    ok = (all(seg[c][1] == 0 for c in _STEPPED if c) and None not in times
          and all(getattr(data[0], f).size == seg[c][1] for c, f in fields.items()))  # fmt: skip
    copy_in = np.array([seg[c] for c in COPY_IN], dtype=np.int64)
    static = np.array([seg[c] for c in _COMPONENTS if c not in COPY_IN and seg[c][1]],
                      dtype=np.int64).reshape(-1, 2)  # fmt: skip
    addr = np.zeros((len(data), len(COPY_IN)), dtype=np.uint64)
    if ok:
        for w, d in enumerate(data):
            addr[w, 0] = d._address + times[w]
            for k, c in enumerate(COPY_IN[1:], start=1):
                addr[w, k] = getattr(d, fields[c]).ctypes.data
    return ok, copy_in, static, addr


class Workers:
    """What each worker thread steps with: a copy of the Batch's model and a scratch mjData.

    A simulation's model is the Batch's with that simulation's expanded fields (gravity, and
    with mass scales the masses, inertias and what ``mj_setConst`` derives from them): those
    fields are copied into the worker's model before each of its steps, from ``per_sim``
    (n, L), all expanded fields of a simulation side by side. One model per worker, not one
    per simulation, is what a Batch does too: a model read by every step stays in cache
    (one per simulation, 640 of them, measured a third slower). Call :meth:`refresh` after
    writing expanded fields (``Batch.expand``, ``set_const``).
    """

    def __init__(self, batch: mujoco.batch.Batch, nworker: int) -> None:
        self.batch = batch
        self.models = [batch.get_model(0) for _ in range(nworker)]
        self.mptr = np.array([m._address for m in self.models], dtype=np.uint64)
        self.data = [mujoco.MjData(m) for m in self.models]
        self.dptr = np.array([d._address for d in self.data], dtype=np.uint64)
        # mjWarningStat warning[mjNWARNING] = {int lastinfo; int number}, contiguous
        self.wptr = np.array([d.warning.lastinfo.ctypes.data for d in self.data], np.uint64)
        for d, w in zip(self.data, self.wptr, strict=True):
            if d.warning.number.ctypes.data != int(w) + 4 or d.warning.number.strides != (8,):
                raise ImportError("mjData.warning is not the {lastinfo, number} array expected")
        self.copy_ok, self.copy_in, self.static, self.caddr = copy_layout(self.models[0],
                                                                          self.data)
        self.names: list[str] = []
        self.refresh()

    def refresh(self, slots: np.ndarray | None = None) -> None:
        """Copy the expanded fields of simulations ``slots`` (default all) into ``per_sim``."""
        b = self.batch
        names = [n for n in mujoco.batch.MODEL_FIELDS if b.expanded(n) is not None]
        if names != self.names:  # a new layout: every simulation again
            self.names, slots = names, None
            fields = [b.expanded(n) for n in names]
            for n, f in zip(names, fields, strict=True):
                if f.dtype != np.float64:
                    raise NotImplementedError(f"expanded model field {n} is {f.dtype}")
            self.flen = np.array([f[0].size for f in fields], dtype=np.int64)
            self.foff = np.concatenate([[0], np.cumsum(self.flen)]).astype(np.int64)
            self.faddr = np.array([[self._target(m, n).ctypes.data for n in names]
                                   for m in self.models], dtype=np.uint64).reshape(
                                       len(self.models), len(names))  # fmt: skip
            self.per_sim = np.empty((b.nsim, int(self.foff[-1])))
        rows = np.arange(b.nsim) if slots is None else np.asarray(slots, dtype=np.intp)
        for k, n in enumerate(names):
            vals = b.expanded(n)[rows]
            self.per_sim[rows, self.foff[k] : self.foff[k + 1]] = vals.reshape(len(rows), -1)

    @staticmethod
    def _target(model: mujoco.MjModel, name: str) -> np.ndarray:
        """The model's own array of a field (a view into the model, C order)."""
        arr = getattr(model.opt, name[4:]) if name.startswith("opt.") else getattr(model, name)
        if not (isinstance(arr, np.ndarray) and arr.flags.c_contiguous and arr.base is not None):
            raise NotImplementedError(f"model field {name} is not an array view of the model")
        return arr


def runs_compiled(cpg) -> bool:
    """Whether a physics-rate controller is a CPG whose step is the compiled one (this loop
    runs it itself): its class names that step as ``compiled_step``
    (:class:`biped_mj.control.cpg.CPG` does) and the object's ``step`` is that method, not
    overridden or wrapped; anything else (a bank of CPGs, a wrapped ``step``) is stepped
    through its own ``step``, one physics step per call."""
    own = getattr(type(cpg), "compiled_step", None)
    return own is not None and getattr(getattr(cpg, "step", None), "__func__", None) is own


#: What the loop reads in place of a CPG (u, v, u0, prm) and of a sweep's monitor when it has
#: none: values of the types it always gets, so that it is compiled once.
NO_CPG = (np.zeros((0, 12)), np.zeros((0, 12)), np.zeros(0), idle_params())
NO_MONITOR = ((1.0, 1.0, 1.0), *monitor_arrays(np.zeros(1), 0.0))


class Checks(NamedTuple):
    """A sweep's success test, run inside the loop (see :func:`biped_mj.experiments.sweep`).

    ``step`` is the global step at the call's start, ``check_every`` the steps between checks,
    ``first_end`` the earliest step at which an active simulation reaches its ``nsteps``;
    ``slot_start`` (n,) the global step at which each slot started and ``slot_cfg`` (n,) the
    configuration (monitor index) each slot runs; ``monitor`` =
    :meth:`~biped_mj.experiments.success.SuccessMonitor.kernel_state`.
    """

    step: int
    check_every: int
    first_end: int
    nsteps: int
    slot_start: np.ndarray
    slot_cfg: np.ndarray
    monitor: tuple


# ---------------------------------------------------------------------- the loop's pieces
@njit(cache=True, inline="always")
def judge_row(i, b, t, geo, qpos, qvel, anchor, table, mon, qi, qdi, f, below, fgi):
    """One success check of simulation i, judged as configuration b of the monitor ``mon``
    (:meth:`~biped_mj.experiments.success.SuccessMonitor.kernel_state`) at time t (s); returns
    :func:`~biped_mj.physics.kernels.success.judge`'s code (0 = passed). The inputs are those
    of the sweep's former NumPy check, value for value: the step-start observation (which also
    refreshes the anchors), the terrain under the hip and the feet, the largest |generalized
    velocity| (NaN if any is NaN). qi, qdi (6,), f (8,), below (2,), fgi (4,) are scratch."""
    flat, linear, at_anchor, l1, l2, kg, bg = geo[0], geo[1], geo[2], geo[3], geo[4], geo[5], geo[6]
    observe_row(qpos, qvel, i, anchor, table, flat, linear, at_anchor, l1, l2, kg, bg, qi, qdi,
                 f, below, fgi)  # fmt: skip
    vmax = 0.0
    for c in range(6):
        a = abs(qdi[c])
        if np.isnan(a):
            vmax = a
            break
        if a > vmax:
            vmax = a
    hg = height_at(table, i, flat, linear, qi[0])
    gr = height_at(table, i, flat, linear, f[0])
    gl = height_at(table, i, flat, linear, f[2])
    return judge(t, qi[0], qi[1], f[0], f[1], f[2], f[3], hg, gr, gl, below[0], below[1], vmax,
                 mon[0], b, mon[1], mon[2], mon[3], mon[4], mon[5], mon[6], mon[7])  # fmt: skip


@njit(cache=True, inline="always")
def _check_row(j, step, at_check, ids, status, clock, geo, qpos, qvel, anchor, table,
               slot_start, nsteps, slot_cfg, mon, qi, qdi, f, below, fgi):  # fmt: skip
    """The sweep's check of row j at global step ``step``: the success test of its
    configuration (:func:`judge_row`, at every check, or where it reaches its end), status
    OVER if it failed or ended."""
    i = ids[j]
    ending = step - slot_start[i] >= nsteps
    if not (at_check or ending):
        return
    b = slot_cfg[i]
    failed = False
    if mon[1][b]:  # alive
        code = judge_row(i, b, clock[i], geo, qpos, qvel, anchor, table, mon, qi, qdi, f, below,
                         fgi)  # fmt: skip
        failed = code != 0
    if failed or ending:
        status[j] = OVER


@njit(cache=True)
def check_rows(rows, step, at_check, ids, status, clock, geo, qpos, qvel, anchor, table,
               slot_start, nsteps, slot_cfg, mon):  # fmt: skip
    """:func:`_check_row` for the local rows ``rows``, from Python (a sweep's first check and
    the check of refilled slots at their start)."""
    qi, qdi, f = np.empty(6), np.empty(6), np.empty(8)
    below, fgi = np.empty(2, dtype=np.bool_), np.empty(4)
    for r in range(rows.shape[0]):
        _check_row(rows[r], step, at_check, ids, status, clock, geo, qpos, qvel, anchor, table,
                   slot_start, nsteps, slot_cfg, mon, qi, qdi, f, below, fgi)  # fmt: skip


@njit(cache=True, nogil=True)
def _prime(w, nworker, set_state, state, bits, mptr, dptr, wptr, warning, ids, status, static,
           copy_ok, fast, primed):  # fmt: skip
    """Whether worker w steps this call's rows by the copy path (fast[w]): where every running
    row of its blocks has the same components that a step leaves alone (:data:`COPY_IN`'s
    complement, compared bit for bit) and no warning counted, its scratch mjData takes one
    row's whole state now, and before each step only the components COPY_IN (time, qpos, qvel,
    warm start, ctrl, mocap positions) of the row, after it the first :data:`COPY_OUT` back:
    the scratch then holds what ``mj_setState`` would have written, without the copies of
    what every row has alike. Otherwise the row's whole state, as ``Batch.step``. A step that
    warns (MuJoCo then resets the mjData) saves the whole state and takes the row copied here,
    ``primed[w]``, again."""
    fast[w] = False
    if not copy_ok:
        return
    nrow = ids.shape[0]
    first = -1
    for b in range(w, (nrow + BLOCK - 1) // BLOCK, nworker):
        for j in range(b * BLOCK, min(nrow, (b + 1) * BLOCK)):
            if status[j] != 0:
                continue
            i = ids[j]
            if first < 0:
                first = i
            for k in range(static.shape[0]):
                for c in range(static[k, 0], static[k, 0] + static[k, 1]):
                    if bits[i, c] != bits[first, c]:
                        return
            for c in range(NWARNING):
                if warning[i, c, 0] != 0 or warning[i, c, 1] != 0:
                    return
    if first < 0:
        return
    for c in range(state.shape[1]):
        primed[w, c] = state[first, c]
    set_state(mptr[w], dptr[w], primed[w].ctypes.data, SPEC)
    counters = carray(_voidptr(wptr[w]), (NWARNING, 2), np.int32)
    for c in range(NWARNING):
        counters[c, 0], counters[c, 1] = 0, 0
    fast[w] = True


@njit(cache=True, nogil=True)
def _worker(w, nworker, nstep, step_end, check_now, at_check, dt, geo, plant, fns, sims, rows,
            arrays, cpg, sweep, counts):  # fmt: skip
    """Worker w's blocks (b = w, w + nworker, ...) over ``nstep`` steps, then, with
    ``check_now``, their check at global step ``step_end``. Adds its simulated steps
    (steps x simulations) to counts[w]. The tuples are :func:`_loop`'s. (Calls of more than
    30 arguments cannot be inlined: CPython passes them as a tuple.)"""
    mj_step, set_state, get_state = fns
    state, _, per_sim, mptr, faddr, foff, dptr, wptr, warning, copy_in, _, caddr, _, fast, \
        primed = sims
    ids, status, clock, tq, applied, theta_mid, omega, fg_mid = rows
    qpos, qvel, ctrl, mocap, anchor, table, limit = arrays
    use_cpg, u, v, u0, prm = cpg
    _, _, _, slot_start, nsteps, slot_cfg, mon = sweep
    by_copy = fast[w]
    flat, linear, at_anchor, l1, l2, kg, bg = geo[0], geo[1], geo[2], geo[3], geo[4], geo[5], geo[6]
    kk, bk, printed, h = geo[7], geo[8], geo[9], geo[10]
    clip, gate_ankles = plant
    qi, qdi, f = np.empty(6), np.empty(6), np.empty(8)
    below, fgi = np.empty(2, dtype=np.bool_), np.empty(4)
    z, drive, scratch = cpg_scratch()
    d, m = dptr[w], mptr[w]
    counters = carray(_voidptr(wptr[w]), (NWARNING, 2), np.int32)
    nfield = foff.shape[0] - 1
    nrow = ids.shape[0]
    stride = state.shape[1] * 8
    base = state.ctypes.data
    done = 0
    for b in range(w, (nrow + BLOCK - 1) // BLOCK, nworker):
        j0 = b * BLOCK
        j1 = min(nrow, j0 + BLOCK)
        for _ in range(nstep):
            live = 0
            for j in range(j0, j1):
                if status[j] == 0:
                    live += 1
                    prepare_row(qpos, qvel, ids[j], j, anchor, table, flat, linear, at_anchor,
                                 l1, l2, kg, bg, kk, bk, printed, h, ctrl, mocap, theta_mid,
                                 omega, fg_mid, qi, qdi, f)  # fmt: skip
            if live == 0:
                break
            if use_cpg:  # the neurons, in place; their torques into tq
                step_block(j0, j1 - j0, status, u, v, u0, theta_mid, omega, fg_mid, dt, prm,
                           z, drive, scratch, u, v, tq)  # fmt: skip
            for j in range(j0, j1):
                if status[j] == 0:
                    apply_row(ids[j], j, tq, limit, clip, gate_ankles, fg_mid, ctrl, applied)
            for j in range(j0, j1):
                if status[j] != 0:
                    continue
                i = ids[j]
                for k in range(nfield):  # this simulation's model: its expanded fields
                    n0, n1 = foff[k], foff[k + 1]
                    dst = carray(_voidptr(faddr[w, k]), (n1 - n0,), np.float64)
                    for c in range(n1 - n0):
                        dst[c] = per_sim[i, n0 + c]
                bad = False
                if by_copy:  # see _prime
                    for k in range(copy_in.shape[0]):
                        o, n = copy_in[k, 0], copy_in[k, 1]
                        dst = carray(_voidptr(caddr[w, k]), (n,), np.float64)
                        for c in range(n):
                            dst[c] = state[i, o + c]
                    mj_step(m, d)
                    for k in range(COPY_OUT):
                        o, n = copy_in[k, 0], copy_in[k, 1]
                        src = carray(_voidptr(caddr[w, k]), (n,), np.float64)
                        for c in range(n):
                            state[i, o + c] = src[c]
                    for c in range(NWARNING):
                        if counters[c, 1] != 0:
                            bad = True
                    if bad:  # MuJoCo reset the mjData: all of it to the row, then as primed
                        get_state(m, d, base + i * stride, SPEC)
                        for c in range(NWARNING):
                            warning[i, c, 0], warning[i, c, 1] = counters[c, 0], counters[c, 1]
                            counters[c, 0], counters[c, 1] = 0, 0
                        set_state(m, d, primed[w].ctypes.data, SPEC)
                else:
                    row = base + i * stride
                    for c in range(NWARNING):  # the simulation's counters, as a Batch loads them
                        counters[c, 0], counters[c, 1] = warning[i, c, 0], warning[i, c, 1]
                    set_state(m, d, row, SPEC)
                    mj_step(m, d)
                    get_state(m, d, row, SPEC)
                    for c in range(NWARNING):
                        warning[i, c, 0], warning[i, c, 1] = counters[c, 0], counters[c, 1]
                        if counters[c, 1] != 0:
                            bad = True
                clock[i] += dt
                if bad:
                    status[j] = DIVERGED
            done += live
        if check_now:
            for j in range(j0, j1):
                if status[j] == 0:
                    _check_row(j, step_end, at_check, ids, status, clock, geo, qpos, qvel,
                               anchor, table, slot_start, nsteps, slot_cfg, mon, qi, qdi, f,
                               below, fgi)  # fmt: skip
    counts[w] += done



@njit(cache=True, inline="always")
def _boundary(step, until, judging, check_every, first_end):
    """The end of the stretch that starts at global step ``step``: the next check step, the
    first end of a simulation, or ``until``; and whether to check there (and all rows)."""
    nxt = until
    if judging:
        nxt = min(until, (step // check_every + 1) * check_every)
        if first_end <= step:  # as the former loop: past a first end, every step is checked
            nxt = step + 1
        elif first_end < nxt:
            nxt = first_end
    at_check = nxt % check_every == 0
    return nxt, judging and (at_check or nxt >= first_end), at_check


@njit(cache=True, inline="always")
def _stop(status, judging):
    """Whether a sweep's call ends here: a row failed, ended or diverged."""
    if judging:
        for j in range(status.shape[0]):
            if status[j] != 0:
                return True
    return False


@njit(cache=True, inline="always")
def _loop(step, until, nworker, dt, t, geo, plant, fns, sims, rows, arrays, cpg, sweep,
          counts):  # fmt: skip
    """Advance the rows ``ids`` from global step ``step`` to ``until`` (fewer if a check stops
    it); returns the step reached. ``t`` (1,) is the engine's clock, advanced by dt per step;
    ``clock`` (n,) each simulation's own, per step it is stepped (s). The tuples:
    fns = (mj_step, mj_setState, mj_getState); sims = (state, the same rows as uint64, the
    per-simulation model fields, the workers' model addresses, the addresses of their
    expanded fields, the fields' offsets in ``per_sim``, the workers' mjData addresses, their
    warning counters' addresses, Batch.warning, and the copy path's layout:
    :func:`copy_layout`'s segments and addresses, and whether it applies); rows = (ids,
    status, clock, torque, applied, theta_mid, omega_shank, fg_mid); arrays = (qpos, qvel,
    ctrl, mocap, anchor, table, torque limit); cpg = (use_cpg, u, v, u0, prm); sweep =
    (judging, check_every, first_end, slot_start, nsteps, slot_cfg, monitor state)."""
    # numba's threads take arrays and scalars, not tuples of them: unpacked here, the tuples
    # are rebuilt in the loop body
    g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10 = geo
    clip, gate_ankles = plant
    mj_step, set_state, get_state = fns
    state, bits, per_sim, mptr, faddr, foff, dptr, wptr, warning, copy_in, static, caddr, \
        copy_ok = sims
    ids, status, clock, tq, applied, theta_mid, omega, fg_mid = rows
    qpos, qvel, ctrl, mocap, anchor, table, limit = arrays
    use_cpg, u, v, u0, prm = cpg
    p0, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11, p12, p13 = prm
    judging, check_every, first_end, slot_start, nsteps, slot_cfg, mon = sweep
    crit, alive, code, t_fail, min_h, max_j, x_last, t_x = mon
    c0, c1, c2 = crit
    fast = np.zeros(nworker, dtype=np.bool_)
    primed = np.empty((nworker, state.shape[1]))
    for w in prange(nworker):
        _prime(w, nworker, set_state, state, bits, mptr, dptr, wptr, warning, ids, status,
               static, copy_ok, fast, primed)  # fmt: skip
    while step < until:
        nxt, check_now, at_check = _boundary(step, until, judging, check_every, first_end)
        for w in prange(nworker):
            _worker(w, nworker, nxt - step, nxt, check_now, at_check, dt,
                    (g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10), (clip, gate_ankles),
                    (mj_step, set_state, get_state),
                    (state, bits, per_sim, mptr, faddr, foff, dptr, wptr, warning, copy_in,
                     static, caddr, copy_ok, fast, primed),
                    (ids, status, clock, tq, applied, theta_mid, omega, fg_mid),
                    (qpos, qvel, ctrl, mocap, anchor, table, limit),
                    (use_cpg, u, v, u0,
                     (p0, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11, p12, p13)),
                    (judging, check_every, first_end, slot_start, nsteps, slot_cfg,
                     ((c0, c1, c2), alive, code, t_fail, min_h, max_j, x_last, t_x)),
                    counts)  # fmt: skip
        for _ in range(nxt - step):
            t[0] += dt
        step = nxt
        if _stop(status, judging):
            break
    return step


# The same loop compiled twice: inlined before numba turns prange into threads, it runs
# serially in the first and on numba's threads in the second (each needs its own cache entry).
@njit(cache=True, nogil=True)
def run_serial(step, until, nworker, dt, t, geo, plant, fns, sims, rows, arrays, cpg, sweep,
               counts):  # fmt: skip
    """:func:`_loop` on the calling thread (nworker = 1)."""
    return _loop(step, until, nworker, dt, t, geo, plant, fns, sims, rows, arrays, cpg, sweep,
                 counts)  # fmt: skip


@njit(cache=True, nogil=True, parallel=True)
def run_parallel(step, until, nworker, dt, t, geo, plant, fns, sims, rows, arrays, cpg, sweep,
                 counts):  # fmt: skip
    """:func:`_loop` with the workers on numba's threads (one scratch mjData each)."""
    return _loop(step, until, nworker, dt, t, geo, plant, fns, sims, rows, arrays, cpg, sweep,
                 counts)  # fmt: skip


# ---------------------------------------------------------------------- one mjData
_TIME_OFFSET: list[int] = []


def data_pointers(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(3,) uint64: the addresses of ``model``, ``data`` and ``data.time``, for
    :func:`run_data` (the offset of ``time`` in the struct is found once per process)."""
    if not _TIME_OFFSET:
        off = _time_offset(data)
        if off is None:
            raise ImportError("the offset of mjData.time could not be found")
        _TIME_OFFSET.append(off)
    return np.array([model._address, data._address, data._address + _TIME_OFFSET[0]],
                    dtype=np.uint64)  # fmt: skip


@njit(cache=True)
def run_data(nstep, prepare_only, check_every, dt, ptrs, mj_step, geo, plant, qpos, qvel, ctrl,
             mocap, table, limit, action, use_cpg, u, v, u0, prm, scratch, crit,
             fall):  # fmt: skip
    """One simulation on its own mjData (the dm_control suite's), ``nstep`` physics steps in
    one call: per step, the rules of the batched loop (:func:`_worker`) in its order, on row 0
    of the mjData's own arrays, and ``mj_step`` on the mjData itself (no state copies).

    1. the success check (:func:`judge_row`) every ``check_every`` steps of the mjData's time
       (and at the end state) until a criterion trips: ``fall`` (2,) = [code, time (s)] gets
       the first failure, later steps are not checked (0 = none yet);
    2. :func:`~biped_mj.physics.step_kernel.prepare_row` (the anchors: the mocap positions
       at the call's start, refreshed for the feet above the terrain and written back);
    3. with ``use_cpg``, the CPG's step (:func:`~biped_mj.physics.kernels.cpg.step_block`,
       its state u, v (1, 12) in place) plus ``action`` (1, 6) (N m, a residual), else
       ``action``, as the motor torques;
    4. :func:`~biped_mj.physics.step_kernel.apply_row` (torque limit (1, 6) when ``clip``,
       the ankle gate D4);
    5. ``mj_step`` (skipped with ``prepare_only``, which prepares one step and returns:
       MuJoCo's own loop then takes it, :mod:`biped_mj.suite.native`).

    ``ptrs`` = :func:`data_pointers`; ``geo``, ``plant``, ``prm`` as :func:`_loop`'s and
    ``u0`` (1,); ``scratch`` = :func:`~biped_mj.physics.kernels.cpg.cpg_scratch`; ``crit``
    = ``SuccessCriteria.kernel_params()``. The model must pass :func:`check_model`. The GIL is
    held (a Python ``mjcb_control`` may run inside ``mj_step``).
    """
    m, d = ptrs[0], ptrs[1]
    time = carray(_voidptr(ptrs[2]), (1,), np.float64)
    flat, linear, at_anchor, l1, l2, kg, bg = geo[0], geo[1], geo[2], geo[3], geo[4], geo[5], geo[6]
    kk, bk, printed, h = geo[7], geo[8], geo[9], geo[10]
    clip, gate_ankles = plant
    z, drive, cpg_rows = scratch
    qi, qdi, f = np.empty(6), np.empty(6), np.empty(8)
    below, fgi = np.empty(2, dtype=np.bool_), np.empty(4)
    theta_mid, omega, fg_mid = np.empty((1, 4)), np.empty((1, 2)), np.empty((1, 2))
    tq, applied = np.empty((1, 6)), np.empty((1, 6))
    status = np.zeros(1, dtype=np.int8)
    anchor = np.empty((1, 2, 2))
    for s in range(2):  # the anchors live in the mocap positions
        anchor[0, s, 0], anchor[0, s, 1] = mocap[0, s, 0], mocap[0, s, 2]
    mon = (crit, np.ones(1, dtype=np.bool_), np.zeros(1, dtype=np.int8), np.full(1, np.nan),
           np.full(1, np.inf), np.zeros(1), np.zeros(1), np.zeros(1))  # fmt: skip
    k0 = int(np.floor(time[0] / dt + 0.5))
    checking = fall[0] == 0.0
    for k in range(nstep + 1):
        if checking and (k0 + k) % check_every == 0:
            code = judge_row(0, 0, time[0], geo, qpos, qvel, anchor, table, mon, qi, qdi, f,
                             below, fgi)  # fmt: skip
            if code != 0:
                fall[0], fall[1] = code, time[0]
                checking = False
        if k == nstep:
            break
        prepare_row(qpos, qvel, 0, 0, anchor, table, flat, linear, at_anchor, l1, l2, kg, bg,
                     kk, bk, printed, h, ctrl, mocap, theta_mid, omega, fg_mid, qi, qdi,
                     f)  # fmt: skip
        if use_cpg:
            step_block(0, 1, status, u, v, u0, theta_mid, omega, fg_mid, dt, prm, z, drive,
                       cpg_rows, u, v, tq)  # fmt: skip
            for c in range(6):
                tq[0, c] += action[0, c]
        else:
            for c in range(6):
                tq[0, c] = action[0, c]
        apply_row(0, 0, tq, limit, clip, gate_ankles, fg_mid, ctrl, applied)
        if prepare_only:
            break
        mj_step(m, d)
