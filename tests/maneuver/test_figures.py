"""Maneuver figures (maneuver.figures): curves that coincide are drawn once and named together."""

from __future__ import annotations

import numpy as np
import pytest

from vacts_design.maneuver import figures as mf


def _series(m: int = 3, n_p: int = 4, spread: float = 0.0) -> tuple[dict, dict]:
    """A symmetric system's time series (every cable, every propeller pair alike), its
    cable k offset by ``k * spread``."""
    t = np.linspace(0.0, 4.0, 41)
    base = 3.0 + 0.1 * np.sin(t)
    off = spread * np.arange(m)
    tension = (base[:, None] + off)[None]  # (runs, T, m)
    length = (1.0 + 0.2 * np.sin(t / 2))[:, None] + off
    thrust = np.empty((len(t), m, n_p))
    thrust[:, :, [0, 3]] = 3.7 + 0.01 * np.sin(t)[:, None, None]
    thrust[:, :, [1, 2]] = 3.4 + 0.01 * np.cos(t)[:, None, None]
    thrust += off[None, :, None]
    ts = {
        "time": t,
        "runs": np.array([0]),
        "tension": tension,
        "tension_max": tension + 3.3,
        "slack": np.zeros((1, len(t), m), bool),
        "cable_distance": length[None],
        "cable_length_desired": length,
        "winch_saturated": np.zeros((1, len(t), m), bool),
        "winch_speed": np.gradient(length, t, axis=0)[None],
        "winch_speed_limit": np.full((1, len(t), m), 0.08),
        "propeller_thrust": thrust[None],
        "propeller_command": thrust[None],
        "propeller_saturated": np.zeros((1, len(t), m), bool),
    }
    ctx = {"name": "test", "winch_limit": 0.7, "thrust_min": [0.0] * m, "thrust_max": [4.5] * m}
    return ts, ctx


def _legend(ax) -> list[str]:
    leg = ax.get_legend()
    return [] if leg is None else [x.get_text() for x in leg.get_texts()]


def test_coincident_groups_equal_curves_only():
    a = np.linspace(0, 1, 50)
    lead = mf._coincident([a, a + 1e-12, a + 1e-3, a.copy(), a + 1e-3])
    assert lead == [0, 0, 2, 0, 2]
    assert mf._labels("t", lead) == ["t_1 = t_2 = t_4", None, "t_3 = t_5", None, None]
    assert mf._coincident([a, a + 1e-6]) == [0, 1]  # a visible gap: two curves
    nan = a.copy()
    nan[3] = np.nan
    assert mf._coincident([nan, nan.copy(), a]) == [0, 0, 2]  # NaN where the other has one


@pytest.mark.parametrize("spread", [0.0, 0.05])
def test_figures_name_coinciding_curves_once(spread):
    ts, ctx = _series(spread=spread)
    fig, notes = mf.draw("tensions", ts, ctx)
    (ax,) = fig.axes
    lengths, lnotes = mf.draw("cable_lengths", ts, ctx)
    props, pnotes = mf.draw("propeller_thrusts", ts, ctx)
    if spread == 0:
        assert _legend(ax) == ["t_1 = t_2 = t_3"]
        assert len(ax.get_lines()) == 1 + 1 + 1  # one tension, its bound, the zero line
        assert "t_1 = t_2 = t_3: the tensions and their bounds coincide (drawn once)" in notes
        assert _legend(lengths.axes[0]) == ["l_1 = l_2 = l_3"]
        assert any("l_1 = l_2 = l_3: the cable lengths" in n for n in lnotes)
    else:  # cables apart: one entry each, no note
        assert _legend(ax) == ["t_1", "t_2", "t_3"]
        assert not [n for n in notes if "coincide" in n]
        assert _legend(lengths.axes[0]) == ["l_1", "l_2", "l_3"]
    # the propellers of each multirotor: f_1 = f_4 and f_2 = f_3, in every panel's legend
    for ax in props.axes:
        assert _legend(ax) == ["f_1 = f_4", "f_2 = f_3"]
    assert sum("f_1 = f_4: the thrusts coincide" in n for n in pnotes) == 3


def test_readme_figure_names_the_axes_whose_error_coincides():
    ts, ctx = _series()
    t = ts["time"]
    des = np.zeros((len(t), 3))
    pos = des.copy()
    pos[:, 2] = 0.03  # z 3 cm above its target, x and y on it
    ts.update(payload_position=pos[None], payload_position_desired=des)
    fig = mf.fig11_12(ts, ctx)
    assert _legend(fig.axes[0]) == ["x = y: mean +0.00 cm", "z: mean +3.00 cm"]
    assert _legend(fig.axes[1]) == ["l_1 = l_2 = l_3"]
