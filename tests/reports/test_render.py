"""The figure jobs give the same files drawn side by side as drawn one after another."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from reports.render import render, workers_for


def write_pid(path: Path, text: str) -> Path:
    path.write_text(f"{text} {os.getpid()}")
    return path


def fail(path: Path) -> Path:
    raise ValueError(f"cannot draw {path.name}")


@pytest.mark.parametrize("workers", [1, 2], ids=["serial", "two-processes"])
def test_every_job_runs_once_and_its_result_comes_back_by_name(tmp_path, workers):
    jobs = [(f"f{k}", write_pid, (tmp_path / f"f{k}.txt", f"job{k}")) for k in range(5)]
    out = render(jobs, workers=workers)
    assert list(out) == [name for name, _, _ in jobs]
    texts = [out[f"f{k}"].read_text().split() for k in range(5)]
    assert [t[0] for t in texts] == [f"job{k}" for k in range(5)]
    pids = {t[1] for t in texts}
    assert (pids == {str(os.getpid())}) == (workers == 1)  # forked workers draw in parallel


def test_a_failing_job_raises_in_the_caller(tmp_path):
    jobs = [("ok", write_pid, (tmp_path / "a", "a")), ("bad", fail, (tmp_path / "b.png",))]
    with pytest.raises(ValueError, match=r"cannot draw b\.png"):
        render(jobs, workers=2)


def test_no_more_workers_than_jobs():
    assert workers_for(1) == 1
    assert 1 <= workers_for(100) <= (os.cpu_count() or 1)


@pytest.mark.parametrize("legend_rows", [0, 30], ids=["no-legend", "legend-of-30-rows"])
def test_a_long_legend_grows_the_figure_instead_of_failing(legend_rows):
    # 30 legend rows need 7.7 in below the panels: matplotlib refuses margins that meet
    # ("bottom cannot be >= top"), so the figure grows to keep each row of panels 1.6 in
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from reports.figures import MIN_PANEL, layout

    fig, axes = plt.subplots(2, 2, figsize=(9, 6))
    layout(fig, legend_rows=legend_rows, title=True)
    height = fig.get_size_inches()[1]
    panel = axes[1][0].get_position().height * height  # the lower row [in]
    if legend_rows == 0:
        assert height == 6  # room enough: the figure keeps its size
    else:  # grown past 6 in; a panel loses only the row gap's share of MIN_PANEL
        assert height > 0.24 * 30 + 2 * MIN_PANEL and panel > 0.9 * MIN_PANEL
    plt.close(fig)


def test_a_run_without_truth_late_in_its_run_leaves_a_gap_not_a_blow_up():
    # a truth that stopped at 0.6 s: a calm run's error is missing after it (a gap); a run
    # that blew up at 0.8 s is drawn at the top of the axis from then on
    import matplotlib.pyplot as plt
    import numpy as np

    from reports.figures import _panel_time
    from reports.series import Series

    t = np.linspace(0.0, 1.0, 11)
    err = np.where(t < 0.6, 1e-3 * (1 + t), np.nan)
    tip = np.zeros((11, 2))
    calm = Series("calm", t, tip, err, None, None, None)
    blown = Series("blown", t, tip, np.where(t < 0.8, err, np.nan), None, None, 0.8)
    fig, ax = plt.subplots()
    _panel_time(ax, [calm, blown], "error", "error [m]", "error")
    top = ax.get_ylim()[1]
    calm_y, blown_y = (np.asarray(line.get_ydata(), float) for line in ax.lines[:2])
    plt.close(fig)
    assert np.all(np.isnan(calm_y[t[1:] >= 0.6]))  # no truth there: nothing drawn
    assert np.all(np.isnan(blown_y[(t[1:] >= 0.6) & (t[1:] < 0.8)]))
    assert np.all(blown_y[t[1:] >= 0.8] == top)  # blown up: at the top of the axis
