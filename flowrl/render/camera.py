"""The pinhole model of a MuJoCo perspective camera, as ``mjr_render`` draws it into an image.

Conventions (MuJoCo's camera frame and the row order of ``mujoco.Renderer``'s images):

* the camera looks along its frame's -z axis, +x is image right and +y is image up;
* ``data.cam_xmat`` maps camera-frame vectors to world vectors (its columns are the camera axes);
* image coordinates are (column u, row v) with rows going down; pixel (row r, column c) covers
  [c, c + 1] x [r, r + 1], so its centre is (c + 0.5, r + 0.5);
* the principal point is the image centre and pixels are square, with focal length
  f = (H / 2) / tan(fovy / 2) in pixels (the vertical field of view ``model.cam_fovy`` spans the height).
"""

from __future__ import annotations

import dataclasses
import functools

import mujoco
import numpy as np


@dataclasses.dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of one camera rendered at ``height x width`` pixels."""

    focal: float
    """Focal length in pixels."""
    height: int
    width: int

    @classmethod
    def from_model(cls, model: mujoco.MjModel, camera: str | int, height: int, width: int) -> PinholeCamera:
        """Reads ``camera``'s fovy from ``model``; raises ValueError for cameras this model does not cover."""
        cam = model.camera(camera)
        if model.cam_projection[cam.id] != mujoco.mjtProjection.mjPROJ_PERSPECTIVE:
            raise ValueError(f"camera {cam.name!r} is orthographic; ground-truth flow supports perspective cameras "
                             "only (remove projection='orthographic' from the MJCF camera)")
        if np.any(model.cam_sensorsize[cam.id] > 0):
            raise ValueError(f"camera {cam.name!r} sets sensorsize/focal intrinsics; ground-truth flow supports "
                             "fovy cameras only (give the MJCF camera a fovy instead)")
        fovy = np.deg2rad(float(model.cam_fovy[cam.id]))
        return cls(focal=(height / 2) / np.tan(fovy / 2), height=height, width=width)

    def pixel_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Returns (u, v), each float64 ``[H, W]`` (read-only): the image coordinates of every pixel centre."""
        return _pixel_centres(self.height, self.width)

    def rays(self) -> np.ndarray:
        """Returns float64 ``[H, W, 3]`` (read-only): per pixel centre, the camera-frame point at z-depth 1."""
        return _rays(self.focal, self.height, self.width)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns (u, v, in_front) for camera-frame points ``[..., 3]``; u, v are meaningless where not in_front."""
        forward = -points[..., 2]
        in_front = forward > 0
        safe = np.where(in_front, forward, 1.0)
        u = self.width / 2 + self.focal * points[..., 0] / safe
        v = self.height / 2 - self.focal * points[..., 1] / safe
        return u, v, in_front


@functools.lru_cache(maxsize=16)
def _pixel_centres(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    v, u = np.meshgrid(np.arange(height) + 0.5, np.arange(width) + 0.5, indexing="ij")
    u.flags.writeable = v.flags.writeable = False  # cached and shared
    return u, v


@functools.lru_cache(maxsize=16)
def _rays(focal: float, height: int, width: int) -> np.ndarray:
    u, v = _pixel_centres(height, width)
    x = (u - width / 2) / focal
    y = -(v - height / 2) / focal  # rows go down, camera +y is up
    rays = np.stack([x, y, -np.ones_like(x)], axis=-1)  # the camera looks along -z
    rays.flags.writeable = False
    return rays
