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
        "time": {"t_end": 2.0, "method": "modal", "dt": 0.05},
    }
    hubrod_sweep.run(study, output=tmp_path / "summ.nc", workers=1)
    code = plot.main([str(tmp_path / "summ.nc"), "--output-dir", str(tmp_path / "png")])
    err = capsys.readouterr().err
    assert code == 2 and "nothing to plot" in err and "store = 'full'" in err
    assert not list((tmp_path / "png").glob("*.png"))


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
