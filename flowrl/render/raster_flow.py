"""RasterFlow: the exact backward optical flow of the raster-drawn 2D tasks, from the raster's own ray tests.

What. The same field as :class:`flowrl.render.segmentation_flow.GroundTruthFlow` (``gt_flow=True``; the paper's flow
*backwards*, from the current frame to the frame ``frame_gap`` steps earlier, on the current frame's pixels,
paper §3): per pixel of the current frame, the displacement (dx along columns, dy along rows, in pixels) from
its centre to where the surface point it shows was seen ``frame_gap`` steps back. Static pixels get exactly
zero, and so do the pixels of a geom that did not move or whose point was behind the camera back then.

How. :class:`~flowrl.render.raster.Raster2dRenderer` already knows, per pixel a moving sphere or capsule
covers, which geom wins the depth test and where the pixel centre's ray meets that geom's mesh (in the geom's
own frame, :meth:`~flowrl.render.raster.Raster2dRenderer.visible_surface`). A point fixed in a rigid geom's
frame is carried back by the geom's earlier pose, ``x' = pos_(t-gap) + mat_(t-gap) local``, and projected by
the world-fixed pinhole camera. The MuJoCo-based path instead reads the body and the z-depth of every pixel
from an OpenGL segmentation-and-depth pass, unprojects, and moves the point by its body's rigid motion: the same
maths without that pass per instance and camera, and without MuJoCo's RGB frames, which it needs to match
(bench/inputs.py, Chaser2d, 8 envs: the ground-truth-flow input at 0.81 of the image input's env-steps per
CPU-second this way, 0.10 with ``renderer="mujoco"``).

Poses are those the renderer drew (``geom_xpos``/``geom_xmat`` as ``mj_step`` leaves them, no ``mj_forward``), so
a Catcher2d respawn, whose frame still shows the old ball, has the old ball's flow; the frame after it maps the
new ball back to the old one (a teleport of many pixels, as the MuJoCo-based path gives too). Resets fill an
instance's history with its reset pose: zero flow until it moves, the first frame of the episode standing in
for the missing earlier ones, like ``pixels_prev``.

Agreement with the MuJoCo-based path over random states (tests/render/test_raster_flow.py: Chaser2d at frame
gaps 1 and 2, Catcher2d with a respawn, the multi-texture Chaser2d, partial resets): end-point error 0.005-0.014 px
over the moving pixels; 0.06-0.07% of them disagree (by more than 0.01 px), all silhouette pixels that the two
rasterisers cover differently (the same 0.1% of object pixels where the raster's image differs from MuJoCo's);
on the others the two agree within ~1e-6 px (the reference reads a float32 depth buffer).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np


class RasterFlow:
    """Backward flow of N instances over ``frame_gap`` steps for the cameras a raster renderer draws.

    An :class:`~flowrl.render.base.ExactFlow` (what ``Raster2dRenderer.exact_backward_flow`` returns, made there
    so that this module needs nothing of the renderer's but its methods): ``reset(i, data)`` starts instance
    ``i``'s history at its current pose (its flow becomes zero); ``step(datas)`` records every instance's poses
    and recomputes :attr:`flow` from what the renderer shows of ``datas`` now. Call ``step`` after the renderer
    drew the frame (then the drawn fragments are reused; otherwise the renderer finds them again).

    Args:
        renderer: the :class:`~flowrl.render.raster.Raster2dRenderer` (the env's own, or one kept for the flow
            only: the fragments do not depend on the render quality of the RGB image).
        cameras: camera names, in channel order (dx, dy per camera).
        frame_gap: how many steps back the previous frame is.
        num_envs: instances.
    """

    def __init__(self, renderer, cameras: Sequence[str], frame_gap: int, num_envs: int):
        self.renderer, self.camera_names = renderer, tuple(cameras)
        self.cameras = [renderer.camera(name) for name in self.camera_names]  # raises for a camera that moves
        size, geoms = renderer.size, len(renderer.moving_geoms)
        self.flow = np.zeros((num_envs, 2 * len(self.camera_names), size, size), dtype=np.float32)
        """float32 ``[N, 2K, size, size]``: the latest flow of every instance."""
        # the last frame_gap + 1 poses per instance, a ring: slot `_now` holds the current one, the slot after it
        # (cyclically) the one frame_gap steps back
        self._pos = np.zeros((frame_gap + 1, num_envs * geoms, 3))
        self._mat = np.zeros((frame_gap + 1, num_envs * geoms, 3, 3))
        self._now, self._geoms = 0, geoms
        centres = np.arange(size) + 0.5
        self._centres = np.stack([np.tile(centres, size), np.repeat(centres, size)])  # (column, row) per flat pixel
        self._written = np.zeros(0, np.int64)  # where the last step wrote into flow: all that is non-zero

    def reset(self, i: int, data: mujoco.MjData) -> None:
        """Starts instance ``i``'s episode at the pose ``data`` shows now; its flow becomes zero."""
        pos, mat = self.renderer.moving_poses([data])
        rows = slice(i * self._geoms, (i + 1) * self._geoms)
        self._pos[:, rows], self._mat[:, rows] = pos, mat
        self.flow[i] = 0.0

    def step(self, datas: Sequence[mujoco.MjData]) -> np.ndarray:
        """Records the current poses of every instance and returns the updated :attr:`flow`."""
        n = len(datas)
        if n != len(self.flow):
            raise ValueError(f"step needs all {len(self.flow)} instances, got {n}")
        self._now = (self._now + 1) % len(self._pos)
        before = (self._now + 1) % len(self._pos)
        poses = self.renderer.moving_poses(datas)
        self._pos[self._now], self._mat[self._now] = poses
        flat_flow = self.flow.reshape(-1)
        flat_flow[self._written] = 0.0    # cheaper than clearing the whole buffer: the objects cover ~1% of it
        image, written = self._centres.shape[1], []
        for k, (name, camera) in enumerate(zip(self.camera_names, self.cameras)):
            surface = self.renderer.visible_surface(datas, name, poses)
            flow = backward_flow_of_surface(surface, camera, self._geoms, self._centres,
                                            (self._pos[self._now], self._mat[self._now]),
                                            (self._pos[before], self._mat[before]))
            instance, pixel = np.divmod(surface.flat, image)
            at = instance * (2 * len(self.cameras) * image) + 2 * k * image + pixel      # dx of view k in flow
            written.append(np.concatenate([at, at + image]))                           # dx, then dy
            # where a pixel repeats (a depth tie), the last fragment wins, as in the image
            flat_flow[written[-1]] = flow.reshape(-1)
        self._written = np.concatenate(written)
        return self.flow


def backward_flow_of_surface(surface, camera, geoms: int, centres: np.ndarray,
                             poses_now: tuple[np.ndarray, np.ndarray],
                             poses_before: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The backward flow ``[2, M]`` (dx, dy in pixels) of the fragments of a :class:`VisibleSurface`.

    Args:
        surface: the fragments (flat pixel id, geom, point in the geom's frame) of the current frame.
        camera: the raster's world-fixed camera (``pos``, ``basis`` rows right / up / forward, ``focal``).
        geoms: moving geoms per instance.
        centres: each flat pixel's centre (column, row) in image coordinates, ``[2, size * size]``.
        poses_now, poses_before: the moving geoms' (centres ``[N * geoms, 3]``, rotations ``[N * geoms, 3, 3]``,
            instance after instance) at the current frame and ``frame_gap`` steps back.

    A fragment of a geom whose pose did not change gets exactly zero (not rounding noise), as does one whose
    earlier point lies on or behind the camera plane.
    """
    instance, pixel = np.divmod(surface.flat, centres.shape[1])
    row = instance * geoms + surface.geom
    pos, mat = poses_before
    # Per (instance, geom) row, the affine map from the geom's frame at t to the camera's axes (right, up,
    # forward) at t - gap, x = A l + b with A = basis mat and b = basis (pos - camera): table[j, c] = A[c, j]
    # and table[3, c] = b[c], so that a frame costs a few numpy calls whatever the number of fragments.
    table = np.empty((4, 3, len(pos)))
    table[:3] = np.dot(camera.basis, mat).transpose(2, 0, 1)
    table[3] = np.dot(camera.basis, (pos - camera.pos).T)
    table = table.reshape(12, -1).take(row, axis=1).reshape(4, 3, -1)                          # [4, 3, M]
    local = surface.local
    seen = table[0] * local[0] + table[1] * local[1] + table[2] * local[2] + table[3]   # right, up, forward [3, M]
    still = (pos == poses_now[0]).all(1) & (mat == poses_now[1]).all((1, 2))                  # [N * geoms]
    moved = ~still.take(row) & (seen[2] > 0)
    scale = np.array([[camera.focal], [-camera.focal]]) / np.where(moved, seen[2], 1.0)       # image y is down
    flow = seen[:2] * scale + len(camera.x) / 2 - centres.take(pixel, axis=1)   # principal point: the centre
    return np.where(moved, flow, 0.0)
