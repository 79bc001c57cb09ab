"""Offscreen rendering of named cameras for many MjData of one model, with selectable quality."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np


@dataclasses.dataclass(frozen=True)
class RenderQuality:
    """What the renderer draws; shadows and multisampling cost ~10x on software GL."""

    shadows: bool
    reflection: bool
    msaa_samples: int


RENDER_QUALITY = {
    # Default: no shadows, no reflections, no multisampling (~660 frames/s at 84x84 on Mesa llvmpipe).
    "fast": RenderQuality(shadows=False, reflection=False, msaa_samples=0),
    # MuJoCo's defaults, as the authors' mujoco-py renders looked (~270 frames/s).
    "paper": RenderQuality(shadows=True, reflection=True, msaa_samples=4),
}


def render_quality(name: str) -> RenderQuality:
    """Returns the preset called ``name``; raises ValueError listing the valid ones."""
    if name not in RENDER_QUALITY:
        raise ValueError(f"unknown render_quality {name!r}; expected one of {sorted(RENDER_QUALITY)}")
    return RENDER_QUALITY[name]


class CameraRenderer:
    """One GL context that renders ``size x size`` RGB images of any camera of ``model``.

    The context is created on first use, so an env can be built in one process and rendered in another
    (ParallelEnv workers). Images are written into caller-owned arrays, so a batch needs no extra copies.
    """

    def __init__(self, model: mujoco.MjModel, size: int, quality: RenderQuality):
        self.model, self.size, self.quality = model, size, quality
        self._renderer: mujoco.Renderer | None = None

    def _ensure(self) -> mujoco.Renderer:
        if self._renderer is None:
            # The offscreen buffer and its multisampling are fixed when the GL context is made.
            vis = self.model.vis
            vis.global_.offwidth = max(vis.global_.offwidth, self.size)
            vis.global_.offheight = max(vis.global_.offheight, self.size)
            vis.quality.offsamples = self.quality.msaa_samples
            self._renderer = mujoco.Renderer(self.model, self.size, self.size)
            flags = self._renderer.scene.flags
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.quality.shadows
            flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.quality.reflection
        return self._renderer

    def render(self, data: mujoco.MjData, camera: str, out: np.ndarray) -> None:
        """Draws ``camera`` as it sees ``data`` now (no mj_forward) into ``out`` (uint8, size x size x 3)."""
        renderer = self._ensure()
        renderer.update_scene(data, camera=camera)
        renderer.render(out=out)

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

    def upload_texture(self, texture_id: int) -> None:
        """Sends the model's current bitmap of ``texture_id`` to the GPU (after editing ``model.tex_data``)."""
        renderer = self._ensure()
        renderer._gl_context.make_current()  # mujoco.Renderer keeps its context private; mjr_* need it current
        mujoco.mjr_uploadTexture(self.model, renderer._mjr_context, texture_id)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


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
