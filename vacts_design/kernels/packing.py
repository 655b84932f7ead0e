"""Parameter rows of the compiled tension kernel: the column layout, the packing of per-design
arrays into a constant row plus varying columns, and the entries of a result row.

Plain numpy (no numba): :mod:`vacts_design.model.tension` packs the problems and unpacks the
results without loading the compiler; :mod:`vacts_design.kernels.tension_search` reads the rows.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CLASSIFY_STEP", "LAYOUT", "RESULT", "pack"]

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


def pack(B: int, **columns) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pack named per-design arrays (see :data:`LAYOUT`) into kernel parameters.

    A sweep varies few parameters, so the columns that are equal for every design go into
    one constant row and only the others into a (k, B) matrix: the kernel starts each
    design from the constant row and overwrites the k varying columns.

    Returns
    -------
    const : ndarray, shape (width,)
    cols : ndarray of int64, shape (k,)
        Column index of each varying parameter.
    varying : ndarray, shape (k, B)
    """
    const = np.empty(_WIDTH)
    cols: list[int] = []
    blocks: list[np.ndarray] = []
    for name, sl in LAYOUT.items():
        val = np.asarray(columns[name], dtype=float)
        width = sl.stop - sl.start if isinstance(sl, slice) else 1
        start = sl.start if isinstance(sl, slice) else sl
        if val.ndim == 0 or (val.ndim == 1 and width > 1):  # one value for every design
            const[start : start + width] = np.broadcast_to(val, (width,))
            continue
        if val.shape[0] == 1 or val.strides[0] == 0:  # a broadcast constant
            const[start : start + width] = val[0].reshape(width)
            continue
        val = val.reshape(B, width)
        first = val[0]
        const[start : start + width] = first
        # a few designs tell most varying columns apart; the full comparison only for the rest
        varies = (val[[B // 2, B - 1, B // 3]] != first).any(axis=0) | np.isnan(first)
        unsure = np.flatnonzero(~varies)
        if len(unsure):
            varies[unsure] = (val[:, unsure] != first[unsure]).any(axis=0)
        for c in np.flatnonzero(varies):
            cols.append(start + int(c))
            blocks.append(val[:, c])
    varying = np.empty((len(blocks), B))  # one row per varying column: contiguous writes
    for k, col in enumerate(blocks):
        varying[k] = col
    return const, np.asarray(cols, dtype=np.int64), varying


#: Entries of one interval result row (see :func:`_interval`).
RESULT = ("lo", "hi", "limit_lo", "limit_hi", "status", "pieces", "w_lo", "w_hi", "thrust",
          "hover_lo", "hover_hi")  # fmt: skip
