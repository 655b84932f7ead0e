"""Overrides of a system config: ``--set PATH=VALUE`` parsing and :func:`override_system`.

``PATH=VALUE`` arguments are split at the first ``=`` outside brackets, the path parsed by
:mod:`~vacts_design.config.paths` and VALUE as safe YAML (:mod:`~vacts_design.config.yamlio`).
:func:`override_system` applies overrides (wildcards allowed) and validates the result,
naming the override a validation error comes from (see :mod:`~vacts_design.config.schema`).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

from ..base.errors import ConfigError, one_line
from .paths import (
    _is_list,
    _is_map,
    _shallow,
    _tokens,
    expand_path,
    format_path,
    parse_path,
    paths_overlap,
    set_path,
)
from .schema import validate_system, with_environment
from .yamlio import parse_yaml_value

__all__ = ["apply_overrides", "iter_overrides", "override_system", "parse_set_argument"]


# --------------------------------------------------------------------------------------
def _split_assignment(text: str) -> int:
    """Index of the first '=' outside [...] (and outside quotes inside brackets), or -1."""
    depth, quote, i = 0, "", 0
    while i < len(text):
        c = text[i]
        if quote:
            if c == "\\":
                i += 1
            elif c == quote:
                quote = ""
        elif depth and c in "'\"":
            quote = c
        elif c == "[":
            depth += 1
        elif c == "]":
            depth = max(depth - 1, 0)
        elif c == "=" and not depth:
            return i
        i += 1
    return -1


def parse_set_argument(text: str, *, source: str = "--set") -> tuple[str, Any]:
    """Split ``PATH=VALUE`` into the canonical path text and the VALUE parsed as safe YAML.

    >>> parse_set_argument("quadrotors[0].winches[0].offset=[0.01, 0, -0.02]")
    ('quadrotors[0].winches[0].offset', [0.01, 0, -0.02])

    ConfigError with source ``--set`` (or ``source``) when there is no ``=``, the path is not a
    valid key path or VALUE is not valid YAML (an empty VALUE is refused: write ``null``).
    """
    source = one_line(source)
    if not isinstance(text, str):
        raise ConfigError(source, "<argument>", "a PATH=VALUE string", text)
    eq = _split_assignment(text)
    if eq < 0:
        raise ConfigError(
            source,
            one_line(text.strip()) or "<argument>",
            "PATH=VALUE, e.g. 'cables[*].inclination=50'",
            text,
        )
    path = format_path(parse_path(text[:eq], source=source))
    return path, parse_yaml_value(text[eq + 1 :], source=source, path=path)


def _compact(value: Any) -> str:
    import json

    try:
        text = json.dumps(value, allow_nan=True)
    except (TypeError, ValueError):
        text = repr(value)
    return one_line(text)


def iter_overrides(overrides: Any, *, source: str = "--set") -> Iterator[tuple[str, Any, str]]:
    """Normalise overrides to ``(path, value, text)`` triples, ``text`` being ``PATH=VALUE``.

    Accepts a mapping ``{path: value}``, or an iterable of ``"PATH=VALUE"`` strings (parsed by
    :func:`parse_set_argument`) and/or ``(path, value)`` pairs.
    """
    source = one_line(source)
    if overrides is None:
        return
    if isinstance(overrides, str):
        overrides = [overrides]
    items: Iterable[Any] = overrides.items() if _is_map(overrides) else overrides
    try:
        iterator = iter(items)
    except TypeError:
        raise ConfigError(source, "<argument>", "PATH=VALUE overrides", overrides) from None
    for item in iterator:
        if isinstance(item, str):
            path, value = parse_set_argument(item, source=source)
            yield path, value, one_line(item.strip())
        elif isinstance(item, (tuple, list)) and len(item) == 2:
            path = format_path(_tokens(item[0], source))
            yield path, item[1], f"{path}={_compact(item[1])}"
        else:
            raise ConfigError(
                source, "<argument>", "a PATH=VALUE string or a (path, value) pair", item
            )


def apply_overrides(data: Any, overrides: Any, *, source: str = "--set") -> Any:
    """A new document with every override applied in order (wildcards allowed).

    ``overrides``: see :func:`iter_overrides`. Nothing is validated here except that each path
    exists (the last key may be new); re-validate the result (``config.override_system`` does
    both and attributes validation errors to the override that caused them).
    """
    for path, value, _ in iter_overrides(overrides, source=source):
        data = set_path(data, path, value, source=source)
    return _shallow(data) if _is_map(data) or _is_list(data) else data


def _reraise(err: ConfigError, source: str) -> ConfigError:
    plain = f"{err.source}: {err.path or '<root>'}: expected {err.expected}"
    return ConfigError(source, err.path, err.expected, err.got, show_got=str(err) != plain)


def _label(texts: list[str], label: str) -> str:
    def cut(t: str) -> str:
        return t if len(t) <= 80 else t[:77] + "..."

    if len(texts) > 3:
        return f"after {len(texts)} {label} overrides"
    return "after " + ", ".join(f"{label} {cut(t)}" for t in texts)


def override_system(
    system: Any, overrides: Any, *, source: str = "<dict>", label: str = "--set"
) -> dict:
    """Apply overrides (``{path: value}``, ``"PATH=VALUE"`` strings or pairs; wildcards allowed)
    to a system and validate the result (returns the new normalized dict).

    ``source`` names the config; errors follow the convention of the module docstring
    (``label`` replaces ``--set`` in the messages, e.g. ``set`` for a study's fixed overrides).
    """
    source = one_line(source)
    items = list(iter_overrides(overrides, source=label))
    current = system
    touched: list[tuple[str, list[str]]] = []
    for path, value, text in items:
        where = f"{source} ({_label([text], label)})"
        current = with_environment(current, path)
        concrete = expand_path(current, path, source=where, missing_ok=True)
        current = set_path(current, path, value, source=where)
        touched.append((text, concrete))
    try:
        return validate_system(current, source=source)
    except ConfigError as err:
        culprit = [t for t, paths in touched if any(paths_overlap(err.path, p) for p in paths)]
        texts = culprit[-1:] if culprit else [t for t, _ in touched]
        if not texts:
            raise
        raise _reraise(err, f"{source} ({_label(texts, label)})") from None
