"""Who draws flowrl's frames, and the exact optical flow of what they drew (the :class:`Renderer` interface).

``RENDERER_CLASSES`` maps the env's ``renderer`` names to the two implementations: ``"mujoco"``, MuJoCo's OpenGL
renderer (any task; its exact flow from segmentation and depth), and ``"raster"``, the numpy renderer of the 2D
tasks' ``"fast"`` image (its exact flow from its own ray tests).
"""

from flowrl.render.base import ExactFlow, PaintBackground, Renderer
from flowrl.render.camera import PinholeCamera
from flowrl.render.mujoco_gl import MujocoRenderer
from flowrl.render.quality import RENDER_QUALITY, RenderQuality, render_quality
from flowrl.render.raster import Raster2dRenderer
from flowrl.render.raster_flow import RasterFlow
from flowrl.render.segmentation_flow import GroundTruthFlow, backward_flow

RENDERER_CLASSES: dict[str, type[Renderer]] = {MujocoRenderer.name: MujocoRenderer,
                                               Raster2dRenderer.name: Raster2dRenderer}
"""Renderer name (the env's ``renderer`` argument) -> class."""

__all__ = ["RENDERER_CLASSES", "RENDER_QUALITY", "ExactFlow", "GroundTruthFlow", "MujocoRenderer", "PaintBackground",
           "PinholeCamera", "Raster2dRenderer", "RasterFlow", "RenderQuality", "Renderer", "backward_flow",
           "render_quality"]
