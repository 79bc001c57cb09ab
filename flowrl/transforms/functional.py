"""Pure tensor maths behind flowrl's motion-input and normalisation transforms (no state, no tensordicts).

Images are channels-first ``[*B, C, H, W]``. uint8 images are divided by 255; floating images are taken as
already scaled to [0, 1] (e.g. after TorchRL's ``ToTensorImage``). Every motion input comes out float32, scaled
the way the authors' networks see it (divide by 255, no mean subtraction; flow raw).
"""

from __future__ import annotations

import torch

MOTION_MASK_THRESHOLD = 0.1
"""The authors' "clip" network: a flow component counts as moving where ``|flow_c| > 0.1``."""
FLOW_VECTOR_TOP_K = 6
"""Vector flow: the mean of the 6 largest-magnitude values of each flow channel."""


# ------------------------------------------------------------------ images
def to_unit_float(image: torch.Tensor) -> torch.Tensor:
    """uint8 ``image`` divided by 255, floating ``image`` as float32 unchanged (assumed already in [0, 1])."""
    if image.dtype == torch.uint8:
        return image.to(torch.float32).div_(255.0)
    if image.is_floating_point():
        return image.to(torch.float32)
    raise ValueError(f"images must be uint8 (0-255) or floating (0-1), got dtype {image.dtype}")


def _check_pair(pixels_prev: torch.Tensor, pixels_cur: torch.Tensor) -> None:
    if pixels_prev.shape != pixels_cur.shape or pixels_cur.dim() < 3:
        raise ValueError(f"expected two channels-first frames [*B, C, H, W] of one shape, got "
                         f"{tuple(pixels_prev.shape)} and {tuple(pixels_cur.shape)}")


def frame_difference(pixels_prev: torch.Tensor, pixels_cur: torch.Tensor) -> torch.Tensor:
    """The image-difference input ``[cur, prev - cur] / 255``: ``[*B, 2C, H, W]`` float32.

    As the authors' ``diff_frames`` builds it: current image first, then previous minus current,
    per channel (no grayscale, no abs). The first half lies in [0, 1], the second in [-1, 1].
    """
    _check_pair(pixels_prev, pixels_cur)
    cur = to_unit_float(pixels_cur)
    return torch.cat([cur, to_unit_float(pixels_prev) - cur], dim=-3)


def frame_stack(pixels_prev: torch.Tensor, pixels_cur: torch.Tensor) -> torch.Tensor:
    """The image-stack input ``[cur, prev] / 255``: ``[*B, 2C, H, W]`` float32, current first."""
    _check_pair(pixels_prev, pixels_cur)
    return torch.cat([to_unit_float(pixels_cur), to_unit_float(pixels_prev)], dim=-3)


def flow_net_pair(pixels_prev: torch.Tensor, pixels_cur: torch.Tensor) -> torch.Tensor:
    """TinyFlowNet's input ``[prev, cur] / 255``: ``[*B, 2C, H, W]`` float32, previous first."""
    _check_pair(pixels_prev, pixels_cur)
    return torch.cat([to_unit_float(pixels_prev), to_unit_float(pixels_cur)], dim=-3)


def with_image(motion: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """``[motion, image / 255]`` on channels: the flow and segmentation agents' input."""
    if motion.dim() < 3 or motion.shape[:-3] != image.shape[:-3] or motion.shape[-2:] != image.shape[-2:]:
        raise ValueError(f"motion {tuple(motion.shape)} and image {tuple(image.shape)} must share batch and H, W")
    return torch.cat([motion.to(torch.float32), to_unit_float(image)], dim=-3)


# ------------------------------------------------------------------ flow-derived inputs
def motion_mask(flow: torch.Tensor, threshold: float = MOTION_MASK_THRESHOLD) -> torch.Tensor:
    """1.0 where ``|flow_c| > threshold``, else 0.0, per flow channel independently (2 or 4 channels, not one)."""
    if not flow.is_floating_point():
        raise ValueError(f"motion_mask expects a floating flow, got dtype {flow.dtype}")
    return (flow.abs() > threshold).to(torch.float32)


def flow_vector(flow: torch.Tensor, k: int = FLOW_VECTOR_TOP_K) -> torch.Tensor:
    """Signed mean of the ``k`` largest-``|value|`` pixels of each channel: ``[*B, F, H, W]`` -> ``[*B, F]``.

    Ties in ``|value|`` go to the lower flat (row-major) index first, the order TensorFlow's ``top_k`` returns.
    """
    if flow.dim() < 3 or not flow.is_floating_point():
        raise ValueError(f"flow_vector expects a floating flow [*B, F, H, W], got {flow.dtype} {tuple(flow.shape)}")
    flat = flow.to(torch.float32).flatten(-2)
    if not 1 <= k <= flat.shape[-1]:
        raise ValueError(f"flow_vector k must be in [1, H*W={flat.shape[-1]}], got {k}")
    order = torch.sort(flat.abs(), dim=-1, descending=True, stable=True).indices[..., :k]
    return flat.gather(-1, order).mean(dim=-1)


def append_to_state(state: torch.Tensor, extra: torch.Tensor) -> torch.Tensor:
    """``[state, extra]`` on the last dim, in ``state``'s dtype (extra values are appended unnormalised)."""
    if state.shape[:-1] != extra.shape[:-1]:
        raise ValueError(f"state {tuple(state.shape)} and appended {tuple(extra.shape)} must share the batch dims")
    return torch.cat([state, extra.to(state.dtype)], dim=-1)


# ------------------------------------------------------------------ history over stored trajectories
def previous_frame_indices(is_first: torch.Tensor, frame_gap: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Time indices of the "previous" frame for every root and every ``next`` observation of a trajectory.

    ``is_first`` ``[*B, T]`` marks the root observations that start an episode (index 0 is always taken as a start:
    frames before the slice are unknown). For the root observation at t the previous frame is root ``max(t - gap,
    s)``, ``s`` the start of its episode; for ``next`` at t (frame t + 1 of that episode) it is root ``max(t + 1 -
    gap, s)``: the env's "frame_gap steps back, clamped to the episode's first frame".
    Returns two int64 tensors ``[*B, T]`` of indices into the root observations.
    """
    if frame_gap < 1:
        raise ValueError(f"frame_gap must be >= 1, got {frame_gap}")
    t = torch.arange(is_first.shape[-1], device=is_first.device).expand(is_first.shape)
    first = is_first.clone()
    first[..., 0] = True
    start = torch.where(first, t, torch.zeros_like(t)).cummax(dim=-1).values
    return torch.maximum(t - frame_gap, start), torch.maximum(t + 1 - frame_gap, start)


# ------------------------------------------------------------------ running statistics (baselines' ImVecNormalize)
def running_moments_update(mean: torch.Tensor, var: torch.Tensor, count: torch.Tensor,
                           batch: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Merges a batch ``[N, *shape]`` into running (mean, var, count) with Chan et al.'s parallel formula.

    This is baselines' ``RunningMeanStd.update``: the batch's own mean and population
    variance over dim 0 are combined with the running ones, weighted by the counts. Computed in float64.
    """
    batch = batch.to(torch.float64)
    n = batch.shape[0]
    if n == 0:
        return mean, var, count
    batch_mean, batch_var = batch.mean(dim=0), batch.var(dim=0, unbiased=False)
    total = count + n
    delta = batch_mean - mean
    new_mean = mean + delta * (n / total)
    m2 = var * count + batch_var * n + delta.square() * (count * n / total)
    return new_mean, m2 / total, total


def normalize(x: torch.Tensor, mean: torch.Tensor, var: torch.Tensor, eps: float = 1e-8,
              clip: float = 10.0) -> torch.Tensor:
    """``clip((x - mean) / sqrt(var + eps), -clip, clip)`` computed in float64, returned in ``x``'s dtype."""
    out = (x.to(torch.float64) - mean) / torch.sqrt(var + eps)
    return out.clamp(-clip, clip).to(x.dtype)


def discounted_return(ret: torch.Tensor, reward: torch.Tensor, gamma: float) -> torch.Tensor:
    """One step of the running discounted return ``ret * gamma + reward`` (float64; never reset at episode ends)."""
    return ret * gamma + reward.to(torch.float64)


def scale_reward(reward: torch.Tensor, return_var: torch.Tensor, eps: float = 1e-8,
                 clip: float = 10.0) -> torch.Tensor:
    """``clip(reward / sqrt(Var(return) + eps), -clip, clip)``: no mean subtraction, in ``reward``'s dtype."""
    out = reward.to(torch.float64) / torch.sqrt(return_var + eps)
    return out.clamp(-clip, clip).to(reward.dtype)
