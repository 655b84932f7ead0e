"""The quintic rest-to-rest segments and holds of SPEC §6 against their closed forms and
finite differences."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vacts_design.maneuver.trajectory import QUINTIC_PEAK_SPEED, Trajectory, quintic


def test_quintic_is_rest_to_rest_and_matches_its_closed_form():
    s, ds, dds = quintic([0.0, 0.5, 1.0])
    np.testing.assert_allclose(s, [0.0, 0.5, 1.0], atol=1e-15)
    np.testing.assert_allclose(ds[[0, 2]], 0.0, atol=1e-15)
    np.testing.assert_allclose(dds, 0.0, atol=1e-12)
    assert ds[1] == QUINTIC_PEAK_SPEED  # 30 τ²(1 − τ)² at τ = ½
    tau = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(quintic(tau)[0], 10 * tau**3 - 15 * tau**4 + 6 * tau**5, atol=1e-15)
    assert quintic(tau)[1].max() == QUINTIC_PEAK_SPEED


@settings(max_examples=25, deadline=None)
@given(
    q0=st.floats(-2, 2),
    q1=st.floats(-2, 2),
    start=st.floats(0, 5),
    duration=st.floats(0.5, 10),
)
def test_segment_values_rates_and_holds(q0, q1, start, duration):
    traj = Trajectory.build([q0, 7.0], [(start, duration, [(0, q1)])])
    t = np.linspace(0, start + duration + 2, 4001)
    x, v, a = traj(t)
    np.testing.assert_allclose(x[t <= start, 0], q0)
    np.testing.assert_allclose(x[t >= start + duration, 0], q1, atol=1e-12)
    np.testing.assert_allclose(x[:, 1], 7.0)  # what a segment does not name stays
    # the rates are the derivatives of the values (central differences inside the segment)
    h = 1e-6
    inner = (t > start + 1e-3) & (t < start + duration - 1e-3)
    xp, vp, _ = traj(t[inner] + h)
    xm, vm, _ = traj(t[inner] - h)
    scale = max(abs(q1 - q0), 1e-9)
    np.testing.assert_allclose((xp - xm)[:, 0] / (2 * h), v[inner, 0], atol=1e-5 * scale / duration)
    np.testing.assert_allclose(
        (vp - vm)[:, 0] / (2 * h), a[inner, 0], atol=1e-4 * scale / duration**2
    )
    assert traj.peak_speed(0) == QUINTIC_PEAK_SPEED * abs(q1 - q0) / duration


def test_chained_segments_start_where_the_previous_ended():
    traj = Trajectory.build([1.0], [(25, 10, [(0, 1.0)]), (5, 10, [(0, 1.4)])])  # any order
    x, v, _ = traj([0, 10, 15, 20, 30, 35, 40])
    np.testing.assert_allclose(x[:, 0], [1.0, 1.2, 1.4, 1.4, 1.2, 1.0, 1.0], atol=1e-12)
    assert v[1, 0] > 0 and v[4, 0] < 0 and v[3, 0] == 0
