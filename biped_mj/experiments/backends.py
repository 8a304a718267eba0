"""Where the chunks of a sweep run: in this process, or as Ray tasks on a local or remote cluster.

Both backends take the same arguments: ``tasks``, a list of ``(index, payload)``; ``run_chunk``,
the function that turns one payload into its result (``run_chunk(payload)``); and ``on_done``,
called in this process as ``on_done(index, result)`` as soon as a task has finished, so the
caller can write its resume part file (atomically) at once. A sweep therefore has one code path,
and a Ray run's results can be compared bit for bit with a local one.

:func:`run_chunks_local` runs the tasks in order, in this process; the first exception stops it
and propagates unchanged (the results finished before it have been handed to ``on_done``).

:func:`run_chunks_ray` sends every task to Ray (``pip install 'biped-mj[ray]'``). ``run_chunk``
and the payloads travel with Ray's pickler (cloudpickle): a module-level function of
``biped_mj`` is sent by reference, so every machine of a cluster needs the same ``biped-mj``
checkout installed. A task that raises, or whose worker dies, is retried ``max_retries`` times;
one that still fails is logged with its index, the others go on, and once they have all finished
(and been handed to ``on_done``) a ``RuntimeError`` lists the failed indices. Resuming the sweep
then runs only those. Ray is imported inside the function only: nothing else needs it.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import socket
from collections.abc import Callable
from typing import Any

from biped_mj.errors import BipedError

MISSING_RAY = "--backend ray needs Ray: pip install 'biped-mj[ray]'"
#: seconds an address has to accept a TCP connection before ``ray.init`` (:func:`probe_address`)
PROBE_TIMEOUT = 5.0


def run_chunks_local(
    tasks: list[tuple[int, Any]],
    run_chunk: Callable[[Any], Any],
    on_done: Callable[[int, Any], None],
    *,
    progress: Callable[[int, int], None] | None = None,
    log: Callable[[str], None] = print,
) -> None:
    """Run ``run_chunk(payload)`` for every ``(index, payload)`` in order, in this process.

    ``on_done(index, result)`` follows each task, then ``progress(done, total)``. An exception
    of ``run_chunk`` (or ``on_done``) propagates at once, unchanged. ``log`` is accepted for the
    same call as :func:`run_chunks_ray`; nothing is logged.
    """
    tasks = _check_tasks(tasks)
    total = len(tasks)
    for done, (index, payload) in enumerate(tasks, start=1):
        on_done(index, run_chunk(payload))
        if progress is not None:
            progress(done, total)


def _call(run_chunk: Callable[[Any], Any], payload: Any) -> Any:
    """The Ray task: module level, so that workers import it by reference."""
    return run_chunk(payload)


def run_chunks_ray(
    tasks: list[tuple[int, Any]],
    run_chunk: Callable[[Any], Any],
    on_done: Callable[[int, Any], None],
    *,
    address: str | None = None,
    max_retries: int = 2,
    num_cpus_per_task: float = 1.0,
    num_cpus: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    log: Callable[[str], None] = print,
) -> None:
    """Run ``run_chunk(payload)`` for every ``(index, payload)`` as a Ray task.

    Args:
        tasks: ``(index, payload)`` pairs; indices are unique (they name the results).
        run_chunk: a module-level function (or another picklable callable) of the payload.
        on_done: called in this process as ``on_done(index, result)`` in completion order.
        address: None starts a local Ray on this machine (``num_cpus`` CPUs, None = all) and
            shuts it down at the end; ``"auto"`` (the cluster this machine joined with
            ``ray start``), ``"HOST:6379"`` (a head's GCS; this machine must be a node of that
            cluster) or ``"ray://HOST:10001"`` (Ray Client, needs ``ray[client]``) connects to a
            running cluster, which keeps running afterwards (this driver only disconnects). If
            this process already called ``ray.init``, that Ray is used and left as it is.
        max_retries: how often a task that raised or lost its worker is run again (>= 0).
        num_cpus_per_task: CPUs Ray reserves for one task (match the engine's threads).
        num_cpus: CPUs of a local Ray (``address=None`` only; None = all cores).
        progress: called as ``progress(done, total)`` after each task finished or failed.
        log: where the one-line messages go (start, failed tasks).

    Raises:
        BipedError: Ray is not installed, a bad argument, or no cluster at ``address``
            (nothing accepts a connection there within :data:`PROBE_TIMEOUT` seconds, or
            ``ray.init`` fails to connect).
        RuntimeError: some tasks failed after their retries (after all others finished).
    """
    try:
        import ray
    except ImportError:
        raise BipedError(MISSING_RAY) from None
    tasks = _check_tasks(tasks)
    if isinstance(max_retries, bool) or not isinstance(max_retries, int) or max_retries < 0:
        raise BipedError(f"max_retries must be an integer >= 0, got {max_retries!r}")
    if not num_cpus_per_task > 0:
        raise BipedError(f"num_cpus_per_task must be > 0, got {num_cpus_per_task!r}")
    if num_cpus is not None and (isinstance(num_cpus, bool) or not isinstance(num_cpus, int)
                                 or num_cpus < 1):  # fmt: skip
        raise BipedError(f"num_cpus must be an integer >= 1 or None, got {num_cpus!r}")
    if num_cpus is not None and address is not None:
        raise BipedError(f"num_cpus is for a local Ray only; the cluster at {address!r} "
                         "has its own CPUs")  # fmt: skip
    if not tasks:
        return
    owned = _init_ray(ray, address, num_cpus, log)
    total = len(tasks)
    pending: dict[Any, int] = {}
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        if cpus < num_cpus_per_task:
            short = (f"the Ray cluster has {cpus:g} CPUs, fewer than the "
                     f"{num_cpus_per_task:g} each task needs")  # fmt: skip
            if owned and address is None:  # a local Ray never grows: the tasks would wait forever
                raise BipedError(short)
            log(f"ray: {short}; the tasks wait until an autoscaler adds nodes")
        log(f"ray: {total} tasks on {cpus:g} CPUs ({num_cpus_per_task:g} per task, "
            f"{max_retries} retries)")  # fmt: skip
        remote = ray.remote(max_retries=max_retries, retry_exceptions=True,
                            num_cpus=num_cpus_per_task)(_call)  # fmt: skip
        fn = ray.put(run_chunk)  # pickled once, not once per task
        pending = {remote.remote(fn, payload): index for index, payload in tasks}
        failed: dict[int, BaseException] = {}
        done = 0
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                index = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as e:  # the task's own error (RayTaskError) or a lost worker
                    failed[index] = e
                    log(f"ray: task {index} failed after {max_retries} retries: {_describe(e)}")
                else:
                    on_done(index, result)
                done += 1
                if progress is not None:
                    progress(done, total)
        if failed:
            first = failed[min(failed)]
            lines = "; ".join(f"{i}: {_describe(failed[i])}" for i in sorted(failed))
            raise RuntimeError(f"{len(failed)} of {total} Ray tasks failed after {max_retries} "
                               f"retries, indices {sorted(failed)} ({lines}); the other "
                               "results were handed on, so a resume runs only these"
                               ) from first  # fmt: skip
    finally:
        for ref in pending:  # interrupted (or on_done raised): stop what is still queued
            with contextlib.suppress(Exception):  # best effort: shutdown ends them anyway
                ray.cancel(ref)
        if owned:
            ray.shutdown()


def _check_tasks(tasks: list[tuple[int, Any]]) -> list[tuple[int, Any]]:
    tasks = list(tasks)
    for t in tasks:
        if not (isinstance(t, tuple) and len(t) == 2):
            raise BipedError(f"a task must be an (index, payload) pair, got {t!r:.80}")
    indices = [i for i, _ in tasks]
    if len(set(indices)) != len(indices):
        dup = sorted({i for i in indices if indices.count(i) > 1})
        raise BipedError(f"task indices must be unique, repeated: {dup}")
    return tasks


def _init_ray(ray: Any, address: str | None, num_cpus: int | None,
              log: Callable[[str], None]) -> bool:  # fmt: skip
    """Start or connect to Ray; True when this call did (and so must shut it down)."""
    if ray.is_initialized():
        log("ray: using the Ray this process already initialised")
        return False
    quiet = {"log_to_driver": False, "logging_level": logging.WARNING,
             "ignore_reinit_error": True}  # fmt: skip
    if address is None:
        # "local": a new local instance even where RAY_ADDRESS names a cluster
        ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, **quiet)
        return True
    if not isinstance(address, str) or not address.strip():
        raise BipedError(f"Ray address must be 'auto', 'HOST:PORT' or 'ray://HOST:PORT', "
                         f"got {address!r}")  # fmt: skip
    if address.startswith("ray://") and importlib.util.find_spec("grpc") is None:
        raise BipedError(f"a ray:// address ({address}) needs Ray Client: pip install "
                         f"'ray[client]=={ray.__version__}' (or run on a cluster node with "
                         "--ray-address auto or HOST:6379)")  # fmt: skip
    probe_address(address)
    try:
        ray.init(address=address, **quiet)
    except (ConnectionError, TimeoutError) as e:
        raise BipedError(f"cannot connect to the Ray cluster at {address!r}: "
                         f"{_first_line(e)}") from None  # fmt: skip
    log(f"ray: connected to {address}")
    return True  # only disconnects: the cluster keeps running


def probe_address(address: str, timeout: float = PROBE_TIMEOUT) -> None:
    """Refuse a ``HOST:PORT`` (or ``ray://HOST:PORT``) where nothing accepts a TCP connection
    within ``timeout`` seconds, in one line naming the address: ``ray.init`` would retry for
    minutes, printing its warnings. ``auto`` and an address without a port are left to Ray."""
    host, sep, port = address.strip().removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        return
    host = host.strip("[]")  # an IPv6 address in brackets
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as e:
        why = e.strerror or str(e) or type(e).__name__  # "Connection refused", "timed out"
        raise BipedError(f"cannot connect to the Ray cluster at {address!r}: {why} (a TCP "
                         f"connection to {host}:{port}, {timeout:g} s timeout)") from None


def _describe(e: BaseException) -> str:
    """``Type: first line`` of a task's error (the cause inside Ray's wrapper, if any)."""
    cause = getattr(e, "cause", None)
    err = cause if isinstance(cause, BaseException) else e
    return f"{type(err).__name__}: {_first_line(err)}"


def _first_line(e: BaseException) -> str:
    lines = [ln for ln in str(e).strip().splitlines() if ln.strip()]
    return lines[0].strip() if lines else "(no message)"
