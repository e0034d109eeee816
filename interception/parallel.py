"""One function over many items in worker processes, results in order.

Workers are forked where the platform can (Linux, macOS): they inherit the
function and the items, so only indices travel to them and only results come
back (a lambda or a closure works too). Elsewhere they are spawned and the
function and items are pickled. A worker that dies (killed, out of memory)
fails the call instead of hanging it.

With ``keep`` the workers are kept for the next call with ``keep`` and as many
workers, instead of being started (forked) for every call: the function and
the items are then pickled to them (they were forked before the call), and
they run the code as it was when they started. They end at the interpreter's
exit, or with :func:`shutdown`. A worker process keeps none: its maps start
their own workers.

Usage::

    results = parallel_map(oracle.solve, scenarios, processes=2, progress=True, label="oracles")
"""

import atexit
import collections
import concurrent.futures
import math
import multiprocessing
import numbers
import os
from concurrent.futures.process import BrokenProcessPool

#: The function and items of the maps in progress, by token, which forked workers inherit.
_FORKED = {}
#: The pools of workers kept between maps (``keep``), by number of workers: (the process
#: that started them, the pool). A process forked from that one does not use them (nor end them).
_KEPT = {}


def shutdown():
    """End the worker processes kept by ``parallel_map(..., keep=True)`` (waiting for
    their tasks); the next such map starts new ones."""
    while _KEPT:
        _, (owner, pool) = _KEPT.popitem()
        if owner == os.getpid():
            pool.shutdown(wait=True, cancel_futures=True)


def _kept_pool(workers, context):
    owner, pool = _KEPT.get(workers, (None, None))
    if owner != os.getpid():  # none yet, or another process's (this one was forked from it)
        pool = concurrent.futures.ProcessPoolExecutor(workers, mp_context=context)
        _KEPT[workers] = (os.getpid(), pool)
    return pool


atexit.register(shutdown)


def parallel_map(fn, items, processes=1, progress=False, label="items", weight=None, chunksize=1, here=False,
                 keep=False):
    """``[fn(item) for item in items]``, computed in ``processes`` worker processes.

    Parameters
    ----------
    fn : callable
        Called once per item, in a worker (in this process when one process suffices).
    items : iterable
    processes : int
        Worker processes, >= 1; never more than the items (1: no worker at all).
    progress : bool
        Show the project's progress bar (:class:`~interception.progress.Bar`, on a terminal only).
    label : str
        The bar's label.
    weight : callable, optional
        ``weight(item)``: how far the bar moves when ``item`` is done (1 by default;
        for example the number of episodes in a batch).
    chunksize : int
        Items per task sent to a worker, >= 1.
    here : bool
        This process takes tasks too, as one of the ``processes`` (``processes - 1``
        workers): none waits idle while the others work, one fewer is started,
        and its results need not travel.
    keep : bool
        Keep the workers for the next map with ``keep`` and as many workers (not
        started again for each map); ``fn`` and the items are pickled to them.
        :func:`shutdown` ends them (so does the interpreter's exit).

    Returns
    -------
    list
        The results, in the order of ``items``.

    Raises
    ------
    ValueError
        ``processes`` or ``chunksize`` below 1 (or not whole).
    """
    for name, value in (("processes", processes), ("chunksize", chunksize)):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) \
                or int(value) != value or value < 1:
            raise ValueError(f"{name} must be a whole number >= 1, got {value!r}")
    items = list(items)
    weight = weight or (lambda item: 1)
    bar = None
    if progress:
        from interception.progress import Bar
        bar = Bar(sum(weight(item) for item in items), label)
    try:
        tasks = [range(i, min(i + int(chunksize), len(items))) for i in range(0, len(items), int(chunksize))]
        processes = min(int(processes), len(tasks))
        if processes <= 1:
            results = []
            for item in items:
                results.append(fn(item))
                bar and bar.update(weight(item))
            return results
        # a worker process keeps none of its own: it would not end them at its exit (atexit does
        # not run there) and would wait for them
        keep = keep and multiprocessing.parent_process() is None
        return _in_workers(fn, items, tasks, processes, bar, weight, here, keep)
    finally:
        bar and bar.close()


def _in_workers(fn, items, tasks, processes, bar, weight, here=False, keep=False):
    fork = "fork" in multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if fork else None)
    results = [None] * len(items)
    token = id(items)
    workers = processes - 1 if here else processes
    inherit = fork and not keep  # kept workers were forked before this map: send them fn and the items
    if inherit:
        _FORKED[token] = (fn, items)

    def done(task, out):
        results[task.start:task.stop] = out
        if bar:
            bar.update(sum(weight(items[i]) for i in task))

    submitted = []

    def submit(task):
        future = pool.submit(_forked, token, task.start, task.stop) if inherit else \
            pool.submit(_call, fn, items[task.start:task.stop])
        submitted.append(future)
        return future

    def run():
        if not here:
            futures = {submit(task): task for task in tasks}
            for future in concurrent.futures.as_completed(futures):
                done(futures[future], future.result())
        else:
            _alongside(fn, items, tasks, workers, submit, done)
    try:
        if keep:
            pool = _kept_pool(workers, context)
            try:
                run()
            except BrokenProcessPool:
                _KEPT.pop(workers, None)  # a worker died: the next map starts new ones
                pool.shutdown(wait=True, cancel_futures=True)
                raise
            except BaseException:
                for future in submitted:  # the first error ends the map; the workers stay
                    future.cancel()
                raise
        else:
            with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
                try:
                    run()
                except BaseException:
                    pool.shutdown(wait=True, cancel_futures=True)  # the first error ends the map
                    raise
    finally:
        _FORKED.pop(token, None)
    return results


def _alongside(fn, items, tasks, workers, submit, done):
    """The tasks shared between the workers and this process: each worker has at
    most two queued (its next one is there when it finishes), this process takes
    the next task itself, and collects what the workers finished in between."""
    pending, queue = {}, collections.deque(tasks)
    while queue or pending:
        while queue and len(pending) < 2 * workers:
            task = queue.popleft()
            pending[submit(task)] = task
        if queue:
            task = queue.popleft()
            done(task, [fn(item) for item in items[task.start:task.stop]])
            finished = [f for f in pending if f.done()]
        else:
            finished, _ = concurrent.futures.wait(pending, return_when=concurrent.futures.FIRST_COMPLETED)
        for future in finished:
            done(pending.pop(future), future.result())


def _forked(token, start, stop):
    """``fn`` over items ``start:stop`` of the map ``token``, in a forked worker."""
    fn, items = _FORKED[token]
    return [fn(item) for item in items[start:stop]]


def _call(fn, part):
    return [fn(item) for item in part]
