"""What an env renders with: a batch of physics states in, uint8 images out, and the exact flow of those images.

:class:`Renderer` is the interface :class:`~flowrl.envs._base.FlowMujocoEnv` calls; it never asks which renderer
it holds. Two implement it: :class:`~flowrl.render.mujoco_gl.MujocoRenderer` (MuJoCo's OpenGL renderer, every
task) and :class:`~flowrl.render.raster.Raster2dRenderer` (numpy, the 2D tasks at the ``"fast"`` quality). Each
computes the exact backward flow of its frames (paper §3: from the current frame to the one ``frame_gap`` steps
back, on the current frame's pixels) from what it knows best: MuJoCo's from a segmentation and depth pass
(:mod:`flowrl.render.segmentation_flow`), the raster's from its own ray tests (:mod:`flowrl.render.raster_flow`).

Scene variants. A task whose scene changes between instances (the multi-texture task's backgrounds) gives each
instance a hashable *background key* and a ``paint_background(model, key)`` callable that edits ``model``'s
textures to show it. The renderer is built with the callable and handed the keys with every batch; it decides
when to paint and what to keep (MuJoCo's re-uploads the textures when the key it shows changes, the raster caches
one static image per key).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from typing import ClassVar, Protocol

import mujoco
import numpy as np

from flowrl.render.quality import RenderQuality

PaintBackground = Callable[[mujoco.MjModel, Hashable], None]
"""``paint_background(model, key)``: edits ``model`` (its textures) so that it shows background ``key``."""


class ExactFlow(Protocol):
    """The exact backward flow of N instances' frames over ``frame_gap`` steps, as ``gt_flow=True`` emits it."""

    flow: np.ndarray
    """float32 ``[N, 2K, size, size]``: (dx, dy) in pixels per camera, in camera order; the latest of each instance."""

    def reset(self, i: int, data: mujoco.MjData) -> None:
        """Starts instance ``i``'s history at the pose ``data`` shows now; its flow becomes zero."""

    def step(self, datas: Sequence[mujoco.MjData]) -> np.ndarray:
        """Records every instance's current pose (call after the frame was drawn) and returns the updated ``flow``."""


class Renderer(Protocol):
    """Draws a model's cameras for a batch of its physics states (``MjData`` as ``mj_step`` left them).

    Built as ``cls(model, size, quality, paint_background=None)`` (what ``flowrl.render.RENDERER_CLASSES`` holds).
    """

    name: ClassVar[str]
    """What the env's ``renderer`` argument calls it: ``"mujoco"`` or ``"raster"``."""
    size: int
    """Side of the square images in pixels."""
    quality: RenderQuality

    def render_frames(self, datas: Sequence[mujoco.MjData], cameras: Sequence[str], out: np.ndarray,
                      backgrounds: Sequence[Hashable] | None = None) -> None:
        """Draws ``cameras`` for every ``datas[b]`` into ``out[b]``: uint8 ``[B, 3 * len(cameras), size, size]``, each
        camera's RGB channels in ``cameras`` order (the layout of ``pixels``). ``backgrounds[b]``: instance ``b``'s
        background key (default 0)."""

    def exact_backward_flow(self, cameras: Sequence[str], frame_gap: int, num_envs: int) -> ExactFlow:
        """A tracker of the exact backward flow of the frames this renderer draws of ``cameras``."""

    def close(self) -> None:
        """Frees the GL contexts this renderer made, if any."""
