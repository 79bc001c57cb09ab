"""MujocoRenderer: MuJoCo's own OpenGL renderer of named cameras, for many MjData of one model."""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from typing import ClassVar

import mujoco
import numpy as np

from flowrl.render.base import PaintBackground
from flowrl.render.quality import RenderQuality
from flowrl.render.segmentation_flow import GroundTruthFlow

_NONE_SHOWN = object()
"""The background key of a GL context whose textures no painting chose (a fresh one)."""


class MujocoRenderer:
    """One GL context that renders ``size x size`` RGB images of any camera of ``model`` (a :class:`Renderer`).

    The context is created on first use, so an env can be built in one process and rendered in another
    (ParallelEnv workers). Images are written into caller-owned arrays, so a batch needs no extra copies.

    Args:
        model: the model to draw (shared with the env: a background is painted into its textures).
        size: image side in pixels.
        quality: the preset (:data:`~flowrl.render.quality.RENDER_QUALITY`).
        paint_background: ``paint_background(model, key)`` edits ``model``'s textures to show background ``key``;
            the renderer calls it whenever the key it draws differs from the one it showed last, and uploads
            the textures that then differ from its GPU copies (one upload of the 84x504 skybox costs 5-20 ms on
            llvmpipe, bench/README.md). ``None``: the scene has one look (every key draws the same).
    """

    name: ClassVar[str] = "mujoco"

    def __init__(self, model: mujoco.MjModel, size: int, quality: RenderQuality,
                 paint_background: PaintBackground | None = None):
        self.model, self.size, self.quality = model, size, quality
        self._paint = paint_background
        self._renderer: mujoco.Renderer | None = None
        self._shown: Hashable = _NONE_SHOWN   # the background key whose textures the GL context holds
        self._on_gpu: np.ndarray | None = None   # model.tex_data as the GL context holds it (with paint_background)
        self._frame = np.empty((size, size, 3), np.uint8)   # what GL reads back, before render_frames lays it out

    def _ensure(self) -> mujoco.Renderer:
        if self._renderer is None:
            # The offscreen buffer and its multisampling are fixed when the GL context is made.
            vis = self.model.vis
            vis.global_.offwidth = max(vis.global_.offwidth, self.size)
            vis.global_.offheight = max(vis.global_.offheight, self.size)
            vis.quality.offsamples = self.quality.msaa_samples
            self._renderer = mujoco.Renderer(self.model, self.size, self.size)
            if self._paint is not None:  # the new context holds the textures as they are now
                self._on_gpu = self.model.tex_data.copy()
            flags = self._renderer.scene.flags
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.quality.shadows
            flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.quality.reflection
        return self._renderer

    def render(self, data: mujoco.MjData, camera: str, out: np.ndarray, background: Hashable = 0) -> None:
        """Draws ``camera`` as it sees ``data`` now (no mj_forward) into ``out`` (uint8, size x size x 3)."""
        self._show(background)
        self._draw(data, camera, out)

    def render_frames(self, datas: Sequence[mujoco.MjData], cameras: Sequence[str], out: np.ndarray,
                      backgrounds: Sequence[Hashable] | None = None) -> None:
        """Draws ``cameras`` for every ``datas[b]`` into ``out[b]`` (uint8 ``[B, 3 * len(cameras), size, size]``).

        Instances are drawn grouped by background key, the one on the GPU first, so that a batch paints and
        uploads each background at most once.
        """
        n, s = len(datas), self.size
        backgrounds = [0] * n if backgrounds is None else list(backgrounds)
        shape = (n, 3 * len(cameras), s, s)
        if len(backgrounds) != n or out.shape != shape:
            raise ValueError(f"render_frames needs out of shape {shape} and one background per data, "
                             f"got {out.shape} and {len(backgrounds)} backgrounds")
        for b in self._drawing_order(backgrounds):
            self._show(backgrounds[b])
            for k, camera in enumerate(cameras):
                self._draw(datas[b], camera, self._frame)
                out[b, 3 * k:3 * k + 3] = self._frame.transpose(2, 0, 1)

    def exact_backward_flow(self, cameras: Sequence[str], frame_gap: int, num_envs: int) -> GroundTruthFlow:
        """The flow from one segmentation and depth pass of this renderer per instance and camera and step."""
        return GroundTruthFlow(self.model, cameras, self.size, frame_gap, num_envs, self)

    def render_segmentation_depth(self, data: mujoco.MjData, camera: str, ids_out: np.ndarray,
                                  depth_out: np.ndarray) -> None:
        """Draws ``camera``'s object ids and depth as it sees ``data`` now, in one GL pass (no mj_forward).

        ``ids_out`` (int32, size x size x 2) receives (object id, ``mjtObj`` type) per pixel and -1 where no
        object was drawn (skybox), the format of ``mujoco.Renderer``'s segmentation mode. ``depth_out``
        (float32, size x size) receives the metric z-depth: the distance along the camera's viewing axis,
        not along the pixel's ray (checked against a plane in tests/flow/test_ground_truth.py). Rows are
        top first, like :meth:`render`. Both come from one ``mjr_render`` in MuJoCo's segmentation mode,
        read together, instead of the two passes ``mujoco.Renderer`` needs.
        The "paper" preset's multisampling leaves ids and depth unchanged (the flow tests check it).
        """
        renderer = self._ensure()
        renderer.update_scene(data, camera=camera)
        scene, context = renderer.scene, renderer._mjr_context  # private in mujoco.Renderer; mjr_* need them
        size = self.size
        rect = mujoco.MjrRect(0, 0, size, size)
        rgb = np.empty((size, size, 3), dtype=np.uint8)
        depth = np.empty((size, size), dtype=np.float32)
        saved = scene.flags.copy()
        scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            renderer._gl_context.make_current()
            mujoco.mjr_render(rect, scene, context)
            mujoco.mjr_readPixels(rgb, depth, rect, context)
        finally:
            np.copyto(scene.flags, saved)
        # Segmentation colour = segid + 1 packed little-endian in RGB; 0 is "nothing drawn".
        rgb = rgb.astype(np.int64)
        segment = rgb[..., 0] | (rgb[..., 1] << 8) | (rgb[..., 2] << 16)
        table = np.full((scene.ngeom + 2, 2), -1, dtype=np.int32)  # last row: colours no geom has
        for k in range(scene.ngeom):
            geom = scene.geoms[k]
            if geom.segid >= 0:
                table[geom.segid + 1] = geom.objid, geom.objtype
        ids_out[:] = table[np.minimum(segment, scene.ngeom + 1)][::-1]
        depth_out[:] = _metric_depth(depth, self.model, bool(scene.camera[0].orthographic))[::-1]

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
            self._shown, self._on_gpu = _NONE_SHOWN, None

    def _draw(self, data: mujoco.MjData, camera: str, out: np.ndarray) -> None:
        renderer = self._ensure()
        renderer.update_scene(data, camera=camera)
        renderer.render(out=out)

    def _show(self, key: Hashable) -> None:
        """Puts background ``key``'s textures on the GPU if another one is there: paints the model, then uploads
        the textures that differ from what the GPU holds (the model is shared: another renderer may have painted
        it since this one last uploaded)."""
        if self._paint is None:
            return
        renderer = self._ensure()
        if self._shown == key:
            return
        model = self.model
        self._paint(model, key)
        for texture in range(model.ntex):
            texels = slice(model.tex_adr[texture], model.tex_adr[texture]
                           + model.tex_width[texture] * model.tex_height[texture] * model.tex_nchannel[texture])
            if not np.array_equal(model.tex_data[texels], self._on_gpu[texels]):
                renderer._gl_context.make_current()  # mujoco.Renderer keeps its context private; mjr_* need it
                mujoco.mjr_uploadTexture(model, renderer._mjr_context, texture)
                self._on_gpu[texels] = model.tex_data[texels]
        self._shown = key

    def _drawing_order(self, backgrounds: list) -> Sequence[int]:
        """The instances grouped by background key (in order of first appearance), the key shown now first."""
        if self._paint is None or all(key == backgrounds[0] for key in backgrounds):
            return range(len(backgrounds))
        groups: dict = {self._shown: []} if self._shown in backgrounds else {}
        for b, key in enumerate(backgrounds):
            groups.setdefault(key, []).append(b)
        return [b for group in groups.values() for b in group]


def _metric_depth(buffer: np.ndarray, model: mujoco.MjModel, orthographic: bool) -> np.ndarray:
    """Converts MuJoCo's reversed-Z depth buffer (``mjDEPTH_ZEROFAR``, 1 at the near plane) to metres.

    The clip planes are ``vis.map.znear/zfar * stat.extent`` as ``mjv_updateScene`` sets them; the
    inversion of the perspective matrix follows ``mujoco.Renderer``'s depth mode (float32 matrix entries,
    as glFrustum computes them, and float64 arithmetic).
    """
    near = np.float32(model.vis.map.znear * model.stat.extent)
    far = np.float32(model.vis.map.zfar * model.stat.extent)
    z = buffer.astype(np.float64)
    if orthographic:
        return (far - z * (far - near)).astype(np.float32)
    c = np.float32(-0.5) * (-(far + near) / (far - near)) - np.float32(0.5)
    d = np.float32(-0.5) * (-(np.float32(2) * far * near) / (far - near))
    return (d / (z + c)).astype(np.float32)
