"""The house style of every HTML page the tool writes: Jinja2 templates with autoescaping.

Every page (the study report, the explorer, the optimisation and maneuver reports) extends
``templates/base.html.j2``: one stylesheet (``house.css``), a Content-Security-Policy that
forbids fetching anything from the network, and the page script (``house.js``) that records on
``<body>`` how many images decoded (``data-images-ok`` / ``data-images-total``) and how many
resources the page fetched (``data-fetched``), which the headless-browser tests read.

Templates are autoescaped (``select_autoescape`` on ``.j2``): values are text unless a caller
marks a trusted fragment with :class:`markupsafe.Markup`.  Undefined names are errors, so a
misspelt variable fails the report's tests instead of rendering as nothing.

Every number a report writes goes through :func:`fmt` (the template filter ``fmt`` too):
significant digits, one rule for fixed and scientific notation, ``—`` for a missing value.
A table column goes through :func:`fmt_column` (a whole table through :func:`fmt_table`):
all its numbers in one notation, so that a column compares by eye (``2.462e-03`` above
``7.386e-04``, not ``0.002462``).  Columns of one quantity only: a key-value table, or a
table whose rows are different quantities, formats each value (or row) on its own.
"""

from __future__ import annotations

import base64
import math
import os
import tempfile
from collections.abc import Container, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import jinja2
import numpy as np
from markupsafe import Markup

__all__ = [
    "CSP",
    "FIXED_MIN_EXPONENT",
    "Markup",
    "Notation",
    "column_notation",
    "count",
    "data_uri",
    "environment",
    "fmt",
    "fmt_column",
    "fmt_table",
    "render",
    "write_page",
]

#: What a page may load: nothing from the network; inline styles and scripts; images
#: embedded as ``data:`` URIs.  Pages with their own needs (the explorer's plotly.js, which
#: builds WebGL shaders) pass ``csp=`` to :func:`render`.
CSP = (
    "default-src 'none'; img-src data:; style-src 'unsafe-inline'; "
    "script-src 'unsafe-inline'; base-uri 'none'; form-action 'none'"
)


#: The two notations of :func:`fmt`: ``0.002462`` and ``2.462e-03``.
Notation = Literal["fixed", "scientific"]

#: The smallest decimal exponent written in fixed notation (``0.001``): smaller numbers
#: (rounded to the digits shown) are scientific, and so are those with more integer digits
#: than significant digits.
FIXED_MIN_EXPONENT = -3


def _exponent(v: float, digits: int) -> int:
    """The decimal exponent of ``v`` rounded to ``digits`` significant digits (9.9996 → 1)."""
    return int(f"{v:.{digits - 1}e}".rpartition("e")[2])


def _own_notation(v: float, digits: int) -> Notation:
    e = _exponent(v, digits)
    return "fixed" if FIXED_MIN_EXPONENT <= e < digits else "scientific"


def _numbers(values: Iterable[Any]) -> Iterator[float]:
    """The finite non-zero floats of ``values``, lists and arrays among them opened."""
    for v in values:
        if isinstance(v, (list, tuple, np.ndarray)):
            yield from _numbers(v)
        elif isinstance(v, (float, np.floating)) and math.isfinite(v) and v != 0:
            yield float(v)


def _significant(values: Iterable[Any], digits: int) -> list[float]:
    """The numbers of ``values`` (as :func:`_numbers`) that carry the column's scale: all but
    those below ``10**-digits`` of its largest magnitude (an azimuth of 3.2e-05° beside
    179.9°: zero to the digits the column shows)."""
    nums = list(_numbers(values))
    if not nums:
        return []
    floor = max(abs(v) for v in nums) * 10.0**-digits
    return [v for v in nums if abs(v) >= floor]


def column_notation(values: Iterable[Any], digits: int = 4) -> Notation:
    """The one notation of a column of ``values``: scientific when any of its significant
    numbers needs it (magnitude below ``10**FIXED_MIN_EXPONENT``, or ``10**digits`` and
    above), fixed otherwise.  Text, integers, booleans, zeros, NaN and infinities do not
    count; lists are opened; a number below ``10**-digits`` of the column's largest does not
    count either (in a fixed column it keeps its own notation: ``179.9`` above ``3.2e-05``,
    not ``1.799e+02`` above ``3.2e-05``)."""
    return (
        "scientific"
        if any(_own_notation(v, digits) == "scientific" for v in _significant(values, digits))
        else "fixed"
    )


def fmt(
    value: Any, digits: int = 4, *, zeros: bool = False, notation: Notation | None = None
) -> str:
    """A value as a researcher reads it: numbers to ``digits`` significant digits.

    - floats: fixed notation (``0.4405``, ``406.2``) from ``10**FIXED_MIN_EXPONENT`` to
      ``10**digits``, scientific (``7.386e-04``, ``1.545e+04``) outside, unless ``notation``
      imposes one (a column's: :func:`column_notation`, as :func:`fmt_column` does);
      with ``notation="fixed"`` a number below ``10**FIXED_MIN_EXPONENT`` stays scientific
      (in a column of fixed notation, only a negligible one is: :func:`column_notation`);
      ``0`` for zero; trailing zeros dropped (``2.27``, ``2e-04``) unless ``zeros`` keeps
      them, so that the values of a column show the same digits (``2.270``, ``2.000e-04``);
    - None and NaN ``—``, infinities ``∞`` / ``−∞``; booleans ``yes`` / ``no``; integers
      as they are (``count`` writes thousands separators);
    - lists, tuples and arrays ``[a, b, c]``, their numbers in one notation;
    - text (a :class:`~markupsafe.Markup` fragment too) unchanged, anything else ``str()``.
    """
    if value is None:
        return "—"
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return _float(float(value), digits, zeros, notation)
    if isinstance(value, (list, tuple, np.ndarray)):
        items = list(value)
        nt = notation or column_notation(items, digits)
        return "[" + ", ".join(fmt(x, digits, zeros=zeros, notation=nt) for x in items) + "]"
    return str(value)


def _float(v: float, digits: int, zeros: bool, notation: Notation | None) -> str:
    if math.isnan(v):
        return "—"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    if v == 0:
        return "0"
    own = _own_notation(v, digits)
    small = own == "scientific" and _exponent(v, digits) < FIXED_MIN_EXPONENT
    if (notation or own) == "scientific" or small:
        mantissa, _, exp = f"{v:.{digits - 1}e}".partition("e")
        return (mantissa if zeros else _strip(mantissa)) + "e" + exp
    text = f"{v:.{max(digits - 1 - _exponent(v, digits), 0)}f}"
    return text if zeros else _strip(text)


def _strip(text: str) -> str:
    """``2.2700`` → ``2.27``, ``50.00`` → ``50``."""
    return text.rstrip("0").rstrip(".") if "." in text else text


def fmt_column(values: Sequence[Any], digits: int = 4, *, zeros: bool = False) -> list[str]:
    """The cells of a table column: each value as :func:`fmt` gives it, all numbers in the
    column's one :func:`column_notation` (``2.462e-03`` above ``7.386e-04``, not
    ``0.002462``)."""
    nt = column_notation(values, digits)
    return [fmt(v, digits, zeros=zeros, notation=nt) for v in values]


def fmt_table(
    rows: Sequence[Sequence[Any]], digits: int = 4, *, zeros: Container[int] = ()
) -> list[list[str]]:
    """The rows of a table with every column as :func:`fmt_column` gives it (the columns
    whose index is in ``zeros`` keep trailing zeros); text cells stay as they are."""
    columns = [
        fmt_column(col, digits, zeros=j in zeros) for j, col in enumerate(zip(*rows, strict=True))
    ]
    return [list(r) for r in zip(*columns, strict=True)] if columns else [[] for _ in rows]


def count(value: Any) -> str:
    """A count (designs, rows, points per second) with thousands separators: ``1,000,000``."""
    return f"{round(float(value)):,}"


def data_uri(payload: bytes, mime: str = "image/png") -> str:
    """``payload`` as a ``data:`` URI (figures are embedded, never fetched)."""
    return f"data:{mime};base64,{base64.b64encode(payload).decode('ascii')}"


_ENV: jinja2.Environment | None = None


def _bytecode_cache() -> jinja2.BytecodeCache | None:
    """Compiled templates kept between commands, in ``$XDG_CACHE_HOME/vacts_design/templates``
    (``~/.cache/...``); None when that directory cannot be made.

    Compiling the report's templates costs ~0.05 s of every ``vacts report``.  Jinja2 keys
    each entry by the template's name and a checksum of its source (and its own and
    Python's versions), so an edited template is compiled again; an entry is written to a
    temporary file and renamed, so concurrent reports share the directory safely."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    where = os.path.join(base, "vacts_design", "templates")
    try:
        os.makedirs(where, mode=0o700, exist_ok=True)
        if not os.access(where, os.W_OK | os.X_OK):
            return None
    except OSError:
        return None
    return jinja2.FileSystemBytecodeCache(where)


def environment() -> jinja2.Environment:
    """The one Jinja2 environment of the package (templates from ``report/templates``)."""
    global _ENV
    if _ENV is None:
        env = jinja2.Environment(
            loader=jinja2.PackageLoader("vacts_design.report", "templates"),
            bytecode_cache=_bytecode_cache(),
            autoescape=jinja2.select_autoescape(enabled_extensions=("j2", "html")),
            undefined=jinja2.StrictUndefined,
            trim_blocks=True,
            lstrip_blocks=True,
            keep_trailing_newline=True,
        )
        env.filters["fmt"] = fmt
        env.filters["count"] = count
        env.filters["data_uri"] = data_uri
        _ENV = env
    return _ENV


def render(template: str, context: Mapping[str, Any] | None = None, **kw: Any) -> str:
    """Render ``templates/TEMPLATE`` with ``context`` (and keyword values).

    The base template needs ``title``, ``kind`` (``'study report'``, ...), ``version``
    and ``sections`` (``[(id, title), ...]``, the table of contents); ``csp`` defaults to
    :data:`CSP`.
    """
    values: dict[str, Any] = {"csp": CSP, "lead": "", **(context or {}), **kw}
    return environment().get_template(template).render(values)


def write_page(path: str | os.PathLike[str], text: str | Sequence[bytes]) -> Path:
    """Write ``text`` (or UTF-8 ``bytes`` parts, one after the other) to ``path``
    atomically (a temporary file renamed into place)."""
    out = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}-", suffix=out.suffix, dir=out.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            if isinstance(text, str):
                fh.write(text.encode("utf-8"))
            else:
                for part in text:
                    fh.write(part)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
