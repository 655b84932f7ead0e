"""Tracking statistics of a synthetic log with known errors."""

from __future__ import annotations

import numpy as np
import pytest

from vacts_design.maneuver.stats import BAND_PERCENTILES, bands, run_statistics, summary


def synthetic(N=3, T=101, m=3, n=3):
    t = np.linspace(0, 1, T)
    des = np.zeros((T, 3))
    pos = np.zeros((N, T, 3))
    pos[..., 0] = 0.02  # 2 cm in x, constant
    pos[..., 2] = 0.01 * np.sin(2 * np.pi * t)  # zero mean, std 1/√2 cm in z
    flags = np.zeros((N, T, m), bool)
    flags[0, :10, 0] = True
    return {
        "time": t,
        "runs": np.arange(N),
        "payload_mass": np.full(N, 0.67),
        "external_force": np.zeros((N, 3)),
        "payload_position": pos,
        "payload_position_desired": des,
        "cable_distance": np.full((N, T, m), 1.01),
        "cable_length_desired": np.ones((T, m)),
        "winch_saturated": flags,
        "slack": np.zeros((N, T, m), bool),
        "propeller_saturated": np.zeros((N, T, n), bool),
        "tension": np.full((N, T, m), 2.0) + np.arange(N)[:, None, None],
        "constraint_error": np.zeros((N, T)),
    }


def test_run_statistics_and_summary():
    log = synthetic()
    margin = {
        "capacity_margin": np.ones((3, 101)),
        "capacity_margin_dynamic": np.where(np.arange(101) == 50, -0.1, 1.0)[None].repeat(3, 0),
    }
    recs = run_statistics(log, margin)
    r = recs[0]
    assert r["payload_error_mean_cm"][0] == pytest.approx(2.0)
    assert r["payload_error_std_cm"][0] == pytest.approx(0.0, abs=1e-12)
    assert r["payload_error_mean_cm"][2] == pytest.approx(0.0, abs=1e-12)
    assert r["payload_error_std_cm"][2] == pytest.approx(np.std(np.sin(2 * np.pi * log["time"])))
    assert r["cable_error_mean_cm"] == pytest.approx([1.0] * 3)
    assert r["winch_saturated_fraction"][0] == pytest.approx(10 / 101)
    assert r["saturated"] and not recs[1]["saturated"]
    assert r["capacity_margin_dynamic_min_N"] == pytest.approx(-0.1)
    assert r["lost_margin"] and r["margin_dynamic_negative_fraction"] == pytest.approx(1 / 101)
    s = summary(recs)
    assert s["fraction_saturated"] == pytest.approx(1 / 3)
    assert s["fraction_lost_margin"] == 1.0
    assert s["percentiles"]["tension_min_N"]["p50"] == pytest.approx(3.0)
    b = bands(log, margin)
    assert b["tension_N"].shape == (len(BAND_PERCENTILES), 101, 3)
    np.testing.assert_allclose(b["tension_N"][2], 3.0)  # the median run


def _record(err, tmin, tmax, gamma, *, saturated=False, slack=False, lost=False, orient=None):
    r = {
        "payload_error_max_cm": err, "tension_min_N": tmin, "tension_max_N": tmax,
        "capacity_margin_min_N": gamma, "saturated": saturated, "slack": slack,
        "lost_margin": lost,
    }  # fmt: skip
    if orient is not None:
        r["orientation_error_max_deg"] = orient
    return r


def test_the_headline_vacts_simulate_prints():
    """vacts simulate printed only the paths; it now says in one line what the runs did."""
    from vacts_design.maneuver.stats import headline

    one = [_record(3.1784, 2.9733, 3.0325, 2.7405)]
    assert headline(one) == (
        "payload error max 3.18 cm, tension 2.97-3.03 N, smallest γ 2.74 N; "
        "no winch saturated, no cable slack"
    )
    one = [_record(9.0, 0.0, 6.0, None, saturated=True, slack=True)]
    assert headline(one) == (
        "payload error max 9 cm, tension 0-6 N, smallest γ — (not computable); "
        "a winch saturated; a cable went slack"
    )
    runs = [
        _record(1.45, 2.72, 5.0, 0.5, saturated=True, orient=1.01),
        _record(2.79, 3.0, 5.78, 0.115, saturated=True, orient=1.17),
        _record(5.52, 2.9, 4.0, 1.2, lost=True, orient=5.25),
    ]
    assert headline(runs) == (
        "3 runs: payload error max 1.45-5.52 cm (median 2.79), orientation error max "
        "1.01-5.25° (median 1.17), tension 2.72-5.78 N, smallest γ 0.115 N; a winch saturated "
        "in 2, a cable went slack in 0, the margin was lost in 1 of them"
    )
