"""The kernel's parameter packing: constant row plus varying columns, scanned or not."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.kernels.test_fused import CASES, _rng, _same, assert_identical
from vacts_design.kernels import packing
from vacts_design.kernels.packing import LAYOUT, pack
from vacts_design.model.pipeline import evaluate_batch


def _unpacked(const, cols, varying, B):
    """Every design's full parameter row, as the kernel builds it."""
    full = np.tile(const, (B, 1))
    for k, c in enumerate(cols):
        full[:, c] = varying[k]
    return full


@settings(max_examples=60, deadline=None)
@given(
    B=st.integers(1, 80),
    constant=st.lists(st.booleans(), min_size=9, max_size=9),
    scan=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_every_design_gets_its_own_row_back_whether_columns_are_scanned(B, constant, scan, seed):
    """Of a (B, 3, 3) R_w, a (B, 3) offset and a (B,) radius, some columns equal in every
    design: the constant row and the varying columns rebuild each design's numbers exactly,
    with the scan for constant columns (``SCAN_MIN`` below B) or without (every column of a
    per-design array varying); the scan leaves out exactly the equal columns."""
    rng = np.random.default_rng(seed)
    R = rng.normal(size=(B, 9))
    R[:, constant] = rng.normal(size=9)[constant]
    off = rng.normal(size=(B, 3))
    r_d = np.full(B, 0.02)
    old = packing.SCAN_MIN
    try:
        packing.SCAN_MIN = 0 if scan else 10**9
        const, cols, varying = pack(B, R_w=R.reshape(B, 3, 3), offset=off, r_d=r_d)
    finally:
        packing.SCAN_MIN = old
    full = _unpacked(const, cols, varying, B)
    np.testing.assert_array_equal(full[:, LAYOUT["R_w"]], R)
    np.testing.assert_array_equal(full[:, LAYOUT["offset"]], off)
    np.testing.assert_array_equal(full[:, LAYOUT["r_d"]], r_d)
    assert len(set(cols)) == len(cols) and varying.shape == (len(cols), B)
    if B == 1:  # one design: everything in the constant row
        assert len(cols) == 0
    elif scan:
        start = LAYOUT["R_w"].start
        want_R = [start + c for c in range(9) if not constant[c]]
        assert [c for c in cols if start <= c < start + 9] == want_R
        assert LAYOUT["r_d"] not in cols  # equal in every design
    else:
        assert len(cols) == 9 + 3 + 1


@pytest.mark.parametrize("name", ["five columns", "rigid, six distinct", "fully asymmetric"])
def test_results_do_not_depend_on_the_scan_for_constant_columns(name, monkeypatch):
    """The fused pass of 300 designs with and without the scan, and the staged path: every
    result bit for bit (the same numbers reach the kernel either way)."""
    system, ov = CASES[name](_rng(11))
    ref = evaluate_batch(system, ov, fused=False)
    for scan_min in (0, 10**9):
        monkeypatch.setattr(packing, "SCAN_MIN", scan_min)
        fused = evaluate_batch(system, ov, fused=True)
        assert_identical(ref, fused)
        assert _same(ref.required, fused.required) and fused.required.shape[0] == fused.size
