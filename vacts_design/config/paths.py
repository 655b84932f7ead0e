"""Key paths into nested config data, e.g. ``quadrotors[1].winches[0].drum_radius``.

Syntax: a key name (``[A-Za-z_][A-Za-z0-9_]*``), then any sequence of ``.key``, ``[i]`` (an
integer index, negative counts from the end), ``[*]`` (every element of a list, in order) and
``['any key']`` (a quoted key, Python string-literal syntax). Whitespace around the whole path
and inside brackets is ignored.

Tokens (:func:`parse_path`) are ``str`` (mapping key), ``int`` (list index) and
:data:`WILDCARD`. Every failure is a one-line :class:`~vacts_design.base.errors.ConfigError`.

Copy-on-write: :func:`set_path` and :func:`apply_overrides` never modify their input; they copy
every container on the way to the value they set and share the untouched sub-trees with the
input (treat results as immutable, or ``copy.deepcopy`` them). A list element reached through a
path is always copied before it is changed, so siblings that the YAML shared through an anchor
(``- *quad``) stay unchanged.
"""

from __future__ import annotations

import ast
import functools
import re
import warnings
from collections.abc import Iterable, Mapping
from typing import Any, TypeGuard

from ..base.errors import ConfigError, Prose, one_line

__all__ = [
    "MAX_DEPTH",
    "WILDCARD",
    "expand_path",
    "format_path",
    "get_path",
    "parse_path",
    "paths_overlap",
    "set_path",
    "tree_copy",
]

#: Deepest nesting of mappings and lists (after alias expansion).
MAX_DEPTH = 64

_EXAMPLE = "quadrotors[0].winches[0].drum_radius"
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_INT = re.compile(r"-?[0-9]+")


class _Wildcard:
    """The ``[*]`` token (a singleton; pickles by reference)."""

    _instance: _Wildcard | None = None

    def __new__(cls) -> _Wildcard:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "WILDCARD"

    def __reduce__(self) -> str:
        return "WILDCARD"


#: The ``[*]`` token of a parsed path.
WILDCARD = _Wildcard()

Token = str | int | _Wildcard


# --------------------------------------------------------------------------------------
# parsing and formatting
# --------------------------------------------------------------------------------------
def parse_path(text: str, *, source: str = "<path>") -> tuple[Token, ...]:
    """Parse a key path into tokens; ConfigError (naming the path) on a syntax error.

    >>> parse_path("quadrotors[1].winches[*].drum_radius")
    ('quadrotors', 1, 'winches', WILDCARD, 'drum_radius')
    """
    if isinstance(text, str):
        try:
            return _parse_valid(text)  # the same paths are parsed for every chunk
        except ConfigError:
            pass  # parsed again below, for the error naming ``source``
    return _parse(text, source)


@functools.lru_cache(maxsize=4096)
def _parse_valid(text: str) -> tuple[Token, ...]:
    return _parse(text, "<path>")


def _parse(text: Any, source: str) -> tuple[Token, ...]:
    source = one_line(source)
    if not isinstance(text, str):
        raise ConfigError(source, "<path>", f"a key path like {_EXAMPLE}", text)
    s = text.strip()
    if not s:
        raise ConfigError(source, "<path>", f"a key path like {_EXAMPLE}", text)

    def fail(pos: int, problem: str) -> ConfigError:
        return ConfigError(
            source,
            one_line(s),
            f"a key path like {_EXAMPLE} ({problem} at character {pos + 1})",
            show_got=False,
        )

    tokens: list[Token] = []
    i, n = 0, len(s)
    while i < n:
        c = s[i]
        if c == "[":
            j = i + 1
            while j < n and s[j] == " ":
                j += 1
            if j >= n:
                raise fail(j, "an index, * or a quoted key inside [...]")
            tok: Token
            if s[j] == "*":
                tok, j = WILDCARD, j + 1
            elif (m := _INT.match(s, j)) is not None:
                tok, j = int(m.group()), m.end()
            elif s[j] in "'\"":
                quote, k = s[j], j + 1
                while k < n and s[k] != quote:
                    k += 2 if s[k] == "\\" else 1
                if k >= n:
                    raise fail(j, "a closing quote")
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        tok = ast.literal_eval(s[j : k + 1])
                except (SyntaxError, ValueError):
                    raise fail(j, "a valid quoted key") from None
                if not isinstance(tok, str):  # pragma: no cover - a quoted literal is a str
                    raise fail(j, "a quoted key")
                j = k + 1
            else:
                raise fail(j, "an index, * or a quoted key inside [...]")
            while j < n and s[j] == " ":
                j += 1
            if j >= n or s[j] != "]":
                raise fail(j, "a closing ]")
            tokens.append(tok)
            i = j + 1
        elif c == ".":
            if not tokens:
                raise fail(i, "a key name before '.'")
            m = _IDENT.match(s, i + 1)
            if m is None:
                raise fail(i + 1, "a key name after '.' (letters, digits, _; use [i] for indices)")
            tokens.append(m.group())
            i = m.end()
        else:
            if tokens:
                raise fail(i, "'.' or '[' between path parts")
            m = _IDENT.match(s, i)
            if m is None:
                raise fail(i, "a key name (letters, digits, _) or [")
            tokens.append(m.group())
            i = m.end()
    return tuple(tokens)


def format_path(tokens: Iterable[Any]) -> str:
    """Canonical text of a token sequence (inverse of :func:`parse_path`); '' for the root."""
    out: list[str] = []
    for t in tokens:
        if t is WILDCARD:
            out.append("[*]")
        elif isinstance(t, bool):
            out.append(f"[{t!r}]")
        elif isinstance(t, int):
            out.append(f"[{t}]")
        elif isinstance(t, str) and _IDENT.fullmatch(t):
            out.append(f".{t}" if out else t)
        elif isinstance(t, str):
            out.append(f"[{t!r}]")
        else:
            out.append(f"[{one_line(repr(t))}]")
    return "".join(out)


def _tokens(path: str | Iterable[Any], source: str) -> tuple[Token, ...]:
    if isinstance(path, str):
        return parse_path(path, source=source)
    try:
        toks = tuple(path)
    except TypeError:
        raise ConfigError(source, "<path>", f"a key path like {_EXAMPLE}", path) from None
    for t in toks:
        if not (
            t is WILDCARD or isinstance(t, str) or (isinstance(t, int) and not isinstance(t, bool))
        ):
            raise ConfigError(source, format_path(toks), "path tokens str, int or WILDCARD", t)
    if not toks:
        raise ConfigError(source, "<path>", f"a key path like {_EXAMPLE}", path)
    return toks


def paths_overlap(a: str, b: str) -> bool:
    """True if concrete path ``a`` is ``b``, inside ``b`` or contains ``b`` (root overlaps all)."""

    def within(x: str, y: str) -> bool:
        return not y or x == y or x.startswith(y + ".") or x.startswith(y + "[")

    return within(a, b) or within(b, a)


# --------------------------------------------------------------------------------------
# walking data
# --------------------------------------------------------------------------------------
_MISSING = object()


def _is_map(x: object) -> TypeGuard[Mapping[Any, Any]]:
    return isinstance(x, Mapping)


def _is_list(x: object) -> TypeGuard[list[Any] | tuple[Any, ...]]:
    return isinstance(x, (list, tuple))


def _what(node: object) -> object:
    if _is_list(node):
        return Prose(f"a list of {len(node)} entries")
    if _is_map(node):
        keys = ", ".join(one_line(k) for k in node)
        return Prose(f"a mapping with keys {keys}" if keys else "an empty mapping")
    return node


def _walk(
    data: Any, tokens: tuple[Token, ...], source: str, missing_ok: bool
) -> list[tuple[tuple, Any]]:
    """Concrete (tokens, value) pairs matched by ``tokens``, in document order (the text of a
    prefix is only formatted for an error message: this is on every chunk's hot path)."""
    frontier: list[tuple[tuple, Any]] = [((), data)]
    last = len(tokens) - 1
    for k, tok in enumerate(tokens):
        nxt: list[tuple[tuple, Any]] = []
        for prefix, node in frontier:
            if tok is WILDCARD:
                if not _is_list(node):
                    raise ConfigError(
                        source, format_path(prefix), "a list to expand [*] over", _what(node)
                    )
                if not node:
                    raise ConfigError(
                        source, format_path(prefix), "a non-empty list to expand [*] over", node
                    )
                nxt.extend(((*prefix, i), child) for i, child in enumerate(node))
            elif isinstance(tok, int):
                if not _is_list(node):
                    raise ConfigError(
                        source, format_path(prefix), f"a list to take [{tok}] from", _what(node)
                    )
                n = len(node)
                idx = tok + n if tok < 0 else tok
                if not 0 <= idx < n:
                    where = format_path(prefix)
                    if n == 0:
                        expected = f"an index, but {where or 'the list'} is empty"
                    else:
                        expected = (
                            f"an index from 0 to {n - 1} ({where or 'the list'} has {n} entries)"
                        )
                    raise ConfigError(source, where, expected, tok)
                nxt.append(((*prefix, idx), node[idx]))
            else:
                if not _is_map(node):
                    raise ConfigError(
                        source,
                        format_path(prefix),
                        f"a mapping to look up key {tok!r} in",
                        _what(node),
                    )
                if tok in node:
                    nxt.append(((*prefix, tok), node[tok]))
                elif missing_ok and k == last:
                    nxt.append(((*prefix, tok), _MISSING))
                else:
                    keys = ", ".join(one_line(x) for x in node)
                    expected = (
                        f"one of the keys {keys}" if keys else "a key, but the mapping is empty"
                    )
                    raise ConfigError(source, format_path(prefix), expected, tok)
        frontier = nxt
    return frontier


def expand_path(
    data: Any, path: str | Iterable[Any], *, source: str = "<dict>", missing_ok: bool = False
) -> list[str]:
    """Concrete paths matched by ``path`` (``[*]`` expanded in document order, negative indices
    resolved).

    ConfigError if a key or index does not exist: the error's key path is the longest valid
    prefix, and the message lists the available keys or the list length. With
    ``missing_ok=True`` the *last* key may be missing from its mapping (what :func:`set_path`
    needs to add a key).
    """
    source = one_line(source)
    return [format_path(p) for p, _ in _walk(data, _tokens(path, source), source, missing_ok)]


def get_path(data: Any, path: str | Iterable[Any], *, source: str = "<dict>") -> Any:
    """The value at ``path`` (not a copy); with a ``[*]`` a list of the values, in order."""
    source = one_line(source)
    tokens = _tokens(path, source)
    if WILDCARD not in tokens:  # a concrete path: walk it directly (hot: build_system)
        node = data
        try:
            for tok in tokens:
                if isinstance(tok, int) and not isinstance(node, list | tuple):
                    raise TypeError
                if isinstance(tok, int) and tok < 0:
                    raise IndexError
                node = node[tok]
            return node
        except (KeyError, IndexError, TypeError):
            pass  # _walk raises the ConfigError that says why
    found = _walk(data, tokens, source, False)
    if any(t is WILDCARD for t in tokens):
        return [v for _, v in found]
    return found[0][1]


def tree_copy(value: Any) -> Any:
    """Deep copy of plain data (mappings, lists, scalars) that shares nothing (unlike
    copy.deepcopy, which keeps the sharing of anchors, and takes 4x as long); tuples become
    lists."""
    if _is_map(value):
        return {k: tree_copy(v) for k, v in value.items()}
    if _is_list(value):
        return [tree_copy(v) for v in value]
    return value


def _shallow(node: Any) -> Any:
    return dict(node) if _is_map(node) else list(node)


def set_path(data: Any, path: str | Iterable[Any], value: Any, *, source: str = "<dict>") -> Any:
    """A new document with ``value`` at ``path`` (every match of a ``[*]``); ``data`` is untouched.

    The last key may be new (validation then refuses it if the schema does not know it);
    every other key and index must exist. Each target receives its own copy of ``value``.
    """
    source = one_line(source)
    tokens = _tokens(path, source)
    targets = _walk(data, tokens, source, True)
    root = _shallow(data)
    fresh = {id(root)}
    for concrete, _ in targets:
        node = root
        for tok in concrete[:-1]:
            child = node[tok]
            if id(child) not in fresh:
                child = _shallow(child)
                fresh.add(id(child))
                node[tok] = child
            node = child
        node[concrete[-1]] = tree_copy(value)
    return root
