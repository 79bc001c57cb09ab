"""Optical flow: TinyFlowNet's loss and metrics and flow pictures (ground truth: the renderers' exact flow,
``flowrl.render``, and ``flowrl.flow.ground_truth`` for stored states)."""

from flowrl.flow.ground_truth import ground_truth_flow
from flowrl.flow.losses import DEFAULT_MOVING_THRESHOLD, epe, flow_loss, flow_metrics
from flowrl.flow.visualize import (
    difference_to_red_blue,
    flow_to_color,
    flow_to_red_blue,
    save_flow_panel,
    save_png,
    side_by_side,
)
from flowrl.render import GroundTruthFlow, PinholeCamera, backward_flow

__all__ = [
    "DEFAULT_MOVING_THRESHOLD",
    "GroundTruthFlow",
    "PinholeCamera",
    "backward_flow",
    "ground_truth_flow",
    "epe",
    "flow_loss",
    "flow_metrics",
    "difference_to_red_blue",
    "flow_to_color",
    "flow_to_red_blue",
    "save_flow_panel",
    "save_png",
    "side_by_side",
]
