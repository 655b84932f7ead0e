"""Provenance of a run: what was computed, with what software, on which machine, how fast.

:func:`collect` returns the JSON-ready dict the runner writes to ``provenance.json``::

    package            {name, version}
    versions           {distribution: version or null} for vacts_design numpy scipy qpsolvers
                       clarabel trimesh matplotlib joblib PyYAML pyarrow (+ jsonschema tqdm
                       distributed when installed)
    git                {repository, revision, dirty} of the repository the package lives in,
                       or null
    platform           {system, release, machine, platform, node}
    python             {version, implementation, executable}
    cpu_count          os.cpu_count()
    command            the command line (sys.argv)
    study              {name, path, sha256, system, system_sha256}; study_sha256 (the same sha256)
    start_time, end_time   ISO 8601 (UTC)
    wall_time_s, points, rows, points_computed, points_per_second, jobs, backend, ...
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import platform
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["DISTRIBUTIONS", "collect", "git_info", "iso_time", "kernels_info", "versions"]

#: Distributions whose versions are recorded.
DISTRIBUTIONS = (
    "vacts_design",
    "numpy",
    "scipy",
    "qpsolvers",
    "clarabel",
    "trimesh",
    "matplotlib",
    "joblib",
    "PyYAML",
    "pyarrow",
    "jsonschema",
    "tqdm",
    "distributed",
)


def versions(names: tuple[str, ...] = DISTRIBUTIONS) -> dict[str, str | None]:
    """{distribution: installed version, or None when it is not installed}."""
    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    if out.get("vacts_design") is None:
        from ..base.version import __version__

        out["vacts_design"] = __version__
    return out


def _git(args: list[str], cwd: Path) -> str | None:
    try:
        r = subprocess.run(
            ["git", *args],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
            env={**os.environ, "GIT_OPTIONAL_LOCKS": "0", "LC_ALL": "C"},
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def git_info() -> dict[str, Any] | None:
    """Revision of the git repository that contains the vacts_design package, if any."""
    pkg = Path(__file__).resolve().parent
    top = _git(["rev-parse", "--show-toplevel"], pkg)
    if not top:
        return None
    rev = _git(["rev-parse", "HEAD"], pkg)
    status = _git(["status", "--porcelain", "--untracked-files=no"], pkg)
    return {
        "repository": top,
        "revision": rev,
        "dirty": None if status is None else bool(status),
    }


def iso_time(t: float) -> str:
    """ISO 8601 UTC time of a :func:`time.time` value."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t))


def _sha256(path: Path) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def kernels_info() -> dict[str, str | None]:
    """How the compiled kernels ran in this process: ``backend`` ``'aot'`` (the
    ahead-of-time module, named in ``module``), ``'jit'`` (numba) or None (not loaded)."""
    from ..kernels.dispatch import loaded_backend, module_name

    how = loaded_backend()
    return {"backend": how, "module": module_name() if how == "aot" else None}


def collect(
    study: Any,
    *,
    start: float,
    end: float,
    points: int,
    rows: int,
    points_computed: int,
    jobs: int,
    backend: str,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Provenance of a run of ``study`` (a :class:`vacts_design.study.spec.Study`).

    ``start``/``end`` are :func:`time.time` values; ``points_per_second`` is the points
    computed by this invocation over its wall time.
    """
    from ..base.version import __version__

    wall = max(end - start, 0.0)
    out: dict[str, Any] = {
        "package": {"name": "vacts_design", "version": __version__},
        "versions": versions(),
        "git": git_info(),
        "platform": {
            "system": platform.system(),
            "release": platform.release(),
            "machine": platform.machine(),
            "platform": platform.platform(),
            "node": platform.node(),
        },
        "python": {
            "version": platform.python_version(),
            "implementation": platform.python_implementation(),
            "executable": sys.executable,
        },
        "cpu_count": os.cpu_count(),
        # the interpreter's own command line: `python -m vacts_design.cli run ...` is not
        # `.../vacts_design/cli.py run ...` (sys.argv[0] under -m); library callers: sys.argv
        "command": list(getattr(sys, "orig_argv", None) or sys.argv),
        "study": {
            "name": study.name,
            "path": str(study.path),
            "sha256": study.sha256,
            "system": str(study.system_path),
            "system_sha256": _sha256(study.system_path),
        },
        "study_sha256": study.sha256,
        "start_time": iso_time(start),
        "end_time": iso_time(end),
        "wall_time_s": wall,
        "points": int(points),
        "rows": int(rows),
        "points_computed": int(points_computed),
        "points_per_second": (points_computed / wall) if wall > 0 else None,
        "jobs": int(jobs),
        "backend": backend,
        "kernels": kernels_info(),
    }
    if extra:
        out.update(extra)
    return out
