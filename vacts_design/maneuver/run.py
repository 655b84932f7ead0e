"""``vacts simulate``: a maneuver study → a run directory (``docs/STUDIES.md``).

::

    DIR/study.yaml  system.yaml  provenance.json  statistics.json  timeseries.parquet
    DIR/figures/NAME.png|.svg    DIR/report.html  (DIR/run.lock while running)

The study is validated before anything is written; the runs are integrated in batches of
``integrator.batch`` (:mod:`~vacts_design.maneuver.simulate`), ``--jobs`` processes taking
batches from one queue (forked workers, :func:`vacts_design.study.pool.map_shared`), so the
results do not depend on ``--jobs``.  Every file is written atomically.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..base.errors import RunError
from ..config.yamlio import dump_yaml
from ..study.pool import fork_available, map_shared
from ..study.provenance import collect
from ..study.storage import (
    RunDirectory,
    RunLock,
    resolve_run_dir,
    write_atomic,
    write_json_atomic,
)
from .margin import margin_along
from .output import timeseries_table
from .simulate import Setup, batches, concat_batches, setup_from_study, simulate_batch
from .spec import ManeuverStudy, load_maneuver
from .stats import run_statistics, summary

__all__ = ["MAX_RUNS", "simulate_study"]

#: Largest ``--runs``.
MAX_RUNS = 100_000
_OUTPUTS = ("timeseries.parquet", "statistics.json", "provenance.json", "report.html")


def _check_args(runs: Any, jobs: Any) -> tuple[int, int]:
    """``--runs`` and ``--jobs`` (-1: every CPU, as for ``vacts run`` and ``optimize``)."""
    for name, v, hi in (("--runs", runs, MAX_RUNS), ("--jobs", jobs, 1024)):
        ok = not isinstance(v, bool) and isinstance(v, int | np.integer)
        if ok and name == "--jobs" and v == -1:
            continue
        if not ok or not 1 <= v <= hi:
            from ..base.errors import ConfigError

            extra = " (or -1: all CPUs)" if name == "--jobs" else ""
            raise ConfigError(name, "", f"an integer from 1 to {hi}{extra}", v)
    if jobs == -1:
        jobs = os.cpu_count() or 1
    return int(runs), int(jobs)


def _prepare(run: RunDirectory, study: str) -> None:
    run.create(study)
    fig = run.root / "figures"
    if fig.is_symlink():
        raise RunError(f"{fig}: is a symbolic link (refusing to write outside {run.root})")
    if fig.exists() and not fig.is_dir():
        raise RunError(f"{fig}: exists and is not a directory")
    fig.mkdir(exist_ok=True)
    for name in _OUTPUTS:
        p = run.root / name
        if p.is_dir() and not p.is_symlink():
            raise RunError(f"{p}: is a directory (expected a file of the run)")
        if p.is_file() or p.is_symlink():
            p.unlink()
    for p in fig.glob("*.*"):
        if p.suffix in (".png", ".svg") and p.is_file():
            p.unlink()


class _Progress:
    """A progress bar over the controller ticks of every batch (this process's batches
    advance it tick by tick, a worker's when its batch is done)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.bar = None
        if enabled:
            from ..base.progress import progress_bar

            self.bar = progress_bar(total=total, unit="tick", desc="simulate", leave=False)

    def tick(self, _k: int) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def batch(self, ticks: int) -> None:
        if self.bar is not None:
            self.bar.update(ticks)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _simulate(setup: Setup, runs: int, batch: int, jobs: int, bar: _Progress) -> dict:
    items = batches(runs, batch)
    ticks = setup.ticks + 1

    def worker(item: list[int]) -> dict:
        out = simulate_batch(setup, item)
        out.pop("_final")
        return out

    def here(item: list[int]) -> dict:
        out = simulate_batch(setup, item, progress=bar.tick)
        out.pop("_final")
        out["_here"] = True
        return out

    jobs = jobs if fork_available() else 1
    done = []
    for out in map_shared(worker, here, items, jobs):
        if not out.pop("_here", False):
            bar.batch(ticks * len(out["runs"]))
        done.append(out)
    done.sort(key=lambda o: int(o["runs"][0]))
    return concat_batches(done)


def simulate_study(
    path: str | os.PathLike,
    *,
    out: str | os.PathLike | None = None,
    runs: int = 1,
    jobs: int = 1,
    progress: bool = False,
    report: bool = True,
) -> Path:
    """Simulate a maneuver study into a run directory (default ``results/<name>``).

    Raises :class:`~vacts_design.base.errors.StudyError` (bad study, before anything is
    written), :class:`~vacts_design.base.errors.RunError` (unsafe or locked directory) or
    :class:`~vacts_design.base.errors.ComputationError` (the simulation failed).
    """
    runs, jobs = _check_args(runs, jobs)
    study: ManeuverStudy = load_maneuver(path)
    run = RunDirectory(resolve_run_dir(out, study.name))
    t_wall = time.time()
    t0 = time.perf_counter()
    _prepare(run, study.name)
    with RunLock(run.lock_path):
        write_atomic(run.root / "study.yaml", dump_yaml(study.resolved()).encode("utf-8"))
        write_atomic(run.root / "system.yaml", dump_yaml(study.system).encode("utf-8"))
        setup = setup_from_study(study)
        bar = _Progress((setup.ticks + 1) * runs, progress)
        try:
            t_sim = time.perf_counter()
            log = _simulate(setup, runs, int(study.integrator["batch"]), jobs, bar)
            sim_wall = time.perf_counter() - t_sim
        finally:
            bar.close()
        t_margin = time.perf_counter()
        margin = margin_along(study.system, log, source=study.source)
        margin_wall = time.perf_counter() - t_margin
        records = run_statistics(log, margin)
        st = dict(log["stats"])
        st["wall_s"] = sim_wall
        simulated = (st["simulated_s"] + st["settle_s"]) * runs  # the settling is simulated too
        st["simulated_seconds_per_wall_second"] = simulated / sim_wall
        st["constraint_error_max_m"] = float(np.nanmax(log["constraint_error"]))
        st["margin_wall_s"] = margin_wall
        stats = {
            "study": study.name,
            "runs": records,
            "summary": summary(records),
            "reference": study.reference,
            "simulation": st,
            "units": {"error": "cm, actual − desired", "tension": "N", "margin": "N"},
        }
        table = timeseries_table(log, margin)
        tmp = run.root / f".timeseries.parquet.tmp-{os.getpid()}"
        # floats split by byte (BYTE_STREAM_SPLIT) then zstd: a third smaller than plain zstd
        floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
        pq.write_table(
            table,
            tmp,
            compression="zstd",
            use_byte_stream_split=floats,  # type: ignore[arg-type]  # pyarrow takes column names too; its stubs say bool
            use_dictionary=False,
        )
        os.replace(tmp, run.root / "timeseries.parquet")
        write_json_atomic(run.root / "statistics.json", stats)
        prov = collect(
            study,
            start=t_wall,
            end=time.time(),
            points=runs,
            rows=table.num_rows,
            points_computed=runs,
            jobs=jobs,
            backend="processes" if jobs > 1 else "serial",
            extra={
                "kind": "maneuver",
                "simulation": st,
                "timings": {
                    "simulate_s": sim_wall,
                    "margin_s": margin_wall,
                    "total_s": time.perf_counter() - t0,
                },
            },
        )
        write_json_atomic(run.root / "provenance.json", prov)
        if report:
            from .report import build_maneuver_report

            build_maneuver_report(run.root)
    return run.root
