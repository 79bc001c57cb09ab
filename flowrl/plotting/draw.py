"""Draws the paper's figure types to PNG: score vs frames (mean ± std over seeds) and relative score vs speed.

Figures are ``matplotlib.figure.Figure`` objects saved through the Agg canvas directly, without pyplot: no global
backend is chosen or needed, so plotting works headless and importing this module changes nothing.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from flowrl.plotting.aggregate import SeedCurve

PANEL_INCHES = (4.2, 3.0)
TITLE_CHARS_PER_INCH = 9
LEGEND_ROWS = 3
"""Legend rows that the space below the panels holds; each row beyond makes the figure that much taller."""
"""How many characters of the (12 pt) figure title fit in an inch of figure width, with room to spare."""


@dataclass(frozen=True)
class Line:
    """How one condition is drawn in every panel."""

    label: str
    colour: str
    linestyle: str = "-"


@dataclass(frozen=True)
class RelativePoints:
    """One condition's relative final scores against speed (Fig. 6)."""

    line: Line
    speeds: np.ndarray
    mean: np.ndarray
    std: np.ndarray


def _grid(count: int, columns: int):
    from matplotlib.figure import Figure

    columns = max(1, min(columns, count))
    rows = math.ceil(count / columns)
    fig = Figure(figsize=(PANEL_INCHES[0] * columns, PANEL_INCHES[1] * rows + 0.9), layout="constrained")
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for ax in axes[count:]:
        ax.set_visible(False)
    return fig, axes[:count]


def fit_title(title: str, width_inches: float) -> str:
    """``title`` broken into lines that fit a figure ``width_inches`` wide (a one-panel figure is only 4.2 inches,
    too narrow for a long title on one line: matplotlib would cut it off at both edges)."""
    return textwrap.fill(title, width=max(20, int(TITLE_CHARS_PER_INCH * width_inches)), break_long_words=False)


def fit_legend(fig, handles: list, labels: list[str], columns: int):
    """The figure's legend below its panels, in at most ``columns`` columns: fewer where long labels would make it
    wider than the figure (matplotlib would cut it off at both edges). Rows beyond ``LEGEND_ROWS`` make the figure
    taller by their height, so that the panels keep theirs."""
    for ncols in range(columns, 0, -1):
        legend = fig.legend(handles, labels, loc="outside lower center", ncols=ncols, frameon=False)
        fig.draw_without_rendering()
        if ncols == 1 or legend.get_window_extent().width <= fig.bbox.width:
            break
        legend.remove()
    rows = math.ceil(len(labels) / ncols)
    if rows > LEGEND_ROWS:
        row_inches = legend.get_window_extent().height / fig.dpi / rows
        fig.set_figheight(fig.get_figheight() + (rows - LEGEND_ROWS) * row_inches)
    return legend


def _legend_and_save(fig, axes, title: str, path: Path) -> Path:
    """One legend for all panels, below them, about two entries per panel column wide."""
    handles, labels = {}, []
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label not in handles:
                handles[label] = handle
                labels.append(label)
    fig.suptitle(fit_title(title, fig.get_figwidth()))
    columns = len({ax.get_subplotspec().colspan.start for ax in axes})
    fit_legend(fig, [handles[label] for label in labels], labels, max(1, min(len(labels), 2 * columns)))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def draw_curves(path: Path, title: str, panels: Sequence[tuple[str, Sequence[tuple[SeedCurve, Line]]]],
                ylabel: str, columns: int = 3) -> Path:
    """One panel per ``(panel title, [(curve, line), ...])``: mean over seeds, ± one std shaded; writes ``path``."""
    fig, axes = _grid(len(panels), columns)
    for ax, (panel_title, curves) in zip(axes, panels):
        for curve, line in curves:
            millions = curve.frames / 1e6
            # A marker where a curve has a single frame (a run that logged once), which a line would not show.
            ax.plot(millions, curve.mean, color=line.colour, linestyle=line.linestyle, label=line.label,
                    marker="o" if millions.size == 1 else None)
            if np.isfinite(curve.std).any():
                ax.fill_between(millions, curve.mean - curve.std, curve.mean + curve.std, color=line.colour,
                                alpha=0.2, linewidth=0)
        ax.set_title(panel_title)
        ax.set_xlabel("frames (millions)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    return _legend_and_save(fig, axes, title, path)


def draw_relative(path: Path, title: str, panels: Sequence[tuple[str, Sequence[RelativePoints]]],
                  reference_label: str, columns: int = 3) -> Path:
    """Final score relative to the reference agent against ball speed, ± one std, one panel per task."""
    fig, axes = _grid(len(panels), columns)
    for ax, (panel_title, series) in zip(axes, panels):
        ax.axhline(1.0, color="black", linewidth=1, linestyle=":", label=reference_label)
        for points in series:
            std = np.where(np.isfinite(points.std), points.std, 0.0)
            ax.errorbar(points.speeds, points.mean, yerr=std, color=points.line.colour,
                        linestyle=points.line.linestyle, marker="o", capsize=3, label=points.line.label)
        ax.set_title(panel_title)
        ax.set_xlabel("target speed (m/s)")
        ax.set_ylabel(f"final score / {reference_label}")
        ax.grid(alpha=0.3)
    return _legend_and_save(fig, axes, title, path)
