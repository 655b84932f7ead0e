"""Parameter rows of the compiled tension kernel: the column layout, the packing of per-design
arrays into a constant row plus varying columns, and the entries of a result row.

Plain numpy (no numba): :mod:`vacts_design.model.tension` packs the problems and unpacks the
results without loading the compiler; :mod:`vacts_design.kernels.tension_search` reads the rows.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CLASSIFY_STEP", "LAYOUT", "RESULT", "SCAN_MIN", "Packed", "pack"]

#: The limit binding at an interval end is read this far (N) outside the end, so that the
#: numpy and compiled paths (whose ends agree to ~1e-12 N) classify ties alike.
CLASSIFY_STEP = 1e-9

#: Column layout of the packed parameter rows.
LAYOUT: dict[str, int | slice] = {
    "u": slice(0, 3),
    "cos": 3,
    "sin": 4,
    "w": 5,
    "g": 6,
    "mass": 7,
    "x_G": slice(8, 11),
    "b": slice(11, 15),  # reciprocals 1 / b_k
    "A": slice(15, 27),
    "fmin": 27,
    "fmax": 28,
    "kind": 29,
    "point": slice(30, 33),
    "offset": slice(33, 36),
    "R_w": slice(36, 45),
    "r_d": 45,
    "x_off": 46,
    "wind": 47,
    "tau_max": 48,
    "tmin": 49,
    "tup": 50,
}
_WIDTH = 51


_SPANS = {
    name: ((sl.start, sl.stop - sl.start) if isinstance(sl, slice) else (sl, 1))
    for name, sl in LAYOUT.items()
}


Packed = tuple[np.ndarray, np.ndarray, np.ndarray]

_F8 = np.dtype(np.float64)  # (another float64 dtype object only costs an asarray)


#: Up to this many designs, :func:`pack` does not look for the columns of a per-design
#: array that are equal in every design: all of its columns are varying (the kernel copies
#: a few more numbers per design; the comparisons would cost more than they save).
SCAN_MIN = 1024


def pack(B: int, base: Packed | None = None, **columns) -> Packed:
    """Pack named per-design arrays (see :data:`LAYOUT`) into kernel parameters.

    A sweep varies few parameters, so the columns that are equal for every design go into
    one constant row and only the others into a (k, B) matrix: the kernel starts each
    design from the constant row and overwrites the k varying columns.  Any subset of the
    names may be given, added to the pack ``base`` of other names (entries of the constant
    row no name was given for are NaN).  Of a per-design array of up to :data:`SCAN_MIN`
    designs every column is varying (the same numbers reach the kernel either way).

    Returns
    -------
    const : ndarray, shape (width,)
    cols : ndarray of int64, shape (k,)
        Column index of each varying parameter.
    varying : ndarray, shape (k, B)
    """
    const = np.full(_WIDTH, np.nan) if base is None else base[0].copy()
    cols: list[int] = [] if base is None else base[1].tolist()
    blocks: list[np.ndarray] = []  # (B, w) blocks of varying columns, in the order of cols
    for name, value in columns.items():
        start, width = _SPANS[name]
        if type(value) is not np.ndarray or value.dtype is not _F8:
            value = np.asarray(value, dtype=float)
        val = value
        nd = val.ndim
        if nd == 0 or (nd == 1 and width > 1):  # one value for every design
            const[start : start + width] = val
            continue
        if val.strides[0] == 0 or val.shape[0] == 1:  # a broadcast constant
            if nd == 1:  # width 1: its first element
                const[start] = val[0]
            else:
                const[start : start + width] = val[0].ravel()
            continue
        val = val.reshape(B, width)
        first = val[0]
        const[start : start + width] = first
        every = B <= SCAN_MIN
        if not every:
            # a few designs tell most varying columns apart; the full comparison only for
            # the rest
            varies = (val[[B // 2, B - 1, B // 3]] != first).any(axis=0) | np.isnan(first)
            if not varies.all():
                unsure = np.flatnonzero(~varies)
                varies[unsure] = (val[:, unsure] != first[unsure]).any(axis=0)
            every = bool(varies.all())
        if every:
            cols.extend(range(start, start + width))
            blocks.append(val)
        else:
            where = np.flatnonzero(varies)
            cols.extend((start + where).tolist())
            blocks.append(val[:, where])
    n0 = 0 if base is None else len(base[2])
    k = n0 + sum(b.shape[1] for b in blocks)
    varying = np.empty((k, B))  # one row per varying column
    if base is not None and n0:
        varying[:n0] = base[2]
    for blk in blocks:
        w = blk.shape[1]
        varying[n0 : n0 + w] = blk.T
        n0 += w
    return const, np.asarray(cols, dtype=np.int64), varying


#: Entries of one interval result row (see :func:`_interval`).
RESULT = ("lo", "hi", "limit_lo", "limit_hi", "status", "pieces", "w_lo", "w_hi", "thrust",
          "hover_lo", "hover_hi")  # fmt: skip
