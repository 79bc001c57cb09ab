"""TinyFlowNet's training loss and flow-quality metrics (paper supplement "Training TinyFlowNet details").

Flow tensors are ``[*B, 2V, H, W]`` with V = 1 view (2D tasks) or 2 views (3D tasks), each view a (dx, dy) pair in
pixels (the TinyFlowNet convention, see ``flowrl.modules.TinyFlowNet``). In 3D the channels are [top dx, top dy,
side dx, side dy], the same order as the network's output, so output and target are compared channel for channel.
"""

from __future__ import annotations

import torch

DEFAULT_MOVING_THRESHOLD = 0.1
"""Pixels whose target flow is longer than this (pixels) count as moving in ``flow_metrics``.

0.1 px is the authors' segmentation threshold (applied there per component); a ball moving
at the tasks' speeds shifts by more than 1 px per step, so static pixels (|flow| = 0 in ground truth) and moving
ones are far apart on either side of it.
"""


def epe(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """End-point error per pixel, √(Σ_c (a − b)²) over the 2 flow channels: ``[*B, 2, H, W]`` → ``[*B, H, W]``.

    Uses ``vector_norm``, whose gradient is 0 (not NaN) where a == b exactly; the authors' √Σ(·)² in TF would give
    NaN there, which never happens with real predictions.
    """
    if a.shape != b.shape:
        raise ValueError(f"epe needs two flows of one shape, got {tuple(a.shape)} and {tuple(b.shape)}")
    if a.dim() < 3 or a.shape[-3] != 2:
        raise ValueError(f"epe expects [*B, 2, H, W] (one (dx, dy) view), got shape {tuple(a.shape)}")
    return torch.linalg.vector_norm(a - b, dim=-3)


def _view_epe(a: torch.Tensor, b: torch.Tensor, name: str) -> torch.Tensor:
    """EPE of every view: ``[*B, 2V, H, W]`` pairs → ``[*B, V, H, W]``."""
    if a.shape != b.shape:
        raise ValueError(f"{name}: prediction {tuple(a.shape)} and target {tuple(b.shape)} differ in shape")
    if a.dim() < 3 or a.shape[-3] not in (2, 4):
        raise ValueError(f"{name} expects [*B, 2 or 4, H, W] flow (1 or 2 views), got shape {tuple(a.shape)}")
    views = a.shape[-3] // 2
    split = lambda t: t.unflatten(-3, (views, 2))  # noqa: E731 - [.., 2V, H, W] -> [.., V, 2, H, W]
    return torch.linalg.vector_norm(split(a) - split(b), dim=-3)


FLOW_LOSS_WEIGHTINGS = ("code", "balanced")


def flow_loss(flow: torch.Tensor, upflow: torch.Tensor, target: torch.Tensor, weighting: str = "code",
              moving_threshold: float = DEFAULT_MOVING_THRESHOLD) -> torch.Tensor:
    """The authors' TinyFlowNet training loss (supplement FlowLoss_2D / FlowLoss_3D).

    2D: 100 · mean over B×H×W of [EPE(flow, T) + 0.5 · EPE(upflow, T)].
    3D: 50 · mean over B×H×W of the same sum taken over both views. The authors' graph pairs output channels 2:4
    with its first target list (T1) and 0:2 with its second (T2); with our target laid out [top, side] like the
    output, that is T2 = top view (channels 0:2), T1 = side view (channels 2:4), each compared with the matching
    output channels. The weight 100 / V (V views) reproduces both factors.

    ``weighting="balanced"`` (ours, not the paper's) replaces the mean over all pixels by the mean over static
    pixels plus the mean over moving ones (target longer than ``moving_threshold`` px, per view), the same factor
    in front. In the 2D datasets ~0.1% of the pixels move (a 9-pixel ball), and EPE's gradient has norm 1 at every
    pixel however small its error, so under the plain mean the moving pixels' signal drowns in the static pixels'
    noise: a net at the zero-flow plateau stays there for thousands of steps (the authors ran 600k). Balancing
    gives both groups equal say, which a CPU budget of a few thousand steps needs. A batch with no moving pixel
    falls back to the plain mean.
    """
    if weighting not in FLOW_LOSS_WEIGHTINGS:
        raise ValueError(f"unknown flow loss weighting {weighting!r}; expected one of {list(FLOW_LOSS_WEIGHTINGS)}")
    full = _view_epe(flow, target, "flow_loss")
    half = _view_epe(upflow, target, "flow_loss")
    views = full.shape[-3]
    per_pixel = full + 0.5 * half  # [*B, V, H, W]
    moving = None if weighting == "code" else _view_epe(torch.zeros_like(target), target, "flow_loss") > moving_threshold
    if moving is None or not moving.any():
        return (100.0 / views) * per_pixel.sum(dim=-3).mean()
    static = ~moving
    # Each mean is over the (sample, view, pixel) entries of its group; × V matches the code's sum over views.
    static_mean = per_pixel[static].mean() if static.any() else per_pixel.new_zeros(())
    return 100.0 * (static_mean + per_pixel[moving].mean())


@torch.no_grad()
def flow_metrics(
    flow: torch.Tensor, target: torch.Tensor, moving_threshold: float = DEFAULT_MOVING_THRESHOLD
) -> dict[str, float]:
    """Flow-quality metrics of a prediction against its target, averaged over every (sample, view, pixel).

    Returns:
        ``epe``: mean EPE over all pixels (the authors' logged "mse" in 2D; in 3D they logged the sum over both
        views, i.e. 2 × this value). ``epe_moving``: mean EPE over pixels whose target is longer than
        ``moving_threshold`` px. ``epe_zero`` / ``epe_zero_moving``: the same for a zero-flow prediction, the
        baseline any useful net must beat. ``moving_fraction``: the share of moving pixels. The two moving
        metrics are NaN when no pixel moves.
    """
    if moving_threshold < 0:
        raise ValueError(f"moving_threshold must be >= 0 pixels, got {moving_threshold}")
    err = _view_epe(flow.float(), target.float(), "flow_metrics")
    zero = _view_epe(torch.zeros_like(target, dtype=torch.float32), target.float(), "flow_metrics")  # = |target|
    moving = zero > moving_threshold
    n_moving = int(moving.sum())
    nan = float("nan")
    return {
        "epe": float(err.mean()),
        "epe_moving": float(err[moving].mean()) if n_moving else nan,
        "epe_zero": float(zero.mean()),
        "epe_zero_moving": float(zero[moving].mean()) if n_moving else nan,
        "moving_fraction": n_moving / moving.numel(),
    }
