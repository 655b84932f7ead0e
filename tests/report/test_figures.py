"""Figures: labelled axes with units, legends, titles naming the study, no pyplot state."""

from __future__ import annotations

import importlib.util
import itertools
import json
import re
import subprocess
import sys

import numpy as np
import pytest
from matplotlib import colors as mcolors
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.text import Annotation
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from tests.support import DATA, drawn_texts, overlapping_texts
from vacts_design.report import figures as plots

UNIT = re.compile(r"\[[^\]]+\]")


def _load_fabricate():
    spec = importlib.util.spec_from_file_location(
        "report_fabricate", DATA / "report" / "fabricate.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


fab = _load_fabricate()
AXES = list(fab.STUDY["sweep"])


@pytest.fixture(scope="module")
def stored():
    cols, designs = fab.results()
    data = {}
    for k, v in cols.items():
        data[k] = np.asarray(v, dtype=object) if isinstance(v[0], str) else np.asarray(v)
    return data, designs


def _labelled(ax) -> None:
    labels = [ax.get_xlabel(), ax.get_ylabel()]
    if isinstance(ax, Axes3D):
        labels.append(ax.get_zlabel())
    for text in labels:
        assert text.strip(), f"empty axis label on {ax.get_title()!r}"
        assert UNIT.search(text), f"axis label without a unit in brackets: {text!r}"


def _legend_texts(ax) -> list[str]:
    leg = ax.get_legend()
    assert leg is not None, f"no legend on {ax.get_title()!r}"
    return [t.get_text() for t in leg.get_texts()]


def _data_axes(fig: Figure):
    # colourbars are axes too; they carry a label but are not data panels
    return [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]


def _hatched(ax) -> list:
    """Artists drawn with a hatch (contour sets keep theirs in ``.hatches``)."""
    out = []
    for c in [*ax.collections, *ax.patches]:
        hatches = getattr(c, "hatches", None)
        if (hatches and any(hatches)) or c.get_hatch():
            out.append(c)
    return out


def _suptitle(fig: Figure) -> str:
    return fig.get_suptitle()


# --------------------------------------------------------------------------------------
# names
# --------------------------------------------------------------------------------------
def test_axis_and_metric_labels_carry_units():
    assert plots.axis_label("quadrotors[*].winches[0].drum_radius") == "drum radius [mm]"
    assert plots.axis_label("cables[*].inclination") == "inclination θ [°]"
    assert plots.axis_label("cables[1].azimuth") == "azimuth φ (cable 2) [°]"
    assert plots.axis_label("payload.mass") == "payload mass [kg]"
    assert plots.axis_label("quadrotors[*].winches[0].rot_z") == "winch RotZ [°]"
    assert UNIT.search(plots.axis_label("something.unknown"))
    assert plots.metric_label("capacity_margin_N") == "capacity margin γ [N]"
    assert plots.metric_label("reciprocal_manipulability").endswith("1/w_s [-]")
    assert plots.metric_label("tension_max_N[2]") == "upper tension bound t̄ (cable 3) [N]"
    assert plots.metric_label("thrust_N[0]").endswith("(multirotor 1) [N]")
    assert plots.axis_scale("quadrotors[*].winches[0].drum_radius") == 1e3


def test_metric_and_axis_columns_resolve():
    names = ["point", "capacity_margin_N", "tension_max_N[0]", "a.offset[0]", "a.offset[1]"]
    assert plots.resolve_column(names, "capacity_margin") == "capacity_margin_N"
    assert plots.resolve_column(names, "tension_max[0]") == "tension_max_N[0]"
    assert plots.resolve_column(names, "capacity_margin_N") == "capacity_margin_N"
    with pytest.raises(KeyError, match="wrench_volume"):
        plots.resolve_column(names, "wrench_volume")
    assert plots.axis_columns(names, "a.offset") == ["a.offset[0]", "a.offset[1]"]
    with pytest.raises(KeyError):
        plots.axis_columns(names, "b")
    assert plots.format_value("quadrotors[*].winches[0].rot_z", 90.0) == "RotZ = 90°"
    assert plots.format_value("architecture", "vacts") == "VACTS"
    assert plots.format_value("quadrotors[*].yaw", "optimal") == "yaw = optimal"
    off = plots.format_value("quadrotors[*].winches[0].offset", (0.02, 0.0, 0.0))
    assert off == "offset = [0.02, 0, 0] m"


# --------------------------------------------------------------------------------------
# line plots
# --------------------------------------------------------------------------------------
def test_line_plot_acts_vacts_optimum_and_reference(stored):
    data, _ = stored
    fig = plots.line_plot(
        data,
        x=fab.INCL,
        y="capacity_margin",
        hue="architecture",
        axes=AXES,
        mark="optimum",
        reference={"x": 50, "label": "paper: ACTS optimum 50°"},
        study="fixture-study",
    )
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    _labelled(ax)
    assert ax.get_xlabel() == "inclination θ [°]"
    assert ax.get_ylabel() == "capacity margin γ [N]"
    texts = _legend_texts(ax)
    assert any(t.startswith("ACTS") for t in texts)
    assert any(t.startswith("VACTS") for t in texts)
    assert "paper: ACTS optimum 50°" in texts
    assert "infeasible (γ < 0)" in texts  # shaded region below γ = 0
    assert "fixture-study" in _suptitle(fig)
    assert ax.get_title()
    # the optimum of each curve is marked (star) and annotated
    stars = [ln for ln in ax.lines if ln.get_marker() == "*"]
    assert len(stars) == 2
    acts_star = max(stars, key=lambda ln: ln.get_ydata()[0])
    assert acts_star.get_xdata()[0] == 50.0
    assert acts_star.get_ydata()[0] == pytest.approx(4.41, abs=0.01)
    assert len(ax.texts) == 2 and "50°" in ax.texts[0].get_text() + ax.texts[1].get_text()
    assert any("ACTS: γ* = 4.41 N at 50°" in n for n in fig.vacts_notes)
    # ... each note on none of the curves, the reference line, the legend, the other note
    assert not _annotation_clashes(fig)
    # the γ = 0 line and the vertical reference line
    assert any(list(ln.get_ydata()) == [0, 0] for ln in ax.lines)
    assert any(list(ln.get_xdata()) == [50.0, 50.0] for ln in ax.lines)


def test_line_plot_one_curve_per_vector_axis_value(stored):
    data, _ = stored
    fig = plots.line_plot(
        data, x=fab.RADIUS, y="capacity_margin", hue=[fab.OFFSET], axes=AXES, study="s"
    )
    (ax,) = fig.axes
    _labelled(ax)
    assert ax.get_xlabel() == "drum radius [mm]"
    texts = _legend_texts(ax)
    curves = [t for t in texts if t.startswith("offset")]
    # 2 offsets × 2 architectures (never mixed in one curve)
    assert sorted(curves) == sorted(
        [
            "offset = [0, 0, 0] m, ACTS",
            "offset = [0, 0, 0] m, VACTS",
            "offset = [0.02, 0, 0] m, ACTS",
            "offset = [0.02, 0, 0] m, VACTS",
        ]
    )
    # the inclination axis is reduced to its best value: said on the figure and in the notes
    assert fig.vacts_reduction == "best over inclination θ"
    assert ax.get_legend().get_title().get_text() == "best over inclination θ"
    assert any("highest value (best over inclination θ; reduce: max)" in n for n in fig.vacts_notes)
    # drum radius shown in mm
    xs = {tuple(ln.get_xdata()) for ln in ax.lines if len(ln.get_xdata()) == 4}
    assert (10.0, 20.0, 30.0, 50.0) in xs
    # designs that cannot hover have no γ: marked on the axis, counted in the notes
    assert "not computable (e.g. cannot hover)" in texts


def test_line_plot_lower_is_better_metric(stored):
    data, _ = stored
    fig = plots.line_plot(
        data,
        x=fab.INCL,
        y="reciprocal_manipulability",
        hue="architecture",
        axes=AXES,
        mark="optimum",
    )
    (ax,) = fig.axes
    _labelled(ax)
    assert ax.get_ylabel().endswith("1/w_s [-]")
    assert len(_legend_texts(ax)) == 2
    stars = [ln for ln in ax.lines if ln.get_marker() == "*"]
    assert all(s.get_xdata()[0] == 45.0 for s in stars)  # minimum of 1/(sin θ cos θ + c)
    assert not any("infeasible" in t for t in _legend_texts(ax))


def test_line_plot_single_architecture_and_scales(stored):
    data, _ = stored
    fig = plots.line_plot(
        data,
        x=fab.INCL,
        y="tension_max[0]",
        architecture="acts",
        axes=AXES,
        yscale="log",
        reference={"y": 10.0, "label": "10 N"},
    )
    (ax,) = fig.axes
    _labelled(ax)
    assert ax.get_yscale() == "log"
    assert ax.get_ylabel() == "upper tension bound t̄ (cable 1) [N]"
    assert any(t.startswith("10 N") for t in _legend_texts(ax))
    with pytest.raises(KeyError, match="vector leaf"):
        plots.line_plot(data, x=fab.OFFSET, y="capacity_margin")
    with pytest.raises(KeyError, match="no results column"):
        plots.line_plot(data, x=fab.INCL, y="wrench_volume")


#: γ of the Table II VACTS at 50° against the drum radius, 5-50 mm (studies/yaw_policy.yaml,
#: as its run stores it, to 3 decimals): both optima at 5 mm, the optimal-yaw curve 1.3 N
#: above the radial one's optimum.
YAW = "quadrotors[*].yaw"
YAW_GAMMA = {
    "radial": [1.014, 0.545, 0.124, -0.494, -1.152, -1.741, -2.268, -2.74, -3.165, -3.547,
               -3.893, -4.206, -4.49, -4.749, -4.986, -5.203, -5.403, -5.587, -5.757],
    "optimal": [2.35, 2.256, 2.153, 2.045, 1.935, 1.825, 1.716, 1.609, 1.505, 1.403, 1.304,
                1.208, 1.115, 1.024, 0.937, 0.851, 0.768, 0.688, 0.61],
}  # fmt: skip


def _yaw_policy_results() -> dict[str, np.ndarray]:
    radii = np.linspace(0.005, 0.05, 19)
    policies = list(YAW_GAMMA)
    return {
        fab.RADIUS: np.repeat(radii, len(policies)),
        YAW: np.array(policies * len(radii), dtype=object),
        "architecture": np.array(["vacts"] * (len(radii) * len(policies)), dtype=object),
        "status": np.array(["ok"] * (len(radii) * len(policies)), dtype=object),
        "capacity_margin_N": np.column_stack([YAW_GAMMA[p] for p in policies]).ravel(),
    }


def _segment_hits(box, xy: np.ndarray) -> bool:
    """Whether the polyline ``xy`` (display pixels) passes through ``box``: each segment
    walked in steps of at most half a pixel."""
    for p, q in itertools.pairwise(xy):
        if not (np.isfinite(p).all() and np.isfinite(q).all()):
            continue
        n = max(2, int(np.ceil(2 * np.hypot(*(q - p)))) + 1)
        pts = p + np.linspace(0, 1, n)[:, None] * (q - p)
        inside = (pts[:, 0] > box.x0) & (pts[:, 0] < box.x1)
        if ((pts[:, 1] > box.y0) & (pts[:, 1] < box.y1) & inside).any():
            return True
    return False


def _annotation_clashes(fig: Figure) -> list[str]:
    """What the text of each annotation of ``fig``, as a report draws it, lies on: a line
    (curve or reference) or a marker of the axes, another text, the legend, or the outside
    of the axes."""
    drawn = drawn_texts(fig)
    clashes = [f"{a!r} on {b!r}" for a, b in overlapping_texts(drawn)]
    notes = [(t, box) for t, box in drawn if isinstance(t, Annotation)]
    assert notes, "no annotation drawn"
    px = fig.dpi / 72
    for note, box in notes:
        ax = note.axes
        what = note.get_text()
        for line in ax.get_lines():
            xy = line.get_transform().transform(np.asarray(line.get_xydata(), float))
            if line.get_linestyle() not in ("None", "none", "") and _segment_hits(box, xy):
                clashes.append(f"{what!r} on the line {line.get_label()!r}")
            if line.get_marker() not in ("None", "none", "", None):
                r = line.get_markersize() / 2 * px
                grown = box.expanded(1, 1).padded(r)
                if any(grown.contains(x, y) for x, y in xy if np.isfinite([x, y]).all()):
                    clashes.append(f"{what!r} on a marker of {line.get_label()!r}")
        legend = ax.get_legend()
        if legend is not None and box.overlaps(legend.get_window_extent()):
            clashes.append(f"{what!r} on the legend")
        frame = ax.get_window_extent()
        if not (
            frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 <= box.y1 <= frame.y1
        ):
            clashes.append(f"{what!r} outside the axes")
    return clashes


def test_line_plot_optimum_notes_lie_on_nothing():
    """The yaw-policy study's figure: its radial-yaw note stood on the optimal-yaw curve."""
    fig = plots.line_plot(
        _yaw_policy_results(),
        x=fab.RADIUS,
        y="capacity_margin",
        hue=YAW,
        axes=[fab.RADIUS, YAW],
        mark="optimum",
        title="Capacity margin against drum radius, radial and optimal yaw",
        study="yaw-policy",
    )
    (ax,) = fig.axes
    assert sorted(t.get_text() for t in ax.texts) == [
        "γ* = 1.01 N at 5 mm",
        "γ* = 2.35 N at 5 mm",
    ]
    assert not _annotation_clashes(fig)


# --------------------------------------------------------------------------------------
# heatmaps
# --------------------------------------------------------------------------------------
def test_heatmap_marks_infeasible_region(stored):
    data, _ = stored
    fig = plots.heatmap_plot(
        data,
        x=fab.RADIUS,
        y=fab.INCL,
        z="capacity_margin",
        axes=AXES,
        architecture="vacts",
        study="fixture-study",
    )
    panels = _data_axes(fig)
    assert len(panels) == 1
    ax = panels[0]
    _labelled(ax)
    assert ax.get_xlabel() == "drum radius [mm]" and ax.get_ylabel() == "inclination θ [°]"
    texts = _legend_texts(ax)
    assert "infeasible (γ < 0)" in texts and "γ = 0" in texts
    assert "not computable" in texts  # designs that cannot hover
    mesh = ax.collections[0]
    assert isinstance(mesh.norm, mcolors.TwoSlopeNorm) and mesh.norm.vcenter == 0.0
    assert mesh.get_cmap().name.startswith("RdBu")
    cbar = [a for a in fig.axes if a.get_label() == "<colorbar>"]
    assert cbar and "capacity margin γ [N]" in (cbar[0].get_ylabel() + cbar[0].get_xlabel())
    assert _hatched(ax), "no hatched infeasible region"
    assert "fixture-study" in _suptitle(fig)
    assert any("cells infeasible" in n for n in fig.vacts_notes)


def test_heatmap_one_panel_per_architecture(stored):
    data, _ = stored
    fig = plots.heatmap_plot(data, x=fab.RADIUS, y=fab.INCL, axes=AXES)
    panels = _data_axes(fig)
    assert len(panels) == 2
    assert {p.get_title().split("— ")[-1] for p in panels} == {"ACTS", "VACTS"}
    for ax in panels:
        _labelled(ax)
        _legend_texts(ax)
    # shared colour scale
    assert panels[0].collections[0].norm is panels[1].collections[0].norm


def test_heatmap_of_a_positive_metric_uses_a_sequential_map(stored):
    data, _ = stored
    fig = plots.heatmap_plot(
        data, x=fab.RADIUS, y=fab.INCL, z="reciprocal_manipulability", architecture="acts"
    )
    ax = _data_axes(fig)[0]
    _labelled(ax)
    assert not isinstance(ax.collections[0].norm, mcolors.TwoSlopeNorm)


def test_heatmap_caption_names_the_reduction_applied(stored):
    # the default reduction is the best design of each cell: max for γ, min for 1/w_s,
    # named as a study writes it ("best" is no value of reduce)
    data, _ = stored
    for z, how in (("capacity_margin", "max"), ("reciprocal_manipulability", "min")):
        fig = plots.heatmap_plot(data, x=fab.RADIUS, y=fab.INCL, z=z, axes=AXES)
        assert fig.vacts_notes[0] == (
            f"each cell: best over winch offset (reduce: {how}); only admissible designs "
            "(status ≠ excluded) count"
        )


def test_heatmap_on_a_one_row_grid_hatches_cells(stored):
    data, _ = stored
    sel = np.asarray(data[fab.RADIUS]) == 0.05
    small = {k: np.asarray(v)[sel] for k, v in data.items()}
    sel2 = np.asarray(small[fab.INCL]) == 85.0
    small = {k: v[sel2] for k, v in small.items()}
    fig = plots.heatmap_plot(small, x=fab.RADIUS, y=fab.INCL, architecture="acts", axes=AXES)
    ax = _data_axes(fig)[0]
    assert "infeasible (γ < 0)" in _legend_texts(ax)
    assert _hatched(ax)


# --------------------------------------------------------------------------------------
# the four spaces
# --------------------------------------------------------------------------------------
def test_spaces_plot_has_four_labelled_panels(stored):
    _, designs = stored
    fig = plots.spaces_plot(designs["nominal-acts"], label="nominal", study="fixture-study")
    panels = _data_axes(fig)
    assert len(panels) == 4
    assert all(isinstance(ax, Axes3D) for ax in panels)
    titles = [ax.get_title() for ax in panels]
    for tag, word in zip("abcd", ("propeller", "thrust", "tension", "wrench"), strict=True):
        assert any(t.startswith(f"({tag})") and word in t for t in titles), titles
    for ax in panels:
        _labelled(ax)
        assert len(_legend_texts(ax)) >= 2
    wrench = panels[3]
    assert [wrench.get_xlabel(), wrench.get_ylabel(), wrench.get_zlabel()] == [
        "f_x [N]",
        "f_y [N]",
        "f_z [N]",
    ]
    # W_a of three cables is a parallelepiped: six merged facets, not twelve triangles
    fig.canvas.draw()  # 3-D collections hold their projected polygons once drawn
    polys = [c for c in wrench.collections if isinstance(c, Poly3DCollection)]
    assert any(len(c.get_paths()) == 6 for c in polys)
    texts = _legend_texts(wrench)
    assert any("capacity-margin ball" in t and "4.41" in t for t in texts)
    assert "task wrench w_t" in texts
    assert "fixture-study" in _suptitle(fig) and "nominal" in _suptitle(fig)


def test_spaces_plot_infeasible_design_and_rigid_body(stored):
    _, designs = stored
    fig = plots.spaces_plot(designs["nominal-vacts"])
    wrench = _data_axes(fig)[3]
    assert any("outside W_a" in t for t in _legend_texts(wrench))
    # a rigid body (d = 6) with four cables: the force projection of W_a
    d = json.loads(json.dumps(designs["nominal-acts"]))
    rng = np.random.default_rng(3)
    W = np.vstack([rng.normal(size=(3, 4)), 0.1 * rng.normal(size=(3, 4))])
    W[2] = np.abs(W[2]) + 0.5
    d.update(
        W=W.tolist(),
        tension_lo=[0.0] * 4,
        tension_hi=[8.0] * 4,
        required=[[0, 0, 9.81, 0, 0, 0]],
        capacity_margin=1.5,
    )
    fig = plots.spaces_plot(d)
    panels = _data_axes(fig)
    assert "force projection" in panels[3].get_title()
    assert "first 3 of 4 cables" in panels[2].get_title()
    for ax in panels:
        _labelled(ax)


def test_spaces_plot_tick_labels_do_not_run_into_one_another(stored):
    """W_a of the VACTS is narrow in f_x, f_y: its short axes carried as many ticks as the
    long one and read "−3.0−1.5 0.0 1.5 3.0"; a short axis now carries fewer."""
    _, designs = stored
    number = re.compile(r"^[−-]?[0-9.,]+$")
    for key in ("nominal-acts", "nominal-vacts"):
        pairs = overlapping_texts(drawn_texts(plots.spaces_plot(designs[key])))
        ticks = [(a, b) for a, b in pairs if number.match(a) and number.match(b)]
        assert not ticks, f"{key}: tick labels overlap: {ticks}"


# --------------------------------------------------------------------------------------
# limits
# --------------------------------------------------------------------------------------
def test_limits_plot_counts_reasons_and_binding_limits(stored):
    data, _ = stored
    cnt = plots.limit_counts(data)
    status = np.asarray(data["status"]).astype(str)
    assert cnt["not_ok"] == int((status != "ok").sum())
    assert sum(sum(v.values()) for v in cnt["reasons"].values()) == cnt["not_ok"]
    assert cnt["limits_scope"] == "infeasible"
    assert sum(sum(v.values()) for v in cnt["limits"].values()) == 3 * cnt["not_ok"]
    assert "winch_torque" in cnt["limits"]
    fig = plots.limits_plot(data, study="fixture-study")
    a, b = _data_axes(fig)
    for ax in (a, b):
        _labelled(ax)
        assert set(_legend_texts(ax)) == {"ACTS", "VACTS"}
    assert a.get_title().startswith("(a) why ") and b.get_title().startswith("(b) binding")
    assert "fixture-study" in _suptitle(fig)
    # counts read as counts: 100,000 on the ticks, not 100000 (each axis its own formatter)
    fa, fb = a.xaxis.get_major_formatter(), b.yaxis.get_major_formatter()
    assert fa is not fb
    assert fa(100000, 0) == "100,000" and fb(2500, 0) == "2,500"


def test_limits_plot_without_recorded_limits_shows_no_empty_frame(stored):
    """Without the binding limits (metric 'limits' not recorded) panel (b) was an empty
    frame holding a message, beside a caption describing its chart: only panel (a) is
    drawn, unlabelled."""
    data, _ = stored
    no_limits = {k: v for k, v in data.items() if not k.startswith("limit_")}
    cnt = plots.limit_counts(no_limits)
    assert cnt["not_ok"] > 0 and cnt["limits"] == {}
    fig = plots.limits_plot(no_limits)
    axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(axes) == 1 and axes[0].axison
    _labelled(axes[0])
    assert axes[0].get_title() == f"why {cnt['not_ok']:,} of {cnt['rows']:,} rows are infeasible"
    assert not any("(b)" in t for t in drawn_texts(fig))

    # one reason: its bars in a wider slot, not a block filling the panel
    reason = np.asarray(no_limits["reason"]).astype(str)
    main = max(cnt["reasons"], key=lambda r: sum(cnt["reasons"][r].values()))
    keep = (reason == "") | (reason == main)
    one = {k: np.asarray(v)[keep] for k, v in no_limits.items()}
    assert list(plots.limit_counts(one)["reasons"]) == [main]
    ax = _data_axes(plots.limits_plot(one))[0]
    lo, hi = sorted(ax.get_ylim())
    thick = sum(b.get_height() for b in ax.patches if b.get_width() > 0)
    assert 0 < thick / (hi - lo) < 0.5


def test_limits_plot_of_few_designs_ticks_whole_counts(stored):
    """One infeasible design: the count axes were ticked at 0, 0.2, 0.4, … and, formatted
    as whole numbers, read "0 0 0 1 1 1"; each count is ticked once, at whole numbers."""
    data, _ = stored
    status = np.asarray(data["status"]).astype(str)
    first = int(np.flatnonzero(status == "infeasible")[0])
    keep = (status == "ok") | (np.arange(status.size) == first)
    few = {k: np.asarray(v)[keep] for k, v in data.items()}
    assert plots.limit_counts(few)["not_ok"] == 1
    fig = plots.limits_plot(few)
    fig.canvas.draw()
    a, b = _data_axes(fig)
    for axis in (a.xaxis, b.yaxis):
        lo, hi = sorted(axis.get_view_interval())
        ticks = [t for t in axis.get_majorticklocs() if lo <= t <= hi]
        assert ticks and all(float(t).is_integer() for t in ticks), ticks
        shown = [t.get_text() for t in axis.get_ticklabels() if t.get_text()]
        assert len(shown) == len(set(shown)), shown


def test_limits_plot_all_feasible(stored):
    data, _ = stored
    ok = np.asarray(data["status"]).astype(str) == "ok"
    only_ok = {k: np.asarray(v)[ok] for k, v in data.items()}
    cnt = plots.limit_counts(only_ok)
    assert cnt["not_ok"] == 0 and cnt["reasons"] == {} and cnt["limits_scope"] == "all"
    fig = plots.limits_plot(only_ok)
    for ax in _data_axes(fig):
        _labelled(ax)


# --------------------------------------------------------------------------------------
# output and global state
# --------------------------------------------------------------------------------------
def test_save_figure_writes_150_dpi_png_and_svg(stored, tmp_path):
    from PIL import Image

    data, _ = stored
    fig = plots.line_plot(data, x=fab.INCL, y="capacity_margin", hue="architecture", axes=AXES)
    png, svg = plots.save_figure(fig, tmp_path / "figures" / "gamma")
    assert png.name == "gamma.png" and svg.name == "gamma.svg"
    with Image.open(png) as im:
        dpi = im.info["dpi"]
        assert dpi[0] == pytest.approx(150, abs=0.5)
        assert im.size == (round(6.4 * 150), round(4.3 * 150))
    text = svg.read_text()
    assert text.startswith("<?xml") and "<svg" in text
    # reproducible SVG: no date stamp
    assert "<dc:date>" not in text


def test_figures_leave_no_pyplot_or_rc_state():
    code = f"""
import sys, json, importlib.util
import matplotlib
# (reading rcParams["backend"] would itself import pyplot: leave it out)
before = {{k: matplotlib.rcParams[k] for k in matplotlib.rcParams if k != "backend"}}
import numpy as np
from vacts_design.report import figures as plots
spec = importlib.util.spec_from_file_location("f", {str(DATA / "report/fabricate.py")!r})
fab = importlib.util.module_from_spec(spec); spec.loader.exec_module(fab)
cols, designs = fab.results()
data = {{k: np.asarray(v, dtype=object if isinstance(v[0], str) else None)
        for k, v in cols.items()}}
import tempfile, pathlib
out = pathlib.Path(tempfile.mkdtemp())
figs = [
    plots.line_plot(data, x=fab.INCL, y="capacity_margin", hue="architecture", mark="optimum"),
    plots.heatmap_plot(data, x=fab.RADIUS, y=fab.INCL),
    plots.spaces_plot(designs["nominal-acts"]),
    plots.limits_plot(data),
]
for i, f in enumerate(figs):
    plots.save_figure(f, out / str(i))
pyplot = "matplotlib.pyplot" in sys.modules
changed = [k for k in before if before[k] != matplotlib.rcParams[k]]
print(json.dumps({{"pyplot": pyplot, "changed": changed}}))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out == {"pyplot": False, "changed": []}


def test_a_heatmap_cell_of_excluded_designs_only_is_no_admissible_design_not_a_failure():
    """A 3 x 3 grid of γ: the cell (1, 1) holds only excluded designs, the cell (2, 0) no
    number.  The excluded cell was grey, "not computable"; the infeasible cell beside it
    (γ < 0 at (0, 1)) was not hatched: the contour through cell centres leaves out the
    quads touching a masked cell."""
    from matplotlib.patches import Rectangle

    xs, ys = [1.0, 2.0, 3.0], [10.0, 20.0, 30.0]
    x, y = np.meshgrid(xs, ys)
    g = np.array([[1.0, 2.0, 3.0], [-1.0, 5.0, 2.0], [np.nan, 1.0, 4.0]])
    status = np.full(g.shape, "ok", dtype=object)
    status[g < 0] = "infeasible"
    status[1, 1] = "excluded"
    data = {
        "quadrotors[*].winches[0].drum_radius": x.ravel() / 1e3,
        "cables[*].inclination": y.ravel(),
        "capacity_margin_N": g.ravel(),
        "status": status.ravel(),
    }
    fig = plots.heatmap_plot(
        data, x="quadrotors[*].winches[0].drum_radius", y="cables[*].inclination",
        z="capacity_margin",
    )  # fmt: skip
    (ax,) = _data_axes(fig)
    texts = _legend_texts(ax)
    assert "no admissible design" in texts and "not computable" in texts
    cells = {
        (round(r.get_x() + r.get_width() / 2, 6), round(r.get_y() + r.get_height() / 2, 6)):
        r.get_hatch()
        for r in ax.patches if isinstance(r, Rectangle)
    }  # fmt: skip
    assert cells[(2.0, 20.0)] == ".."  # the excluded cell
    assert cells[(1.0, 20.0)] == "///"  # the infeasible cell beside it
    # only the excluded cell: no "not computable" entry
    data["capacity_margin_N"] = np.nan_to_num(g, nan=1.0).ravel()
    fig = plots.heatmap_plot(
        data, x="quadrotors[*].winches[0].drum_radius", y="cables[*].inclination",
        z="capacity_margin",
    )  # fmt: skip
    texts = _legend_texts(_data_axes(fig)[0])
    assert "no admissible design" in texts and "not computable" not in texts


def test_displayed_units_are_the_stored_units_converted():
    """The report's axis units (``report.plotdata``) and the units the result files store
    (``config.units``, checked against the schema) say the same thing: the same unit in
    another notation, or mm where the scale from the stored m is 1000."""
    from vacts_design.config.units import KEY_UNITS
    from vacts_design.report.plotdata import _LEAVES

    notation = {"°": "deg", "N·m": "N*m", "N·s²": "N*s^2", "N·m·s²": "N*m*s^2", "m/s²": "m/s^2"}
    for leaf, (_label, shown, scale) in _LEAVES.items():
        if shown == "-":
            assert leaf not in KEY_UNITS, leaf
            continue
        stored = KEY_UNITS[leaf]
        if scale == 1e3:
            assert (shown, stored) == ("mm", "m"), leaf
        else:
            assert scale == 1.0 and notation.get(shown, shown) == stored, leaf


def _contrast(a, b) -> float:
    """WCAG 2 contrast ratio of two colours (1: the same luminance … 21: black on white)."""

    def lum(c):
        rgb = np.asarray(mcolors.to_rgba(c), float)[:3]
        lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
        return float(lin @ [0.2126, 0.7152, 0.0722])

    hi, lo = sorted((lum(a), lum(b)), reverse=True)
    return (hi + 0.05) / (lo + 0.05)


def _hatch_colours_at(ax, x: float, y: float) -> list:
    """The hatch colours drawn at the data point (x, y): a hatched contour region that holds
    it (inside its clip path, if any), a hatched patch that holds it."""
    ax.figure.canvas.draw()  # the layout sets the transforms
    point = ax.transData.transform((x, y))
    out = []
    for c in [*ax.collections, *ax.patches]:
        hatches = getattr(c, "hatches", None) or [c.get_hatch()]
        if not any(hatches):
            continue
        inside = any(
            p.contains_point(point, transform=c.get_transform()) for p in c.get_paths()
        ) if hasattr(c, "get_paths") else c.contains_point(point)  # fmt: skip
        clip = c.get_clip_path()
        if clip is not None:
            inside &= clip.get_fully_transformed_path().contains_point(point)
        if inside:
            out.append(mcolors.to_rgba(np.asarray(c.get_hatchcolor()).reshape(-1, 4)[0]))
    return out


def test_the_infeasible_hatch_contrasts_with_every_cell():
    """The hatch of γ < 0 was dark red on every cell: it vanished on the darkest reds of the
    colour map.  Each infeasible cell (the contour-hatched region, the cells hatched one by
    one beside a cell without a number, a one-row grid) is hatched in a colour that
    contrasts with its own, and the legend key shows the swatches drawn."""
    xs, ys = [1.0, 2.0, 3.0, 4.0], [10.0, 20.0, 30.0]
    g = np.array([[2.0, 1.0, -0.2, -0.4], [1.5, -0.3, -4.0, -8.0], [np.nan, -7.5, -0.25, -6.0]])
    for rows in (slice(None), slice(1, 2)):  # the 3 x 4 grid, its middle row alone
        gg = g[rows]
        x, y = np.meshgrid(xs, np.asarray(ys)[rows])
        data = {
            fab.RADIUS: x.ravel() / 1e3,
            fab.INCL: y.ravel(),
            "capacity_margin_N": gg.ravel(),
            "status": np.where(gg < 0, "infeasible", "ok").astype(object).ravel(),
        }
        fig = plots.heatmap_plot(data, x=fab.RADIUS, y=fab.INCL, z="capacity_margin")
        (ax,) = _data_axes(fig)
        mesh = ax.collections[0]
        faces = mesh.to_rgba(mesh.get_array()).reshape(*gg.shape, 4)
        used = set()
        for iy, ix in zip(*np.nonzero(gg < 0), strict=True):
            drawn = _hatch_colours_at(ax, xs[ix], y[iy, ix])
            assert drawn, f"cell γ = {gg[iy, ix]} not hatched"
            for h in drawn:
                assert _contrast(h, faces[iy, ix]) >= 3, (
                    f"hatch {h} on the cell γ = {gg[iy, ix]} ({faces[iy, ix]}) does not show"
                )
                used.add(h)
        # both a light and a dark infeasible cell: both hatch colours
        assert used == {mcolors.to_rgba("black"), mcolors.to_rgba("white")}
        # the key: a swatch per hatch colour, each as visible on its face as on the map
        leg = ax.get_legend()
        assert "infeasible (γ < 0)" in [t.get_text() for t in leg.get_texts()]
        keys = [p for p in leg.findobj(Rectangle) if p.get_hatch() == "///"]
        assert {mcolors.to_rgba(p.get_hatchcolor()) for p in keys} == used
        for p in keys:
            assert _contrast(p.get_hatchcolor(), p.get_facecolor()) >= 3
