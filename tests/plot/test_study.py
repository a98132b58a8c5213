"""Figures of a stored study (drillopt.plot.study), from a small real study."""

from __future__ import annotations

import pytest
from matplotlib.figure import Figure

from drillopt.plot import study as plot_study_module
from drillopt.robust import CONSTRAINT_NAMES


@pytest.fixture(scope="module")
def ds(small_study):
    return plot_study_module.as_dataset(small_study)


def test_figures_return_figures(ds):
    for robust in (False, True):
        assert isinstance(plot_study_module.objective(ds, robust=robust), Figure)
        assert isinstance(plot_study_module.feasibility(ds, robust=robust), Figure)
        for name in CONSTRAINT_NAMES:
            fig = plot_study_module.constraint(ds, name, robust=robust)
            ax = fig.axes[0]
            limits = [line for line in ax.lines if line.get_linestyle() == "--"]
            assert limits, name  # the limit is drawn
            assert limits[0].get_ydata()[0] == float(ds[f"limit_{name}"])
    assert isinstance(plot_study_module.convergence(ds), Figure)


def test_one_line_per_weight_on_bit(ds):
    fig = plot_study_module.objective(ds)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["$f_c$ = 95 kN", "$f_c$ = 105 kN"]


def test_panels_take_ax(ds):
    fig = Figure()
    a, b = fig.subplots(1, 2)
    assert plot_study_module.objective(ds, ax=a) is fig
    assert plot_study_module.constraint(ds, "fatigue_damage", robust=True, ax=b) is fig


def test_plot_study_writes_every_figure(ds, tmp_path):
    paths = plot_study_module.plot_study(ds, tmp_path)
    assert set(paths) == set(plot_study_module.FIGURES)
    for key, path in paths.items():
        assert path.name == plot_study_module.FIGURES[key]
        assert path.stat().st_size > 5000


def test_the_study_figures_drawn_by_render_are_savefigs(ds, tmp_path):
    """``render`` (one draw per figure, renderers shared with their text caches) writes what
    ``savefig`` writes, figure by figure."""
    import io

    jobs = plot_study_module.figure_jobs(ds)
    paths = plot_study_module.render(jobs, {k: tmp_path / f"{k}.png" for k in jobs}, workers=1)
    assert set(paths) == set(jobs)
    for key, path in paths.items():
        buf = io.BytesIO()
        jobs[key]().savefig(buf, format="png", dpi=plot_study_module.DPI,
                            pil_kwargs=dict(plot_study_module.PNG_OPTIONS))  # fmt: skip
        assert path.read_bytes() == buf.getvalue(), key
