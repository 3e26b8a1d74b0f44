"""Figures are drawn from the Dataset alone and show its data."""

from __future__ import annotations

import numpy as np

import hubrod_sweep
from hubrod_sweep.output import plot

SMALL = {
    "study": {"name": "p", "scene": "prescribed"},
    "system": {"alpha": 0.1, "delta": 0.1, "N": 2},
    "motion": {"gamma0": 0.2, "T": 5.0},
    "time": {"t_end": 20.0, "dt": 0.01, "save_dt": 0.05},
}


def test_trajectory_phases_and_history_show_the_data(tmp_path):
    out = tmp_path / "p.nc"
    ds = hubrod_sweep.run(SMALL, output=out, workers=1)
    figures = plot.draw(ds)
    assert set(figures) == {"trajectory", "history", "phases"}
    lines = figures["trajectory"].axes[0].get_lines()
    # four phases, coloured apart, together the whole trajectory
    segments = [ln for ln in lines if ln.get_label() in dict(plot.PHASES)]
    assert len(segments) == 4
    v = np.concatenate([ln.get_xdata() for ln in segments])
    assert set(np.round(v, 15)) == set(np.round(ds.tip_v.values, 15))
    hist = figures["history"].axes[0].get_lines()[0]
    np.testing.assert_array_equal(hist.get_ydata(), ds.tip_v.values)
    written = plot.plot_file(out, tmp_path / "figs")
    assert sorted(p.name for p in written) == ["p_history.png", "p_phases.png", "p_trajectory.png"]
    assert all(p.stat().st_size > 10_000 for p in written)


def test_sweep_draws_one_curve_per_case():
    study = {**SMALL, "sweep": {"alpha": [0.0, 0.5, 1.0]}}
    ds = hubrod_sweep.run(study, workers=1)
    ax = plot.draw(ds)["trajectory"].axes[0]
    curves = [ln for ln in ax.get_lines() if ln.get_label().startswith("$\\alpha$")]
    assert len(curves) == 3
    np.testing.assert_array_equal(curves[2].get_ydata(), ds.tip_w.sel(alpha=1.0).values)


def test_modes_campbell_and_frequency_curves():
    campbell = {
        "study": {"name": "m", "scene": "modes"},
        "system": {"alpha": 0.1, "N": 4},
        "modes": {"count": 4},
        "sweep": {"gamma": {"start": 0.0, "stop": 2.0, "num": 5}},
    }
    ds = hubrod_sweep.run(campbell, workers=1)
    ax = plot.draw(ds)["campbell"].axes[0]
    assert len(ax.get_lines()) >= 4
    curve = {**campbell, "sweep": {"beta": [0.2, 0.6, 1.0], "alpha": [0.5, 1.0]}}
    ds = hubrod_sweep.run(curve, workers=1)
    ax = plot.draw(ds)["frequency"].axes[0]
    first = ax.get_lines()[0]
    np.testing.assert_array_equal(first.get_xdata(), ds.beta.values)
    np.testing.assert_array_equal(
        first.get_ydata(), ds.frequency.sel(alpha=0.5).isel(mode=0).values
    )


def test_plot_command_line(tmp_path, capsys):
    out = tmp_path / "p.nc"
    hubrod_sweep.run(SMALL, output=out, workers=1)
    assert plot.main([str(out), "--output-dir", str(tmp_path / "f")]) == 0
    assert (tmp_path / "f" / "p_trajectory.png").is_file()
    assert plot.main([str(tmp_path / "missing.nc")]) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_a_summaries_only_file_is_refused_with_a_reason(tmp_path, capsys):
    study = {
        "study": {"name": "summ", "scene": "prescribed", "store": "summary"},
        "time": {"t_end": 2.0, "integrator": "modal", "dt": 0.05},
    }
    hubrod_sweep.run(study, output=tmp_path / "summ.nc", workers=1)
    code = plot.main([str(tmp_path / "summ.nc"), "--output-dir", str(tmp_path / "png")])
    err = capsys.readouterr().err
    assert code == 2 and "nothing to plot" in err and "store = 'full'" in err
    assert not list((tmp_path / "png").glob("*.png"))


def inside_the_figure(fig) -> bool:
    """Everything each axes draws (labels, titles, tick labels, legend, colour bar) lies
    within the figure: nothing is clipped at its edges."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    for ax in fig.axes:
        ext = ax.get_tightbbox(renderer)
        if ext.x0 < box.x0 - 1 or ext.y0 < box.y0 - 1 or ext.x1 > box.x1 + 1 or ext.y1 > box.y1 + 1:
            return False
    return True


def test_twelve_cases_flagged_and_failed_apart_legend_outside(tmp_path):
    ds = hubrod_sweep.run("studies/plots/torque_12.toml", workers=1)
    codes = ds.status.values
    assert (codes == 0).sum() == 9 and (codes == 4).sum() == 2 and (codes == 3).sum() == 1
    for kind, fig in plot.draw(ds).items():
        ax = fig.axes[0]
        lines = [ln for ln in ax.get_lines() if ln.get_label().startswith("$\\bar E_0$")]
        assert len(lines) == 12
        assert (
            len({tuple(np.round(ln.get_color(), 6)) for ln in lines if "(" not in ln.get_label()})
            == 9
        )
        styles = {ln.get_label(): ln.get_linestyle() for ln in lines}
        assert [s for k, s in styles.items() if "flagged: status 4" in k] == ["--", "--"]
        assert [s for k, s in styles.items() if "failed: status 3" in k] == [":"]
        # the axes hold the clean cases, not the flagged ones 10 times larger
        clean = (
            ds.tip_v.isel(E0=slice(0, 9)) if kind == "history" else ds.tip_w.isel(E0=slice(0, 9))
        )
        assert ax.get_ylim()[1] < 1.2 * float(abs(clean).max())
        legend = ax.get_legend()
        fig.canvas.draw()
        assert legend.get_window_extent().x0 >= ax.get_window_extent().x1  # beside, not over
        assert inside_the_figure(fig), kind


def test_a_hundred_cases_have_a_colour_bar_and_all_curves(tmp_path):
    study = {**SMALL, "time": {**SMALL["time"], "t_end": 6.0}}
    study["sweep"] = {
        "alpha": {"start": 0.0, "stop": 1.0, "num": 10},
        "beta": [0.1 * k for k in range(1, 11)],
    }
    ds = hubrod_sweep.run(study, workers=1)
    figures = plot.draw(ds)
    fig = figures["trajectory"]
    assert len(fig.axes) == 2 and "alpha" in fig.axes[1].get_ylabel()  # the colour bar
    assert len(fig.axes[0].get_lines()) == 1 + 100  # the v axis line and every case
    assert fig.axes[0].get_legend() is None
    assert all(inside_the_figure(f) for f in figures.values())


def test_one_si_case_keeps_its_labels_inside_the_figure(tmp_path):
    from tests.test_si_output import SI_STUDY

    path = tmp_path / "si.toml"
    path.write_text(SI_STUDY.replace('[sweep]\nmodel = ["galerkin", "liu"]\n', ""))
    figures = plot.draw(hubrod_sweep.run(path, workers=1))
    assert {"trajectory", "history"} <= set(figures)
    assert all(inside_the_figure(f) for f in figures.values())


def test_design_map_hatches_the_linear_limit_and_marks_failed_cases():
    import xarray as xr

    T, gamma0 = np.linspace(2.0, 20.0, 7), np.linspace(0.1, 1.0, 5)
    value = np.outer(1.0 / T, gamma0)
    status = np.zeros(value.shape, dtype=np.int32)
    status[0, -2:] = 4  # beyond the linear range: hatched
    status[3, 1] = 2  # diverged: a cross
    ds = xr.Dataset(
        {"tip_v_max": (("T", "gamma0"), value, {"long_name": "peak", "units": "1"}),
         "status": (("T", "gamma0"), status)},
        coords={"T": T, "gamma0": gamma0}, attrs={"scene": "prescribed"},
    )  # fmt: skip
    figures = plot.draw(ds)
    assert set(figures) == {"map_tip_v_max"}
    ax = figures["map_tip_v_max"].axes[0]
    crosses = [line for line in ax.get_lines() if line.get_marker() == "x"]
    assert len(crosses) == 1
    assert (crosses[0].get_xdata()[0], crosses[0].get_ydata()[0]) == (T[3], gamma0[1])
    hatched = [c for c in ax.collections if "//" in (getattr(c, "hatches", None) or ())]
    assert hatched and "beyond the linear model" in ax.get_title()
    assert ax.get_xlabel() == "T" and ax.get_ylabel() == r"$\gamma_0$"


def test_a_sample_is_drawn_as_a_scatter_matrix_coloured_by_its_summary():
    import xarray as xr

    rng = np.random.default_rng(4)
    alpha, beta, T = rng.uniform(0, 1, 64), rng.uniform(0.1, 1, 64), 10 ** rng.uniform(0, 1, 64)
    status = np.zeros(64, dtype=np.int32)
    status[5] = 2  # diverged: grey, out of the colour scale
    value = alpha + 2 * beta
    value[5] = 1e3
    ds = xr.Dataset(
        {"tip_v_max": ("case", value, {"long_name": "peak", "units": "1"}),
         "status": ("case", status)},
        coords={"alpha": ("case", alpha), "beta": ("case", beta), "T": ("case", T)},
        attrs={"scene": "prescribed", "sampled_inputs": "alpha beta T",
               "sample_scale": "linear linear log", "sample_design": "sobol"},
    )  # fmt: skip
    figures = plot.draw(ds)
    assert set(figures) == {"scatter_tip_v_max"}
    fig = figures["scatter_tip_v_max"]
    shown = [ax for ax in fig.axes if ax.axison]
    assert len(shown) == 3 * 4 // 2 + 1  # the lower triangle, the diagonal and a colour bar
    grid = np.array(fig.axes[:9]).reshape(3, 3)
    assert grid[2][0].get_yscale() == "log" and grid[2][2].get_xscale() == "log"
    crosses = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert crosses and all(len(ln.get_xdata()) == 1 for ln in crosses)
    assert fig.axes[-1].get_ylim()[1] < 10.0  # the colour scale leaves the failed case out
    assert inside_the_figure(fig)
