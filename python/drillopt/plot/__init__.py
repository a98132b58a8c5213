"""Figures of drillopt (matplotlib, pure Python: no engine needed).

- :mod:`drillopt.plot.point`: one deterministic run (the paper's Figs 3-6);
- :mod:`drillopt.plot.montecarlo`: one Monte Carlo run (Figs 11-12, running estimates,
  histograms);
- :mod:`drillopt.plot.study`: a stored study (Figs 7-10 and 13-16).

Every drawing function returns its :class:`matplotlib.figure.Figure`; a function that draws
one panel takes ``ax=`` to draw into an existing axes (and returns that axes' figure). Nothing
is written to disk unless asked: the ``plot_*`` helpers save the PNG files of the command line.
matplotlib is used through :class:`~matplotlib.figure.Figure` with the Agg canvas, never
through pyplot: no global state, safe in threads and without a display.
"""

from __future__ import annotations

__all__ = ["montecarlo", "point", "study"]
