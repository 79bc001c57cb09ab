"""Exact backward optical flow of a MuJoCo scene, from its rigid-body poses and one segmentation + depth render.

The paper computes flow *backwards*, from the current frame to the previous one, so that the field sits on
the object where it is in the current image (paper §3). For every pixel of the current
frame t this module:

1. reads which body the pixel shows (segmentation: geom or site -> ``model.*_bodyid``) and its z-depth;
2. unprojects the pixel centre with the camera's pinhole model at time t (:mod:`flowrl.render.camera`);
3. moves that 3-D point rigidly with its body from the body's pose at t to its pose at t - gap;
4. projects it with the camera's pose at t - gap (cameras may move: tracking cameras).

The flow is the displacement (dx, dy) in pixels of the rendered image from the current pixel centre to
that projection: dx along image columns (right positive), dy along image rows (down positive). Static
geometry under a fixed camera gets exactly zero; pixels that show no body (skybox), or a non-rigid object
(tendon, flex, skin), or whose point was behind the camera at t - gap, get zero. Channels are (dx, dy) per
camera in the given camera order, so a 2-view env gives ``[dx_0, dy_0, dx_1, dy_1]`` (as TinyFlowNet's:
channels 0:2 belong to the first view).

:class:`GroundTruthFlow` is what :meth:`MujocoRenderer.exact_backward_flow
<flowrl.render.mujoco_gl.MujocoRenderer.exact_backward_flow>` returns: the env's ``gt_flow=True`` of the 3D and
locomotion tasks (and of the 2D tasks with ``renderer="mujoco"``; by default they compute the same field from
the raster renderer's ray tests, :mod:`flowrl.render.raster_flow`, with this class as the reference in
tests/render/test_raster_flow.py). It keeps a per-instance history of the poses the renderer drew
(``data.xpos/xmat``, ``data.cam_xpos/xmat`` as ``mj_step`` leaves them), so the flow describes exactly the env's
``pixels`` and ``pixels_prev``. :func:`flowrl.flow.ground_truth.ground_truth_flow` runs it on stored
full-physics states instead, recomputing the poses from each state with ``mj_forward``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np

from flowrl.render.camera import PinholeCamera


@dataclasses.dataclass
class Poses:
    """What a renderer draws at one instant: world poses of every body and of the chosen cameras."""

    body_pos: np.ndarray
    """float64 ``[..., nbody, 3]`` (``data.xpos``)."""
    body_mat: np.ndarray
    """float64 ``[..., nbody, 3, 3]`` (``data.xmat``: body-frame vectors to world vectors)."""
    cam_pos: np.ndarray
    """float64 ``[..., K, 3]`` (``data.cam_xpos``)."""
    cam_mat: np.ndarray
    """float64 ``[..., K, 3, 3]`` (``data.cam_xmat``)."""


def capture_poses(data: mujoco.MjData, camera_ids: Sequence[int]) -> Poses:
    """Copies the poses in ``data`` as they are now (no ``mj_forward``: the renderer does not run one either)."""
    ids = list(camera_ids)
    return Poses(body_pos=data.xpos.copy(), body_mat=data.xmat.reshape(-1, 3, 3).copy(),
                 cam_pos=data.cam_xpos[ids].copy(), cam_mat=data.cam_xmat[ids].reshape(-1, 3, 3).copy())


def pixel_bodies(model: mujoco.MjModel, ids: np.ndarray) -> np.ndarray:
    """Maps rendered (object id, ``mjtObj`` type) pairs ``[..., 2]`` to body ids ``[...]``.

    Geoms and sites move rigidly with their body; anything else (skybox -1, tendons, flexes, skins,
    decorations) maps to -1, which :func:`backward_flow` gives zero flow.
    """
    objid, objtype = ids[..., 0], ids[..., 1]
    body = np.full(objid.shape, -1, dtype=np.int64)
    for kind, bodyid in ((mujoco.mjtObj.mjOBJ_GEOM, model.geom_bodyid), (mujoco.mjtObj.mjOBJ_SITE, model.site_bodyid)):
        hit = (objtype == int(kind)) & (objid >= 0)  # int(): comparing with the enum object is elementwise Python
        body[hit] = bodyid[objid[hit]]
    return body


def backward_flow(cameras: Sequence[PinholeCamera], bodies: np.ndarray, depth: np.ndarray, poses_t: Poses,
                  poses_tm: Poses) -> np.ndarray:
    """Returns float32 ``[*B, 2K, H, W]``: the backward flow of K views from their segmentation and depth.

    Args:
        cameras: the K views' intrinsics, all ``H x W``.
        bodies: int ``[*B, K, H, W]``, the body each pixel of the current frame shows (-1: none).
        depth: float ``[*B, K, H, W]``, its z-depth in metres.
        poses_t: poses at the current frame, leading dims ``*B``.
        poses_tm: poses at the previous frame (``frame_gap`` steps back), leading dims ``*B``.
    """
    k, h, w = bodies.shape[-3:]
    if len(cameras) != k or depth.shape != bodies.shape:
        raise ValueError(f"bodies {bodies.shape} and depth {depth.shape} must both be [*B, {len(cameras)}, H, W]: "
                         "one segmentation and depth map per camera")
    if any((c.height, c.width) != (h, w) for c in cameras):
        sizes = [(c.height, c.width) for c in cameras]
        raise ValueError(f"cameras are {sizes} but the maps are {h}x{w}; build the PinholeCameras at the render size")
    batch = bodies.shape[:-3]
    n = int(np.prod(batch, dtype=np.int64))
    bodies, depth = bodies.reshape(n, k, h, w), depth.reshape(n, k, h, w).astype(np.float64)
    bp_t, bm_t, cp_t, cm_t = _flat(poses_t, n)
    bp_m, bm_m, cp_m, cm_m = _flat(poses_tm, n)

    # Per (instance, view, body): the affine map from camera-t coordinates of a point on the body to the
    # camera-(t-gap) coordinates of the same material point, p' = A p + c, where
    #   p_world = Cp_t + Cm_t p,   p_world' = Bp_m + M (p_world - Bp_t) with M = Bm_m Bm_t^T,
    #   p' = Cm_m^T (p_world' - Cp_m).
    motion = np.einsum("nbij,nbkj->nbik", bm_m, bm_t)
    a = np.einsum("nkji,nbjl,nklm->nkbim", cm_m, motion, cm_t)
    offset = cp_t[:, :, None, :] - bp_t[:, None, :, :]
    shifted = bp_m[:, None] + np.einsum("nbij,nkbj->nkbi", motion, offset) - cp_m[:, :, None, :]
    c = np.einsum("nkij,nkbi->nkbj", cm_m, shifted)
    # Bodies that did not move under a camera that did not move: exactly zero, not rounding noise.
    still = (np.all(bp_t == bp_m, -1) & np.all(bm_t == bm_m, (-2, -1)))[:, None, :] \
        & (np.all(cp_t == cp_m, -1) & np.all(cm_t == cm_m, (-2, -1)))[:, :, None]

    # Only pixels showing a body that moved relative to its camera need the per-pixel maths.
    safe = np.maximum(bodies, 0)
    inst, view = np.arange(n)[:, None, None, None], np.arange(k)[None, :, None, None]
    ni, ki, ri, ci = np.nonzero((bodies >= 0) & ~still[inst, view, safe])
    body = safe[ni, ki, ri, ci]
    flow = np.zeros((n, k, 2, h, w), dtype=np.float32)
    for j, cam in enumerate(cameras):
        on = ki == j
        pn, pb, pr, pc = ni[on], body[on], ri[on], ci[on]
        points = depth[pn, j, pr, pc][:, None] * cam.rays()[pr, pc]
        moved = np.einsum("pij,pj->pi", a[pn, j, pb], points) + c[pn, j, pb]
        u_prev, v_prev, in_front = cam.project(moved)
        u, v = cam.pixel_centres()
        flow[pn, j, 0, pr, pc] = np.where(in_front, u_prev - u[pr, pc], 0.0)
        flow[pn, j, 1, pr, pc] = np.where(in_front, v_prev - v[pr, pc], 0.0)
    return flow.reshape(*batch, 2 * k, h, w)


def _flat(poses: Poses, n: int) -> tuple[np.ndarray, ...]:
    nbody, k = poses.body_pos.shape[-2], poses.cam_pos.shape[-2]
    return (poses.body_pos.reshape(n, nbody, 3), poses.body_mat.reshape(n, nbody, 3, 3),
            poses.cam_pos.reshape(n, k, 3), poses.cam_mat.reshape(n, k, 3, 3))


class GroundTruthFlow:
    """Backward flow of N MjData instances over ``frame_gap`` steps, as the env's ``gt_flow=True`` computes it.

    Keeps, per instance, the poses of the last ``frame_gap + 1`` rendered frames. ``reset(i, data)`` fills
    instance ``i``'s history with its reset pose (so its flow is zero until it moves, clamped to the first
    frame of the episode like ``pixels_prev``); ``step(datas)`` renders every instance's segmentation +
    depth, pushes the current poses and recomputes :attr:`flow`.

    Args:
        model: the shared model.
        cameras: camera names, in channel order.
        size: side of the square renders (the env's ``render_size``); flow is in these pixels.
        frame_gap: how many steps back the previous frame is.
        num_envs: instances.
        renderer: what draws the segmentation and depth, at ``size`` (``render_segmentation_depth``, e.g. a
            :class:`~flowrl.render.mujoco_gl.MujocoRenderer` of this model).
    """

    def __init__(self, model: mujoco.MjModel, cameras: Sequence[str], size: int, frame_gap: int, num_envs: int,
                 renderer):
        if renderer.size != size:
            raise ValueError(f"renderer draws {renderer.size}x{renderer.size} but flow was asked at {size}x{size}")
        self.model, self.renderer, self.camera_names = model, renderer, tuple(cameras)
        self.camera_ids = [model.camera(name).id for name in self.camera_names]
        self.cameras = [PinholeCamera.from_model(model, name, size, size) for name in self.camera_names]
        k, nbody = len(self.camera_names), model.nbody
        self.flow = np.zeros((num_envs, 2 * k, size, size), dtype=np.float32)
        """float32 ``[N, 2K, size, size]``: the latest flow of every instance."""
        self._ids = np.empty((num_envs, k, size, size, 2), dtype=np.int32)
        self._depth = np.empty((num_envs, k, size, size), dtype=np.float32)
        # history.*[:, 0] is the pose frame_gap steps back, history.*[:, -1] the current one.
        slots = (num_envs, frame_gap + 1)
        self._history = Poses(np.zeros((*slots, nbody, 3)), np.zeros((*slots, nbody, 3, 3)),
                              np.zeros((*slots, k, 3)), np.zeros((*slots, k, 3, 3)))

    def reset(self, i: int, data: mujoco.MjData) -> None:
        """Starts instance ``i``'s episode at the pose ``data`` shows now; its flow becomes zero."""
        now = capture_poses(data, self.camera_ids)
        for field in dataclasses.fields(Poses):
            getattr(self._history, field.name)[i] = getattr(now, field.name)
        self.flow[i] = 0.0

    def step(self, datas: Sequence[mujoco.MjData]) -> np.ndarray:
        """Renders and records the current frame of every instance; returns the updated :attr:`flow`."""
        for i, data in enumerate(datas):
            for j, name in enumerate(self.camera_names):
                self.renderer.render_segmentation_depth(data, name, self._ids[i, j], self._depth[i, j])
        now = [capture_poses(data, self.camera_ids) for data in datas]
        for field in dataclasses.fields(Poses):
            history = getattr(self._history, field.name)
            history[:, :-1] = history[:, 1:]
            history[:, -1] = np.stack([getattr(poses, field.name) for poses in now])
        current = Poses(*(getattr(self._history, f.name)[:, -1] for f in dataclasses.fields(Poses)))
        previous = Poses(*(getattr(self._history, f.name)[:, 0] for f in dataclasses.fields(Poses)))
        self.flow[:] = backward_flow(self.cameras, pixel_bodies(self.model, self._ids), self._depth, current, previous)
        return self.flow
