"""The package version (one place: ``vacts_design.__version__`` and provenance read it)."""

from __future__ import annotations

__all__ = ["__version__"]

__version__ = "0.1.0"
