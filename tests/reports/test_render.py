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
