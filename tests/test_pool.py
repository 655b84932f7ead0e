"""Forked worker pool (vacts_design.pool): results, errors, no re-entry."""

import os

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
