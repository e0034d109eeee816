"""parallel_map: the results of a plain loop, in order, from worker processes."""

import io
import os

import pytest

from interception import parallel
from interception.parallel import parallel_map


def _square_and_pid(x):
    return x * x, os.getpid()


def _fail_on_three(x):
    if x == 3:
        raise ArithmeticError(f"item {x}")
    return x


@pytest.mark.parametrize("processes, chunksize", [(1, 1), (2, 1), (2, 3), (5, 2)])
def test_equals_the_loop_in_order(processes, chunksize):
    items = list(range(11))
    out = parallel_map(_square_and_pid, items, processes, chunksize=chunksize)
    assert [r for r, _ in out] == [x * x for x in items]
    pids = {pid for _, pid in out}
    if processes == 1:
        assert pids == {os.getpid()}  # one process: no worker at all
    else:
        assert os.getpid() not in pids  # the items ran in workers
    assert parallel._FORKED == {}  # nothing left behind


def test_forked_workers_take_closures():
    offset = 7  # a closure cannot be pickled: forked workers inherit it instead
    assert parallel_map(lambda x: x + offset, range(5), 2) == [7, 8, 9, 10, 11]


def test_empty_and_single():
    assert parallel_map(_square_and_pid, [], 2) == []
    assert parallel_map(lambda x: -x, [4], 3) == [-4]


def test_an_error_in_a_worker_is_raised():
    with pytest.raises(ArithmeticError, match="item 3"):
        parallel_map(_fail_on_three, range(6), 2)
    assert parallel._FORKED == {}


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, None, float("inf"), float("nan"), "2"])
def test_bad_processes(bad):
    with pytest.raises(ValueError, match=f"processes must be a whole number >= 1, got {bad!r}"):
        parallel_map(abs, [1], bad)


def test_bad_chunksize():
    with pytest.raises(ValueError, match="chunksize must be a whole number >= 1, got 0"):
        parallel_map(abs, [1], 1, chunksize=0)


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_counts_the_weights(monkeypatch):
    stream = _Terminal()
    monkeypatch.setattr("sys.stderr", stream)
    out = parallel_map(sum, [[1, 2], [3], [4, 5, 6]], 2, progress=True, label="batches", weight=len)
    assert out == [3, 3, 15]
    text = stream.getvalue()
    assert "batches" in text and "6/6" in text


@pytest.mark.parametrize("processes, chunksize", [(2, 1), (3, 2)])
def test_here_this_process_takes_tasks_beside_the_workers(processes, chunksize):
    """With ``here`` the caller is one of the processes: the same results in order,
    from this process and from workers, nothing left behind."""
    items = list(range(40))
    out = parallel_map(_square_and_pid, items, processes, chunksize=chunksize, here=True)
    assert [r for r, _ in out] == [x * x for x in items]
    pids = {pid for _, pid in out}
    assert os.getpid() in pids and len(pids - {os.getpid()}) >= 1
    assert len(pids) <= processes
    assert parallel._FORKED == {}


def test_here_an_error_in_this_process_or_a_worker_is_raised():
    for items in ([3, 4, 5], [0, 1, 3, 4]):  # item 3: the worker's first task, then this process's
        with pytest.raises(ArithmeticError, match="item 3"):
            parallel_map(_fail_on_three, items, 2, here=True)
    assert parallel._FORKED == {}


def _pid(x):
    return os.getpid()


def test_kept_workers_serve_the_next_map_and_shut_down():
    """With ``keep`` the next map runs in the same workers (not started again), the
    results are the loop's in order, with or without ``here``; shutdown ends them
    and the next map starts new ones."""
    try:
        items = list(range(12))
        first = parallel_map(_square_and_pid, items, 3, keep=True)
        second = parallel_map(_square_and_pid, items, 3, keep=True)
        assert [r for r, _ in first] == [r for r, _ in second] == [x * x for x in items]
        workers = {p for _, p in first} | {p for _, p in second}
        assert os.getpid() not in workers and len(workers) <= 3  # 3 workers for both maps: not started again
        beside = parallel_map(_square_and_pid, items, 4, here=True, keep=True)  # 3 workers: the same pool
        assert [r for r, _ in beside] == [x * x for x in items]
        workers |= {p for _, p in beside} - {os.getpid()}
        assert len(workers) <= 3  # the three maps' workers: three at most, none started again
        assert parallel._FORKED == {}
    finally:
        parallel.shutdown()
    assert parallel._KEPT == {}
    again = set(parallel_map(_pid, range(6), 2, keep=True))
    try:
        assert not again & workers  # new workers
    finally:
        parallel.shutdown()


def test_kept_workers_raise_an_error_and_stay():
    try:
        with pytest.raises(ArithmeticError, match="item 3"):
            parallel_map(_fail_on_three, range(6), 2, keep=True)
        with pytest.raises(ArithmeticError, match="item 3"):
            parallel_map(_fail_on_three, [0, 1, 3, 4], 2, here=True, keep=True)
        assert parallel_map(_fail_on_three, [0, 1, 2], 2, keep=True) == [0, 1, 2]
        assert parallel._FORKED == {}
    finally:
        parallel.shutdown()


def _die(x):
    if x == 2:
        os._exit(1)
    return x


def test_a_kept_worker_that_dies_fails_the_map_and_is_replaced():
    from concurrent.futures.process import BrokenProcessPool

    try:
        with pytest.raises(BrokenProcessPool):
            parallel_map(_die, range(4), 2, keep=True)
        assert parallel._KEPT == {}
        assert parallel_map(_die, [0, 1, 3], 2, keep=True) == [0, 1, 3]
    finally:
        parallel.shutdown()


def _map_in_a_child(x):
    """A map with kept workers inside a worker forked from a process that keeps some."""
    return parallel_map(_square_and_pid, [x, x + 1], 2, keep=True)


def test_a_worker_process_keeps_no_workers_of_its_own():
    """A map with ``keep`` in a worker process (forked, it inherits the kept pool of
    the process it was forked from) starts workers of its own and ends them: the maps
    return, the worker processes end."""
    try:
        parent = {p for _, p in parallel_map(_square_and_pid, range(4), 2, keep=True)}
        inner = parallel_map(_map_in_a_child, [1, 2, 3], 2)
        assert [[r for r, _ in out] for out in inner] == [[1, 4], [4, 9], [9, 16]]
        assert not {p for out in inner for _, p in out} & parent
        # beside: the items this process takes use its kept workers, the worker's its own
        inner = parallel_map(_map_in_a_child, [1, 2, 3], 2, here=True)
        assert [[r for r, _ in out] for out in inner] == [[1, 4], [4, 9], [9, 16]]
    finally:
        parallel.shutdown()
