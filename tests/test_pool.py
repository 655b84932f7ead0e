"""Forked worker pool (vacts_design.pool): results from both sides, errors, dead workers."""

import os
import time

import pytest

from vacts_design.pool import fork_available

pytestmark = pytest.mark.skipif(not fork_available(), reason="needs fork (Linux)")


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


def test_tune_malloc_applies_on_linux_only(monkeypatch):
    import sys

    from vacts_design import pool

    if sys.platform.startswith("linux"):
        assert pool.tune_malloc() is True  # glibc accepts the three settings
    monkeypatch.setattr(pool.sys, "platform", "darwin")
    assert pool.tune_malloc() is False
