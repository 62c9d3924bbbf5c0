"""Issue 25: every report figure legible on the page, and numbers in one format per quantity.

The layout check (redkin.render.layout.layout_problems) reads a drawn figure as the report shows it
(its saved width shrunk to the page's 1180 px content width): every text >= 10 px, every panel >= 300 px
wide, no two axes' tight boxes overlapping (colour bars included), no figure text or legend over an
axes, no legend over the bars. Each figure type is built at small sizes from small data (Agg).
"""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from redkin import load_model  # noqa: E402
from redkin.analysis.indices import ErrorDirections, error_directions  # noqa: E402
from redkin.formatting import decimals_for, fixed, rounded, significant, step_decimals, value_range  # noqa: E402
from redkin.render import layout, plots, study_figures  # noqa: E402
from redkin.render.tables import Table  # noqa: E402

SPATIAL = ErrorDirections((True, True, True), (True, True, True), "test")
PLANAR = ErrorDirections((True, True, False), (False, False, True), "test")


@pytest.fixture
def drawn(monkeypatch):
    """The figures the writers hand to save(), kept (nothing is written) and closed afterwards."""
    kept = []

    def keep(fig, path, *args, **kwargs):
        kept.append(fig)
        return path

    monkeypatch.setattr(plots, "save", keep)
    monkeypatch.setattr(study_figures, "save", keep)
    yield kept
    for fig in kept:
        plt.close(fig)


def legible(fig) -> None:
    problems = layout.layout_problems(fig)
    assert not problems, "\n".join(problems)


@pytest.fixture(scope="module")
def maps():
    """(WorkspaceMap, GFNIResult, model) of A (3-DOF spatial, z-beta-gamma), 4-RRR (planar x-y-phi) and hexa8
    (6-DOF: three coordinates fixed in each title), on grids of twice the models' steps (a few slices each)."""
    from redkin.analysis.workspace import PoseGrid, gfni

    out = {}
    for name in ("A", "4-RRR", "hexa8"):
        model = load_model(name)
        ws = model.workspace
        res, wmap = gfni(model, PoseGrid(ws.lower, ws.upper, 2 * np.asarray(ws.step)))
        out[name] = (wmap, res, model)
    return out


# ----------------------------------------------------------------- the check itself


def test_page_width_is_the_report_css_content_width():
    from redkin.render.html import CSS

    body = re.search(r"body\s*\{[^}]*max-width:\s*(\d+)px", CSS)
    assert body and int(body.group(1)) == layout.PAGE_WIDTH_PX


def test_the_check_fails_on_a_strip_of_small_panels():
    """Today's LFNI strip (issue 25): nine 7-pt panels side by side, 2317 px shrunk to the page."""
    fig, axes = plt.subplots(1, 9, figsize=(2.2 * 9 + 1.2, 2.5), constrained_layout=True)
    for ax in axes:
        ax.pcolormesh(np.random.default_rng(0).random((4, 4)))
        ax.set_title("x = 0.05 m", fontsize=7)
        ax.tick_params(labelsize=7)
    width, scale = layout.displayed_scale(fig)
    assert width > 2000 and scale < 0.6
    problems = layout.layout_problems(fig)
    plt.close(fig)
    assert any("px high" in p for p in problems) and any("px wide (< 300 px)" in p for p in problems)


def test_the_check_fails_on_a_colour_bar_over_a_panel_and_a_legend_over_bars():
    """Today's atlas: a colour bar stolen from two panels of a four-column grid, no layout engine, lands over
    the next panel; a legend in the upper right of a histogram whose bars reach it."""
    fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.4))
    sc = axes[0].scatter([0, 1], [0, 1], c=[0, 1])
    axes[1].set_ylabel("lambda3 [a long label]")
    fig.colorbar(sc, ax=axes[:1], shrink=0.8, label="gfni")
    axes[2].hist(np.linspace(0, 1, 200), bins=5, label="a legend with a long label")
    axes[2].legend(loc="upper right")
    problems = layout.layout_problems(fig)
    plt.close(fig)
    assert any("overlaps" in p for p in problems), problems
    assert any("legend over the bars" in p for p in problems), problems


def test_the_check_passes_a_plain_figure_and_sees_a_suptitle_over_an_axes():
    fig, ax = plt.subplots(figsize=(5, 3.5), layout="constrained")
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("t [s]")
    fig.suptitle("title")
    assert layout.layout_problems(fig) == []
    fig.suptitle("title", y=0.5)  # moved onto the axes
    assert any("figure 'title' over" in p for p in layout.layout_problems(fig))
    plt.close(fig)


# ----------------------------------------------------------------- every figure type


@pytest.mark.parametrize("name", ["A", "4-RRR", "hexa8"])
def test_lfni_slices_are_a_legible_grid_with_one_colour_bar(drawn, maps, name, tmp_path):
    wmap, res, model = maps[name]
    plots.lfni_slices({name: maps[name]}, tmp_path / "l.png")
    fig = drawn[-1]
    legible(fig)
    panels = [ax for ax in fig.axes if ax.get_visible() and ax.get_title()]
    bars = [ax for ax in fig.axes if getattr(ax, "_colorbar", None) is not None]
    reached = [z for z, row in zip(wmap.grid.axes[0], wmap.reachable) if np.asarray(row).any()]
    assert len(panels) == len(reached) and len(bars) == 1
    label = bars[0].get_xlabel() + bars[0].get_ylabel()
    assert "LFNI [" in label and "lower is better" in label
    assert len({round(ax.get_position().x0, 3) for ax in panels}) == min(len(panels), plots.GRID_COLUMNS)


def test_two_models_share_one_colour_scale(drawn, maps, tmp_path):
    plots.lfni_slices({name: maps[name] for name in ("A", "4-RRR")}, tmp_path / "two.png")
    fig = drawn[-1]
    legible(fig)
    meshes = [ax.collections[0] for ax in fig.axes if ax.get_visible() and ax.get_title()]
    assert len({m.get_clim() for m in meshes}) == 1


def _workspace_sim(rng, rows=80, planar=False, rotation=True):
    rms = np.abs(rng.normal(50e-6, 10e-6, (rows, 4)))
    if planar:
        rms[:, 2] = 0.0
    return SimpleNamespace(rms=rms, rotation_rms=np.abs(rng.normal(1e-4, 2e-5, rows)) if rotation else None)


def test_error_histograms_keep_legends_off_the_bars_and_drop_a_zero_direction(drawn, tmp_path, rng):
    sims = {"A": _workspace_sim(rng), "B": _workspace_sim(rng)}
    plots.error_histograms(sims, tmp_path / "h.png")
    legible(drawn[-1])
    planar = {"4-RRR": _workspace_sim(rng, planar=True)}
    plots.error_histograms(planar, tmp_path / "p.png", {"4-RRR": error_directions(load_model("4-RRR"))})
    fig = drawn[-1]
    legible(fig)
    labels = [ax.get_xlabel() for ax in fig.axes if ax.get_visible()]
    assert len(labels) == 3 and not any("e_z" in t for t in labels)


@pytest.mark.parametrize("directions", [SPATIAL, PLANAR], ids=["spatial", "planar"])
def test_mode_error_histograms(drawn, tmp_path, rng, directions):
    planar = directions is PLANAR
    sims = {"best hybrid": _workspace_sim(rng, planar=planar), "all-position": _workspace_sim(rng, planar=planar)}
    study_figures.mode_error_histograms(sims, directions, tmp_path / "m.png", "M: TCP error")
    fig = drawn[-1]
    legible(fig)
    assert any("e_z" in ax.get_xlabel() for ax in fig.axes) == (not planar)


@pytest.mark.parametrize("name", ["A", "4-RRR"])
def test_control_mode_maps(drawn, maps, name, tmp_path):
    from redkin.analysis.control import control_modes
    from redkin.analysis.workspace import PoseGrid

    wmap, _, model = maps[name]
    g = wmap.grid
    cm = control_modes(model, PoseGrid(g.lower, g.upper, g.step))
    plots.control_mode_maps({name: (cm, float(np.median(g.axes[0])), model)}, tmp_path / "c.png")
    legible(drawn[-1])


def _sweep(rng, k, designs=40):
    names = ["lambda1", "lambda2", "lambda3"][:k]
    status = np.where(rng.random(designs) < 0.8, 0, 1).astype(np.int8)
    return SimpleNamespace(designs=rng.random((designs, k)), names=names, status=status, settings={"model": "B"})


@pytest.mark.parametrize("k", [1, 2, 3])
def test_atlas_figures(drawn, tmp_path, rng, k):
    from redkin.explore import atlas

    res = _sweep(rng, k)
    atlas.value_figure(res, "gfni", rng.uniform(1, 2, res.status.size), tmp_path / "g.png")
    legible(drawn[-1])
    atlas.status_figure(res, tmp_path / "s.png")
    legible(drawn[-1])


def test_atlas_front_figure(drawn, tmp_path, rng):
    from redkin.explore import atlas

    V = rng.random((40, 2))
    atlas.front_figure(["gfni", "reach"], V, np.ones(40, bool), rng.random(40) < 0.3, tmp_path / "f.png", "B")
    legible(drawn[-1])


@pytest.mark.parametrize("name", ["A", "4-RRR"])
def test_machine_drawings(name):
    from redkin.render.drawings import draw_machine

    fig = draw_machine(load_model(name))
    try:
        legible(fig)
    finally:
        plt.close(fig)


def _trajectory_sim(T=60, m=4):
    t = np.linspace(0.0, 2.0, T)
    subsets = [tuple(j for j in range(m) if j != i) for i in range(m)]  # chain i in force control
    strategies = [SimpleNamespace(name=f"chain {i + 1}", subset=i) for i in range(m)] + \
                 [SimpleNamespace(name="argmin E", subset=None), SimpleNamespace(name="argmin EX", subset=None)]
    choice = np.tile((np.arange(T) // 15) % m, (len(strategies), 1))
    errors = 1e-5 * np.sin(t[None, None, :, None] + np.arange(3)) * np.ones((len(strategies), 2, 1, 1))
    return SimpleNamespace(t=t, subsets=subsets, strategies=strategies, choice=choice, model="A", errors=errors, per_leg=True,
                           tcp=np.c_[np.cos(t), np.sin(t), 0.1 * t], poses=np.c_[0.6 + 0 * t, 0.1 * t, 0.05 * t])


def test_trajectory_figures(drawn, tmp_path):
    sim = _trajectory_sim()
    plots.trajectories({"A": sim.tcp, "B": 0.9 * sim.tcp}, tmp_path / "t.png")
    legible(drawn[-1])
    plots.tracking_errors({"A": (sim.t, sim.errors[0, 0]), "B": (sim.t, 0.8 * sim.errors[0, 0])}, tmp_path / "e.png")
    legible(drawn[-1])
    plots.trajectory_coordinates(sim.t, sim.poses, tmp_path / "p.png", load_model("A"))
    legible(drawn[-1])
    plots.chain_choice(sim, tmp_path / "c.png")
    legible(drawn[-1])
    for directions in (SPATIAL, PLANAR):
        study_figures.tracking_errors(sim, directions, tmp_path / "s.png", "A: TCP error")
        legible(drawn[-1])


def test_convergence_and_empty_figures(drawn, tmp_path):
    runs = {"local": SimpleNamespace(history=[[1, 2.0], [10, 1.6], [100, 1.45]], gfni=1.45)}
    plots.convergence(runs, tmp_path / "c.png", reference=1.44)
    legible(drawn[-1])
    study_figures.design_convergence(runs, tmp_path / "d.png", "M: GFNI optimisation", 2.0)
    legible(drawn[-1])
    plots.empty_figure(tmp_path / "e.png", "LFNI", "no model: nothing to plot")
    legible(drawn[-1])


# ----------------------------------------------------------------- numbers


def test_no_negative_zero_at_any_precision():
    for v in (-0.0, -1e-17, -0.00004999, -0.0000001):
        for decimals in (0, 2, 3, 4):
            text = fixed(v, decimals)
            assert not text.startswith("-") and float(text) == 0.0, (v, decimals, text)
            assert fixed(v, decimals, sign=True).startswith("+")
    assert fixed(-0.005, 2) == "-0.01" and fixed(-1.25, 1) == "-1.2"  # a negative that does not round to 0 keeps its sign
    assert significant(-0.0) == "0.000" and rounded([-1e-12, 1.0, -0.0], 9) == [0.0, 1.0, 0.0]
    assert all(math.copysign(1, x) > 0 for x in rounded([-1e-12, -0.0], 3))


def test_significant_digits_are_counted_and_kept():
    rng = np.random.default_rng(3)
    for v in np.concatenate([10 ** rng.uniform(-3.9, 5, 200), -10 ** rng.uniform(-3.9, 5, 50)]):
        for digits in (3, 4, 6):
            text = significant(v, digits)
            shown = text.lstrip("-").replace(".", "").lstrip("0")
            assert len(shown) >= digits, (v, digits, text)  # trailing zeros kept (4.190, never 4.19)
            assert len(shown) == digits or abs(v) >= 10 ** (digits - 1) - 0.5, (v, digits, text)
            step = 10.0 ** -decimals_for(float(text), digits)
            assert abs(float(text) - v) <= 0.5 * step * (1 + 1e-9), (v, digits, text)  # correctly rounded
    assert significant(4.19) == "4.190" and significant(1.5e-7) == "1.500e-07" and significant(9.99996) == "10.00"
    assert significant(float("nan"), nan="") == "" and significant(float("-inf")) == "-inf"


def test_a_range_has_one_format():
    assert value_range(4.19, 4.441) == "4.190 .. 4.441"
    assert value_range(0.35, 12.5) == "0.35 .. 12.50" and value_range(4.19, 4.441, decimals=2) == "4.19 .. 4.44"
    for lo, hi in ((0.0123, 0.5), (2.909, 3.012), (-0.0001, 7.0)):
        a, b = value_range(lo, hi).split(" .. ")
        assert len(a.split(".")[-1]) == len(b.split(".")[-1])


def test_slice_titles_write_every_sample_of_an_axis_alike(drawn, maps, tmp_path):
    assert [step_decimals(s) for s in (0.05, 0.025, 0.1, 1.0, 0.0125)] == [2, 3, 1, 0, 4]
    assert plots.value_text(("x",), ("m",), 0, -1e-17, 0.05) == "x = 0.00 m"  # a linspace zero a hair below 0
    plots.lfni_slices({"4-RRR": maps["4-RRR"]}, tmp_path / "l.png")
    titles = [ax.get_title().split("x = ")[1].split(" m")[0] for ax in drawn[-1].axes if ax.get_title()]
    assert len(titles) > 2 and "0.0" in titles
    assert {len(t.split(".")[1]) for t in titles} == {1}  # grid step 0.1 m: "-0.2", "0.0", "0.2", never "0" beside "0.1"


def test_tables_show_no_negative_zero_in_html_csv_markdown_and_text():
    t = Table("t", ["a", "b"], [[-0.001, -1e-17], [-2.5, float("nan")]])
    for out in (t.html(), t.csv(), t.markdown(), t.text()):
        assert "-0.00" not in out and "-2.50" in out
    assert "<td>0.00</td>" in t.html() and "0.00,0.00" in t.csv()


def test_twists_and_cli_lines_show_no_negative_zero(capsys):
    from redkin.analysis.mobility import describe_twist
    from redkin.cli import main
    from redkin.cli.common import fmt

    assert describe_twist(np.array([0, 0, 0, -1e-17, -1e-12, 1.0])) == "translation along (+0.000, +0.000, +1.000)"
    assert "-0.000" not in describe_twist(np.array([1.0, -1e-14, 0, 0, 0.6, -1e-13]))
    assert fmt(-1e-9, 6) == "0.000000" and fmt(float("-inf")) == "-inf"
    assert main(["pose", "3-PRS-UPS", "--pose", "0.6,0,0"]) == 0
    out = capsys.readouterr().out
    assert "-0.0" not in out
    for line in (s for s in out.splitlines() if s.startswith("leg ")):  # every joint value says its unit
        for joint in re.findall(r"  ([A-Z]) ([^A-Z]*)", " " + line.split(":", 1)[1]):
            assert joint[1].strip().endswith(("m", "rad")), line


def test_sweep_summary_columns_align():
    from redkin.cli.explore import sweep_output

    res = SimpleNamespace(
        counts=lambda: {"ok": 3, "infeasible": 1, "failed": 0, "pending": 0}, status=np.zeros(4), names=["a", "b"],
        settings={"sampler": "sobol", "seed": 0}, evaluations=4, batches=1, wall_seconds=1.0, store="s.zarr",
        feasible=np.array([True, True, True, False]), designs=np.arange(8.0).reshape(4, 2),
        objectives={"gfni": np.array([1.45169, 1.6, 1.7, 1.0]), "reach": np.array([0.5, 0.9, 0.2, 1.0]),
                    "mean_lfni": np.array([1.2, 1.1, 1.3, 1.0])})  # a label longer than the others
    variables = {"a": {"default": 1.0, "lower": 0.5, "upper": 2.0, "scale": ["tool"]},
                 "b": {"default": 0.0, "lower": -1.0, "upper": 1.0, "rotate": [{"axis": [0, 0, 1], "paths": ["tool"]}]}}
    _, text = sweep_output(SimpleNamespace(name="B", design={"variables": variables}), res)
    lines = text.splitlines()
    assert sum(line.startswith(" ") for line in lines) == 1  # the second variable's line: no label of its own
    starts = {re.match(r"(\S+( \S+)?)?\s+", line).end() for line in lines}
    assert len(starts) == 1, text
    assert re.search(r"^best gfni +1\.45169 at a = 0\.00000, b = 1\.00000$", text, re.M), text


@pytest.mark.parametrize("name", ["A", "4-RRR"])
def test_load_maps_are_legible(drawn, name):
    """The 'Under the process load' figure: panels >= 300 px and texts >= 10 px on the page (it was one row of
    three 233 px panels with 7 pt ticks)."""
    from redkin.analysis import process_load as pl
    from redkin.analysis.workspace import PoseGrid

    model = load_model(name)
    ws = model.workspace
    lmap = pl.load_workspace(model, PoseGrid(ws.lower, ws.upper, 2 * np.asarray(ws.step)))
    study_figures.load_maps(lmap, model, "unused.png", f"{name}: under the process load (lower is better)")
    legible(drawn[-1])
