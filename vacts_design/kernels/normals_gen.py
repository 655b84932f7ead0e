"""Source of :mod:`vacts_design.kernels.normals`: the facet normals of common shapes unrolled.

:func:`vacts_design.kernels.fused._normals` computes the facet normals of one design by
walking the Laplace-expansion tables of :func:`vacts_design.model.margin.fused_tables`: every
term reads two table entries (signed indices, each with numba's wrap-around test), so that
for the 6-cable rigid body (810 terms) it costs ~25 instructions per multiplication.
:func:`source` writes the same walk out as straight-line code for given tables, one
function per shape: the same products, summed in the same order with the same signs (a
product by ±1 is an exact negation, and ``a + (-b)`` is ``a - b`` bit for bit), so the
normals are the table walk's bit for bit, with every minor in a register.

Plain Python (no numba): ``tests/kernels/test_normals.py`` checks that
:mod:`~vacts_design.kernels.normals` is what :func:`source` writes for
:data:`SHAPES` (``VACTS_UPDATE_GENERATED=1`` writes it again) and that it equals the walk.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["SHAPES", "source"]

#: The (d, m) written out: the point mass with 3 to 8 cables, the rigid body with 6.
SHAPES = tuple((3, m) for m in range(3, 9)) + ((6, 6),)

# header entries of the tables (kernels.fused: _T_D, _T_M, _T_NF, _T_N1, _T_NLEV, _T_FIRST,
# _T_LEV, _T_PERM, _T_SIGN)
_D, _M, _NF, _N1, _NLEV, _FIRST, _LEV, _PERM, _SIGN = 0, 1, 2, 5, 6, 8, 9, 10, 11

_HEAD = '''"""Facet normals of common (d, m) unrolled (generated: do not edit).

Written by :func:`vacts_design.kernels.normals_gen.source` from
:func:`vacts_design.model.margin.fused_tables`; ``VACTS_UPDATE_GENERATED=1 pytest
tests/kernels/test_normals.py`` writes it again.  Each function computes what
:func:`vacts_design.kernels.fused._normals` computes for its shape, bit for bit.
"""

from numba import njit

from .box_ls import LEAF

__all__ = ["unrolled_normals"]
'''


def _function(tab: np.ndarray) -> tuple[str, str]:
    """The name and source of the unrolled normals of one shape's tables."""
    t = [int(x) for x in tab]
    d, m, nF, n1, nlev = t[_D], t[_M], t[_NF], t[_N1], t[_NLEV]
    name = f"_normals_{d}_{m}"
    lines = ["", "", "@njit(**LEAF)", f"def {name}(Wt, N):"]
    prev = [f"Wt[{t[t[_FIRST] + e]}]" for e in range(n1)]  # level 1: entries of W
    pos = t[_LEV]
    for lev in range(nlev):
        k, ne = t[pos], t[pos + 1]
        s0 = t[pos + 2] != 0
        s1 = k > 1 and t[pos + 3] != 0
        terms = pos + 2 + k
        cur = []
        for e in range(ne):
            at = terms + 2 * k * e
            expr = ""
            for j in range(k):
                prod = f"Wt[{t[at + 2 * j]}] * {prev[t[at + 2 * j + 1]]}"
                if j == 0:
                    expr = prod if s0 else f"-({prod})"
                else:
                    plus = s1 if (j - 1) % 2 == 0 else not s1
                    expr += (" + " if plus else " - ") + prod
            var = f"e{lev + 2}_{e}"
            lines.append(f"    {var} = {expr}")
            cur.append(var)
        pos = terms + 2 * k * ne
        prev = cur
    for i in range(d):
        row = t[t[_PERM] + i]
        negative = t[t[_SIGN] + i] < 0
        for f in range(nF):
            value = prev[row * nF + f]
            lines.append(f"    N[{i * nF + f}] = {'-' if negative else ''}{value}")
    return name, "\n".join(lines) + "\n"


def source(tables: Mapping[tuple[int, int], np.ndarray]) -> str:
    """The module :mod:`vacts_design.kernels.normals` for the tables of each shape (d, m)."""
    parts = [_HEAD]
    names = []
    for (d, m), tab in tables.items():
        name, text = _function(np.asarray(tab))
        assert (int(tab[_D]), int(tab[_M])) == (d, m)
        names.append((d, m, name))
        parts.append(text)
    body = [
        "",
        "",
        "@njit(**LEAF)",
        "def unrolled_normals(d, m, Wt, N):",
        '    """The facet normals of a written-out shape into ``N``; False for another shape."""',
    ]
    for d, m, name in names:
        body += [f"    if d == {d} and m == {m}:", f"        {name}(Wt, N)", "        return True"]
    body.append("    return False")
    parts.append("\n".join(body) + "\n")
    return "".join(parts)
