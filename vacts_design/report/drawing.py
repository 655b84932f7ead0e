"""Figures drawn once: the content-addressed figure cache, and the processes that draw.

A figure's files are named by its :meth:`~vacts_design.report.plotdata.PlotData.key` (the
SHA-256 of everything the drawing reads, of the house style, of the drawing code and of the
versions of the package, matplotlib and Pillow): ``RUN/.cache/figures/KEY.png``, ``KEY.svg``
and ``KEY.json`` (the caption sentences the drawing itself added; written last, so an entry
is complete when it exists).  :class:`FigureCache` copies the files of a figure whose key it
holds into ``figures/`` and a report draws only the others; the entries the report did not
use are removed afterwards (the cache holds the last report's figures).  The drawing is
deterministic, so a figure taken from the cache is byte for byte the one drawn afresh; a
changed plot declaration, a changed reduced input (the points of a curve, the cells of a
heatmap, the counts of the limits chart, the exported design of a spaces figure), style or
version changes the key and the figure is drawn again.  ``vacts report --redraw`` ignores
the cache.

:class:`Drawer` draws what the cache lacks: in this process (``jobs=1``), or in a *drawing
process* forked from this one (``jobs`` > 1, Linux) that imports matplotlib while this one
goes on with the report (reading the results, the tables, the explorer), then forks one
child per figure, up to ``jobs`` at once (copy-on-write: they share its imports).  Whatever
a drawing process did not deliver (it died, a child failed) is drawn here at
:meth:`Drawer.finish`: the files are the same either way.

(A drawing process forked before ``vacts run``'s sweep, importing matplotlib at ``nice`` 19,
was tried and left out: the sweep keeps both cores busy until its last chunk (the issue's
10^6 study: 20 chunks of ~0.17 s per core, so ~0.1 s of idle core to gain), and figure
children forked from it would inherit ``nice`` 19, starved whenever the machine is busy.)
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import pickle
import select
import shutil
import signal
import struct
import sys
import time
from collections import deque
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from ..base.errors import RunError
from .plotdata import PlotData

__all__ = ["CACHE_DIR", "Drawer", "FigureCache", "Forked", "draw_entry", "drawing_jobs"]

#: The cache of a run directory, relative to it.
CACHE_DIR = Path(".cache") / "figures"
#: The file a report locks in the cache while it uses it (:meth:`FigureCache.locked`).
LOCK_NAME = ".lock"

#: Modules a drawing process imports before its first figure (``mplot3d``: spaces figures).
PRELOAD = ("vacts_design.report.figures",)
PRELOAD_3D = ("mpl_toolkits.mplot3d",)


class FigureCache:
    """The figure cache of run directory ``run`` (created on first use; see the module doc).

    ``redraw``: every lookup misses (the figures are drawn again and the cache refilled).
    """

    def __init__(self, run: str | os.PathLike[str], *, redraw: bool = False):
        self.run = Path(run)
        self.dir = self.run / CACHE_DIR
        self.redraw = redraw
        for p in (self.run / CACHE_DIR.parent, self.dir):
            if p.is_symlink():
                raise RunError(f"{p}: is a symbolic link (refusing to write outside {self.run})")
        self.dir.mkdir(parents=True, exist_ok=True)

    def files(self, key: str) -> tuple[Path, Path, Path]:
        """The PNG, the SVG and the notes (JSON) of ``key``."""
        return self.dir / f"{key}.png", self.dir / f"{key}.svg", self.dir / f"{key}.json"

    def has(self, key: str) -> bool:
        """Is ``key`` drawn (and not to be redrawn)?"""
        if self.redraw:
            return False
        return all(p.is_file() for p in self.files(key))

    def cold(self) -> bool:
        """Nothing to reuse (``redraw``, or no entry at all): every figure will be drawn."""
        return self.redraw or not any(self.dir.glob("*.json"))

    def notes(self, key: str) -> list[str]:
        """The caption sentences the drawing of ``key`` added."""
        try:
            data = json.loads(self.files(key)[2].read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise RunError(f"{self.dir}: unreadable cache entry {key}: {exc}") from exc
        return [str(n) for n in data.get("notes", [])]

    def install(self, key: str, base: Path) -> tuple[Path, Path]:
        """Copy the files of ``key`` to ``BASE.png`` and ``BASE.svg``."""
        png, svg, _ = self.files(key)
        out = base.with_suffix(".png"), base.with_suffix(".svg")
        for src, dst in zip((png, svg), out, strict=True):
            shutil.copyfile(src, dst)
        return out

    def prune(self, keep: Iterable[str]) -> None:
        """Remove every entry not in ``keep`` (and leftovers of interrupted drawings)."""
        keep = set(keep)
        for p in self.dir.iterdir():
            if p.name == LOCK_NAME:
                continue
            if p.name.split(".", 1)[0] not in keep or p.name.startswith("."):
                with contextlib.suppress(OSError):
                    p.unlink()

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the cache for one report: a second report of the same run directory (a
        ``vacts report`` while ``vacts run`` writes its own, two at once) waits here until
        the first is done, instead of pruning the entries the first is installing or
        drawing.  An advisory ``flock`` of ``.lock`` in the cache (released if the process
        dies); no lock where the platform has no ``fcntl``."""
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            yield
            return
        path = self.dir / LOCK_NAME
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
        except OSError as exc:
            raise RunError(f"{path}: cannot open the figure cache's lock: {exc}") from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            os.close(fd)  # (closing releases the lock)


def draw_entry(data: PlotData, cache_dir: Path, key: str) -> None:
    """Draw ``data`` into the cache entry ``key`` of ``cache_dir`` (atomically: temporary
    files renamed into place, the notes last)."""
    from . import figures

    fig = figures.draw(data)
    tmp = cache_dir / f".tmp-{key}-{os.getpid()}"
    png, svg = figures.save_figure(fig, tmp)
    os.replace(png, cache_dir / f"{key}.png")
    os.replace(svg, cache_dir / f"{key}.svg")
    extra = fig.vacts_notes[len(data.notes) :]
    meta = tmp.with_suffix(".json")
    meta.write_text(json.dumps({"notes": extra}, ensure_ascii=False), encoding="utf-8")
    os.replace(meta, cache_dir / f"{key}.json")


# --------------------------------------------------------------------------------------
# drawing processes
# --------------------------------------------------------------------------------------
_PR_SET_PDEATHSIG = 1
_HEADER = struct.Struct("<Q")


def _die_with_parent() -> None:
    """SIGKILL this (forked) process when its parent exits; Ctrl-C is the parent's."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)


def _send(fd: int, payload: bytes) -> None:
    view = memoryview(_HEADER.pack(len(payload)) + payload)
    while view:
        view = view[os.write(fd, view) :]


def _read_exactly(fd: int, n: int) -> bytes | None:
    parts, got = [], 0
    while got < n:
        b = os.read(fd, n - got)
        if not b:
            return None
        parts.append(b)
        got += len(b)
    return b"".join(parts)


def _recv(fd: int) -> bytes | None:
    """One frame (``b""``: the end), or None at end of file."""
    head = _read_exactly(fd, _HEADER.size)
    if head is None:
        return None
    (n,) = _HEADER.unpack(head)
    return _read_exactly(fd, n) if n else b""


def _serve(fd: int, jobs: int, preload: tuple[str, ...]) -> None:  # pragma: no cover - a fork
    """The drawing process: import ``preload``, then draw every job in a forked child."""
    import importlib

    for name in preload:
        with contextlib.suppress(ImportError):
            importlib.import_module(name)
    pending: deque[tuple[PlotData, Path, str]] = deque()
    children: set[int] = set()
    eof = False
    while not eof or pending or children:
        while children:  # reap finished children (only ours exist here)
            pid, _ = os.waitpid(-1, os.WNOHANG)
            if pid == 0:
                break
            children.discard(pid)
        while pending and len(children) < jobs:
            data, cache_dir, key = pending.popleft()
            pid = os.fork()
            if pid == 0:
                code = 1
                try:
                    _die_with_parent()
                    draw_entry(data, cache_dir, key)
                    code = 0
                finally:
                    os._exit(code)
            children.add(pid)
        if eof:
            if children:  # block until one of them ends
                pid, _ = os.waitpid(-1, 0)
                children.discard(pid)
            continue
        ready, _, _ = select.select([fd], [], [], 0.01 if children else None)
        if ready:
            frame = _recv(fd)
            if not frame:  # the end (or the parent is gone)
                eof = True
            else:
                pending.append(pickle.loads(frame))


def drawing_jobs(jobs: int | None) -> int:
    """Processes that draw a report's figures at once: ``jobs``, else the CPUs this process
    may use, at most 4."""
    if jobs is not None:
        return max(1, int(jobs))
    try:
        return min(len(os.sched_getaffinity(0)), 4)
    except AttributeError:  # pragma: no cover - not Linux
        return 1


class Drawer:
    """Draws figures into a :class:`FigureCache` (see the module doc).

    ``jobs`` > 1 (and ``os.fork``): a drawing process is forked now (``start=True``) or at
    the first :meth:`submit`, importing ``preload`` first.  ``jobs`` = 1: figures are drawn
    in this process, at :meth:`finish`.  A drawer serves one report: :meth:`finish` waits
    for every figure submitted, :meth:`close` ends the drawing process in any case.
    """

    def __init__(
        self,
        jobs: int = 1,
        *,
        start: bool = False,
        preload: tuple[str, ...] = PRELOAD,
    ):
        self.jobs = max(1, int(jobs)) if hasattr(os, "fork") else 1
        self.preload = preload
        self.pid: int | None = None
        self.fd: int | None = None
        self.jobs_sent: list[tuple[PlotData, Path, str]] = []
        self.local: list[tuple[PlotData, Path, str]] = []
        self.closed = False
        if start and self.jobs > 1:
            self._fork()

    def _fork(self) -> None:
        r, w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the drawing process (coverage does not follow)
            code = 1
            try:
                os.close(w)
                _die_with_parent()
                _serve(r, self.jobs, self.preload)
                code = 0
            finally:
                os._exit(code)
        os.close(r)
        self.pid, self.fd = pid, w

    def submit(self, data: PlotData, cache: FigureCache, key: str) -> None:
        """Draw ``data`` into entry ``key`` of ``cache`` (now or later, see :meth:`finish`)."""
        job = (data, cache.dir, key)
        if self.jobs > 1 and self.pid is None and not self.closed:
            self._fork()
        if self.fd is not None:
            try:
                _send(self.fd, pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL))
                self.jobs_sent.append(job)
                return
            except OSError:  # the drawing process is gone: draw here
                self._stop(kill=True)
        self.local.append(job)

    def finish(self, timeout: float = 120.0) -> dict[str, str]:
        """Wait for every submitted figure; draw here whatever is missing.  Returns
        ``{key: error}`` of the figures that could not be drawn at all."""
        self._stop(kill=False, timeout=timeout + 20.0 * len(self.jobs_sent))
        errors: dict[str, str] = {}
        todo = self.local + [j for j in self.jobs_sent if not _complete(j[1], j[2])]
        self.local, self.jobs_sent = [], []
        for data, cache_dir, key in todo:
            try:
                draw_entry(data, cache_dir, key)
            except Exception as exc:  # one bad figure must not lose the whole report
                errors[key] = f"{type(exc).__name__}: {exc}"
                if os.environ.get("VACTS_DEBUG") == "1":
                    import traceback

                    errors[key] += "\n" + traceback.format_exc()
        return errors

    def _stop(self, *, kill: bool, timeout: float = 0.0) -> None:
        if self.fd is not None:
            with contextlib.suppress(OSError):
                if not kill:
                    _send(self.fd, b"")  # the end: draw what is queued, then exit
            with contextlib.suppress(OSError):
                os.close(self.fd)
            self.fd = None
        if self.pid is not None:
            if kill:
                with contextlib.suppress(OSError):
                    os.kill(self.pid, signal.SIGKILL)
            deadline = time.monotonic() + timeout
            while True:
                try:
                    done, _ = os.waitpid(self.pid, 0 if kill else os.WNOHANG)
                except ChildProcessError:
                    break
                if done:
                    break
                if time.monotonic() > deadline:  # a hung drawing: its figures are redone
                    with contextlib.suppress(OSError):
                        os.kill(self.pid, signal.SIGKILL)
                    kill = True
                    continue
                time.sleep(0.002)
            self.pid = None
        self.closed = True

    def close(self) -> None:
        """End the drawing process (if any) without waiting for its figures."""
        self._stop(kill=True)

    def __enter__(self) -> Drawer:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class Forked:
    """``fn()`` in a child forked now (Linux), while this process goes on; :meth:`wait`
    says whether it ended well.  Without ``os.fork`` nothing runs and :meth:`wait` is False:
    the caller then does the work itself, and as ``fn`` is deterministic the files are the
    same either way.

    ``close``: file descriptors of this process the child must not keep open (the write end
    of a drawing process's pipe: that process ends when every copy of it is closed).
    """

    def __init__(self, fn: Any, *, close: Iterable[int] = ()):
        self.pid: int | None = None
        if not hasattr(os, "fork"):  # pragma: no cover - not POSIX
            return
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child (coverage does not follow)
            code = 1
            try:
                for fd in close:
                    with contextlib.suppress(OSError):
                        os.close(fd)
                _die_with_parent()
                fn()
                code = 0
            except BaseException:
                if os.environ.get("VACTS_DEBUG") == "1":
                    import traceback

                    traceback.print_exc()
            finally:
                os._exit(code)
        self.pid = pid

    def wait(self) -> bool:
        """Wait for the child; True if ``fn`` returned (exit status 0)."""
        if self.pid is None:
            return False
        pid, self.pid = self.pid, None
        try:
            _, status = os.waitpid(pid, 0)
        except ChildProcessError:  # pragma: no cover - reaped elsewhere
            return False
        return os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0

    def kill(self) -> None:
        """End the child without waiting for its work (an error in this process)."""
        if self.pid is not None:
            with contextlib.suppress(OSError):
                os.kill(self.pid, signal.SIGKILL)
            with contextlib.suppress(ChildProcessError, OSError):
                os.waitpid(self.pid, 0)
            self.pid = None


def _complete(cache_dir: Path, key: str) -> bool:
    return all((cache_dir / f"{key}.{ext}").is_file() for ext in ("png", "svg", "json"))
