"""Command-line interface ``vacts``: point, validate, run, report, optimize, simulate.

Every error a user can cause ends in one line on stderr and exit code 2 (bad input) or 1
(could not compute / run failure); no traceback unless ``VACTS_DEBUG=1``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

# numpy's OpenBLAS starts a thread per core at import, each busy-waiting ~0.1 s for work
# this program never hands it (its matrices are small and batched, not BLAS products): one
# thread, so that the second core is not spun away while a report reads its columns and
# builds its explorer (~0.04 s and ~0.1 s of CPU of a warm report).  A user's setting is
# kept, and ``import vacts_design`` (the library) does not import this module.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # (after the environment is set)

from .base.errors import ConfigError, UsageError, VactsError
from .base.version import __version__

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit 2), like every other input error."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} -h)\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="vacts",
        description="Wrench-capability design-space explorer for (variable) aerial cable "
        "towed systems (Li et al., RA-L 2020).",
    )
    p.add_argument("--version", action="version", version=f"vacts_design {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    pt = sub.add_parser("point", help="analyse one design: tensions, thrust windows, γ, w_s")
    pt.add_argument("config", help="system config (YAML)")
    pt.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="override a key path, VALUE parsed as YAML (repeatable), "
        "e.g. --set 'cables[*].inclination=45'",
    )
    pt.add_argument("--architecture", choices=("acts", "vacts"), help="override architecture")
    pt.add_argument("--json", action="store_true", help="print one JSON object")

    va = sub.add_parser("validate", help="validate a system config or a study file")
    va.add_argument("file")

    run = sub.add_parser("run", help="run a study (parameter sweep)")
    run.add_argument("study", help="study file (YAML)")
    run.add_argument("--jobs", "-j", type=int, default=1, help="processes computing chunks")
    run.add_argument("--out", help="run directory (default results/<study name>)")
    run.add_argument("--resume", action="store_true", help="skip chunks already finished")
    run.add_argument(
        "--backend",
        choices=("processes", "loky", "dask"),
        default="processes",
        help="local worker processes (forked on Linux; the default), joblib's loky, or Dask",
    )
    run.add_argument("--scheduler", help="Dask scheduler address (with --backend dask)")
    run.add_argument("--chunk-size", type=int, default=None, help="design points per chunk")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    run.add_argument("--no-report", action="store_true", help="skip figures and report.html")

    rep = sub.add_parser("report", help="rebuild figures and report.html of a run directory")
    rep.add_argument("run_dir")
    rep.add_argument(
        "--redraw",
        action="store_true",
        help="draw every figure again (default: reuse those whose data did not change)",
    )

    opt = sub.add_parser(
        "optimize", help="optimise the designs of a study (differential evolution, NSGA-II, Sobol)"
    )
    opt.add_argument("study", help="optimisation study file (YAML, with an optimize section)")
    opt.add_argument("--out", help="run directory (default results/<study name>)")
    opt.add_argument(
        "--resume", action="store_true", help="continue an interrupted run from its checkpoints"
    )
    opt.add_argument(
        "--jobs", "-j", type=int, default=1, help="processes sharing the problems (same results)"
    )
    opt.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    opt.add_argument("--no-report", action="store_true", help="skip figures and report.html")

    sim = sub.add_parser("simulate", help="simulate a maneuver study (closed loop, Sec. III)")
    sim.add_argument("study", help="maneuver study file (YAML with a maneuver: section)")
    sim.add_argument("--out", help="run directory (default results/<study name>)")
    sim.add_argument("--runs", type=int, default=1, help="Monte Carlo runs (default 1)")
    sim.add_argument("--jobs", "-j", type=int, default=1, help="processes simulating batches")
    sim.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    sim.add_argument("--no-report", action="store_true", help="skip figures and report.html")
    return p


def _load_with_sets(path: str, sets: Sequence[str]):
    from .config.loading import load_system

    # load_system names the one override responsible for an error, keeps --set order
    return load_system(path, list(sets) or None)


def _fmt(x: float | None, spec: str = ".3f") -> str:
    return "—" if x is None else format(x, spec)


def _human(res, path: str, elapsed: float) -> str:
    d = res.point(0)
    sysb = res.system
    lines = []
    kind = "point mass" if sysb.dim == 3 else "rigid body"
    lines.append(
        f"{path}: {d['architecture'].upper()}, {sysb.n_multirotors} multirotors, "
        f"{sysb.n_cables} cables, {kind} {sysb.payload_mass[0]:.3f} kg"
    )
    verdict = "feasible" if d["feasible"] else d["status"]
    if d["status"] == "excluded":
        verdict = "excluded" + (", γ ≥ 0" if d["feasible"] else "")
    lines.append(
        f"capacity margin γ = {_fmt(d['capacity_margin'])}"
        + (" N" if d["capacity_margin"] is not None else "")  # no unit after "—"
        + f"  [{verdict}]"
        + (f"  — {d['reason']}" if d["reason"] else "")
    )
    if d["binding_facet"] is not None:
        f = d["binding_facet"]
        lines.append(
            "  binding facet: spanned by cables "
            + ", ".join(str(c + 1) for c in f["cables"])
            + f" ({f['side']} side), required-wrench vertex {d['binding_vertex'] + 1}"
        )
    if d["manipulability"] is not None:
        w = d["manipulability"]
        lines.append(
            f"manipulability w_s = {w:.6g}   (1/w_s = {1 / w:.6g})"
            if w
            else "manipulability w_s = 0 (singular)"
        )
    lines.append("")
    lines.append("cable  quad  azimuth  inclination  length   tension interval [N]    binds (top)")
    for c in d["cables"]:
        i = c["index"]
        lo, hi = c["tension_bounds_N"]
        interval = f"[{_fmt(lo)}, {_fmt(hi)}]"
        extra = "" if c["status"] == "ok" else f"  ({c['status']})"
        lines.append(
            f"{i + 1:>5}  {c['quadrotor'] + 1:>4}  {np.rad2deg(sysb.azimuth[0, i]):7.1f}°"
            f"  {np.rad2deg(sysb.inclination[0, i]):10.1f}°  {sysb.length[0, i]:5.2f} m"
            f"   {interval:<22}  {c['limit_hi'].replace('_', ' ')}{extra}"
        )
    lines.append("")
    lines.append(
        "multirotor  mass [kg]  yaw      heading  hover window [N]    "
        "window at t_max [N]   thrust at t_max [N]"  # (columns of 18 and 20 + 2 characters)
    )
    for q in d["quadrotors"]:
        hw = q["hover_thrust_window_N"]
        tw = q["thrust_window_at_max_tension_N"]
        hover = f"[{_fmt(hw[0], '.2f')}, {_fmt(hw[1], '.2f')}]"
        at_max = f"[{_fmt(tw[0], '.2f')}, {_fmt(tw[1], '.2f')}]"
        lines.append(  # each value under the start of its header
            f"{q['index'] + 1:>10}  {q['mass_kg']:9.3f}  {q['yaw']:<7}"
            f"  {_fmt(q['heading_deg'], '6.1f')}°"
            f"  {hover:<18}  {at_max:<20}  {_fmt(q['thrust_at_max_tension_N'], '.2f')}"
        )
    if "geometry" in d:
        lines.append("")
        lines.extend(_geometry_lines(d["geometry"]))
    lines.append("")
    lines.append(f"({elapsed * 1e3:.0f} ms)")
    return "\n".join(lines)


def _geometry_lines(g: dict) -> list[str]:
    """The formation in its environment (SPEC §5) for ``vacts point``."""
    verdict = "fits" if g["fits"] else g["exclusion"]
    lines = [
        f"environment: {verdict}",
        f"  extent  width_x = {_fmt(g['width_x'])} m   width_y = {_fmt(g['width_y'])} m"
        f"   height = {_fmt(g['height'])} m",
        f"  clearance_min = {_fmt(g['clearance_min'])} m (smallest gap between two spheres)"
        f"   environment_margin = {_fmt(g['environment_margin'])} m (to the nearest wall)",
        "  multirotor  centre x, y, z [m]           radius [m]",
    ]
    for j, (c, r) in enumerate(zip(g["multirotor_centres"], g["multirotor_radii"], strict=True)):
        lines.append(f"  {j + 1:>10}  [{c[0]:7.3f}, {c[1]:7.3f}, {c[2]:7.3f}]   {r:.3f}")
    return lines


def _cmd_point(args) -> int:
    from .model.pipeline import METRICS, evaluate_batch

    data = _load_with_sets(args.config, args.sets)
    # the formation's geometry is printed for a config with an environment (SPEC §5)
    metrics = [m for m in METRICS if m != "geometry" or data.get("environment") is not None]
    t0 = time.perf_counter()
    res = evaluate_batch(
        data, size=1, architecture=args.architecture, source=args.config, metrics=metrics
    )
    elapsed = time.perf_counter() - t0
    if args.json:
        out = res.point(0)
        out["config"] = str(args.config)
        out["overrides"] = list(args.sets)
        out["elapsed_s"] = elapsed
        print(json.dumps(out, indent=2, allow_nan=False))
    else:
        print(_human(res, args.config, elapsed))
    return 0


def _cmd_validate(args) -> int:
    from .config.schema import validate_system
    from .config.yamlio import load_yaml

    data = load_yaml(args.file)
    # a maneuver section makes a maneuver study whatever else the file holds (vacts run and
    # vacts simulate tell it so): a stray optimize section is then its error, not maneuver
    if isinstance(data, dict) and "maneuver" in data:
        from .maneuver.spec import load_maneuver

        man = load_maneuver(args.file)
        print(
            f"{args.file}: valid maneuver study '{man.name}' ({man.duration:g} s, "
            f"{len(man.segments)} segments, {man.ticks} controller ticks)"
        )
        return 0
    if isinstance(data, dict) and "optimize" in data:
        from .optimize.spec import load_optimization

        opt = load_optimization(args.file)
        print(
            f"{args.file}: valid optimisation study '{opt.name}' ({len(opt.problems)} "
            f"optimisations, method {opt.method}, budget {opt.budget} design evaluations each)"
        )
        return 0
    if isinstance(data, dict) and ("sweep" in data or "system" in data):
        from .study.spec import load_study

        study = load_study(args.file)
        print(f"{args.file}: valid study '{study.name}' ({study.size} design points)")
        return 0
    cfg = validate_system(data, source=args.file)
    print(
        f"{args.file}: valid system config ({cfg['architecture']}, "
        f"{len(cfg['quadrotors'])} multirotors, {len(cfg['cables'])} cables)"
    )
    return 0


def _refuse_maneuver(path: str) -> None:
    """``vacts run`` of a maneuver study: a one-line pointer to ``vacts simulate``."""
    from .config.yamlio import load_yaml

    try:
        data = load_yaml(path)
    except ConfigError:
        return  # the runner reports the file's problem
    if isinstance(data, dict) and "maneuver" in data:
        from .base.errors import StudyError

        raise StudyError(
            path,
            "maneuver",
            "a design study (sweep); this is a maneuver study: run it with vacts simulate",
            None,
            show_got=False,
        )


def _cmd_simulate(args) -> int:
    from .maneuver.run import simulate_study

    run_dir = simulate_study(
        args.study,
        out=args.out,
        runs=args.runs,
        jobs=args.jobs,
        progress=not args.quiet and sys.stderr.isatty(),
        report=not args.no_report,
    )
    print(f"results: {run_dir}")
    stats = Path(run_dir) / "statistics.json"
    if stats.is_file():
        from .maneuver.stats import headline

        print(f"summary: {headline(json.loads(stats.read_text(encoding='utf-8'))['runs'])}")
    report = Path(run_dir) / "report.html"
    if report.exists():
        print(f"report:  {report}")
    return 0


def _cmd_run(args) -> int:
    from .study.runner import run_study

    _refuse_maneuver(args.study)

    run_dir = run_study(
        args.study,
        jobs=args.jobs,
        out=args.out,
        resume=args.resume,
        backend=args.backend,
        scheduler=args.scheduler,
        chunk_size=args.chunk_size,
        progress=not args.quiet and sys.stderr.isatty(),
        report=not args.no_report,
    )
    print(f"results: {run_dir}")
    report = Path(run_dir) / "report.html"
    if report.exists():
        print(f"report:  {report}")
    explorer = Path(run_dir) / "explore.html"
    if explorer.exists() and not args.no_report:
        print(f"explore: {explorer}")
    return 0


#: The table each kind of run directory holds (``vacts run``, ``optimize``, ``simulate``).
_RUN_TABLES = ("results.parquet", "optima.parquet", "timeseries.parquet")


def _cmd_report(args) -> int:
    from .base.errors import UsageError

    run = Path(args.run_dir)
    kinds = "vacts run, vacts optimize or vacts simulate writes one"
    if not run.exists():
        raise UsageError(f"{run}: no such directory (expected a run directory: {kinds})")
    if not run.is_dir():
        raise UsageError(f"{run}: not a directory (expected a run directory: {kinds})")
    if not any((run / name).is_file() for name in _RUN_TABLES):
        raise UsageError(f"{run}: not a run directory (none of {', '.join(_RUN_TABLES)}: {kinds})")
    if (Path(args.run_dir) / "optima.parquet").is_file():
        from .optimize.report import build_optimization_report

        print(f"report: {build_optimization_report(args.run_dir)}")
        return 0
    # (maneuver.report imports its figures, and matplotlib, only to build a report)
    from .maneuver.report import build_maneuver_report, is_maneuver_run

    if is_maneuver_run(args.run_dir):
        print(f"report: {build_maneuver_report(args.run_dir)}")
        return 0
    from .report.html import build_report

    path = build_report(args.run_dir, redraw=args.redraw)
    print(f"report: {path}")
    print(f"explore: {path.parent / 'explore.html'}")
    return 0


def _cmd_optimize(args) -> int:
    from .optimize.run import run_optimization

    run_dir = run_optimization(
        args.study,
        out=args.out,
        resume=args.resume,
        jobs=args.jobs,
        progress=not args.quiet and sys.stderr.isatty(),
        report=not args.no_report,
    )
    print(f"results: {run_dir}")
    for name in sorted(p.name for p in Path(run_dir).glob("best-*.yaml")):
        print(f"best:    {Path(run_dir) / name}")
    report = Path(run_dir) / "report.html"
    if report.exists():
        print(f"report:  {report}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vacts`` console script."""
    parser = _parser()
    args = parser.parse_args(argv)
    handlers = {
        "point": _cmd_point,
        "validate": _cmd_validate,
        "run": _cmd_run,
        "report": _cmd_report,
        "optimize": _cmd_optimize,
        "simulate": _cmd_simulate,
    }
    debug = os.environ.get("VACTS_DEBUG") == "1"
    try:
        return handlers[args.command](args)
    except (ConfigError, UsageError) as exc:  # bad input: exit 2
        if debug:
            raise
        print(f"vacts: error: {exc}", file=sys.stderr)
        return 2
    except VactsError as exc:
        if debug:
            raise
        print(f"vacts: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("vacts: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:  # never a traceback for the user
        if debug:
            raise
        print(
            f"vacts: internal error: {type(exc).__name__}: {exc} "
            "(set VACTS_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return 1


def entry() -> None:  # pragma: no cover - the installed ``vacts`` command
    """``vacts``: :func:`main`, then exit without tearing the interpreter down.

    Everything the commands write is closed and fsynced by then; unloading numba, LLVM and
    pyarrow at exit would only add 0.1-0.2 s to every command.
    """
    from .study.pool import tune_malloc

    tune_malloc()  # this process is ours: keep freed memory for the next chunk
    try:
        code = main()
    except SystemExit as exc:  # argparse --help / errors
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
