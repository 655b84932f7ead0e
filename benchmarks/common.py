"""Shared pieces of the benchmark harness: paths, generated studies, measured subprocesses.

Every measurement runs in its own child process (``vacts run`` itself, or
``benchmarks/tasks.py TASK``) so that its peak memory is that child's alone: :func:`measured`
reaps the child with :func:`os.wait4`, whose ``ru_maxrss`` is the largest resident set of the
child and of every descendant it waited for (the loky workers of ``--jobs 2``), and also
samples the summed RSS of the whole process tree from ``/proc`` (a lower bound of the tree's
true peak, since a sample can miss a short spike).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "benchmarks"
#: Where generated studies, run directories, logs and figures go (git-ignored);
#: ``VACTS_BENCH_OUT`` moves it (the smoke test uses a temporary directory).
OUT = Path(os.environ.get("VACTS_BENCH_OUT") or BENCH / "out").resolve()
CONFIGS = ROOT / "configs"
PY = sys.executable

#: Vector values of the winch-offset axis (m); the first n are used.
OFFSETS = [
    [0.0, 0.0, 0.0],
    [0.01, 0.0, 0.0],
    [0.02, 0.0, 0.0],
    [-0.01, 0.0, 0.0],
    [0.0, 0.01, 0.0],
    [0.0, 0.02, 0.0],
    [0.0, 0.0, -0.01],
    [0.0, 0.0, -0.02],
    [0.01, 0.01, 0.0],
    [0.02, 0.02, -0.01],
]

#: The four sweep axes of the generated studies (first axis slowest), with their ranges.
AXES = (
    ("quadrotors[*].winches[0].drum_radius", (0.005, 0.05)),
    ("cables[*].inclination", (20.0, 70.0)),
    ("quadrotors[*].winches[0].rot_z", (0.0, 90.0)),
    ("quadrotors[*].winches[0].offset", None),
)
METRICS = ("capacity_margin", "tension_bounds", "limits")


def grid_counts(n: int) -> tuple[int, int, int, int]:
    """Axis lengths (drum radius, inclination, rot_z, offset) whose product is ``n``.

    Factors of 10 go to offset, rot_z and inclination (10 each), then drum radius (up to
    100), inclination and rot_z (up to 100); the remainder multiplies the drum-radius axis:
    10^4 → 10 × 10 × 10 × 10, 10^6 → 100 × 100 × 10 × 10, 10^7 → 100 × 100 × 100 × 10.
    """
    if n < 1:
        raise ValueError(f"a study needs at least one point, got {n}")
    counts = [1, 1, 1, 1]
    rest = n
    for axis, cap in ((3, 10), (2, 10), (1, 10), (0, 100), (1, 100), (2, 100)):
        while rest % 10 == 0 and counts[axis] * 10 <= cap:
            counts[axis] *= 10
            rest //= 10
    counts[0] *= rest
    return tuple(counts)  # type: ignore[return-value]


def default_chunk_size(n: int) -> int:
    """The runner's default chunk (50 000 points), smaller for small studies so that even a
    10^4-point run gives each of 2 workers a chunk (the chunk size never depends on
    --jobs)."""
    return int(min(50_000, max(500, -(-n // 2))))


def write_study(
    path: Path,
    n: int,
    *,
    system: Path = CONFIGS / "vacts_table2.yaml",
    name: str = "bench",
    chunk_size: int | None = None,
    metrics: tuple[str, ...] = METRICS,
    runner_chunks: bool = False,
) -> Path:
    """Write a study of exactly ``n`` points (product of :data:`AXES`) and return its path.

    ``chunk_size`` defaults to :func:`default_chunk_size`; ``runner_chunks`` leaves it out,
    so that the runner's own default applies (50 000 points, at most the study).
    """
    counts = grid_counts(n)
    lines = [
        f"name: {name}",
        f"description: benchmark study of {n} points ({' x '.join(map(str, counts))})",
        f"system: {json.dumps(str(system))}",
        "sweep:",
    ]
    for (key, rng), c in zip(AXES, counts, strict=True):
        if rng is None:
            if c > len(OFFSETS):
                raise ValueError(f"at most {len(OFFSETS)} offsets, got {c}")
            lines.append(f"  '{key}': {json.dumps(OFFSETS[:c])}")
        elif c == 1:
            lines.append(f"  '{key}': [{0.5 * (rng[0] + rng[1]):g}]")
        else:
            lines.append(f"  '{key}': {{linspace: [{rng[0]:g}, {rng[1]:g}, {c}]}}")
    lines.append(f"metrics: [{', '.join(metrics)}]")
    if not runner_chunks:
        lines.append(f"chunk_size: {chunk_size or default_chunk_size(n)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------
# measured child processes
# --------------------------------------------------------------------------------------
_PAGE = os.sysconf("SC_PAGE_SIZE")


def _tree_rss(root: int) -> int:
    """Summed RSS (bytes) of ``root`` and all its descendants, read from /proc."""
    parent: dict[int, int] = {}
    rss: dict[int, int] = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        pid = int(entry.name)
        try:
            with open(f"/proc/{pid}/stat", "rb") as f:
                stat = f.read()
            with open(f"/proc/{pid}/statm", "rb") as f:
                statm = f.read().split()
        except OSError:
            continue
        tail = stat[stat.rfind(b")") + 2 :].split()
        parent[pid] = int(tail[1])
        rss[pid] = int(statm[1]) * _PAGE
    total = 0
    todo = [root]
    seen = set()
    children: dict[int, list[int]] = {}
    for pid, pp in parent.items():
        children.setdefault(pp, []).append(pid)
    while todo:
        pid = todo.pop()
        if pid in seen:
            continue
        seen.add(pid)
        total += rss.get(pid, 0)
        todo.extend(children.get(pid, []))
    return total


@dataclass
class Measured:
    """Outcome of :func:`measured`."""

    cmd: list[str]
    returncode: int
    wall_s: float
    maxrss_bytes: int  # ru_maxrss of the child (largest process of its tree, waited for)
    tree_peak_bytes: int  # largest sampled sum of RSS over the process tree
    user_s: float
    sys_s: float
    stdout: str
    stderr: str
    data: dict[str, Any] = field(default_factory=dict)

    def check(self) -> Measured:
        if self.returncode != 0:
            tail = "\n".join(self.stderr.strip().splitlines()[-15:])
            raise RuntimeError(f"command failed ({self.returncode}): {' '.join(self.cmd)}\n{tail}")
        return self


def measured(
    cmd: list[str],
    *,
    cwd: Path = ROOT,
    env: dict[str, str] | None = None,
    sample_every: float = 0.2,
    json_out: Path | None = None,
) -> Measured:
    """Run ``cmd`` to completion; wall time, peak RSS (wait4 and sampled tree), output.

    With ``json_out`` the child is expected to write a JSON document there, returned as
    ``.data``.
    """
    logs = OUT / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    tag = f"{os.getpid()}-{time.monotonic_ns()}"
    out_path, err_path = logs / f"{tag}.out", logs / f"{tag}.err"
    if json_out is not None and json_out.exists():
        json_out.unlink()
    full_env = dict(os.environ)
    full_env.update(env or {})
    with open(out_path, "wb") as fo, open(err_path, "wb") as fe:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=cwd, env=full_env, stdout=fo, stderr=fe)
        peak = [0]
        stop = threading.Event()

        def sample() -> None:
            while not stop.is_set():
                try:
                    peak[0] = max(peak[0], _tree_rss(proc.pid))
                except Exception:
                    pass
                stop.wait(sample_every)

        th = threading.Thread(target=sample, daemon=True)
        th.start()
        _, status, ru = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        stop.set()
        th.join()
        proc.returncode = os.waitstatus_to_exitcode(status)
    stdout = out_path.read_text(errors="replace")
    stderr = err_path.read_text(errors="replace")
    out_path.unlink()
    err_path.unlink()
    data = {}
    if json_out is not None and json_out.exists():
        data = json.loads(json_out.read_text())
    return Measured(
        cmd=list(cmd),
        returncode=proc.returncode,
        wall_s=wall,
        maxrss_bytes=int(ru.ru_maxrss) * 1024,  # Linux: KiB
        tree_peak_bytes=peak[0],
        user_s=ru.ru_utime,
        sys_s=ru.ru_stime,
        stdout=stdout,
        stderr=stderr,
        data=data,
    )


def load_average() -> tuple[float, float, float]:
    return os.getloadavg()
