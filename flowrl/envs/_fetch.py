"""FetchEnv: what the 3D tasks share (the mocap-welded Fetch arm of gymnasium-robotics, two camera views)."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path
from typing import ClassVar

import mujoco
import numpy as np
import torch
from torchrl.data import Unbounded

from flowrl import keys
from flowrl.envs._base import HIGH_RES_SIZE, FlowMujocoEnv
from flowrl.render import MujocoRenderer

FETCH_PACKAGE = "gymnasium_robotics"
"""The installed package whose Fetch model (robot.xml, shared.xml, STL meshes) the 3D scenes load."""

UNLIMITED_UNDER_MUJOCO_150 = ("torso_lift_joint", "head_pan_joint", "head_tilt_joint", "shoulder_pan_joint",
                              "shoulder_lift_joint", "elbow_flex_joint", "wrist_flex_joint")
"""Joints that gymnasium-robotics marks ``limited="true"`` but the authors' robot_*.xml leave without ``limited``:
MuJoCo 1.50 defaulted ``limited`` to false, so the authors' arm ignored these ranges."""


@dataclasses.dataclass(frozen=True)
class CameraMount:
    """A camera the authors added to ``robot0:base_link`` (in a body of its own, at the body's origin)."""

    body: str
    name: str
    pos: tuple[float, float, float]
    quat: tuple[float, ...] | None = None
    euler: tuple[float, float, float] | None = None
    fovy: float = 45.0


def fetch_assets_dir() -> Path:
    """Returns ``gymnasium_robotics/envs/assets`` of the installed package, without importing it.

    Importing gymnasium_robotics registers its gym ids and prints a notice; locating it needs neither.
    """
    found = importlib.util.find_spec(FETCH_PACKAGE)
    if found is None or not found.submodule_search_locations:
        raise ModuleNotFoundError("the 3D tasks load the Fetch robot from gymnasium-robotics; "
                                  "install it with `pip install gymnasium-robotics`")
    assets = Path(next(iter(found.submodule_search_locations))) / "envs" / "assets"
    if not (assets / "fetch" / "robot.xml").is_file():
        raise FileNotFoundError(f"no fetch/robot.xml under {assets}; reinstall gymnasium-robotics")
    return assets


def split_views(pixels: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Returns the (top, side) RGB views ``[*B, 3, H, W]`` of 3D ``pixels`` ``[*B, 6, H, W]``."""
    if pixels.shape[-3] != 6:
        raise ValueError(f"expected 6 channels [top RGB, side RGB] on dim -3, got shape {tuple(pixels.shape)}")
    return pixels[..., 0:3, :, :], pixels[..., 3:6, :, :]


class FetchEnv(FlowMujocoEnv):
    """The gym Fetch robot with no actuators, its gripper welded to a mocap body (paper §4.2).

    The scene is the task's MJCF (floor, light, ball) around gymnasium-robotics' ``fetch/robot.xml`` and
    ``fetch/shared.xml``, edited as the authors' robot_catcher.xml / robot_keep_up.xml edit them: the mocap's
    visual geoms removed, ``external_camera_0`` replaced by ``fixed``, cameras ``top`` and ``top_w`` added
    (ids 3, 4, 5), the grip site moved (KeepUp) and a pad added (KeepUp, :meth:`_edit_robot`).

    The agent moves the mocap target, never a joint: each step re-seats the mocap on the gripper's current
    pose and adds the task's increment (the orientation "delta" is added to the quaternion's components,
    MuJoCo normalises it; docs/fidelity.md ENV11). One step runs ``FRAME_SKIP`` Euler substeps of 2 ms, then locks the
    fingers (qpos := 0, qvel left alone, ENV14) and calls ``mj_forward``. Every episode starts from the
    state the authors' ``_env_setup`` leaves: base placed, welds reset, mocap at the grip site plus
    ``MOCAP_OFFSET``, ``SETUP_STEPS`` env steps of settling (run once, at construction).

    Observations: ``pixels`` = [top RGB, side RGB] (``CAMERAS = ("top", "fixed")``; :func:`split_views`
    separates them); ``state`` = grip-site position (3), its velocity x dt (3), the finger joint velocities
    x dt (2); ``object_position``/``object_velocity`` = the ball's world position and velocity from its
    slide joints (also right after a respawn whose frame is stale).

    Args:
        no_movement: apply no action (the mocap stays at its setup pose), for flow datasets.
        arm_joint_limits: enforce the Fetch joint ranges that MuJoCo 1.50 ignored (see
            ``UNLIMITED_UNDER_MUJOCO_150``); False (the authors' behaviour) leaves them free.
        **base_kwargs: see :class:`FlowMujocoEnv`.
    """

    CAMERAS: ClassVar[tuple[str, ...]] = ("top", "fixed")
    STATE_DIM: ClassVar[int] = 8
    CAMERA_MOUNTS: ClassVar[tuple[CameraMount, ...]]
    GRIP_SITE_POS: ClassVar[tuple[float, float, float]] = (0.02, 0.0, 0.0)
    BASE_QPOS: ClassVar[dict[str, float]] = {"robot0:slide0": 0.4049, "robot0:slide1": 0.48, "robot0:slide2": 0.0}
    MOCAP_OFFSET: ClassVar[tuple[float, float, float]]
    """Setup mocap target minus the initial grip site (the authors' offset with gripper_extra_height 0.3)."""
    SETUP_STEPS: ClassVar[int] = 10
    FINGER_JOINTS: ClassVar[tuple[str, str]] = ("robot0:r_gripper_finger_joint", "robot0:l_gripper_finger_joint")
    FLOW_DATASET_KWARGS: ClassVar[dict] = {"no_movement": True}
    """How TinyFlowNet's data is rendered: the arm holds still and only the ball moves (the authors' checkpoint
    directory names say no_movement)."""

    def __init__(self, no_movement: bool = False, arm_joint_limits: bool = False, **base_kwargs):
        self.no_movement, self.arm_joint_limits = bool(no_movement), bool(arm_joint_limits)
        super().__init__(**base_kwargs)
        m = self.model
        self._grip = m.site("robot0:grip").id
        self._ball_site = m.site("tar").id
        self._gripper_body = m.body("robot0:gripper_link").id
        self._ball_qpos = np.array([m.joint(j).qposadr[0] for j in ("tar:x", "tar:y", "tar:z")])
        self._ball_qvel = np.array([m.joint(j).dofadr[0] for j in ("tar:x", "tar:y", "tar:z")])
        self._ball_origin = m.body("tar").pos.copy()
        self._finger_qpos = np.array([m.joint(j).qposadr[0] for j in self.FINGER_JOINTS])
        self._finger_qvel = np.array([m.joint(j).dofadr[0] for j in self.FINGER_JOINTS])
        self._jacp = np.zeros((3, m.nv))
        self._view_renderers: dict[int, MujocoRenderer] = {}
        self._setup_state = self._run_setup()

    # ------------------------------------------------------------------ scene
    def _load_model(self) -> mujoco.MjModel:
        return self._compose_scene().compile()

    def _compose_scene(self) -> mujoco.MjSpec:
        """Returns the task's MJCF with the package's Fetch files included and the authors' edits applied."""
        assets = fetch_assets_dir()
        includes = {name: (assets / "fetch" / name).read_bytes() for name in ("robot.xml", "shared.xml")}
        xml = self._xml_path().read_text()
        spec = mujoco.MjSpec.from_string(xml, include=includes)
        spec.meshdir = str(assets / "stls" / "fetch")
        spec.texturedir = str(assets / "textures")
        for geom in list(spec.body("robot0:mocap").geoms):
            spec.delete(geom)
        if not self.arm_joint_limits:
            for name in UNLIMITED_UNDER_MUJOCO_150:
                spec.joint(f"robot0:{name}").limited = mujoco.mjtLimited.mjLIMITED_FALSE
        spec.delete(spec.camera("external_camera_0"))
        base = spec.body("robot0:base_link")
        for mount in self.CAMERA_MOUNTS:
            body = spec.body(mount.body) or base.add_body(name=mount.body)
            orientation = {"quat": mount.quat} if mount.quat is not None else {"euler": mount.euler}
            body.add_camera(name=mount.name, pos=mount.pos, fovy=mount.fovy, **orientation)
        spec.site("robot0:grip").pos = self.GRIP_SITE_POS
        self._edit_robot(spec)
        return spec

    def _edit_robot(self, spec: mujoco.MjSpec) -> None:
        """Hook: further task edits of the robot (the KeepUp pad); none by default."""

    def _run_setup(self) -> mujoco.MjData:
        """The authors' ``_env_setup``; returns the settled state every episode starts from."""
        m = self.model
        data = mujoco.MjData(m)
        for name, value in self.BASE_QPOS.items():
            data.qpos[m.joint(name).qposadr[0]] = value
        # Reset the mocap weld to zero relative pose; since MuJoCo 2 the pose follows the 3-D anchor.
        for k in np.flatnonzero(m.eq_type == mujoco.mjtEq.mjEQ_WELD):
            m.eq_data[k, 3:10] = (0, 0, 0, 1, 0, 0, 0)
        mujoco.mj_forward(m, data)
        data.mocap_pos[0] = data.site_xpos[self._grip] + np.asarray(self.MOCAP_OFFSET)
        data.mocap_quat[0] = (1, 0, 0, 0)
        # Plain sim steps: the finger lock is part of the env step, not of the setup.
        mujoco.mj_step(m, data, nstep=self.SETUP_STEPS * self.FRAME_SKIP)
        mujoco.mj_forward(m, data)
        return data

    @property
    def setup_state(self) -> mujoco.MjData:
        """The settled state every episode starts from (read it, do not modify it)."""
        return self._setup_state

    # ------------------------------------------------------------------ shared mechanics
    def _restore_setup(self, i: int) -> None:
        """Puts instance ``i`` back to the settled setup state (qpos, qvel, mocap, time, warm start)."""
        mujoco.mj_copyData(self.physics[i], self.model, self._setup_state)

    def _simulate(self, data: mujoco.MjData) -> None:
        """One env step: FRAME_SKIP mj_steps, then the locked fingers' qpos := 0 and mj_forward."""
        mujoco.mj_step(self.model, data, nstep=self.FRAME_SKIP)
        data.qpos[self._finger_qpos] = 0.0
        mujoco.mj_forward(self.model, data)

    def _move_mocap(self, i: int, pos_delta, quat_delta) -> None:
        """The authors' ``mocap_set_action``: mocap := gripper pose, then pos += delta, quat += delta."""
        data = self.physics[i]
        data.mocap_pos[0] = data.xpos[self._gripper_body] + pos_delta
        data.mocap_quat[0] = data.xquat[self._gripper_body] + quat_delta

    # ------------------------------------------------------------------ named quantities
    def grip_position(self, i: int) -> np.ndarray:
        """Returns the grip site's world position as of the last ``mj_forward``."""
        return self.physics[i].site_xpos[self._grip].copy()

    def ball_site_position(self, i: int) -> np.ndarray:
        """Returns the ball site's world position as of the last ``mj_forward`` (stale right after a respawn)."""
        return self.physics[i].site_xpos[self._ball_site].copy()

    def ball_position(self, i: int) -> np.ndarray:
        """Returns the ball's world position from its slide joints: body origin + (q_x, q_y, q_z)."""
        return self._ball_origin + self.physics[i].qpos[self._ball_qpos]

    def ball_velocity(self, i: int) -> np.ndarray:
        """Returns the ball's world velocity in m/s (its slides run along the world axes)."""
        return self.physics[i].qvel[self._ball_qvel].copy()

    def _robot_state(self, i: int) -> np.ndarray:
        """[grip pos (3), grip velocity * dt (3), r/l finger qvel * dt (2)]."""
        data = self.physics[i]
        mujoco.mj_jacSite(self.model, data, self._jacp, None, self._grip)
        grip_velocity = self._jacp @ data.qvel
        return np.concatenate([data.site_xpos[self._grip], grip_velocity * self.dt,
                               data.qvel[self._finger_qvel] * self.dt])

    def _extra_specs(self) -> dict:
        shape = (self.num_envs, 3)
        return {keys.OBJECT_POSITION: Unbounded(shape=shape, device=self.device),
                keys.OBJECT_VELOCITY: Unbounded(shape=shape, device=self.device)}

    def _extra_observations(self) -> dict[str, torch.Tensor]:
        position = np.stack([self.ball_position(i) for i in range(self.num_envs)])
        velocity = np.stack([self.ball_velocity(i) for i in range(self.num_envs)])
        return {keys.OBJECT_POSITION: torch.as_tensor(position, dtype=torch.float32),
                keys.OBJECT_VELOCITY: torch.as_tensor(velocity, dtype=torch.float32)}

    # ------------------------------------------------------------------ visualisation
    def render_view(self, i: int, camera: str, size: int = HIGH_RES_SIZE) -> np.ndarray:
        """Returns instance ``i`` seen by ``camera`` ("top", "fixed" or "top_w") as uint8 ``[size, size, 3]``."""
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            raise ValueError(f"unknown camera {camera!r}; expected one of 'top', 'fixed', 'top_w'")
        renderer = self._view_renderers.get(size)
        if renderer is None:
            renderer = self._view_renderers[size] = MujocoRenderer(self.model, size, self._renderer.quality)
        out = np.empty((size, size, 3), dtype=np.uint8)
        renderer.render(self.physics[i], camera, out)
        return out

    def close(self, *, raise_if_closed: bool = True) -> None:
        for renderer in self._view_renderers.values():
            renderer.close()
        self._view_renderers.clear()
        super().close(raise_if_closed=raise_if_closed)
