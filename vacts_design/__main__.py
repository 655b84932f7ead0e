"""``python -m vacts_design``: the ``vacts`` command."""

from __future__ import annotations

from .cli import entry

if __name__ == "__main__":
    entry()
