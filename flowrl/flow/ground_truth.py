"""Exact backward flow of stored MuJoCo states: the ground truth of frames re-rendered from a dataset's states.

The maths (segmentation and depth, rigid motion, pinhole projection) is the MuJoCo renderer's exact flow,
:mod:`flowrl.render.segmentation_flow`; the env's ``gt_flow=True`` gets it (or the raster's analytic flow of the
2D tasks) from its renderer. :func:`ground_truth_flow` runs it on pairs of stored full-physics states.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from flowrl.render.mujoco_gl import MujocoRenderer
from flowrl.render.quality import RENDER_QUALITY
from flowrl.render.segmentation_flow import GroundTruthFlow


def ground_truth_flow(source, state_t: np.ndarray, state_tm: np.ndarray, *, cameras: Sequence[str] | None = None,
                      size: int | None = None, renderer=None) -> np.ndarray:
    """Returns float32 ``[*B, 2K, H, W]``: the backward flow from stored state ``state_t`` to ``state_tm``.

    The states are MuJoCo full-physics states (``mujoco.mj_getState(model, data, state,
    mujoco.mjtState.mjSTATE_FULLPHYSICS)``), one ``[S]`` or a batch ``[*B, S]`` each; ``state_tm`` is the
    earlier one (``frame_gap`` steps back). Each is set into a scratch MjData and ``mj_forward`` recomputes
    the poses from its qpos; the current frame's segmentation and depth are rendered from ``state_t``.

    Which to use: this function describes frames re-rendered from the stored states after ``mj_forward``
    (e.g. a dataset rendered offline). The env's ``gt_flow=True`` describes the frames the env rendered,
    from the poses ``mj_step`` left (no extra ``mj_forward``, ``flowrl/envs/_arm2d.py``). After plain steps
    the two differ by micrometres (RK4's last stage evaluates the poses at nearly the new qpos): < 1e-3 px
    of flow, and now and then one silhouette pixel. They differ for real where a task edits qpos after the
    step without ``mj_forward`` (e.g. Catcher2d's respawn, docs/fidelity.md ENV2): there the env's frame
    and flow still show the old pose.

    Args:
        source: a flowrl env (its ``model``, ``CAMERAS``, ``render_size`` and renderer are used) or an
            ``mujoco.MjModel`` (then ``cameras`` is required).
        cameras: camera names in channel order (default: the env's ``CAMERAS``).
        size: side of the square render in pixels (default: the env's ``render_size``, else 84).
        renderer: a renderer of ``size`` with ``render_segmentation_depth`` to reuse (a
            :class:`~flowrl.render.mujoco_gl.MujocoRenderer`); by default the env's, else a temporary one.
    """
    if isinstance(source, mujoco.MjModel):
        model, env_renderer = source, None
        if cameras is None:
            raise ValueError("ground_truth_flow(model, ...) needs cameras=(names...); or pass the env instead")
    else:
        model, env_renderer = source.model, source._renderer
        cameras = source.CAMERAS if cameras is None else cameras
        size = source.render_size if size is None else size
    size = 84 if size is None else size
    state_t, state_tm = np.asarray(state_t, dtype=np.float64), np.asarray(state_tm, dtype=np.float64)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    expected = mujoco.mj_stateSize(model, spec)
    if state_t.shape != state_tm.shape or state_t.shape[-1:] != (expected,):
        raise ValueError(f"states must both be [..., {expected}] mjSTATE_FULLPHYSICS arrays of this model; got "
                         f"{state_t.shape} and {state_tm.shape} (use mujoco.mj_getState(..., mjSTATE_FULLPHYSICS))")
    owned = None
    if renderer is None:
        if env_renderer is not None and env_renderer.size == size:
            renderer = env_renderer
        else:
            renderer = owned = MujocoRenderer(model, size, RENDER_QUALITY["fast"])
    batch = state_t.shape[:-1]
    flat_t, flat_tm = state_t.reshape(-1, expected), state_tm.reshape(-1, expected)
    tracker = GroundTruthFlow(model, cameras, size, 1, 1, renderer)
    data = mujoco.MjData(model)
    out = np.empty((len(flat_t), 2 * len(tracker.camera_names), size, size), dtype=np.float32)
    try:
        for b in range(len(flat_t)):
            mujoco.mj_setState(model, data, flat_tm[b], spec)
            mujoco.mj_forward(model, data)
            tracker.reset(0, data)
            mujoco.mj_setState(model, data, flat_t[b], spec)
            mujoco.mj_forward(model, data)
            out[b] = tracker.step([data])[0]
    finally:
        if owned is not None:
            owned.close()
    return out.reshape(*batch, *out.shape[1:])
