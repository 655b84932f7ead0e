"""The progress bar of long commands (``vacts run``, ``optimize``, ``simulate``): tqdm on stderr.

One place for what every bar shares: it writes to stderr and follows the terminal's size,
and keeps :data:`FALLBACK_COLUMNS` x :data:`FALLBACK_ROWS` where the terminal reports a size
of 0 (``script`` without a size, some editors' shells): tqdm then takes the bar for one
below the bottom of a screen of 0 rows, and prints nothing at all.
"""

from __future__ import annotations

import os
import sys
from typing import Any, TextIO

__all__ = ["FALLBACK_COLUMNS", "FALLBACK_ROWS", "progress_bar", "size_options"]

#: Size of the bar's screen where the terminal reports 0 columns or 0 rows.
FALLBACK_COLUMNS = 80
FALLBACK_ROWS = 24


def size_options(stream: TextIO) -> dict[str, Any]:
    """tqdm's size options for ``stream``: follow the terminal, with a fixed width and
    height where it reports 0 (or has no size at all)."""
    try:
        size = os.get_terminal_size(stream.fileno())
        columns, rows = size.columns, size.lines
    except (AttributeError, OSError, ValueError):  # no descriptor, or not a terminal
        columns = rows = 0
    if columns > 0 and rows > 0:
        return {"dynamic_ncols": True}  # (tqdm's dynamic size reads both: rows too)
    return {
        "ncols": columns if columns > 0 else FALLBACK_COLUMNS,
        "nrows": rows if rows > 0 else FALLBACK_ROWS,
        "dynamic_ncols": False,
    }


def progress_bar(**kwargs: Any) -> Any:
    """A ``tqdm`` bar on stderr (keyword arguments as tqdm's), sized by :func:`size_options`."""
    from tqdm import tqdm

    if kwargs.get("file") is None:
        kwargs["file"] = sys.stderr
    for key, value in size_options(kwargs["file"]).items():
        kwargs.setdefault(key, value)
    return tqdm(**kwargs)
