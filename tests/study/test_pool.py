"""Forked worker pool (vacts_design.study.pool): results from both sides, errors, dead workers."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vacts_design.study.pool import fork_available

pytestmark = pytest.mark.skipif(not fork_available(), reason="needs fork (Linux)")


def _pid_of(x):
    time.sleep(0.01)  # long enough for the forked worker to take items too
    return x, os.getpid()


def _worker_fails(x):
    raise ValueError(f"worker side {x}")


def _parent_fails(x):
    raise KeyError(f"parent side {x}")


def _slow_pid_of(x):
    time.sleep(0.25)  # the parent takes an item before the worker has taken them all
    return _pid_of(x)


def test_shared_map_uses_this_process_and_the_workers():
    from vacts_design.study.pool import map_shared

    out = list(map_shared(_pid_of, _pid_of, range(40), 2))
    assert sorted(v for v, _ in out) == list(range(40))
    pids = {p for _, p in out}
    assert os.getpid() in pids and len(pids) == 2  # both took items
    assert sorted(map_shared(_pid_of, _pid_of, [7], 2)) == [(7, os.getpid())]  # one item: here


def test_shared_map_errors_from_either_side():
    from vacts_design.study.pool import map_shared

    with pytest.raises(ValueError, match="worker side"):
        list(map_shared(_worker_fails, _pid_of, range(40), 2))
    # whichever item this process takes first raises (a fixed item could go to the worker
    # when this process is descheduled, as on a loaded machine)
    with pytest.raises(KeyError, match="parent side"):
        list(map_shared(_slow_pid_of, _parent_fails, range(8), 2))


def _dies(x):
    os._exit(3)  # as if killed: no exception, no result


def test_a_worker_that_dies_is_a_run_error_naming_resume():
    from vacts_design.base.errors import RunError
    from vacts_design.study.pool import map_shared

    with pytest.raises(RunError, match=r"worker process died.*1 chunk\(s\) not computed.*--resume"):
        # this process sleeps on each item, so the worker takes one (and dies with it)
        list(map_shared(_dies, lambda x: (time.sleep(0.02), x)[1], range(12), 2))


def test_tune_malloc_applies_on_linux_only(monkeypatch):
    import sys

    from vacts_design.study import pool

    if sys.platform.startswith("linux"):
        assert pool.tune_malloc() is True  # glibc accepts the three settings
    monkeypatch.setattr(pool.sys, "platform", "darwin")
    assert pool.tune_malloc() is False


_THP = Path("/sys/kernel/mm/transparent_hugepage/enabled")


@pytest.mark.skipif(
    not _THP.exists() or "[never]" in _THP.read_text(), reason="no transparent huge pages"
)
def test_tune_malloc_advises_the_grown_heap_onto_huge_pages():
    """A fresh process: after tune_malloc the heap spans ≥ 96 MiB (32 MiB grown + 64 MiB top
    pad), nearly all of it advised MADV_HUGEPAGE ('hg' in smaps), none of it touched."""
    probe = (
        "import re\n"
        "from vacts_design.study import pool\n"
        "assert pool.tune_malloc()\n"
        "text = open('/proc/self/smaps').read()\n"
        "blocks = re.split(r'\\n(?=[0-9a-f]+-[0-9a-f]+ )', text)\n"
        "heap = [b for b in blocks if b.split('\\n', 1)[0].endswith('[heap]')]\n"
        "kb = lambda b, k: int(re.search(k + r':\\s+(\\d+) kB', b).group(1))\n"
        "hg = [b for b in heap if ' hg' in b.rsplit('VmFlags:', 1)[1]]\n"
        "print(sum(kb(b, 'Size') for b in heap), sum(kb(b, 'Size') for b in hg),"
        " sum(kb(b, 'Rss') for b in hg))\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    heap_kb, advised_kb, resident_kb = map(int, out.stdout.split())
    assert heap_kb >= 96 * 1024
    assert advised_kb >= heap_kb - 4 * 1024  # all but the start, up to a 2 MiB boundary
    assert resident_kb < 8 * 1024  # advised, not touched


def test_huge_heap_without_a_heap_mapping_declines(monkeypatch):
    from vacts_design.study import pool

    monkeypatch.setattr(pool, "_heap_range", lambda: None)
    assert pool._huge_heap(pool.ctypes.CDLL(None), grow=1 << 20) is False
