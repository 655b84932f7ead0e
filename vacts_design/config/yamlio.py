"""Safe YAML loading: plain data only, a one-line ``ConfigError`` on any failure.

Only the tags :class:`yaml.SafeLoader` knows are accepted (``!!python/object...`` and custom tags
are rejected before anything is constructed); anchors, aliases and merge keys (``<<: *base``)
work; duplicate mapping keys, recursive aliases, alias bombs (documents that expand to more
than :data:`MAX_NODES` nodes) and nesting deeper than :data:`MAX_DEPTH` are rejected.

Every failure is a ``ConfigError`` whose message is one line naming the file:

- file problems (missing, a directory, unreadable, too large, not UTF-8) have the key path
  ``<file>``;
- YAML syntax errors have the key path ``line L, column C`` (1-based);
- problems found while composing (duplicate key, forbidden tag, bad merge) name the key path
  *and* the line and column.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from ..base.errors import ConfigError, Prose, one_line
from .paths import MAX_DEPTH, format_path

__all__ = [
    "MAX_DEPTH",
    "MAX_FILE_BYTES",
    "MAX_NODES",
    "StrictSafeLoader",
    "YamlProblem",
    "dump_yaml",
    "load_yaml",
    "loads_yaml",
    "parse_yaml_value",
]

#: Largest file :func:`load_yaml` reads (bytes).
MAX_FILE_BYTES = 2 * 1024 * 1024
#: Largest number of nodes a document may have once its aliases are expanded.
MAX_NODES = 100_000

_MERGE_TAG = "tag:yaml.org,2002:merge"
_VALUE_TAG = "tag:yaml.org,2002:value"
_KEY_TAGS = {_MERGE_TAG, _VALUE_TAG}
_KEY = object()
_CHECKED_SCALARS = {
    f"tag:yaml.org,2002:{t}" for t in ("int", "float", "bool", "null", "timestamp", "binary")
}  # path token while a mapping key itself is being composed


def short_tag(tag: str | None) -> str:
    if tag is None:
        return "?"
    if tag.startswith("tag:yaml.org,2002:"):
        return "!!" + tag[len("tag:yaml.org,2002:") :]
    return tag


def _mark_text(mark: Any) -> str:
    if mark is None:
        return ""
    return f"line {mark.line + 1}, column {mark.column + 1}"


class YamlProblem(yaml.MarkedYAMLError):
    """Raised by :class:`StrictSafeLoader` for a well-formed document it refuses.

    Carries the key path (tuple of tokens), what was expected and what was found.
    """

    def __init__(self, key_path: tuple, expected: str, got: object, mark: Any):
        super().__init__(
            context=None, context_mark=None, problem=f"expected {expected}", problem_mark=mark
        )
        self.key_path = key_path
        self.expected = expected
        self.got = got


class StrictSafeLoader(yaml.SafeLoader):
    """:class:`yaml.SafeLoader` that refuses duplicate keys, unknown tags and deep nesting.

    Usable directly (``yaml.load(text, Loader=StrictSafeLoader)``): refused documents raise
    :class:`YamlProblem`. :func:`loads_yaml` adds alias-bomb and recursion checks.

    Floats also follow YAML 1.2: ``1e-6`` and ``4E5`` are numbers (YAML 1.1 and plain
    ``yaml.safe_load`` would read them as strings).
    """

    def __init__(self, stream: Any):
        super().__init__(stream)
        self._vpath: list = []

    # -- path tracking -----------------------------------------------------------------
    def _key_path(self) -> tuple:
        return tuple(t for t in self._vpath if t is not None and t is not _KEY)

    def compose_node(self, parent: Node | None, index: Any) -> Node:
        token: object
        if parent is None:
            token = None
        elif isinstance(index, int):
            token = index
        elif index is None:
            token = _KEY
        elif isinstance(index, ScalarNode):
            token = index.value
        else:
            token = "<complex key>"
        self._vpath.append(token)
        try:
            if len(self._vpath) > MAX_DEPTH + 1:
                raise YamlProblem(
                    self._key_path(),
                    f"at most {MAX_DEPTH} levels of nesting",
                    Prose("deeper nesting"),
                    self.peek_event().start_mark,
                )
            is_alias = self.check_event(yaml.AliasEvent)
            node = super().compose_node(parent, index)
            assert node is not None  # PyYAML's compose_node returns a node or raises
            if not is_alias:
                self._check_tag(node, key=token is _KEY)
                if isinstance(node, ScalarNode) and node.tag in _CHECKED_SCALARS:
                    self._check_scalar(node)
            return node
        finally:
            self._vpath.pop()

    def _check_tag(self, node: Node, *, key: bool) -> None:
        tag = node.tag
        if tag in self.yaml_constructors and tag is not None:
            return
        if key and tag in _KEY_TAGS:
            return
        raise YamlProblem(
            self._key_path(),
            "plain YAML data (no object or custom tags)",
            Prose(f"tag {short_tag(tag)!r}"),
            node.start_mark,
        )

    def _check_scalar(self, node: ScalarNode) -> None:
        """Construct a non-string scalar now, so that a bad ``!!int abc`` is reported with its
        key path and line (construction itself has no marks)."""
        try:
            self.construct_object(node)
        except Exception:
            raise YamlProblem(
                self._key_path(),
                f"a valid {short_tag(node.tag)} value",
                Prose(repr(node.value)),
                node.start_mark,
            ) from None

    def compose_mapping_node(self, anchor: Any) -> MappingNode:
        node = super().compose_mapping_node(anchor)
        here = self._key_path()
        seen: dict = {}
        for key_node, value_node in node.value:
            if key_node.tag == _MERGE_TAG:
                self._check_merge(value_node, here)
                key: Any = "<<"
            elif key_node.tag == _VALUE_TAG:
                key = key_node.value
            elif not isinstance(key_node, ScalarNode):
                raise YamlProblem(
                    here,
                    "plain scalar keys (no list or mapping used as a key)",
                    Prose(f"a {key_node.id} key"),
                    key_node.start_mark,
                )
            else:
                key = self.construct_object(key_node)
            try:
                first = seen.get(key)
            except TypeError:  # pragma: no cover - scalars are hashable
                first = None
            if first is not None:
                raise YamlProblem(
                    (*here, key_node.value),
                    f"each key once per mapping ({_mark_text(key_node.start_mark)}"
                    f" repeats the key of {_mark_text(first)})",
                    Prose(f"duplicate key {key_node.value!r}"),
                    None,
                )
            try:
                seen[key] = key_node.start_mark
            except TypeError:  # pragma: no cover
                pass
        return node

    def flatten_mapping(self, node: MappingNode) -> None:
        """Resolve merge keys correctly (PyYAML 6.0's own version drops a key that a merged
        mapping overrides after a nested merge: ``b: &b {<<: *a, x: 2}``, ``c: {<<: *b}``
        gave ``c.x`` from ``a``). Explicit keys win over merged ones, and among the
        mappings of ``<<: [*p, *q]`` the earlier one wins, as the YAML merge spec says."""
        node.value = self._flat_pairs(node)

    def _flat_pairs(self, node: MappingNode) -> list:
        sources: list = []
        explicit: list = []
        for key_node, value_node in node.value:
            if key_node.tag == _MERGE_TAG:
                subs = value_node.value if isinstance(value_node, SequenceNode) else [value_node]
                for sub in subs:
                    if not isinstance(sub, MappingNode):
                        raise yaml.constructor.ConstructorError(
                            None,
                            None,
                            f"expected a mapping to merge, found a {sub.id}",
                            sub.start_mark,
                        )
                sources.extend(subs)
            else:
                if key_node.tag == _VALUE_TAG:
                    key_node.tag = "tag:yaml.org,2002:str"
                explicit.append((key_node, value_node))
        if not sources:
            return explicit
        merged: dict = {}
        for sub in sources:
            # within one flattened mapping the later pair wins; across sources the earlier one
            own: dict = {}
            for pair in self._flat_pairs(sub):
                own[self._key_id(pair[0])] = pair
            for key, pair in own.items():
                merged.setdefault(key, pair)
        return [*merged.values(), *explicit]

    def _key_id(self, key_node: Node) -> Any:
        if isinstance(key_node, ScalarNode):
            try:
                key = self.construct_object(key_node)
                hash(key)
                return key
            except Exception:  # pragma: no cover - scalar keys are hashable
                pass
        return ("<node>", id(key_node))

    def _check_merge(
        self, value_node: ScalarNode | SequenceNode | MappingNode, here: tuple
    ) -> None:
        nodes = value_node.value if isinstance(value_node, SequenceNode) else [value_node]
        for sub in nodes:
            if not isinstance(sub, MappingNode):
                raise YamlProblem(
                    (*here, "<<"),
                    "a mapping or a list of mappings to merge (<<: *anchor)",
                    Prose(f"a {sub.id}"),
                    sub.start_mark,
                )


StrictSafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def _check_graph(root: Node) -> None:
    """Reject recursive aliases, alias bombs and too deep (expanded) nesting.

    Iterative post-order walk over the node graph with memoised (size, depth) per node.
    """
    memo: dict[int, tuple[int, int]] = {}
    on_stack: set[int] = set()
    # frames: (node, path, children iterator, accumulated size, max child depth)
    stack: list[list] = [[root, (), None, 1, 0]]
    on_stack.add(id(root))
    while stack:
        frame = stack[-1]
        node, path = frame[0], frame[1]
        if frame[2] is None:
            if isinstance(node, MappingNode):
                children = []
                for k, v in node.value:
                    tok = k.value if isinstance(k, ScalarNode) else "<complex key>"
                    children.append((k, path))
                    children.append((v, (*path, tok)))
            elif isinstance(node, SequenceNode):
                children = [(v, (*path, i)) for i, v in enumerate(node.value)]
            else:
                children = []
            frame[2] = iter(children)
        advanced = False
        for child, cpath in frame[2]:
            cid = id(child)
            if cid in memo:
                size, depth = memo[cid]
                frame[3] += size
                frame[4] = max(frame[4], depth)
                if frame[3] > MAX_NODES:
                    raise YamlProblem(
                        cpath,
                        f"a document of at most {MAX_NODES} nodes once aliases are expanded",
                        Prose("more (alias bomb?)"),
                        child.start_mark,
                    )
                continue
            if cid in on_stack:
                raise YamlProblem(
                    cpath,
                    "no recursive alias (an anchor used inside itself)",
                    Prose("a recursive alias"),
                    child.start_mark,
                )
            on_stack.add(cid)
            stack.append([child, cpath, None, 1, 0])
            advanced = True
            break
        if advanced:
            continue
        stack.pop()
        on_stack.discard(id(node))
        size = frame[3]
        depth = frame[4] + (1 if isinstance(node, (MappingNode, SequenceNode)) else 0)
        if depth > MAX_DEPTH:
            raise YamlProblem(
                path,
                f"at most {MAX_DEPTH} levels of nesting once aliases are expanded",
                Prose(f"{depth} levels"),
                node.start_mark,
            )
        memo[id(node)] = (size, depth)
        if stack:
            parent = stack[-1]
            parent[3] += size
            parent[4] = max(parent[4], depth)
            if parent[3] > MAX_NODES:
                raise YamlProblem(
                    path,
                    f"a document of at most {MAX_NODES} nodes once aliases are expanded",
                    Prose("more (alias bomb?)"),
                    node.start_mark,
                )


def _join(prefix: str, tokens: tuple = ()) -> str:
    """``prefix`` (an already formatted key path) followed by ``tokens``."""
    rest = format_path(tokens)
    if not prefix or not rest:
        return prefix or rest
    return prefix + ("" if rest.startswith("[") else ".") + rest


def _compose(text: str, source: str, prefix: str, what: str) -> Node | None:
    """Compose ``text`` into a checked node graph; ConfigError on any problem."""
    loader = None
    try:
        loader = StrictSafeLoader(text)
        node = loader.get_single_node()
        if node is not None:
            _check_graph(node)
        return node
    except YamlProblem as exc:
        where = _mark_text(exc.problem_mark)
        expected = exc.expected + (f" ({where})" if where else "")
        tokens = exc.key_path
        path = _join(prefix, tokens[:12]) + ("[...]" if len(tokens) > 12 else "")
        raise ConfigError(source, path, expected, exc.got) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or "invalid YAML"
        if exc.context and exc.context.startswith("expected a single document"):
            problem = "a second document (one document per file)"
        elif exc.context and exc.problem and exc.problem.startswith(("but ", "second ")):
            problem = f"{exc.context}, {exc.problem}"
        raise _syntax_error(source, prefix, mark, what, problem) from None
    except yaml.reader.ReaderError as exc:
        ch = exc.character
        ch_text = repr(chr(ch)) if isinstance(ch, int) else repr(ch)
        pos = exc.position if isinstance(exc.position, int) else 0
        mark = yaml.Mark(
            "",
            pos,
            text.count("\n", 0, pos),
            pos - (text.rfind("\n", 0, pos) + 1),
            None,
            None,  # type: ignore[arg-type]  # types-PyYAML: PyYAML's own marks have pointer None
        )
        raise _syntax_error(
            source, prefix, mark, what, f"unacceptable character {ch_text}"
        ) from None
    except yaml.YAMLError as exc:
        raise _syntax_error(source, prefix, None, what, str(exc)) from None
    except RecursionError:
        raise ConfigError(
            source,
            _join(prefix) or "<root>",
            f"at most {MAX_DEPTH} levels of nesting",
            Prose("deeper nesting"),
        ) from None
    finally:
        if loader is not None:
            loader.dispose()


def _syntax_error(source: str, prefix: str, mark: Any, what: str, problem: str) -> ConfigError:
    where = _mark_text(mark)
    if prefix:
        path = _join(prefix)
        expected = f"{what}" + (f" ({where})" if where else "")
    else:
        path = where or "<file>"
        expected = what
    return ConfigError(source, path, expected, Prose(one_line(problem)))


def _construct(node: Node, source: str, prefix: str, what: str) -> Any:
    loader = StrictSafeLoader("")  # the stream is not needed to construct a composed node
    try:
        return loader.construct_document(node)
    except RecursionError:
        raise ConfigError(
            source,
            _join(prefix) or "<root>",
            f"at most {MAX_DEPTH} levels of nesting",
            Prose("deeper nesting"),
        ) from None
    except Exception as exc:  # any constructor failure of a *safe* tag (bad !!int, merge...)
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc) or type(exc).__name__
        raise _syntax_error(source, prefix, mark, what, problem) from None
    finally:
        loader.dispose()


def loads_yaml(text: str, source: str = "<string>") -> Any:
    """Parse one YAML document from ``text`` safely; ConfigError naming ``source`` on failure.

    An empty document (nothing, only comments, or a bare ``null``) is an error.
    """
    source = one_line(source)
    if not isinstance(text, str):
        raise ConfigError(source, "<file>", "YAML text", text)
    node = _compose(text, source, "", "valid YAML syntax")
    if node is None or node.tag == "tag:yaml.org,2002:null":
        raise ConfigError(source, "<root>", "a YAML document", Prose("an empty document"))
    return _construct(node, source, "", "valid YAML syntax")


def parse_yaml_value(text: str, *, source: str = "--set", path: str = "") -> Any:
    """Parse a ``--set`` VALUE as one safe YAML value; errors name ``source`` and ``path``.

    ``null`` (or ``~``) gives None; an empty VALUE is refused (write ``null``).
    """
    source = one_line(source)
    if not isinstance(text, str):
        raise ConfigError(source, path, "a YAML value", text)
    if not text.strip():
        raise ConfigError(source, path, "a YAML value after '=' (write null for none)", text)
    node = _compose(text, source, path, "a valid YAML value")
    if node is None:
        raise ConfigError(source, path, "a YAML value after '=' (write null for none)", text)
    return _construct(node, source, path, "a valid YAML value")


def load_yaml(path: str | os.PathLike) -> Any:
    """Load one YAML file safely (see the module docstring); ConfigError naming the file."""
    source = one_line(os.fspath(path)) if isinstance(path, (str, os.PathLike)) else repr(path)
    if not isinstance(path, (str, os.PathLike)):
        raise ConfigError("<path>", "<file>", "a file name", path)
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise ConfigError(
            source, "<file>", "an existing YAML file", Prose("no such file or directory")
        ) from None
    except OSError as exc:
        raise ConfigError(
            source, "<file>", "a readable YAML file", Prose(one_line(exc.strerror or exc))
        ) from None
    if p.is_dir():
        raise ConfigError(source, "<file>", "a YAML file", Prose("a directory"))
    if not p.is_file():
        raise ConfigError(source, "<file>", "a regular YAML file", Prose("a special file"))
    if st.st_size > MAX_FILE_BYTES:
        raise ConfigError(
            source,
            "<file>",
            f"a YAML file of at most {MAX_FILE_BYTES} bytes",
            Prose(f"{st.st_size} bytes"),
        )
    try:
        with open(p, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(
            source, "<file>", "a readable YAML file", Prose(one_line(exc.strerror or exc))
        ) from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(
            source, "<file>", f"a YAML file of at most {MAX_FILE_BYTES} bytes", Prose("more")
        )
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            source,
            "<file>",
            "a UTF-8 text file",
            Prose(f"undecodable byte 0x{raw[exc.start]:02x} at offset {exc.start}"),
        ) from None
    if "\x00" in text:
        raise ConfigError(
            source,
            "<file>",
            "a UTF-8 text file",
            Prose(f"a NUL byte at offset {text.index(chr(0))} (binary data?)"),
        )
    if not text.strip():
        raise ConfigError(source, "<root>", "a YAML document", Prose("an empty file"))
    return loads_yaml(text, source)


#: PyYAML's emitter in C (libyaml) where PyYAML was built with it, 3-4x faster (an
#: optimisation writes a config per optimum: 2.3 instead of 7.9 ms each here).  For
#: printable text it writes what the pure-Python emitter writes (a test compares them);
#: it escapes characters beyond the Basic Multilingual Plane and refuses lone surrogates,
#: which the pure-Python one then writes.
_DUMPER: Any = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
_OPTIONS: dict[str, Any] = {"sort_keys": False, "default_flow_style": None, "allow_unicode": True}


def dump_yaml(data: Any) -> str:
    """Plain data as block YAML (keys in order, flow style for lists of scalars)."""
    try:
        return yaml.dump(data, Dumper=_DUMPER, **_OPTIONS)
    except UnicodeEncodeError:  # a lone surrogate: libyaml writes UTF-8 only
        return yaml.dump(data, Dumper=yaml.SafeDumper, **_OPTIONS)
