"""The progress bar (base.progress): it follows the terminal, and keeps a size where the
terminal reports none (tqdm alone then prints nothing: a bar below a screen of 0 rows)."""

from __future__ import annotations

import io
import os
import pty

import pytest

from vacts_design.base import progress


def _pty(columns: int, rows: int):
    """A pseudo-terminal of that size (0 x 0: what ``script`` without a size reports)."""
    import fcntl
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, columns, 0, 0))
    return master, os.fdopen(slave, "w", encoding="utf-8")


def _read_all(master: int, quiet: float = 0.3) -> bytes:
    """Everything written to the terminal so far.  The kernel hands a pseudo-terminal's
    output to its master side asynchronously, so one read can return only the first
    writes (under load: the 0 % bar without the 50 % one); read until nothing more comes
    for ``quiet`` seconds."""
    import select

    out = b""
    while select.select([master], [], [], quiet)[0]:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: nothing more will come
            break
        if not chunk:
            break
        out += chunk
    return out


def _drawn(make, columns: int, rows: int) -> str:
    master, tty = _pty(columns, rows)
    try:
        bar = make(total=10, file=tty, desc="study", mininterval=0)
        bar.update(5)
        bar.close()
        tty.flush()
        return _read_all(master).decode("utf-8", "replace")
    finally:
        tty.close()
        os.close(master)


@pytest.mark.parametrize(("columns", "rows"), [(0, 0), (120, 40), (0, 40), (120, 0)])
def test_the_bar_is_drawn_whatever_size_the_terminal_reports(columns, rows):
    master, tty = _pty(columns, rows)
    try:
        opts = progress.size_options(tty)
    finally:
        tty.close()
        os.close(master)
    if columns and rows:  # the terminal's own size, followed
        assert opts == {"dynamic_ncols": True}
    else:  # what it reports where it reports it, the fallback for the rest
        assert opts == {
            "ncols": columns or progress.FALLBACK_COLUMNS,
            "nrows": rows or progress.FALLBACK_ROWS,
            "dynamic_ncols": False,
        }
    out = _drawn(progress.progress_bar, columns, rows)
    assert "study:  50%" in out and "5/10" in out, out


def test_tqdm_alone_prints_nothing_on_a_terminal_of_no_size():
    """The control: why the fallback exists."""
    from tqdm import tqdm

    assert "study" not in _drawn(lambda **kw: tqdm(dynamic_ncols=True, **kw), 0, 0)


def test_a_stream_without_a_terminal_gets_the_fallback_size():
    assert progress.size_options(io.StringIO()) == {
        "ncols": progress.FALLBACK_COLUMNS,
        "nrows": progress.FALLBACK_ROWS,
        "dynamic_ncols": False,
    }
