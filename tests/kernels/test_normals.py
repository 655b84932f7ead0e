"""The unrolled facet normals (:mod:`vacts_design.kernels.normals`): generated from the Laplace
tables, equal to the table walk of :func:`vacts_design.kernels.fused._normals` bit for bit.

``VACTS_UPDATE_GENERATED=1 pytest tests/kernels/test_normals.py`` writes the module again.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from vacts_design.kernels import fused, normals, normals_gen
from vacts_design.model.margin import fused_tables

GENERATED = Path(normals.__file__)


def test_module_is_what_the_generator_writes() -> None:
    text = normals_gen.source({s: fused_tables(*s) for s in normals_gen.SHAPES})
    if os.environ.get("VACTS_UPDATE_GENERATED") == "1":
        GENERATED.write_text(text)
    assert GENERATED.read_text() == text, "VACTS_UPDATE_GENERATED=1 writes it again"


def _walk(tab: np.ndarray, Wt: np.ndarray) -> np.ndarray:
    d, nF = int(tab[0]), int(tab[2])
    size = int(tab[7])
    N = np.full(d * nF, np.nan)
    fused._normals(tab, Wt, N, np.empty(size), np.empty(size))
    return N


@pytest.mark.parametrize("shape", normals_gen.SHAPES + ((6, 7), (6, 8)))
def test_unrolled_equals_the_table_walk(shape: tuple[int, int]) -> None:
    d, m = shape
    tab = fused_tables(d, m)
    nF = int(tab[2])
    rng = np.random.default_rng(d * 10 + m)
    for trial in range(40):
        Wt = rng.normal(size=d * m) * 10.0 ** rng.integers(-3, 4, d * m)
        if trial % 4 == 1:  # exact zeros and signed zeros (a coplanar layout)
            Wt[rng.integers(0, d * m, 3)] = 0.0
            Wt[rng.integers(0, d * m, 2)] = -0.0
        if trial % 4 == 2:  # duplicate columns: zero minors
            Wt.reshape(d, m)[:, 1] = Wt.reshape(d, m)[:, 0]
        N = np.full(d * nF, np.nan)
        done = normals.unrolled_normals(d, m, Wt, N)
        assert done == (shape in normals_gen.SHAPES)
        if not done:
            assert np.isnan(N).all()  # another shape: untouched, the walk computes it
            continue
        ref = _walk(tab, Wt)
        # bit for bit, signed zeros included
        assert np.array_equal(N.view(np.int64), ref.view(np.int64)), (shape, trial)
