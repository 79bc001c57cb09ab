"""What each paper figure shows: its tasks (one panel each), its conditions in legend order, labels and line styles.

One ``FigureSpec`` per ``flowrl/conf/experiment/<figure>.yaml``; ``flowrl-plot`` picks the spec named by the runs'
``experiment=`` choice, and plots any other directory with ``GENERIC`` (panels and conditions as found).
Labels follow the paper's names for the inputs (§4: "Image", "Image stack", "Image difference", "LSTM",
"Segmentation", "Flow"); "LSTM" is the agent trained with the authors' all-pairs value loss, as in the paper, and
"LSTM, per-sample value loss" the corrected one the paper does not have.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

TASK_TITLES = {
    "chaser2d": "2D Chaser", "catcher2d": "2D Catcher", "catcher3d": "3D Catcher", "keepup3d": "3D KeepUp",
    "chaser2d_multitexture": "2D Chaser, multi-texture", "keepup3d_high_penalty": "3D KeepUp, high motion penalty",
    "hopper": "Hopper", "swimmer": "Swimmer", "walker": "Walker",
}
INPUT_LABELS = {
    "image": "Image", "stack": "Image stack", "diff": "Image difference", "lstm": "LSTM",
    "segmentation": "Segmentation", "flow": "Flow", "flow_gt": "Flow, ground truth", "vector_flow": "Vector flow",
    "vector_flow_gt": "Vector flow of the exact flow", "velocity_gt": "Velocity, ground truth",
    "flow_scratch": "TinyFlowNet from scratch", "lstm_per_sample": "LSTM, per-sample value loss",
}
MODEL_LABELS = {"nature": "Nature CNN", "residual": "ResNet", "residual_paper": "ResNet (Table S2)"}


@dataclass(frozen=True)
class FigureSpec:
    """One figure's layout.

    Args:
        name: the experiment config it plots (``flowrl/conf/experiment/<name>.yaml``); also the output file stem.
        title: the figure's title.
        tasks: panel order (tasks found but not listed follow, sorted).
        conditions: ``(input, model)`` pairs in legend order (others found follow, sorted).
        labels: legend labels of ``(input, model)`` pairs that the input name alone does not describe.
        linestyles: matplotlib line style per input (the paper dashes the ground truths in Fig. S4).
        colour_of: inputs drawn in another input's colour (a ground truth beside its estimate).
        relative_to: for the target-speed figure, the input every final score is divided by (Fig. 6: flow).
        columns: panels per row.
    """

    name: str
    title: str
    tasks: tuple[str, ...] = ()
    conditions: tuple[tuple[str, str], ...] = ()
    labels: Mapping[tuple[str, str], str] = field(default_factory=dict)
    linestyles: Mapping[str, str] = field(default_factory=dict)
    colour_of: Mapping[str, str] = field(default_factory=dict)
    relative_to: str | None = None
    columns: int = 3


DYNAMIC_TASKS = ("chaser2d", "catcher2d", "catcher3d", "keepup3d")
FIG5_INPUTS = ("image", "stack", "diff", "lstm", "lstm_per_sample", "segmentation", "flow")
"""The paper's Fig. 5 inputs ("lstm" with the authors' all-pairs value loss) and the corrected LSTM."""


def _nature(*inputs: str) -> tuple[tuple[str, str], ...]:
    return tuple((name, "nature") for name in inputs)


FIGURES: dict[str, FigureSpec] = {spec.name: spec for spec in (
    FigureSpec("fig3_standard", "Standard control tasks from pixels (Fig. 3)", ("hopper", "swimmer", "walker"),
               _nature("image", "stack", "diff", "flow")),
    FigureSpec("fig5_dynamic", "Tasks with moving objects (Fig. 5)", DYNAMIC_TASKS, _nature(*FIG5_INPUTS),
               columns=2),
    FigureSpec("fig6_speed", "2D Catcher with varying target speed (Fig. 6)", ("catcher2d",),
               _nature(*FIG5_INPUTS), relative_to="flow", columns=2),
    FigureSpec("figS4_motion_repr", "Motion representations (Fig. S4)", DYNAMIC_TASKS,
               _nature("flow", "flow_gt", "vector_flow", "vector_flow_gt", "velocity_gt"),
               linestyles={"flow_gt": "--", "vector_flow_gt": ":", "velocity_gt": "--"},
               colour_of={"flow_gt": "flow", "vector_flow_gt": "vector_flow", "velocity_gt": "vector_flow"},
               columns=2),
    FigureSpec("fig7_scratch", "Learning motion features with RL (Fig. 7)",
               (*DYNAMIC_TASKS, "chaser2d_multitexture", "keepup3d_high_penalty"),
               (("flow", "nature"), ("flow_scratch", "nature"), ("stack", "residual"), ("diff", "residual")),
               labels={("flow", "nature"): "Pretrained TinyFlowNet",
                       ("flow_scratch", "nature"): "TinyFlowNet from scratch",
                       ("stack", "residual"): "ResNet, image stack", ("diff", "residual"): "ResNet, image difference"}),
    FigureSpec("cpu_repro", "CPU-scale reproduction: 2D tasks x motion inputs (docs/results/)", ("chaser2d", "catcher2d"),
               _nature("image", "stack", "diff", "flow_gt", "flow"), linestyles={"flow_gt": "--"},
               colour_of={"flow_gt": "flow"}, columns=2),
    FigureSpec("decisive_pilot", "Pilot: Chaser2d, ball at 0.25 m/s, frame gap 2 (docs/results/decisive/pilot/)",
               ("chaser2d",), _nature("image", "stack", "flow_gt"), linestyles={"flow_gt": "--"},
               colour_of={"flow_gt": "flow"}),
    FigureSpec("decisive_pilot_fast", "Pilot: Chaser2d, ball at 0.5 m/s (docs/results/decisive/pilot_fast/)",
               ("chaser2d",), _nature("image", "diff", "flow_gt"), linestyles={"flow_gt": "--"},
               colour_of={"flow_gt": "flow"}),
    FigureSpec("decisive", "The decisive comparison: Chaser2d, seeds 10-14 (docs/results/decisive/)", ("chaser2d",),
               _nature("image", "stack", "diff", "flow_gt", "lstm", "lstm_per_sample", "flow"),
               linestyles={"flow_gt": "--"}, colour_of={"flow_gt": "flow"}),
)}
GENERIC = FigureSpec("sweep", "flowrl sweep")
"""The layout of a directory that is no paper figure: every task and condition found."""


def condition_label(spec: FigureSpec, input_name: str, model: str, show_model: bool) -> str:
    """The legend label of ``(input_name, model)``; the trunk is named only when the directory has several."""
    if (input_name, model) in spec.labels:
        return spec.labels[(input_name, model)]
    label = INPUT_LABELS.get(input_name, input_name)
    return f"{label} ({MODEL_LABELS.get(model, model)})" if show_model else label


def panel_title(task: str, speed: float | None = None) -> str:
    """A panel's title: the task, and the ball speed where the runs set one."""
    title = TASK_TITLES.get(task, task)
    return title if speed is None else f"{title}, speed {speed:g} m/s"
