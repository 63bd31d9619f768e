"""Run independent tasks in this process, on a local process pool, or on a Dask cluster.

One function, :func:`run`, serves every fleet-sized job (many logs, simulator sweeps). A task
that fails does not stop the others: each task's outcome carries its value or its error
sentence. The local pool forks its workers from a forkserver that has already imported the
modules named in ``preload``, so a worker does not import those again. A Dask cluster is used when a scheduler
address is given (``--scheduler`` or the ``DRILLSCOPE_SCHEDULER`` environment variable);
its workers and its scheduler must be able to import drillscope, and the files they read
and write must be where they can see them (a shared file system, or the same machine).
"""

from __future__ import annotations

import os
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, Callable, Generic, Sequence, TypeVar

from ..errors import DrillscopeError, ParameterError

__all__ = ["Outcome", "run", "default_jobs", "scheduler_address", "SCHEDULER_ENV"]

SCHEDULER_ENV = "DRILLSCOPE_SCHEDULER"

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class Outcome(Generic[R]):
    """What became of one task.

    Attributes
    ----------
    index : int
        The task's position in the input.
    value : object or None
        The task's return value, None when it failed.
    error : str or None
        The failure as one sentence: a :class:`~drillscope.errors.DrillscopeError`'s own
        message (bad input), or ``internal error: ...`` for anything else.
    internal : bool
        Whether the failure was an internal error rather than bad input.
    """

    index: int
    value: R | None
    error: str | None = None
    internal: bool = False

    @property
    def ok(self) -> bool:
        return self.error is None


def _call(func: Callable[[T], R], item: T) -> tuple[R | None, str | None, bool]:
    """Run one task, turning its exception into a sentence (exceptions need not pickle)."""
    try:
        return func(item), None, False
    except DrillscopeError as exc:
        return None, str(exc), False
    except Exception as exc:  # internal: keep the last frame for the user's bug report
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return None, (f"internal error: {type(exc).__name__}: {exc} "
                      f"(at {os.path.basename(where.filename)}:{where.lineno})"), True


def default_jobs() -> int:
    """Worker processes by default: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def share_cores(workers: int) -> None:
    """In a worker process: give the estimator's threads (drillscope.estimation.split) the
    cores this process may use divided by the ``workers`` running at once, at least one,
    unless ``DRILLSCOPE_THREADS`` is set already: the processes of a fleet already use the
    cores, so their threads do not oversubscribe them."""
    from ..estimation.split import THREADS_ENV

    if not os.environ.get(THREADS_ENV):
        os.environ[THREADS_ENV] = str(max(1, default_jobs() // max(1, workers)))


def scheduler_address(option: str | None) -> str | None:
    """The Dask scheduler address from the option, else from ``DRILLSCOPE_SCHEDULER``
    (``tcp://host:port``, or ``host:port``).

    Raises
    ------
    ParameterError
        The address is malformed.
    """
    address = (option or os.environ.get(SCHEDULER_ENV) or "").strip()
    if not address:
        return None
    scheme, sep, rest = address.rpartition("://")
    host, colon, port = rest.rpartition(":")
    if (sep and scheme not in ("tcp", "tls", "ws", "wss", "inproc", "ucx")) or not colon or not host \
            or not port.isdigit():
        raise ParameterError(f"the Dask scheduler address {address!r} is malformed; give one like "
                             f"tcp://host:8786 with --scheduler or {SCHEDULER_ENV}.")
    return address


def run(func: Callable[[T], R], items: Sequence[T], *, jobs: int | None = None, scheduler: str | None = None,
        preload: Sequence[str] = ("drillscope",), on_done: Callable[[Outcome[R]], None] | None = None,
        ) -> list[Outcome[R]]:
    """Apply ``func`` to every item; return the outcomes in input order.

    Parameters
    ----------
    func : callable
        A module-level function (it is pickled by reference for the workers).
    items : sequence
        Its arguments, one per task (picklable).
    jobs : int, optional
        Local worker processes (default :func:`default_jobs`); 1, or a single task, runs in
        this process. Ignored when ``scheduler`` is given.
    scheduler : str, optional
        Address of a running Dask distributed scheduler (``tcp://host:8786``).
    preload : sequence of str
        Modules the local forkserver imports once before forking workers (the forkserver
        is started once per process, by the first local pool).
    on_done : callable, optional
        Called in this process with each outcome as it completes (progress bars).
    """
    if jobs is not None and jobs < 1:
        raise ParameterError(f"--jobs = {jobs} is impossible; give 1 or more worker processes.")
    done = on_done or (lambda outcome: None)
    if scheduler:
        outcomes = _run_dask(func, items, scheduler, done)
    elif len(items) <= 1 or (jobs or default_jobs()) == 1:
        outcomes = []
        for i, item in enumerate(items):
            outcomes.append(Outcome(i, *_call(func, item)))
            done(outcomes[-1])
    else:
        outcomes = _run_local(func, items, min(jobs or default_jobs(), len(items)), preload, done)
    return sorted(outcomes, key=lambda o: o.index)


def _run_local(func: Callable[[T], R], items: Sequence[T], workers: int, preload: Sequence[str],
               done: Callable[[Outcome[R]], None]) -> list[Outcome[R]]:
    """Run on a pool of ``workers`` processes. A worker that dies (killed, a crash in
    compiled code) breaks a ``ProcessPoolExecutor`` and fails every task still in it, so
    the tasks not finished then are run again, each on a fresh process of its own
    (:func:`_run_isolated`): the one that kills its process fails alone, the others finish.
    A finished task is never run again."""
    import multiprocessing as mp
    from concurrent.futures.process import BrokenProcessPool

    context = mp.get_context("forkserver")
    context.set_forkserver_preload(list(preload))
    outcomes: dict[int, Outcome[R]] = {}
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=share_cores, initargs=(workers,))
    try:
        futures = {pool.submit(_call, func, item): i for i, item in enumerate(items)}
        for future in as_completed(futures):
            if isinstance(future.exception(), BrokenProcessPool):
                break  # the rest, isolated, below
            outcomes[futures[future]] = Outcome(futures[future], *_result(future))
            done(outcomes[futures[future]])
        for future, i in futures.items():  # finished before the pool broke, not yet collected
            if i not in outcomes and future.done() and not future.cancelled() and future.exception() is None:
                outcomes[i] = Outcome(i, *future.result())
                done(outcomes[i])
    except BaseException:  # interrupted (Ctrl-C, SIGTERM): no worker goes on writing after we stop
        _stop(pool)
        raise
    pool.shutdown(wait=True, cancel_futures=True)
    left = [i for i in range(len(items)) if i not in outcomes]
    for outcome in _run_isolated(func, items, left, workers, context, done):
        outcomes[outcome.index] = outcome
    return list(outcomes.values())


def _stop(pool: ProcessPoolExecutor) -> None:
    """Terminate the workers of ``pool`` and shut it down without waiting."""
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def _run_isolated(func: Callable[[T], R], items: Sequence[T], left: list[int], workers: int, context: Any,
                  done: Callable[[Outcome[R]], None]) -> list[Outcome[R]]:
    """Run the tasks ``left``, each in a process of its own, ``workers`` at a time; a task
    whose process dies fails with the signal or exit code that ended it."""
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    outcomes: list[Outcome[R]] = []
    queue = list(left)
    running: dict[Any, tuple[int, ProcessPoolExecutor, list[Any]]] = {}
    try:
        while queue or running:
            while queue and len(running) < workers:
                i = queue.pop(0)
                one = ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=share_cores,
                                          initargs=(workers,))
                future = one.submit(_call, func, items[i])
                running[future] = (i, one, list(one._processes.values()))
            finished, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for future in finished:
                i, one, processes = running.pop(future)
                if isinstance(future.exception(), BrokenProcessPool):
                    value = None, f"internal error: the worker process died ({_death(processes)}); the other " \
                                  "tasks finished", True
                else:
                    value = _result(future)
                one.shutdown(wait=True)
                outcomes.append(Outcome(i, *value))
                done(outcomes[-1])
    except BaseException:
        for _, one, _ in running.values():
            _stop(one)
        raise
    return outcomes


def _death(processes: list[Any]) -> str:
    """How the worker processes ended: the signal that killed them, or their exit code."""
    import signal

    for process in processes:
        process.join(timeout=5)
        code = process.exitcode
        if code is not None and code < 0:
            try:
                return f"killed by {signal.Signals(-code).name}"
            except ValueError:
                return f"killed by signal {-code}"
        if code:
            return f"exit code {code}"
    return "it stopped without a result"


def _result(future: Any) -> tuple[Any, str | None, bool]:
    try:
        return future.result()
    except Exception as exc:  # the worker died (killed, out of memory): that task failed
        return None, f"internal error: the worker process failed: {type(exc).__name__}: {exc}", True


def _run_dask(func: Callable[[T], R], items: Sequence[T], address: str,
              done: Callable[[Outcome[R]], None]) -> list[Outcome[R]]:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise ParameterError(f"--scheduler {address} needs Dask; install it with: python3 -m pip install "
                             "'drillscope[dask]'.") from None
    try:
        client = Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ParameterError(f"the Dask scheduler at {address} cannot be reached ({exc}); start it, or give the "
                             f"right address with --scheduler or {SCHEDULER_ENV}.") from None
    outcomes = []
    with client:
        futures = client.map(_call, [func] * len(items), list(items), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for future in dask_completed(futures, loop=client.loop):
            outcomes.append(Outcome(index[future.key], *_result(future)))
            future.release()  # the result is here: the scheduler must not run it again if its worker dies
            done(outcomes[-1])
    return outcomes
