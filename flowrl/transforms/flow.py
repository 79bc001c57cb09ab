"""FlowTransform: optical flow from a frozen TinyFlowNet, the paper's flow input (``[flow, image]``)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import torch
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import TensorSpec

from flowrl import keys
from flowrl.errors import UserFileNotFoundError, UserValueError
from flowrl.modules.precision import autocast, memory_format, precision_choice
from flowrl.modules.tinyflownet import load_tinyflownet
from flowrl.transforms import functional as F
from flowrl.transforms._common import key_list, reject_singular_keys
from flowrl.transforms._previous_frame import PreviousFrameTransform
from flowrl.transforms._specs import motion_with_image_spec

CHECKPOINT_DIR = Path(__file__).resolve().parents[1] / "checkpoints"
"""Where shipped TinyFlowNets live, one ``<task>.pt`` per task (``save_tinyflownet`` files)."""
SAME_IMAGES_AS = {"keepup3d_high_penalty": "keepup3d"}
"""Tasks whose images (scene, cameras, object motion) are another task's: they share its TinyFlowNet. KeepUp3d's
high-motion-penalty variant differs only in the reward."""


def shipped_flow_checkpoints(directory: str | os.PathLike | None = None) -> list[str]:
    """Task names that have a shipped TinyFlowNet (``<task>.pt`` in ``directory``, default ``CHECKPOINT_DIR``),
    counting the tasks of ``SAME_IMAGES_AS`` that share one."""
    directory = Path(CHECKPOINT_DIR if directory is None else directory)
    found = {p.stem for p in directory.glob("*.pt")} if directory.is_dir() else set()
    return sorted(found | {task for task, owner in SAME_IMAGES_AS.items() if owner in found})


def load_flow_net(task: str | None = None, checkpoint: str | os.PathLike | None = None,
                  in_channels: int | None = None) -> nn.Module:
    """A TinyFlowNet from ``checkpoint`` (checked against ``task`` if given) or the shipped one for ``task``.

    Raises FileNotFoundError listing the shipped tasks when ``task`` has none, and ValueError when the
    checkpoint's task or input channel count differs from ``task`` / ``in_channels``.
    """
    if checkpoint is None:
        if task is None:
            raise ValueError("load_flow_net needs a checkpoint path or a task name")
        checkpoint = Path(CHECKPOINT_DIR) / f"{SAME_IMAGES_AS.get(task, task)}.pt"
        if not checkpoint.is_file():
            available = shipped_flow_checkpoints()
            raise UserFileNotFoundError(
                f"no shipped TinyFlowNet for task {task!r} ({checkpoint} is missing; available: "
                f"{available or 'none'}); "
                f"train one (flowrl-flow-data task={task} && flowrl-flow-train task={task}) and pass it to "
                f"flowrl-train as +input.transforms.0.checkpoint=outputs/flow/{task}/tinyflownet.pt")
    if task not in SAME_IMAGES_AS:
        return load_tinyflownet(checkpoint, expected_task=task, expected_in_channels=in_channels).net
    # A net trained on this task or on the task whose images these are is the right one
    loaded = load_tinyflownet(checkpoint, expected_in_channels=in_channels)
    if loaded.task not in (task, SAME_IMAGES_AS[task]):
        raise UserValueError(f"{checkpoint} holds a TinyFlowNet for task {loaded.task!r}, not {task!r} (or "
                         f"{SAME_IMAGES_AS[task]!r}, whose images it shares); use one trained for those")
    return loaded.net


class FlowTransform(PreviousFrameTransform):
    """Runs a frozen TinyFlowNet on (previous, current) and writes the flow (paper §3).

    The net sees ``[prev / 255, cur / 255]`` (previous first) and its full-resolution output is taken, without
    gradient, in the net's units (TinyFlowNet: pixels, backward flow). All envs of the batch go through one forward
    on ``device``, under ``torch.inference_mode``; the result comes back as an ordinary float32 tensor on the images'
    device (safe to feed to a network that is being trained).

    Output (one per in_key): float32 ``[*B, F, H, W]`` with F = 2 (one view) or 4 (two views) at ``flow``; with
    ``with_image=True`` the flow agent's input ``[flow, cur / 255]`` (F + C channels) at ``flow_image`` instead.
    Those are the defaults for ``in_keys=["pixels"]``; other in_keys default to ``<in_key>_flow`` /
    ``<in_key>_flow_image``.
    Feed ``flow`` to :class:`MotionMaskTransform` or :class:`FlowVectorTransform` for the segmentation and vector
    agents. A TinyFlowNet trained from scratch by RL belongs in the policy, not in a transform (no gradient here).

    The net is held outside the transform's ``state_dict`` and stays on ``device`` even when TorchRL moves the
    transform to the env's device; it is put in eval mode with gradients off (and channels_last if asked).
    Frame history, partial resets and replay buffers as for :class:`FrameDiffTransform`; the first observation
    of an episode is the pair (cur, cur), as the authors ran it.

    Args:
        flownet: a module mapping ``[N, 2C, H, W]`` in [0, 1] to ``(flow, upflow)`` or ``flow``; or ``None`` to
            load one from ``checkpoint`` / ``task``.
        checkpoint: path of a ``save_tinyflownet`` file.
        task: with ``checkpoint``, the task the checkpoint must be for; alone, load ``CHECKPOINT_DIR/<task>.pt``.
        in_keys: the image keys (default ``["pixels"]``), each with its own history; out_keys: one per in_key.
        with_image: write ``[flow, cur / 255]`` instead of the flow alone.
        frame_gap, prev_keys, reset_key: as for :class:`FrameDiffTransform`.
        device: where the net runs (default: where its parameters are).
        precision: ``"auto"`` (default: bf16 autocast with channels-last tensors on a CPU with native bf16 units,
            float32 elsewhere, see ``flowrl.modules.precision``), ``"bf16"`` or ``"float32"``. What runs is
            ``self.precision``, and why, ``self.precision_reason``.
        channels_last: run the convolutions in channels_last memory format; ``None`` (default): with bf16 only.

    Examples:
        >>> from torchrl.envs import Compose, GymEnv, ToTensorImage, TransformedEnv
        >>> from flowrl.envs import make_env
        >>> env = TransformedEnv(make_env("chaser2d", num_envs=8), FlowTransform(task="chaser2d", with_image=True))
        >>> env.reset()["flow_image"].shape
        torch.Size([8, 5, 84, 84])

        The shipped Chaser2d net on another TorchRL env's 3-channel images (``DMControlEnv(..., from_pixels=True)``
        goes the same way, after ``ToTensorImage``):

        >>> gym = TransformedEnv(GymEnv("InvertedPendulum-v5", from_pixels=True, pixels_only=False, width=84, height=84),
        ...                      Compose(ToTensorImage(in_keys=["pixels"]),
        ...                              FlowTransform(task="chaser2d", in_keys=["pixels"])))
        >>> gym.rollout(3)["next", "flow"].shape
        torch.Size([3, 2, 84, 84])
    """

    def __init__(self, flownet: nn.Module | None = None, *, checkpoint: str | os.PathLike | None = None,
                 task: str | None = None, in_keys: Sequence[NestedKey] | NestedKey | None = None,
                 out_keys: Sequence[NestedKey] | NestedKey | None = None, with_image: bool = False,
                 frame_gap: int = 1, prev_keys: Sequence[NestedKey] | NestedKey | None = None,
                 reset_key: NestedKey | None = None, device: str | torch.device | None = None,
                 precision: str = "auto", channels_last: bool | None = None, **unexpected):
        reject_singular_keys("FlowTransform", unexpected)
        if flownet is not None and (checkpoint is not None or task is not None):
            raise ValueError("pass either flownet or checkpoint/task to FlowTransform, not both")
        if flownet is None:
            flownet = load_flow_net(task=task, checkpoint=checkpoint)
        if not isinstance(flownet, nn.Module):
            raise TypeError(f"flownet must be an nn.Module, got {type(flownet).__name__}")
        in_keys = key_list(keys.PIXELS if in_keys is None else in_keys)
        if out_keys is None and in_keys == [keys.PIXELS]:
            out_keys = [keys.FLOW_IMAGE if with_image else keys.FLOW]
        super().__init__(in_keys, out_keys, frame_gap, prev_keys, reset_key,
                         out_suffix="_flow_image" if with_image else "_flow")
        if device is None:
            device = next(iter(flownet.parameters()), torch.empty(0)).device
        precision, self.precision_reason = precision_choice(precision, device)
        if channels_last is None:
            channels_last = memory_format(precision) == torch.channels_last
        net = flownet.to(device).eval().requires_grad_(False)
        if channels_last:
            net = net.to(memory_format=torch.channels_last)
        # Kept out of nn.Module's registry: TransformedEnv moves transforms to the env's device, the net stays put.
        self.__dict__["_flownet"] = net
        self.device, self.precision, self.channels_last = torch.device(device), precision, channels_last
        self.with_image = with_image

    @property
    def flownet(self) -> nn.Module:
        return self.__dict__["_flownet"]

    def _check_channels(self, pair_channels: int) -> None:
        expected = getattr(self.flownet, "in_channels", None)
        if expected is not None and expected != pair_channels:
            images = self.in_keys[0] if len(self.in_keys) == 1 else self.in_keys
            raise ValueError(f"FlowTransform's net takes {expected} input channels but {images!r} pairs have "
                             f"{pair_channels}; use a net trained on {pair_channels // 2}-channel frames")

    def predict(self, pair: torch.Tensor) -> torch.Tensor:
        """Flow for ``pair`` ``[*B, 2C, H, W]`` in [0, 1] ([prev, cur]): float32 ``[*B, F, H, W]`` on pair's device."""
        self._check_channels(pair.shape[-3])
        batch = pair.shape[:-3]
        x = pair.reshape(-1, *pair.shape[-3:]).to(self.device)
        with torch.inference_mode():
            if self.channels_last:
                x = x.contiguous(memory_format=torch.channels_last)
            with autocast(self.precision, self.device):
                out = self.flownet(x)
            flow = out[0] if isinstance(out, (tuple, list)) else out
        # Outside inference mode: a copy is an ordinary tensor that autograd may save (inference tensors it refuses).
        flow = flow.to(device=pair.device, dtype=torch.float32, memory_format=torch.contiguous_format)
        if flow.is_inference():
            flow = flow.clone()
        return flow.reshape(*batch, *flow.shape[-3:])

    def _motion(self, prev: torch.Tensor, cur: torch.Tensor) -> torch.Tensor:
        flow = self.predict(F.flow_net_pair(prev, cur))
        return F.with_image(flow, cur) if self.with_image else flow

    def _flow_channels(self, image_spec: TensorSpec) -> int:
        pair_channels = 2 * image_spec.shape[-3]
        self._check_channels(pair_channels)
        out = getattr(self.flownet, "out_channels", None) or self.__dict__.get("_probed_channels")
        if out is None:  # a generic module without out_channels: ask it once (specs are rebuilt often)
            probe = torch.zeros(1, pair_channels, *image_spec.shape[-2:])
            out = self.__dict__["_probed_channels"] = self.predict(probe).shape[-3]
        return int(out)

    def _motion_spec(self, image_spec: TensorSpec) -> TensorSpec:
        return motion_with_image_spec(self._flow_channels(image_spec), image_spec if self.with_image else None,
                                      like=image_spec)
