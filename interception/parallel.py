"""One function over many items in worker processes, results in order.

Workers are forked where the platform can (Linux, macOS): they inherit the
function and the items, so only indices travel to them and only results come
back (a lambda or a closure works too). Elsewhere they are spawned and the
function and items are pickled. A worker that dies (killed, out of memory)
fails the call instead of hanging it.

Usage::

    results = parallel_map(oracle.solve, scenarios, processes=2, progress=True, label="oracles")
"""

import concurrent.futures
import math
import multiprocessing
import numbers

#: The function and items of the maps in progress, by token, which forked workers inherit.
_FORKED = {}


def parallel_map(fn, items, processes=1, progress=False, label="items", weight=None, chunksize=1):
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
        return _in_workers(fn, items, tasks, processes, bar, weight)
    finally:
        bar and bar.close()


def _in_workers(fn, items, tasks, processes, bar, weight):
    fork = "fork" in multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if fork else None)
    results = [None] * len(items)
    token = id(items)
    if fork:
        _FORKED[token] = (fn, items)
    try:
        with concurrent.futures.ProcessPoolExecutor(processes, mp_context=context) as pool:
            futures = {(pool.submit(_forked, token, task.start, task.stop) if fork else
                        pool.submit(_call, fn, items[task.start:task.stop])): task for task in tasks}
            try:
                for future in concurrent.futures.as_completed(futures):
                    task = futures[future]
                    results[task.start:task.stop] = future.result()
                    if bar:
                        bar.update(sum(weight(items[i]) for i in task))
            except BaseException:
                pool.shutdown(wait=True, cancel_futures=True)  # the first error ends the map
                raise
    finally:
        _FORKED.pop(token, None)
    return results


def _forked(token, start, stop):
    """``fn`` over items ``start:stop`` of the map ``token``, in a forked worker."""
    fn, items = _FORKED[token]
    return [fn(item) for item in items[start:stop]]


def _call(fn, part):
    return [fn(item) for item in part]
