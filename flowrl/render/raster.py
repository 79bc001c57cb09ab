"""Raster2dRenderer: MuJoCo's "fast" image of a fixed-camera scene whose moving geoms are spheres and capsules.

Why. The 2D tasks' frames are slow through MuJoCo's OpenGL path on a software GL (bench/README.md measures them),
which caps them well below 10x dm_control's plain render. Their camera is fixed and only four small primitives move
(two capsule links and two spheres), so everything else can be drawn once by MuJoCo and cached.

How. This reimplements what MuJoCo's classic renderer does (``src/render/classic/render_gl3.c`` and
``render_context.c`` of MuJoCo's source; read, not copied):

* **Static part**, once per camera and background: MuJoCo itself renders a copy of the model whose moving geoms
  sit in a geom group it does not draw, in colour (the ``"fast"`` preset: no shadows, reflections or MSAA) and
  in metric z-depth.
* **Moving geoms**, per frame: MuJoCo draws spheres and capsules as tessellated meshes (``vis.quality.numslices``
  slices around the axis; ``numstacks / 2`` stacks per hemisphere, ``numstacks`` along a capsule's cylinder)
  lit per vertex and interpolated (Gouraud). Per pixel centre, the pixel's ray is intersected with the exact
  primitive to find the facet it crosses, then with that facet's two triangles (see ``_Tessellation``), which
  gives the depth and the perspective-correct weights of the three vertex colours, as the GL rasteriser uses.
  Near the outline the inscribed mesh and the exact surface part ways: a ray that misses its facet is tried
  on the 3 x 3 facets around it, and is dropped if it misses them all (OpenGL draws nothing there).
* **Vertex colour**, OpenGL 1.x fixed-function lighting as MuJoCo sets it up: colour material tracks ambient and
  diffuse (``rgba``); one directional headlight along the camera's forward axis (``vis.headlight``); local
  viewer; global ambient 0 when a light exists (0.3 without); specular ``geom specular x headlight specular x
  max(n.h, 0)^(128 shininess)`` where ``n.l > 0``; plus ``emission x rgba``; clamped to [0, 1] per vertex, then
  modulated by the material's texture. Textures must be uniform per cube face (the multi-texture ball's "flat"
  cube map is red with one grey face): a fragment takes the colour of the face its interpolated cube-map
  coordinate selects. (At 84 px MuJoCo's mipmapped lookup blends faces near a seam instead: the one known
  difference, measured in tests/render/test_raster.py.)
* **Depth test**: MuJoCo's ``GL_GEQUAL`` on reversed Z, geoms in geom order: the nearest surface wins and the
  later-drawn geom wins a tie, so moving geoms (drawn after the world's) win ties against the cached depth.

All instances of a batch are drawn in one call: per kind of primitive (capsules, spheres), one window size of
pixels around each projection is ray-tested for every instance at once, and only the pixels covered are shaded.
The cost is numpy's per-call and broadcasting overhead (~200 calls a batch on arrays of a few thousand), so the
per-pixel arrays are laid out components first (one contiguous array per coordinate) and the static images are
kept stacked per camera; the arithmetic stays operation for operation what a per-row formulation with einsum and
matmul computes (their summation orders are reproduced, see ``_dot3``), so the pixels are bit for bit the same.
Measured against MuJoCo (tests/render/test_raster.py): 99.9% of the moving objects' pixels identical in
Chaser2d and Catcher2d, the rest edge pixels whose centres lie within ~0.01 px of a mesh edge, where the two
rasterisers' sub-pixel rules differ; ~0.12 ms of CPU a frame at 84 px in batches of 8, the multi-texture ball
included (a batch of one costs ~0.5 ms).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Hashable, Sequence
from typing import ClassVar

import mujoco
import numpy as np

from flowrl.render.base import PaintBackground
from flowrl.render.mujoco_gl import MujocoRenderer
from flowrl.render.quality import RenderQuality
from flowrl.render.raster_flow import RasterFlow

HIDDEN_GROUP = 5
"""A geom group MuJoCo's default ``mjvOption`` does not draw (it draws 0-2): where the static copy puts the
moving geoms."""
_SUPPORTED_TYPES = (int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CAPSULE))
_BARYCENTRIC_SLACK = 1e-6
"""How far outside its facet's triangles (in barycentric units) a ray may pass and still count as on the mesh."""
_NO_LIGHT_AMBIENT = 0.3
"""MuJoCo's global ambient when the scene has no light at all (``initLights`` in render_gl3.c)."""


@dataclasses.dataclass(frozen=True)
class _Camera:
    """A world-fixed perspective camera. The ray through pixel centre (row r, column c) is
    ``x[c] * right + y[r] * up + forward``: its forward component is 1, so a ray parameter is a z-depth."""

    pos: np.ndarray     # [3]
    basis: np.ndarray   # [3, 3] rows: right (image +x), up (image -row), forward (the viewing axis)
    focal: float        # pixels
    x: np.ndarray       # [S] tan-scaled horizontal coordinate of each column's centre
    y: np.ndarray       # [S] tan-scaled vertical coordinate of each row's centre (row 0 at the top)


class _Tessellation:
    """MuJoCo's capsule mesh in the geom's frame (a sphere is a capsule of half-length 0).

    Vertex ``k`` sits at ``(r * xy[k], halflen * h[k] + r * cap[k])`` with normal ``normal[k]``. Facet ``(row, j)``
    (id ``row * slices + j``) spans slice ``j`` of profile row ``row``: rows ``0 .. K-1`` are the bottom cap from
    its pole fan up, the next ``numstacks`` rows the cylinder, the last ``K`` the top cap up to its pole fan
    (``K = numstacks / 2``). Each facet is a quad of vertex ids in the order MuJoCo sends them (a pole fan
    repeats its last vertex). OpenGL draws quad (a0, a1, a2, a3) as the triangles (a0, a1, a3) and
    (a1, a2, a3), Mesa's split under the default last-vertex provoking convention (the high-resolution test
    in tests/render/test_raster.py tells the two possible splits apart).
    """

    def __init__(self, slices: int, stacks: int):
        if slices < 3 or stacks < 4 or stacks % 2:
            raise ValueError(f"vis.quality needs numslices >= 3 and an even numstacks >= 4, got {slices}, {stacks}")
        self.slices, self.cyl_stacks, self.cap_stacks = slices, stacks, stacks // 2
        # MuJoCo computes the angles in float32
        az = (np.float32(2.0 * np.pi) * np.arange(slices + 1, dtype=np.float32) / np.float32(slices)).astype(float)
        el = (np.float32(np.pi / 2) * np.arange(self.cap_stacks, dtype=np.float32)
              / np.float32(self.cap_stacks)).astype(float)
        ca, sa = np.cos(az), np.sin(az)
        nc, nk, ns = stacks + 1, self.cap_stacks, slices + 1
        # cylinder vertex (j, i) = j * nc + i: azimuth j, height -1 + 2 i / stacks
        xy = [np.stack([np.repeat(ca, nc), np.repeat(sa, nc)], 1)]
        h = [np.tile(2.0 * np.arange(nc) / stacks - 1.0, ns)]
        cap = [np.zeros(ns * nc)]
        normal = [np.column_stack([xy[0], np.zeros(ns * nc)])]
        # cap vertex (j, i) = base + j * nk + i: azimuth j, elevation i (0 = equator), then the pole
        ring = np.stack([np.outer(ca, np.cos(el)).ravel(), np.outer(sa, np.cos(el)).ravel()], 1)
        for sign in (1.0, -1.0):
            z = sign * np.tile(np.sin(el), ns)
            xy.append(np.vstack([ring, [[0.0, 0.0]]]))
            h.append(np.full(ns * nk + 1, sign))
            cap.append(np.append(z, sign))
            normal.append(np.vstack([np.column_stack([ring, z]), [[0.0, 0.0, sign]]]))
        self.xy, self.h, self.cap = np.vstack(xy), np.concatenate(h), np.concatenate(cap)
        self.normal = np.vstack(normal)
        self.vertex_count = len(self.h)
        self._sin_el = np.sin(el)  # a cap point's stack: the last elevation whose sine its height reaches
        top, bottom = ns * nc, ns * nc + ns * nk + 1

        def cap_quad(base, upper, j, i):  # halfSphere's stack i (0 = at the equator) of slice j
            pole = base + ns * nk
            v1, v2 = base + j * nk + i, base + (j + 1) * nk + i
            if i == nk - 1:  # pole fan: (v1, v2, pole) on top, (pole, v2, v1) below
                return [v1, v2, pole, pole] if upper else [pole, v2, v1, v1]
            v3, v4 = base + (j + 1) * nk + i + 1, base + j * nk + i + 1
            return [v1, v2, v3, v4] if upper else [v4, v3, v2, v1]

        rows = ([[cap_quad(bottom, False, j, nk - 1 - r) for j in range(slices)] for r in range(nk)]
                + [[[j * nc + i, (j + 1) * nc + i, (j + 1) * nc + i + 1, j * nc + i + 1] for j in range(slices)]
                   for i in range(stacks)]
                + [[cap_quad(top, True, j, i) for j in range(slices)] for i in range(nk)])
        self.rows = len(rows)
        self.facets = np.asarray(rows, dtype=np.int64).reshape(-1, 4)
        self._around_capsule, self._around_sphere = self._around(False), self._around(True)

    def facet_of(self, local: np.ndarray, radius: np.ndarray, halflen: np.ndarray,
                 safe_halflen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row, slice) of the facet over each local point ``[3, M]`` (components first) on capsules of ``radius``,
        ``halflen`` ``[M]``; ``safe_halflen`` is ``halflen`` with 1 for a sphere's 0."""
        x, y, z = local
        az = np.arctan2(y, x) % (2 * np.pi)
        j = np.minimum((az * (self.slices / (2 * np.pi))).astype(np.int64), self.slices - 1)
        along = (z / safe_halflen + 1.0) * (self.cyl_stacks / 2)
        row_cyl = self.cap_stacks + np.minimum(np.maximum(along.astype(np.int64), 0), self.cyl_stacks - 1)
        abs_z = np.abs(z)
        stack = np.maximum(np.searchsorted(self._sin_el, (abs_z - halflen) / radius, side="right") - 1, 0)
        row_cap = np.where(z >= 0, self.cap_stacks + self.cyl_stacks + stack, self.cap_stacks - 1 - stack)
        return np.where(abs_z < halflen, row_cyl, row_cap), j

    def neighbourhood(self, facet: np.ndarray, sphere: np.ndarray) -> np.ndarray:
        """Facet ids ``[M, 9]`` of the 3 x 3 facets around each facet id; a sphere's caps meet at its equator."""
        return np.where(sphere[:, None], self._around_sphere.take(facet, axis=0),
                        self._around_capsule.take(facet, axis=0))

    def _around(self, sphere: bool) -> np.ndarray:
        """The 3 x 3 neighbourhood table ``[F, 9]``: rows clamped at the poles, slices wrapping around."""
        k, c = self.cap_stacks, self.cyl_stacks
        row, j = np.divmod(np.arange(self.rows * self.slices), self.slices)
        # profile position: a sphere skips the cylinder's rows (zero height)
        pos = np.where(sphere & (row >= k + c), row - c, row)
        last = 2 * k - 1 if sphere else self.rows - 1
        ids = []
        for dp in (-1, 0, 1):
            q = np.clip(pos + dp, 0, last)
            r = np.where(sphere & (q >= k), q + c, q)
            for dj in (-1, 0, 1):
                ids.append(r * self.slices + (j + dj) % self.slices)
        return np.stack(ids, 1)


class Raster2dRenderer:
    """Draws ``size x size`` RGB images of world-fixed cameras as :class:`MujocoRenderer` does in ``"fast"`` quality.

    A :class:`~flowrl.render.base.Renderer`: :meth:`render_frames` draws a batch, :meth:`exact_backward_flow`
    gives the analytic flow of what it drew.

    Args:
        model: the task's model. Its moving geoms (those of bodies not welded to the world) must be opaque
            spheres or capsules whose textures, if any, are uniform, and the model must have no lights beyond
            the headlight; otherwise ``ValueError``.
        size: image side in pixels.
        quality: the ``"fast"`` preset (no shadows, reflections or multisampling); others raise ``ValueError``.
        paint_background: ``paint_background(model, key)`` edits ``model``'s textures so that it shows
            background ``key``; it is called on the static copy before background ``key`` is first drawn.

    :meth:`visible_surface` tells, per pixel a moving geom covers, which geom and which point of its surface the
    pixel shows: the env's exact flow (``gt_flow=True``, :mod:`flowrl.render.raster_flow`) is computed from it.
    ``render_segmentation_depth`` (the MuJoCo-based flow on stored states) goes to a MuJoCo renderer made on first
    use, so a run uses OpenGL only to draw each static background once.
    """

    name: ClassVar[str] = "raster"

    def __init__(self, model: mujoco.MjModel, size: int, quality: RenderQuality,
                 paint_background: PaintBackground | None = None):
        if quality.shadows or quality.reflection or quality.msaa_samples:
            raise ValueError("the raster renderer draws the 'fast' preset only (no shadows, reflections or MSAA); "
                             "use renderer='mujoco' for other render qualities")
        self.model, self.size, self.quality = model, size, quality
        self._gl = MujocoRenderer(model, size, quality)
        moving = np.flatnonzero(model.body_weldid[model.geom_bodyid] != 0)
        # the moving geoms MuJoCo's scene draws (default geom groups 0-2, not fully transparent)
        self._geoms, self._material = _materials(model, moving)
        self._radius = model.geom_size[self._geoms, 0].astype(float)
        is_capsule = model.geom_type[self._geoms] == mujoco.mjtGeom.mjGEOM_CAPSULE
        self._halflen = np.where(is_capsule, model.geom_size[self._geoms, 1], 0.0)
        self._per_face = (self._material.faces != self._material.faces[:, :1]).any((1, 2))
        self._mesh = mesh = _Tessellation(int(model.vis.quality.numslices), int(model.vis.quality.numstacks))
        r, hl = self._radius[:, None], self._halflen[:, None]
        # per primitive, its mesh's vertices [P, V, 3] and cube-map coordinates [P, V, 3], in its own frame
        self._vertices = np.stack([r * mesh.xy[:, 0], r * mesh.xy[:, 1], hl * mesh.h + r * mesh.cap], -1)
        self._vertices_flat = self._vertices.reshape(-1, 3)
        obj_z = np.where(hl > 0, mesh.h, 0.0) + mesh.cap   # capsule caps are unit half-spheres moved to z = +-1
        size = np.column_stack([self._radius, self._radius, np.where(self._halflen > 0, self._halflen, self._radius)])
        scale = np.where(self._material.texuniform[:, None], size, 1.0)[:, None, :]
        self._texcoords = np.stack(np.broadcast_arrays(mesh.xy[:, 0], mesh.xy[:, 1], obj_z), -1) * scale
        # per primitive and facet, its two triangles' ray-test data, flat [P * F, ...]; their vertex ids [F * 2, 3]
        planes, const = _triangle_planes(self._vertices[:, mesh.facets[:, _QUAD_SPLIT]])
        self._tri_planes = planes.reshape(-1, 2, 3, 3)
        self._tri_vertices = mesh.facets[:, _QUAD_SPLIT].reshape(-1, 3)
        # primitives whose windows are alike are ray-tested together: the capsules, and the spheres
        self._groups = [np.flatnonzero(self._halflen > 0), np.flatnonzero(self._halflen == 0)]
        headlight = model.vis.headlight
        if headlight.active:
            self._ambient = np.asarray(headlight.ambient, float)
            self._diffuse = np.asarray(headlight.diffuse, float)
            self._specular = np.asarray(headlight.specular, float)
        else:
            self._ambient, self._diffuse, self._specular = np.full(3, _NO_LIGHT_AMBIENT), np.zeros(3), np.zeros(3)
        self._lit = bool(headlight.active)
        mat = self._material
        brightest = (mat.emission + mat.rgb * (self._ambient + self._diffuse)
                     + mat.specular[:, None] * self._specular * self._lit)
        self._never_clamps = (brightest <= 1.0).all(1)
        self._static_model = copy.copy(model)
        self._static_model.geom_group[moving] = HIDDEN_GROUP
        self._static_renderer = MujocoRenderer(self._static_model, self.size, quality, paint_background)
        self._static_tables: dict[str, _Statics] = {}
        self._cameras: dict[str, _Camera] = {}
        # Tables in the layouts the per-frame code reads (components first: see _draw_moving).
        contiguous = len(self._geoms) and (np.diff(self._geoms) == 1).all()
        self._geom_index = slice(self._geoms[0], self._geoms[-1] + 1) if contiguous else self._geoms
        self._safe_halflen = np.where(self._halflen > 0, self._halflen, 1.0)
        self._normal_t = np.ascontiguousarray(mesh.normal.T)                            # [3, V]
        self._vertices_t = np.ascontiguousarray(self._vertices_flat.T)                  # [3, P * V]
        self._texcoords_t = np.ascontiguousarray(self._texcoords.reshape(-1, 3).T)     # [3, P * V]
        self._tri_const_t = np.ascontiguousarray(const.reshape(-1, 4).T)               # [4, P * F * 2]
        self._tri_vertices_t = np.ascontiguousarray(self._tri_vertices.T)              # [3, F * 2]
        self._faces_t = np.ascontiguousarray(self._material.faces[:, 0].T)             # [3, P]
        self._faces_flat_t = np.ascontiguousarray(self._material.faces.reshape(-1, 3).T)  # [3, P * 6]
        self._rgb_t = np.ascontiguousarray(self._material.rgb.T)                        # [3, P]
        self._emission_t = np.ascontiguousarray(self._material.emission.T)              # [3, P]
        self._white = bool((self._material.faces == 1.0).all())
        self._never_clamps_all = bool(self._never_clamps.all())
        self._batches: dict[int, _Batch] = {}
        self._last_seen: dict[str, tuple] = {}   # camera -> (centres, rotations, _Visible) of its last render_batch

    # ------------------------------------------------------------------ Renderer interface
    def render_frames(self, datas: Sequence[mujoco.MjData], cameras: Sequence[str], out: np.ndarray,
                      backgrounds: Sequence[Hashable] | None = None) -> None:
        """Draws ``cameras`` for every ``datas[b]`` into ``out[b]`` (uint8 ``[B, 3 * len(cameras), size, size]``), one
        :meth:`render_batch` per camera."""
        shape = (len(datas), 3 * len(cameras), self.size, self.size)
        if out.shape != shape:
            raise ValueError(f"render_frames needs out of shape {shape}, got {out.shape}")
        for k, camera in enumerate(cameras):
            self.render_batch(datas, camera, out[:, 3 * k:3 * k + 3], backgrounds, channels_first=True)

    def exact_backward_flow(self, cameras: Sequence[str], frame_gap: int, num_envs: int) -> RasterFlow:
        """The analytic flow of the fragments this renderer draws (a :class:`~flowrl.render.raster_flow.RasterFlow`)."""
        return RasterFlow(self, cameras, frame_gap, num_envs)

    def render(self, data: mujoco.MjData, camera: str, out: np.ndarray, background: Hashable = 0) -> None:
        """Draws ``camera`` as it sees ``data`` now (no mj_forward) into ``out`` (uint8, size x size x 3)."""
        self.render_batch([data], camera, out[None], [background])

    def render_batch(self, datas: Sequence[mujoco.MjData], camera: str, out: np.ndarray,
                     backgrounds: Sequence[Hashable] | None = None, channels_first: bool = False) -> None:
        """Draws ``camera`` for every ``datas[b]`` into ``out[b]`` (uint8 ``[B, size, size, 3]``, or ``[B, 3, size, size]``
        with ``channels_first``; a view is fine).

        ``backgrounds[b]`` is the key of instance ``b``'s static scene (see ``paint_background``); default 0.
        """
        n, s = len(datas), self.size
        backgrounds = [0] * n if backgrounds is None else list(backgrounds)
        shape = (n, 3, s, s) if channels_first else (n, s, s, 3)
        if len(backgrounds) != n or out.shape != shape:
            raise ValueError(f"render_batch needs out of shape {shape} and one background per data, "
                             f"got {out.shape} and {len(backgrounds)} backgrounds")
        cam = self._camera(camera)
        statics = self._statics(camera, backgrounds)
        which = np.array([statics.index[key] for key in backgrounds], np.int64)
        # the moving geoms are drawn straight into out (into a scratch image where out is a strided view)
        image = out if out.flags.c_contiguous else np.empty(shape, np.uint8)
        static_rgb = statics.rgb_channels_first if channels_first else statics.rgb
        if n and (which == which[0]).all():
            image[...] = static_rgb[which[0]]
        else:
            np.take(static_rgb, which, axis=0, out=image, mode="clip")  # keys are valid: no bounds check
        if len(self._geoms) and n:
            centre, rot = self.moving_poses(datas)
            seen = self._visible(datas, cam, statics.depth, which, centre, rot)
            self._last_seen[camera] = (centre, rot, seen)   # what visible_surface reads back for gt_flow
            if seen is not None:
                flat, rgb = seen.flat, self._shade(seen)   # flat pixel ids (instance * s * s + pixel), colours [3, M]
                if channels_first:   # channel c of pixel q of instance b sits at (3 b + c) s s + q
                    flat = flat + (2 * s * s) * (flat // (s * s))
                    image.reshape(-1)[flat + (s * s) * _CHANNELS[:, None]] = rgb
                else:
                    image.reshape(-1, 3)[flat] = rgb.T
        if image is not out:
            out[...] = image

    def moving_poses(self, datas: Sequence[mujoco.MjData]) -> tuple[np.ndarray, np.ndarray]:
        """World poses of the moving geoms as drawn now (``geom_xpos``, ``geom_xmat``, no mj_forward), instance after
        instance: centres ``[B * P, 3]`` and rotations ``[B * P, 3, 3]`` (columns: the geom's axes)."""
        centre = np.concatenate([d.geom_xpos[self._geom_index] for d in datas])                 # [R, 3]
        rot = np.concatenate([d.geom_xmat[self._geom_index] for d in datas]).reshape(-1, 3, 3)  # [R, 3, 3]
        return centre, rot

    def visible_surface(self, datas: Sequence[mujoco.MjData], camera: str,
                        poses: tuple[np.ndarray, np.ndarray] | None = None) -> "VisibleSurface":
        """The fragments of the moving geoms that ``camera``'s image of ``datas`` shows, and their surface points.

        These are the fragments :meth:`render_batch` draws (same ray tests, same depth test against the static
        scene): where the last ``render_batch`` of this camera drew these very poses, its fragments are reused,
        else they are found again (without shading). The static scenes' depth does not depend on the background
        (``paint_background`` edits textures only), so the first one drawn serves. ``poses``: what
        :meth:`moving_poses` returns for ``datas``, where the caller has it already.
        """
        cam = self._camera(camera)
        if poses is None:
            poses = self.moving_poses(datas) if len(datas) else (np.zeros((0, 3)), np.zeros((0, 3, 3)))
        centre, rot = poses
        last = self._last_seen.get(camera)
        if last is not None and last[0].shape == centre.shape and np.array_equal(last[0], centre) \
                and np.array_equal(last[1], rot):
            seen = last[2]
        elif len(self._geoms) and len(datas):
            statics = self._static_tables.get(camera) or self._statics(camera, [0])
            seen = self._visible(datas, cam, statics.depth, np.zeros(len(datas), np.int64), centre, rot)
        else:
            seen = None
        if seen is None:
            return VisibleSurface(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((3, 0)))
        return VisibleSurface(seen.flat, seen.prim, seen.origin + seen.t * seen.ray)

    @property
    def moving_geoms(self) -> np.ndarray:
        """Ids of the moving geoms the raster draws, in :meth:`moving_poses` order."""
        return self._geoms

    def camera(self, name: str) -> "_Camera":
        """The world-fixed pinhole model of camera ``name`` the raster draws with (``ValueError`` if it can move)."""
        return self._camera(name)

    def render_segmentation_depth(self, data: mujoco.MjData, camera: str, ids_out: np.ndarray,
                                  depth_out: np.ndarray) -> None:
        """MuJoCo's object ids and metric depth by OpenGL (:meth:`MujocoRenderer.render_segmentation_depth`)."""
        self._gl.render_segmentation_depth(data, camera, ids_out, depth_out)

    def close(self) -> None:
        self._gl.close()
        self._static_renderer.close()

    # ------------------------------------------------------------------ static part
    def _camera(self, name: str) -> _Camera:
        if name not in self._cameras:
            m = self.model
            cam = m.camera(name).id
            if m.body_weldid[m.cam_bodyid[cam]] != 0 or m.cam_mode[cam] != mujoco.mjtCamLight.mjCAMLIGHT_FIXED:
                raise ValueError(f"the raster renderer needs cameras fixed to the world; {name!r} can move")
            if m.cam_projection[cam] != 0 or m.cam_sensorsize[cam].any():
                raise ValueError(f"the raster renderer draws fovy-defined perspective cameras only; {name!r} is not")
            data = mujoco.MjData(m)
            mujoco.mj_forward(m, data)  # the camera is world-fixed: any state gives its pose
            mat = data.cam_xmat[cam].reshape(3, 3)
            basis = np.stack([mat[:, 0], mat[:, 1], -mat[:, 2]])
            # mjv's frustum: half-height znear * tan(fovy / 2), half-width by the (square) aspect ratio.
            tan = np.tan(np.radians(m.cam_fovy[cam]) / 2)
            # OpenGL samples pixel centres; image row 0 is the top (MuJoCo's reader flips GL's bottom-up rows).
            ndc = (np.arange(self.size) + 0.5) * 2.0 / self.size - 1.0
            x, y = ndc * tan, -ndc * tan
            self._cameras[name] = _Camera(data.cam_xpos[cam].copy(), basis, float(self.size / 2 / tan), x, y)
        return self._cameras[name]

    def _statics(self, camera: str, keys: Sequence[Hashable]) -> "_Statics":
        """The static scenes of ``camera`` drawn so far, stacked; those of ``keys`` not seen yet are drawn first."""
        statics = self._static_tables.get(camera)
        if statics is None or any(key not in statics.index for key in keys):
            index = {} if statics is None else dict(statics.index)
            rgbs = [] if statics is None else [statics.rgb]
            depths = [] if statics is None else [statics.depth]
            for key in dict.fromkeys(keys):
                if key not in index:
                    rgb, depth = self._background(camera, key)
                    index[key] = len(index)
                    rgbs.append(rgb[None])
                    depths.append(depth.reshape(-1))
            rgb = np.concatenate(rgbs)
            statics = _Statics(index, rgb, np.ascontiguousarray(rgb.transpose(0, 3, 1, 2)), np.concatenate(depths))
            self._static_tables[camera] = statics
        return statics

    def _background(self, camera: str, key: Hashable) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's image and metric z-depth (far plane where nothing is drawn) of everything static."""
        model, s = self._static_model, self.size
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        rgb = np.empty((s, s, 3), np.uint8)
        ids, depth = np.empty((s, s, 2), np.int32), np.empty((s, s), np.float32)
        self._static_renderer.render(data, camera, rgb, background=key)   # paints the static copy for key
        self._static_renderer.render_segmentation_depth(data, camera, ids, depth)
        return rgb, depth.astype(float)

    def _batch(self, n: int) -> "_Batch":
        """The row tables of a batch of ``n`` instances (made once per batch size)."""
        if n not in self._batches:
            prim = np.tile(np.arange(len(self._geoms)), n)
            self._batches[n] = _Batch(
                prim=prim, instance=np.repeat(np.arange(n), len(self._geoms)),
                radius=self._radius.take(prim), halflen=self._halflen.take(prim),
                safe_halflen=self._safe_halflen.take(prim),
                groups=[np.flatnonzero(np.isin(prim, g)) for g in self._groups if len(g)],
                depth=np.empty(n * self.size * self.size))
        return self._batches[n]

    # ------------------------------------------------------------------ moving geoms
    def _shade(self, seen: "_Visible") -> np.ndarray:
        """The 8-bit colours ``[3, M]`` of the visible fragments ``seen``."""
        rgb = self._gouraud(seen.ids, seen.weights, seen.prim, seen.origin, -seen.forward)
        texel = self._texel(seen.ids, seen.weights, seen.prim)
        return _to_unorm8(rgb if texel is None else rgb * texel)

    def _visible(self, datas, cam: _Camera, static_depth: np.ndarray, which: np.ndarray, centre: np.ndarray,
                 rot: np.ndarray) -> "_Visible | None":
        """The fragments where a moving primitive of an instance is in front of its static scene.

        ``static_depth`` holds the static scenes' depth (flat, scene after scene), ``which`` each instance's scene;
        ``centre`` ``[R, 3]`` and ``rot`` ``[R, 3, 3]`` are the primitives' world poses, instance after instance
        (:meth:`_moving_poses`). Returns ``None`` where no moving geom is in sight; where flat pixel ids repeat
        (equal depths), the last fragment is the one drawn.

        One row per (instance, primitive). Rays are handled in each primitive's frame: there the mesh is a
        constant table, and the ray of pixel (r, c) is ``x[c] * frame[:, 0] + y[r] * frame[:, 1] + frame[:, 2]``.
        Per fragment (pixel of a row) the vectors are stored components first (``[3, M]``) so that each array
        operation runs over contiguous fragments (the step is dominated by numpy's per-call and broadcasting
        overhead); each value still comes from the same floating-point operations in the same order, the sums
        of products included (numpy's einsum adds a 3-term product ``(p0 + p2) + p1`` when the summed axis is
        the contiguous one, see ``_dot3``), so the image is bit for bit the one of a per-row formulation
        (checked against it over random states when this layout was introduced).
        """
        n, s = len(datas), self.size
        batch = self._batch(n)
        offset = cam.pos - centre                      # camera relative to the primitive, world axes
        rows = _Rows(origin=np.einsum("ri,rij->rj", offset, rot),                # camera in the primitive's frame
                     frame=np.swapaxes(rot, 1, 2) @ cam.basis.T,                 # camera axes in its frame
                     axis_cam=rot[:, :, 2] @ cam.basis.T,                        # primitive axis in camera axes
                     offset_cam=offset @ cam.basis.T)
        windows = self._windows(rows, batch, cam)
        found = [self._cover(idx, rows, cam, windows) for idx in batch.groups]
        row = np.concatenate([f[0] for f in found])
        if not len(row):
            return None
        pr, pc, t = (np.concatenate([f[k] for f in found]) for k in (1, 2, 3))
        p, instance = batch.prim.take(row), batch.instance.take(row)
        origin = rows.origin.T.take(row, axis=1)                                                  # [3, M]
        axes = rows.frame.transpose(2, 1, 0).take(row, axis=2)                    # [camera axis, 3, M]
        ray = cam.x.take(pc) * axes[0] + cam.y.take(pr) * axes[1] + axes[2]                       # [3, M]
        halflen = batch.halflen.take(row)
        facet_row, slice_ = self._mesh.facet_of(origin + t * ray, batch.radius.take(row), halflen,
                                                batch.safe_halflen.take(row))
        facet = facet_row * self._mesh.slices + slice_
        pair = np.empty((len(row), 3, 2))            # (ray, origin) per fragment, as the triangle test takes them
        pair[:, :, 0], pair[:, :, 1] = ray.T, origin.T
        t, ids, weights = self._cross(facet[:, None], p, pair)
        # Near the outline the exact surface and the inscribed mesh part ways: the ray may cross a neighbouring
        # facet, or none (OpenGL then draws nothing there).
        redo = np.flatnonzero(t == np.inf)
        if len(redo):
            around = self._mesh.neighbourhood(facet.take(redo), halflen.take(redo) == 0)
            t[redo], ids[:, redo], weights[:, redo] = self._cross(around, p.take(redo), pair.take(redo, axis=0))
        pixel = pr * s + pc
        flat = instance * (s * s) + pixel
        # The nearest surface per pixel, static ones included: a moving geom wins a tie (it is drawn later).
        # t is inf off the mesh, and the cached depth is finite (the far plane where nothing static is). Only
        # the covered pixels of the depth buffer are read, so only they are filled in.
        depth = batch.depth
        depth[flat] = static_depth.take(which.take(instance) * (s * s) + pixel)
        np.minimum.at(depth, flat, t)
        pick = np.flatnonzero(t == depth.take(flat))
        seen = _Visible(flat=flat.take(pick), prim=p.take(pick), ids=ids.take(pick, axis=1),
                        weights=weights.take(pick, axis=1), origin=origin.take(pick, axis=1),
                        ray=ray.take(pick, axis=1), t=t.take(pick), forward=axes[2].take(pick, axis=1))
        return seen

    def _windows(self, rows: "_Rows", batch: "_Batch", cam: _Camera):
        """Per row, the first pixel column and row and the width and height of a box covering its projection."""
        s = self.size
        radius, halflen = batch.radius, batch.halflen
        # the segment's ends in camera axes (right, up, forward)
        half_segment = (halflen[:, None] * rows.axis_cam)[:, None, :]
        ends = -rows.offset_cam[:, None, :] + _PLUS_MINUS[:, None] * half_segment
        depth = ends[..., 2]                                                  # [R, 2]
        near = depth.min(1) - radius
        if not (near > 1e-9).all():
            raise ValueError("a moving geom reaches behind the raster renderer's camera plane")
        tan = ends[..., :2] / depth[..., None]                                # [R, 2 ends, 2 axes]
        # A sphere of radius r seen at angle a off the axis (per image axis) spans f (tan(a + b) - tan a) with
        # sin b = r / distance, i.e. r f / (depth cos a) to first order: pad by that, at the nearest depth and
        # the largest angle of the two ends, plus a margin for the second-order term.
        pad = (radius * cam.focal / near)[:, None] * np.sqrt(1.0 + (tan * tan).max(1)) * 1.05 + 0.05   # [R, 2]
        centre_px = _PLUS_MINUS * cam.focal * tan + s / 2                    # (column, row) coordinates
        lo = np.minimum(np.maximum(np.floor(centre_px.min(1) - pad), 0), s)
        hi = np.minimum(np.maximum(np.ceil(centre_px.max(1) + pad), 0), s)
        return lo.astype(np.int64), (hi - lo).astype(np.int64), radius, halflen

    def _cover(self, idx: np.ndarray, rows: "_Rows", cam: _Camera, windows):
        """Pixel centres whose ray meets the exact primitive of rows ``idx``: (row, pixel row, column, ray t).

        All rows share one window size (the largest box among them), so the test is one array pass; for
        capsules only the rays that meet the infinite cylinder around the axis go on to the full test.
        """
        s = self.size
        lo, size, radius, halflen = (a.take(idx, axis=0) for a in windows)
        w, h = size.max(0)
        if w <= 0 or h <= 0:
            return (np.zeros(0, np.int64),) * 3 + (np.zeros(0),)
        cols = np.minimum(lo[:, 0], s - w)[:, None] + np.arange(w)                          # [rows, w]
        pix_rows = np.minimum(lo[:, 1], s - h)[:, None] + np.arange(h)                      # [rows, h]
        offset, axis = rows.offset_cam.take(idx, axis=0), rows.axis_cam.take(idx, axis=0)
        x, y = cam.x.take(cols)[:, None, :], cam.y.take(pix_rows)[:, :, None]
        col = lambda a: a[:, None, None]  # noqa: E731 - per-row scalars against the window
        d_off = x * col(offset[:, 0]) + y * col(offset[:, 1]) + col(offset[:, 2])  # ray . (camera - centre)
        d_d = x * x + y * y + 1.0
        o_o, r2 = np.einsum("ri,ri->r", offset, offset), radius * radius
        if not (halflen > 0).any():                                   # spheres
            disc = d_off * d_off - d_d * col(o_o - r2)
            t = (-d_off - np.sqrt(np.maximum(disc, 0.0))) / d_d
            found = np.flatnonzero((disc >= 0) & (t > 0))
            t = t.reshape(-1).take(found)
        else:
            found, t = _cover_capsules(x, y, axis, offset, d_off, d_d, o_o, r2, halflen)
        r, rest = np.divmod(found, h * w)
        i, j = np.divmod(rest, w)
        return idx.take(r), pix_rows[r, i], cols[r, j], t

    def _cross(self, facets: np.ndarray, p: np.ndarray, pair: np.ndarray):
        """Where each ray enters the mesh via ``facets`` ``[M, K]``; ``pair`` ``[M, 3, 2]`` holds each ray's direction
        and origin (``[:, :, 0]``, ``[:, :, 1]``) in its primitive's frame.

        Returns ``t`` ``[M]`` (inf where no candidate triangle is crossed from outside), the three vertex ids of
        the crossed triangle ``[3, M]`` and their barycentric weights ``[3, M]``. The candidates are laid out
        triangles first (``[2K, M]``), so that each operation runs over contiguous fragments.
        """
        m, k = facets.shape
        n_facets = len(self._mesh.facets)
        which = (p[:, None] * n_facets + facets).ravel()                                 # [M K] into the tables
        planes = self._tri_planes.take(which, axis=0).reshape(m, 6 * k, 3)           # N, U, V per triangle
        # (N, U, V) . (ray, o): a matmul (numpy's is BLAS's fused multiply-adds, which no ufunc reproduces)
        n_ray, n_o, u_ray, u_o, v_ray, v_o = np.ascontiguousarray((planes @ pair).reshape(m, 2 * k, 6).T)
        triangle = np.empty((k, 2, m), np.int64)                                      # [2K, M] ids in the mesh
        triangle[:, 0] = 2 * facets.T
        triangle[:, 1] = triangle[:, 0] + 1
        triangle = triangle.reshape(2 * k, m)
        c_n, c_u, c_v, outward = self._tri_const_t.take(triangle + (2 * n_facets) * p, axis=1)  # N.a, U.a, V.a
        front = n_ray * outward < 0                    # entering: against the outward normal
        t = (c_n - n_o) / np.where(front, n_ray, 1.0)
        u = u_o + t * u_ray - c_u
        v = v_o + t * v_ray - c_v
        slack = _BARYCENTRIC_SLACK
        valid = front & (u >= -slack) & (v >= -slack) & (u + v <= 1 + slack) & (t > 0)
        t = np.where(valid, t, np.inf)                                                     # [2K, M]
        # the nearest crossing, the first of equals (t is never NaN: invalid crossings are inf)
        nearest = (t[1] < t[0]).astype(np.int64) if k == 1 else np.argmin(t, 0)
        pick = nearest * m + np.arange(m)
        ids = self._tri_vertices_t.take(triangle.take(pick), axis=1)                       # [3, M]
        weights = np.empty((3, m))
        weights[1], weights[2] = u.take(pick), v.take(pick)
        weights[0] = 1.0 - weights[1] - weights[2]
        return t.take(pick), ids, weights

    def _texel(self, ids: np.ndarray, weights: np.ndarray, p: np.ndarray) -> np.ndarray | None:
        """Texture colour ``[3, M]`` of each fragment: that of the cube face its texture coordinate selects
        (``None`` where every texture is white, which leaves the lit colour as it is).

        MuJoCo generates cube-map coordinates from the unit shape's object coordinates (GL_OBJECT_LINEAR,
        times the geom's size with ``texuniform``); OpenGL interpolates them and picks the face of the largest
        component. (At 84 px MuJoCo's mipmapped, seam-blending lookup mixes neighbouring faces over a pixel's
        footprint; this picks the one face, the measured difference is in tests/render/test_raster.py.) Only
        the fragments of primitives whose faces differ look a face up.
        """
        if self._white:
            return None
        texel = self._faces_t.take(p, axis=1)                                      # [3, M]
        per_face = np.flatnonzero(self._per_face.take(p)) if self._per_face.any() else ()
        if len(per_face):
            p = p.take(per_face)
            corners = self._texcoords_t.take(ids.take(per_face, axis=1) + p * self._mesh.vertex_count, axis=1)
            w = weights.take(per_face, axis=1)
            obj = (w[0] * corners[:, 0] + w[1] * corners[:, 1]) + w[2] * corners[:, 2]       # [3, S], einsum's sum
            axis = np.argmax(np.abs(obj), 0)
            negative = obj[axis, np.arange(len(p))] < 0
            texel[:, per_face] = self._faces_flat_t.take(6 * p + 2 * axis + negative, axis=1)
        return texel

    def _gouraud(self, ids, weights, p, camera, to_light) -> np.ndarray:
        """Interpolated vertex colours ``[3, M]`` of triangles ``ids`` ``[3, M]`` at barycentric ``weights`` ``[3, M]``.

        OpenGL 1.x lighting per vertex, as MuJoCo sets it up; all vectors in the primitive's frame, components
        first: ``camera`` ``[3, M]`` is the eye (local viewer), ``to_light`` ``[3, M]`` the headlight's GL_POSITION
        (w = 0: the direction towards it). Each vertex colour is ``emission + rgb (ambient + diffuse max(n.l, 0))
        + specular [n.l > 0] max(n.h, 0)^exponent``, clamped to [0, 1]. Where no colour can reach 1 (checked per
        primitive at construction) the clamp is idle, and interpolating the two scalar lighting factors gives
        the same colour as interpolating the three vertex colours.
        """
        mat = self._material
        rgb, emission = self._rgb_t.take(p, axis=1), self._emission_t.take(p, axis=1)        # [3, M]
        ambient, diffuse_light, specular_light = self._ambient[:, None], self._diffuse[:, None], self._specular[:, None]
        if not self._lit:
            return emission + rgb * ambient
        normal = self._normal_t.take(ids, axis=1)                                 # [3, 3 corners, M]
        vertex = self._vertices_t.take(ids + p * self._mesh.vertex_count, axis=1)
        n_dot_l = _dot3(normal, to_light)                                          # [3 corners, M]
        view = camera[:, None, :] - vertex
        inv_len = 1.0 / np.sqrt(_dot3(view, view))
        # h = (v + l) / |v + l| with |v + l|^2 = 2 + 2 v.l for unit v and l
        n_dot_h = ((_dot3(normal, view) * inv_len + n_dot_l)
                   / np.sqrt(2.0 + 2.0 * _dot3(view, to_light) * inv_len))
        spec = np.where(n_dot_l > 0, np.maximum(n_dot_h, 0.0) ** mat.exponent.take(p), 0.0)
        diffuse = np.maximum(n_dot_l, 0.0)
        specular = mat.specular.take(p)
        if self._never_clamps_all or self._never_clamps.take(p).all():
            dif, spc = _dot3(weights, diffuse), _dot3(weights, spec)
            return emission + rgb * (ambient + diffuse_light * dif) + (specular * spc) * specular_light
        lit = np.clip(emission + rgb * (ambient + diffuse_light * diffuse[:, None, :])
                      + (specular * spec)[:, None, :] * specular_light, 0.0, 1.0)      # [3 corners, 3, M]
        # the weighted sum in einsum's order for a summed axis that is not the contiguous one
        return (weights[0] * lit[0] + weights[1] * lit[1]) + weights[2] * lit[2]


def _cover_capsules(x, y, axis, offset, d_off, d_d, o_o, r2, halflen):
    """Window pixels (flat ids into ``[rows, h, w]``) whose ray meets the capsule of their row, and the ray ``t``.

    First the infinite cylinder around the axis, over the whole window (missing it misses the capsule); then,
    for the rays that meet it only, where it is entered beyond an end the ray can only enter through that
    end's sphere. ``x`` ``[rows, 1, w]``, ``y`` ``[rows, h, 1]``; ``d_off``, ``d_d`` ``[rows, h, w]``; the rest per row.
    """
    col = lambda a: a[:, None, None]  # noqa: E731 - per-row scalars against the window
    d_axis = x * col(axis[:, 0]) + y * col(axis[:, 1]) + col(axis[:, 2])      # ray . axis
    o_axis = np.einsum("ri,ri->r", offset, axis)
    a = d_d - d_axis * d_axis
    b = d_off - col(o_axis) * d_axis
    disc = b * b - a * col(o_o - o_axis * o_axis - r2)
    meets = np.flatnonzero(disc >= 0)
    r = meets // d_d[0].size
    a, b, disc, d_axis, d_off, d_d = (v.reshape(-1).take(meets) for v in (a, b, disc, d_axis, d_off, d_d))
    o_o, o_axis, r2, hl = o_o.take(r), o_axis.take(r), r2.take(r), halflen.take(r)
    # a ray along the axis (a -> 0) enters "at infinity", which selects the end facing the camera
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        t = (-b - np.sqrt(np.maximum(disc, 0.0))) / np.maximum(a, 1e-300)
        along = o_axis + t * d_axis
    end = np.minimum(np.maximum(along, -hl), hl)                    # the end sphere's centre where beyond
    b_end = d_off - end * d_axis
    disc_end = b_end * b_end - d_d * (o_o - 2 * end * o_axis + end * end - r2)
    t_end = (-b_end - np.sqrt(np.maximum(disc_end, 0.0))) / d_d
    on_side = np.abs(along) <= hl
    t = np.where(on_side, t, t_end)
    hit = np.flatnonzero((on_side | (disc_end >= 0)) & (t > 0))
    return meets.take(hit), t.take(hit)


def _dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot products over the leading (component) axis, summed as numpy's einsum sums 3 products over a contiguous
    axis, ``(p0 + p2) + p1``: the per-row formulation of this renderer used einsum, and the image stays bit for bit."""
    return (a[0] * b[0] + a[2] * b[2]) + a[1] * b[1]


@dataclasses.dataclass(frozen=True)
class VisibleSurface:
    """What a raster frame shows of the moving geoms, one entry per drawn fragment (``visible_surface``).

    Where a flat id repeats (a depth tie), the last entry is the one in the image, as in :meth:`render_batch`.
    """

    flat: np.ndarray   # [M] instance * size * size + row * size + column
    geom: np.ndarray   # [M] which moving geom (index into Raster2dRenderer.moving_geoms)
    local: np.ndarray  # [3, M] the surface point the pixel centre's ray meets, in that geom's frame


@dataclasses.dataclass(frozen=True)
class _Visible:
    """The fragments of moving primitives that win the depth test, components first (``[3, M]``)."""

    flat: np.ndarray      # [M] instance * size * size + pixel
    prim: np.ndarray      # [M] primitive (index into the moving geoms)
    ids: np.ndarray       # [3, M] vertex ids of the crossed triangle
    weights: np.ndarray   # [3, M] their barycentric weights
    origin: np.ndarray    # [3, M] the camera in the primitive's frame
    ray: np.ndarray       # [3, M] the pixel centre's ray in the primitive's frame (forward component 1)
    t: np.ndarray         # [M] ray parameter where it crosses the mesh: the z-depth
    forward: np.ndarray   # [3, M] the camera's viewing axis in the primitive's frame


@dataclasses.dataclass(frozen=True)
class _Rows:
    """Per (instance, primitive) row: the camera in the primitive's frame and vice versa."""

    origin: np.ndarray      # [R, 3] camera position in the primitive's frame
    frame: np.ndarray       # [R, 3, 3] columns: camera right, up, forward in the primitive's frame
    axis_cam: np.ndarray    # [R, 3] the primitive's z axis in camera axes (right, up, forward)
    offset_cam: np.ndarray  # [R, 3] camera - centre in camera axes


@dataclasses.dataclass(frozen=True)
class _Batch:
    """What every batch of one size shares: per row (instance-major), its primitive and instance and their sizes."""

    prim: np.ndarray          # [R]
    instance: np.ndarray      # [R]
    radius: np.ndarray        # [R]
    halflen: np.ndarray       # [R] 0 for a sphere
    safe_halflen: np.ndarray  # [R] halflen, 1 for a sphere
    groups: list              # row ids of each group ray-tested together (capsules, spheres)
    depth: np.ndarray         # [B * S * S] depth buffer, filled in only where a fragment lands


@dataclasses.dataclass(frozen=True)
class _Statics:
    """A camera's static scenes: key -> position, and their images and metric depths stacked in that order."""

    index: dict
    rgb: np.ndarray                 # [K, S, S, 3] uint8
    rgb_channels_first: np.ndarray  # [K, 3, S, S] uint8
    depth: np.ndarray               # [K * S * S] float64


# ------------------------------------------------------------------ geometry helpers
_QUAD_SPLIT = np.array([[0, 1, 3], [1, 2, 3]])
"""How OpenGL (Mesa, last-vertex provoking convention) splits quad (a0, a1, a2, a3) into triangles."""
_TRIANGLES = np.arange(2)
"""A facet's two triangles (``_QUAD_SPLIT``'s rows)."""
_PLUS_MINUS = np.array([1.0, -1.0])
_CHANNELS = np.arange(3)


def _triangle_planes(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per triangle ``(a, b, c)`` of ``tri`` ``[..., 3, 3]``: what a ray test needs, precomputed.

    Returns ``planes`` ``[..., 3, 3]``: the normal ``N = (b - a) x (c - a)`` and the dual vectors ``U``, ``V`` of the
    edges (``U . (b - a) = V . (c - a) = 1``, ``U . (c - a) = V . (b - a) = U . N = V . N = 0``), and ``const``
    ``[..., 4]``: ``N . a``, ``U . a``, ``V . a`` and the sign of ``N`` against the outward direction (0 for a
    degenerate triangle, which no ray can enter). A ray ``o + t d`` meets the plane at ``t = (N.a - N.o) / N.d``,
    where the barycentric weights of ``b`` and ``c`` are ``U.(o + t d) - U.a`` and ``V.(o + t d) - V.a``.
    """
    a, e1, e2 = tri[..., 0, :], tri[..., 1, :] - tri[..., 0, :], tri[..., 2, :] - tri[..., 0, :]
    normal = np.cross(e1, e2)
    area2 = _dot(normal, normal)
    degenerate = area2 < 1e-30
    safe = np.where(degenerate, 1.0, area2)[..., None]
    u = np.cross(e2, normal) / safe
    v = np.cross(normal, e1) / safe
    # the mesh is convex around its frame's origin, so a vertex points outwards
    outward = np.where(degenerate, 0.0, np.sign(_dot(normal, a)))
    const = np.stack([_dot(normal, a), _dot(u, a), _dot(v, a), outward], -1)
    return np.stack([normal, u, v], -2), const


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _to_unorm8(rgb: np.ndarray) -> np.ndarray:
    """Float colour in [0, 1] to the 8-bit framebuffer value (round to nearest, as Mesa converts)."""
    value = np.rint(rgb * 255.0)
    return np.clip(value, 0, 255, out=value).astype(np.uint8)


def _materials(model: mujoco.MjModel, moving: np.ndarray) -> tuple[np.ndarray, "_Materials"]:
    """Those of the ``moving`` geoms that MuJoCo's scene draws (``mjv_updateScene``), and their colours.

    Raises ``ValueError`` for what the raster cannot draw as MuJoCo does: lights, transparent geoms, moving
    geoms other than spheres and capsules, textures that are not uniform per cube face.
    """
    if model.nlight:
        raise ValueError(f"the raster renderer lights scenes by the headlight only; this model has {model.nlight} "
                         "lights (use renderer='mujoco')")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    scene = mujoco.MjvScene(model, maxgeom=max(model.ngeom + 10, 100))
    mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, mujoco.MjvCamera(),
                           mujoco.mjtCatBit.mjCAT_ALL, scene)
    by_geom = {scene.geoms[k].objid: scene.geoms[k] for k in range(scene.ngeom)
               if scene.geoms[k].objtype == mujoco.mjtObj.mjOBJ_GEOM}
    geoms = np.array([g for g in moving if g in by_geom], dtype=np.int64)
    see_through = [model.geom(g).name or f"geom {g}" for g, geom in by_geom.items()
                   if g not in set(geoms) and geom.rgba[3] < 0.995]
    if see_through:  # the moving geoms would be drawn over them instead of blended behind them
        raise ValueError(f"the raster renderer needs opaque static geoms; {see_through} are transparent "
                         "(use renderer='mujoco')")
    rgb, emission, specular, exponent, faces, uniform = [], [], [], [], [], []
    for g in geoms:
        name = model.geom(g).name or f"geom {g}"
        if int(model.geom_type[g]) not in _SUPPORTED_TYPES:
            raise ValueError(f"the raster renderer draws moving spheres and capsules only; {name!r} is "
                             f"{mujoco.mjtGeom(model.geom_type[g]).name} (use renderer='mujoco')")
        geom = by_geom[g]
        if geom.rgba[3] < 0.995:  # MuJoCo's threshold for its transparent pass
            raise ValueError(f"the raster renderer draws opaque geoms only; {name!r} has alpha {geom.rgba[3]:.3f}")
        rgb.append(np.asarray(geom.rgba[:3], float))
        emission.append(geom.emission * rgb[-1])
        specular.append(float(geom.specular))
        exponent.append(128.0 * float(geom.shininess))
        faces.append(_texture_faces(model, geom.texid, name))
        uniform.append(bool(geom.texuniform))
    return geoms, _Materials(np.array(rgb).reshape(-1, 3), np.array(emission).reshape(-1, 3),
                             np.array(specular), np.array(exponent), np.array(faces).reshape(-1, 6, 3),
                             np.array(uniform, bool))


def _texture_faces(model: mujoco.MjModel, texid: int, name: str) -> np.ndarray:
    """Colour in [0, 1] of each cube-map face ``[6, 3]`` (+x, -x, +y, -y, +z, -z, MuJoCo's upload order).

    Without a texture all faces are white (GL_MODULATE leaves the lit colour as it is). Each face must be
    uniform: then inside a face the texture colour is the face's whatever the filtering (MuJoCo samples
    linearly between mipmaps); only near a seam can MuJoCo's lookup blend two faces (see ``_texel``).
    """
    if texid < 0:
        return np.ones((6, 3))
    adr, channels = model.tex_adr[texid], model.tex_nchannel[texid]
    width, height = model.tex_width[texid], model.tex_height[texid]
    texels = model.tex_data[adr:adr + width * height * channels].reshape(-1, channels)
    if channels != 3:
        raise ValueError(f"the raster renderer supports RGB textures only; {name!r}'s has {channels} channels")
    cube = model.tex_type[texid] == mujoco.mjtTexture.mjTEXTURE_CUBE
    # a cube map's faces follow each other (or one square image serves all six)
    faces = texels.reshape(6, -1, 3) if cube and height == 6 * width else texels[None]
    if not all((face == face[0]).all() for face in faces):
        raise ValueError(f"the raster renderer supports textures of uniform colour (per cube face) only; "
                         f"{name!r}'s texture varies (use renderer='mujoco')")
    colours = np.array([face[0] for face in faces], float) / 255.0
    return np.broadcast_to(colours, (6, 3)).copy()


@dataclasses.dataclass(frozen=True)
class _Materials:
    """Per moving primitive: what MuJoCo lights it with and its texture's colour per cube face."""

    rgb: np.ndarray          # [P, 3] ambient and diffuse colour (colour material)
    emission: np.ndarray     # [P, 3] emission x rgb
    specular: np.ndarray     # [P]
    exponent: np.ndarray     # [P] 128 x shininess
    faces: np.ndarray        # [P, 6, 3] texture colour per cube face (+x, -x, +y, -y, +z, -z)
    texuniform: np.ndarray   # [P] texture coordinates scaled by the geom's size
