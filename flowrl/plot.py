"""``flowrl-plot``: the paper's figures from a ``flowrl-train`` sweep directory (CSV logs), as PNG and Markdown.

Reads every run under ``sweep_dir`` (its ``.hydra/config.yaml`` and ``logs/scalars/<metric>.csv``), groups the runs
by condition (task, input, perception trunk, ball speed), refuses directories whose runs differ in anything else
(``flowrl.plotting.mixed``), and writes to ``out`` (default ``<sweep_dir>/plots``):

* ``<figure>.png``: score vs frames, mean ± std over seeds, one panel per task (and speed), as Figs. 3, 5, 7, S4;
* ``<figure>_relative.png``: for runs at several ball speeds (Fig. 6), each input's final score relative to the
  flow agent's against speed;
* ``<figure>.md``: the final scores (mean ± std, seed count), and the relative scores where drawn.

``figure`` defaults to the runs' ``experiment=`` choice (``flowrl/conf/experiment/<figure>.yaml``; see
``flowrl.plotting.figures``).

Example:
    flowrl-plot sweep_dir=multirun/fig5_dynamic
    flowrl-plot sweep_dir=multirun/fig6_speed metric=eval/score out=figures/
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, List, Mapping, Optional, Sequence, TypeVar

import numpy as np
from omegaconf import MISSING

from flowrl.errors import UserValueError, report_user_errors
from flowrl.plotting.aggregate import FinalScore, final_score, group_runs, relative_scores, seed_curve
from flowrl.plotting.draw import Line, RelativePoints, draw_curves, draw_relative
from flowrl.plotting.figures import FIGURES, GENERIC, INPUT_LABELS, FigureSpec
from flowrl.plotting.layout import Layout, make_layout
from flowrl.plotting.mixed import check_same_setup
from flowrl.plotting.runs import SPEED_KEY, Condition, Run, SweepError, load_runs
from flowrl.plotting.table import final_score_table, relative_table

log = logging.getLogger(__name__)

T = TypeVar("T")

METRIC_LABELS = {"train/score": "score", "eval/score": "score (deterministic eval)", "train/return": "return",
                 "eval/return": "return (deterministic eval)"}


def pick_figure(figure: str | None, runs: Sequence[Run]) -> FigureSpec:
    """``figure`` by name, or the figure of the experiment all ``runs`` were launched with, else ``GENERIC``."""
    if figure is not None:
        if figure not in FIGURES and figure != GENERIC.name:
            raise SweepError(f"unknown figure {figure!r}; expected one of {sorted(FIGURES) + [GENERIC.name]}")
        return FIGURES.get(figure, GENERIC)
    experiments = {run.experiment for run in runs}
    name = experiments.pop() if len(experiments) == 1 else None
    return FIGURES.get(name, GENERIC)


def report_missing(spec: FigureSpec, conditions: Sequence[Condition]) -> None:
    """Logs the tasks and conditions of ``spec`` that have no runs (e.g. the second command of Fig. 6 or 7)."""
    tasks = [t for t in spec.tasks if t not in {c.task for c in conditions}]
    series = [s for s in spec.conditions if s not in {(c.input, c.model) for c in conditions}]
    if tasks or series:
        log.warning("%s: no runs for %s; flowrl/conf/experiment/%s.yaml gives the commands that make them", spec.name,
                    ", ".join([*tasks, *(f"input={i} model={m}" for i, m in series)]), spec.name)


def by_panel(layout: Layout, values: Mapping[Condition, T]) -> list[tuple[str, list[tuple[T, Line]]]]:
    """``values`` of each panel of ``layout`` (title, [(value, line), ...] in legend order)."""
    out = []
    for task, speed in layout.panels:
        row = [(values[c], layout.lines[s]) for s in layout.series if (c := Condition(task, *s, speed)) in values]
        out.append((layout.title((task, speed)), row))
    return out


def relative_panels(layout: Layout, finals: Mapping[Condition, FinalScore], reference: str):
    """Fig. 6: per task, each condition's final score relative to ``reference`` against speed; and its table rows."""
    scores = {r.condition: r for r in relative_scores(finals, reference)}
    speeds = sorted({c.speed for c in finals if c.speed is not None})
    lacking = [s for s in speeds if not any(c.speed == s for c in scores)]
    if lacking:
        log.warning("no %s runs with a nonzero score at speed %s: left out of the relative plot", reference,
                    ", ".join(f"{s:g}" for s in lacking))
    panels = []
    for task in dict.fromkeys(task for task, speed in layout.panels if speed is not None):
        series = []
        for s in layout.series:
            points = [scores[c] for v in speeds if (c := Condition(task, *s, v)) in scores]
            if points:
                series.append(RelativePoints(layout.lines[s], np.array([r.condition.speed for r in points]),
                                             np.array([r.mean for r in points]), np.array([r.std for r in points])))
        if series:
            panels.append((layout.title((task, None)), series))
    rows = [(title, {line.label: score for score, line in row}) for title, row in by_panel(layout, scores) if row]
    return panels, rows


def reference_problem(conditions, reference: str, sweep_dir: Path) -> str | None:
    """Why relative scores against ``reference`` cannot be drawn for ``conditions`` (None if they can)."""
    if not any(c.speed is not None for c in conditions):
        return (f"no run under {sweep_dir} sets {SPEED_KEY}, so there are no scores against ball speed to divide by "
                f"reference={reference}; relative scores are for fig6_speed sweeps")
    if not any(c.input == reference for c in conditions):
        return (f"reference input {reference!r} has no runs under {sweep_dir}; pass reference= one of "
                f"{sorted({c.input for c in conditions})}")
    return None


def plot_sweep(sweep_dir: str | Path, figure: str | None = None, out: str | Path | None = None,
               metric: str = "train/score", points: int = 200, smooth: int = 10, final_window: float = 0.1,
               reference: str | None = None, ignore: Sequence[str] = ()) -> list[Path]:
    """Draws the figure of the runs under ``sweep_dir``; returns the paths written (PNGs, then the Markdown table).

    Args:
        sweep_dir: a ``flowrl-train`` multirun directory (or one run's directory).
        figure: a ``FIGURES`` name (or ``sweep``); default: the runs' ``experiment=`` choice.
        out: output directory; default ``<sweep_dir>/plots``.
        metric: the CSV curve to plot (``train/score``, ``eval/score``, ``train/return``, ...).
        points: frame-grid points of the curves.
        smooth: each seed's curve is a trailing mean over this many logged points before seeds are averaged.
        final_window: a seed's final score is its mean over this last fraction of the frames (0: the last value).
        reference: the input that relative scores divide by (default: the figure's; Fig. 6: ``flow``).
        ignore: config keys (or subtrees) that may differ between runs without making the directory "mixed".

    Raises:
        SweepError: the directory is missing, empty, or mixed, a run's log is broken, or ``reference`` has no runs.
    """
    sweep_dir = Path(sweep_dir)
    runs = load_runs(sweep_dir, metric)
    check_same_setup(runs, tuple(ignore))
    spec = pick_figure(figure, runs)
    groups = group_runs(runs)
    report_missing(spec, list(groups))
    layout = make_layout(spec, groups)
    curves = {c: seed_curve(g, points, smooth) for c, g in groups.items()}
    finals = {c: final_score(g, final_window) for c, g in groups.items()}
    out_dir = Path(out) if out is not None else sweep_dir / "plots"
    columns = [layout.label(s) for s in layout.series]

    written = [draw_curves(out_dir / f"{spec.name}.png", spec.title, by_panel(layout, curves),
                           METRIC_LABELS.get(metric, metric), spec.columns)]
    markdown = [f"# {spec.title}\n",
                f"Final `{metric}` per condition: mean ± std over seeds (seed count in brackets); each seed's score "
                f"is its mean over the last {final_window:.0%} of the frames that all seeds of the condition "
                f"reached (`frames`). {len(runs)} runs from `{sweep_dir}`.\n",
                final_score_table([(title, {line.label: final for final, line in row})
                                   for title, row in by_panel(layout, finals)], columns)]

    explicit = reference is not None
    reference = reference if explicit else spec.relative_to
    problem = None if reference is None else reference_problem(groups, reference, sweep_dir)
    if problem is not None and explicit:
        raise SweepError(problem)
    if problem is not None:
        log.warning("%s: relative scores left out", problem)
    elif reference is not None:
        panels, rows = relative_panels(layout, finals, reference)
        label = INPUT_LABELS.get(reference, reference)
        if panels:
            written.append(draw_relative(out_dir / f"{spec.name}_relative.png", spec.title, panels, label,
                                         spec.columns))
            markdown += [f"## Final score relative to {label}\n",
                         f"Each condition's mean final score divided by the {label} agent's at the same task and "
                         f"speed; ± its std over seeds, divided alike.\n",
                         relative_table(rows, [c for c, s in zip(columns, layout.series) if s[0] != reference])]
    table_path = out_dir / f"{spec.name}.md"
    table_path.write_text("\n".join(markdown))
    return [*written, table_path]


HELP_HEADER = """flowrl-plot: the paper's figures (PNG) and final-score tables (Markdown) from a flowrl-train sweep.
  flowrl-plot sweep_dir=multirun/fig5_dynamic [figure=fig5_dynamic] [out=DIR] [metric=eval/score]
  (docs/experiments.md; the options are plot_sweep's arguments)"""


@dataclass
class PlotConfig:
    """``flowrl-plot``'s options (the arguments of :func:`plot_sweep`)."""

    sweep_dir: str = MISSING
    figure: Optional[str] = None
    out: Optional[str] = None
    metric: str = "train/score"
    points: int = 200
    smooth: int = 10
    final_window: float = 0.1
    reference: Optional[str] = None
    ignore: List[str] = field(default_factory=list)


def main() -> None:
    import hydra
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    store = ConfigStore.instance()
    store.store(name="plot_schema", node=PlotConfig)
    # No output directory or log file of its own: the plot goes to out=, its paths to stdout, warnings to stderr.
    stderr_logging = {"version": 1, "formatters": {"plain": {"format": "flowrl-plot: %(message)s"}},
                      "handlers": {"console": {"class": "logging.StreamHandler", "formatter": "plain",
                                               "stream": "ext://sys.stderr"}},
                      "root": {"level": "INFO", "handlers": ["console"]}, "disable_existing_loggers": False}
    store.store(name="plot", node={"defaults": ["plot_schema", {"override hydra/job_logging": "none"}, "_self_"],
                                   "hydra": {"run": {"dir": "."}, "output_subdir": None,
                                             "job_logging": stderr_logging,
                                             "help": {"app_name": "flowrl-plot", "header": HELP_HEADER}}})

    @hydra.main(config_path=None, config_name="plot", version_base="1.3")
    @report_user_errors("flowrl-plot")
    def run(cfg: Any) -> None:
        if OmegaConf.is_missing(cfg, "sweep_dir"):
            raise UserValueError("sweep_dir= is required: flowrl-plot sweep_dir=<a flowrl-train multirun or run "
                                 "directory> [figure=...] [out=...]")
        for path in plot_sweep(**OmegaConf.to_container(cfg, resolve=True)):
            print(path)

    run()


if __name__ == "__main__":
    main()
