"""Forked worker pool (vacts_design.pool): results, errors, no re-entry."""

import os
import time

import pytest

from vacts_design.pool import fork_available, map_unordered

pytestmark = pytest.mark.skipif(not fork_available(), reason="needs fork (Linux)")


def _square_and_pid(x):
    return x * x, os.getpid()


def _fails_on_three(x):
    if x == 3:
        raise ValueError(f"no {x}")
    return x


def test_results_come_from_worker_processes_in_some_order():
    out = list(map_unordered(_square_and_pid, range(12), 2))
    assert sorted(v for v, _ in out) == [k * k for k in range(12)]
    pids = {p for _, p in out}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2


def test_a_worker_exception_is_raised_here_and_the_pool_can_be_used_again():
    with pytest.raises(ValueError, match="no 3"):
        list(map_unordered(_fails_on_three, range(6), 2))
    assert sorted(map_unordered(_fails_on_three, [0, 1, 2], 2)) == [0, 1, 2]


def test_not_reentrant():
    gen = map_unordered(_square_and_pid, range(4), 2)
    next(gen)
    with pytest.raises(RuntimeError, match="not re-entrant"):
        next(map_unordered(_square_and_pid, range(2), 2))
    gen.close()
    assert sorted(v for v, _ in map_unordered(_square_and_pid, range(3), 2)) == [0, 1, 4]


def _pid_of(x):
    time.sleep(0.01)  # long enough for the forked worker to take items too
    return x, os.getpid()


def _worker_fails(x):
    raise ValueError(f"worker side {x}")


def _parent_fails_on(x):
    if x == 2:
        raise KeyError("parent side")
    return _pid_of(x)


def test_shared_map_uses_this_process_and_the_workers():
    from vacts_design.pool import map_shared

    out = list(map_shared(_pid_of, _pid_of, range(40), 2))
    assert sorted(v for v, _ in out) == list(range(40))
    pids = {p for _, p in out}
    assert os.getpid() in pids and len(pids) == 2  # both took items
    assert sorted(map_shared(_pid_of, _pid_of, [7], 2)) == [(7, os.getpid())]  # one item: here


def test_shared_map_errors_from_either_side():
    from vacts_design.pool import map_shared

    with pytest.raises(ValueError, match="worker side"):
        list(map_shared(_worker_fails, _pid_of, range(40), 2))
    with pytest.raises(KeyError, match="parent side"):
        list(map_shared(_pid_of, _parent_fails_on, range(8), 2))


def _dies(x):
    os._exit(3)  # as if killed: no exception, no result


def test_a_worker_that_dies_is_a_run_error_naming_resume():
    from vacts_design.errors import RunError
    from vacts_design.pool import map_shared

    with pytest.raises(RunError, match=r"worker process died.*1 chunk\(s\) not computed.*--resume"):
        # this process sleeps on each item, so the worker takes one (and dies with it)
        list(map_shared(_dies, lambda x: (time.sleep(0.02), x)[1], range(12), 2))
