"""Thrust space (eq. 29, 33): closed form against the LP oracle, layouts, edge cases."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vacts_design.model.propellers import allocation_matrix, layout_geometry, propeller_corners
from vacts_design.model.thrust import ThrustModel, thrust_window_closed_form, thrust_window_lp

KAPPA = 5.4e-8 / 3.55e-6


def test_plus_layout_is_eq29():
    pos, spins = layout_geometry("plus", 0.17)
    M = allocation_matrix(pos, spins, KAPPA)
    r, k = 0.17, KAPPA
    expected = np.array([[1, 1, 1, 1], [0, r, 0, -r], [-r, 0, r, 0], [-k, k, -k, k]], dtype=float)
    np.testing.assert_allclose(M, expected, atol=1e-15)


def test_x_layout_moment_arms():
    pos, spins = layout_geometry("x", 0.2)
    M = allocation_matrix(pos, spins, KAPPA)
    a = 0.2 / np.sqrt(2)
    np.testing.assert_allclose(np.abs(M[1]), a)
    np.testing.assert_allclose(np.abs(M[2]), a)
    np.testing.assert_allclose(M[1].sum(), 0, atol=1e-15)


def _random_layout(rng, kind):
    if kind in ("plus", "x"):
        pos, spins = layout_geometry(kind, rng.uniform(0.1, 0.4))
    else:
        ang = np.sort(rng.uniform(0, 2 * np.pi, 4)) + rng.uniform(-0.2, 0.2, 4)
        rad = rng.uniform(0.1, 0.4, 4)
        pos = np.stack([rad * np.cos(ang), rad * np.sin(ang), rng.normal(0, 0.02, 4)], -1)
        spins = np.array([-1.0, 1.0, -1.0, 1.0])
    return allocation_matrix(pos, spins, rng.uniform(0.005, 0.05))


@pytest.mark.parametrize("kind", ["plus", "x", "custom"])
def test_closed_form_equals_lp_on_random_moments(kind):
    rng = np.random.default_rng({"plus": 1, "x": 2, "custom": 3}[kind])
    for _ in range(8):
        M = _random_layout(rng, kind)
        fmin = rng.uniform(0, 1)
        fmax = fmin + rng.uniform(1, 6)
        # moments from feasible propeller vectors (inside) and random ones (some impossible)
        f = rng.uniform(fmin, fmax, (30, 4))
        moments = np.concatenate([f @ M[1:].T, rng.normal(0, 0.5, (30, 3)) * [1, 1, 0.05]])
        lo, hi = thrust_window_closed_form(M, moments, fmin, fmax)
        lo_lp, hi_lp = thrust_window_lp(M, moments, fmin, fmax)
        ok = lo <= hi
        assert np.all(ok[:30]), "moments of feasible propeller vectors must be feasible"
        np.testing.assert_array_equal(ok, np.isfinite(lo_lp))
        np.testing.assert_allclose(lo[ok], lo_lp[ok], atol=1e-9)
        np.testing.assert_allclose(hi[ok], hi_lp[ok], atol=1e-9)
        # the window contains the thrust of the propeller vector that made the moment
        fz = f.sum(axis=1)
        assert np.all(lo[:30] <= fz + 1e-9) and np.all(fz <= hi[:30] + 1e-9)


def test_zero_moment_window_is_full_range():
    pos, spins = layout_geometry("plus", 0.17)
    M = allocation_matrix(pos, spins, KAPPA)
    lo, hi = thrust_window_closed_form(M, np.zeros(3), 0.5, 4.5)
    assert lo == pytest.approx(2.0) and hi == pytest.approx(18.0)


def test_impossible_moment_is_empty_window():
    pos, spins = layout_geometry("plus", 0.17)
    M = allocation_matrix(pos, spins, KAPPA)
    # mx = r (f2 - f4) can reach at most 0.17 * 4.5
    lo, hi = thrust_window_closed_form(M, [0.17 * 4.5 + 1e-3, 0, 0], 0.0, 4.5)
    assert lo > hi
    lo_lp, hi_lp = thrust_window_lp(M, [0.17 * 4.5 + 1e-3, 0, 0], 0.0, 4.5)
    assert lo_lp == np.inf and hi_lp == -np.inf


def test_hexarotor_uses_lp_and_contains_corner_thrusts():
    ang = np.deg2rad(np.arange(6) * 60.0)
    pos = np.stack([0.25 * np.cos(ang), 0.25 * np.sin(ang), np.zeros(6)], -1)
    spins = np.array([1.0, -1, 1, -1, 1, -1])
    M = allocation_matrix(pos, spins, KAPPA)
    model = ThrustModel(M[None], np.zeros(1), np.full(1, 4.0))
    assert not model.closed_form
    corners = propeller_corners(6, 0.0, 4.0)
    rng = np.random.default_rng(5)
    f = corners[rng.choice(len(corners), 20)]
    lo, hi = model.window((f @ M[1:].T)[None])
    assert np.all(lo[0] <= f.sum(1) + 1e-9) and np.all(f.sum(1) <= hi[0] + 1e-9)


@settings(max_examples=40, deadline=None)
@given(
    mx=st.floats(-0.5, 0.5),
    my=st.floats(-0.5, 0.5),
    mz=st.floats(-0.05, 0.05),
    fmax=st.floats(1.0, 10.0),
    extra=st.floats(0.0, 5.0),
)
def test_raising_thrust_max_widens_window(mx, my, mz, fmax, extra):
    pos, spins = layout_geometry("plus", 0.17)
    M = allocation_matrix(pos, spins, KAPPA)
    lo1, hi1 = thrust_window_closed_form(M, [mx, my, mz], 0.0, fmax)
    lo2, hi2 = thrust_window_closed_form(M, [mx, my, mz], 0.0, fmax + extra)
    if lo1 <= hi1:
        assert lo2 <= lo1 + 1e-12 and hi2 >= hi1 - 1e-12


def test_forced_lp_method_matches_closed_form():
    rng = np.random.default_rng(9)
    M = np.broadcast_to(_random_layout(rng, "plus"), (5, 4, 4))
    fast = ThrustModel(M, np.zeros(5), np.full(5, 4.5))
    lp = ThrustModel(M, np.zeros(5), np.full(5, 4.5), method="lp")
    assert fast.closed_form and not lp.closed_form
    moments = rng.normal(0, 0.1, (5, 7, 3)) * [1, 1, 0.05]
    a, b = fast.window(moments), lp.window(moments)
    ok = a[0] <= a[1]
    np.testing.assert_allclose(a[0][ok], b[0][ok], atol=1e-9)
    np.testing.assert_allclose(a[1][ok], b[1][ok], atol=1e-9)
