"""Loading a system config file: safe YAML, validation, defaults, then overrides."""

from __future__ import annotations

import os
from typing import Any

from ..base.errors import one_line
from .overrides import override_system
from .schema import validate_system
from .yamlio import load_yaml

__all__ = ["load_system"]


def load_system(path: str | os.PathLike, overrides: Any = None) -> dict:
    """Load, validate and normalize a system config file, then apply ``overrides`` (optional,
    see :func:`override_system`) and validate again. ConfigError names the file."""
    raw = load_yaml(path)
    source = one_line(os.fspath(path))
    system = validate_system(raw, source=source)
    if overrides:
        system = override_system(system, overrides, source=source)
    return system
