"""FlowMujocoEnv: the batched TorchRL base every flowrl task builds on."""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Hashable
from pathlib import Path
from typing import ClassVar

import mujoco
import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from flowrl import keys
from flowrl.errors import FlowrlUserError
from flowrl.render import RENDERER_CLASSES, MujocoRenderer, Renderer
from flowrl.render.quality import render_quality as quality_preset  # the name `render_quality` is the kwarg's

RENDERERS = ("auto", *RENDERER_CLASSES)
"""Values of the ``renderer`` kwarg: ``"auto"`` or a renderer's name (``"mujoco"``, ``"raster"``)."""
REQUIRED_CONSTANTS = ("STATE_DIM", "ACTION_DIM")
"""Class constants a task must set (``XML`` too, unless it overrides ``_load_model``)."""
HIGH_RES_SIZE = 512
"""Side of the high-resolution renders (the authors' ``add_high_res_output``)."""
UNSTABLE_WARNINGS = slice(int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADCTRL) + 1)
"""MuJoCo's instability warnings (bad qpos, qvel, qacc, ctrl: consecutive in ``mjtWarning``): it has reset the
instance's state (or zeroed its controls) mid-episode. Their counters start at 0 on every reset, so any count after
a step means that step (or an ignored earlier error)."""


class NonFiniteActionError(FlowrlUserError, ValueError):
    """An action with a NaN or infinite component reached the env; nothing was simulated."""


class NonFiniteRewardError(FlowrlUserError, ValueError):
    """A finite action so large that its reward is not a finite float32 (e.g. a squared control penalty)."""


class PhysicsInstabilityError(RuntimeError):
    """MuJoCo reported an instability (and reset the instance's physics) during a step."""


@dataclasses.dataclass
class StepOutcome:
    """What one physics instance reports after one env step."""

    reward: float
    score: float = 0.0
    terminated: bool = False


class FlowMujocoEnv(EnvBase):
    """N MuJoCo physics instances of one task, stepped in one process and drawn by one renderer.

    The env has the native batch dimension ``batch_size=[num_envs]`` and resets any subset of its
    instances through TorchRL's ``"_reset"`` mask. Instance ``i`` draws all its randomness from its
    own generator seeded with ``seed + i`` (as the authors seeded worker ``i``), so a trajectory does
    not depend on how many envs share the batch.

    A task is a subclass with its class constants (``XML``, ``STATE_DIM``, ``ACTION_DIM``; the others below have
    defaults), its MJCF file and the required hooks; instance ``i``'s physics is ``self.physics[i]`` and its
    generator ``self.rngs[i]``. Construction raises ``TypeError`` naming whatever required part is missing.

    Required hooks:

    * ``_initialize_episode(i)``: at each reset of instance ``i``, after ``mj_resetData``: samples its initial
      state (and calls ``mj_forward`` if the first frame should show it).
    * ``_advance(i, action) -> StepOutcome``: once per env step and instance, before the frame is drawn: the task
      logic around the physics step (``mj_step``), and the reward, score and termination it leads to.
    * ``_robot_state(i) -> np.ndarray``: after every reset and step (through ``_observations``): instance ``i``'s
      ``state`` observation, ``STATE_DIM`` values. Not needed where the task overrides ``_observations``.

    Optional hooks, with their defaults:

    * ``_load_model() -> MjModel``: once, at construction: compiles the model (the file ``XML``).
    * ``_extra_specs() -> dict``: once, at construction: specs (with the batch dim) of task-specific observation
      keys (none).
    * ``_extra_observations() -> dict``: after every reset and step: the values of those keys (none).
    * ``_observations() -> dict``: after every reset and step: ``state`` and the extra keys of every instance
      (``_robot_state`` per instance and ``_extra_observations``; override to read the instances once for both).
    * ``_background_key(i) -> Hashable``: before every frame of instance ``i`` is drawn: which look of a scene
      that varies between instances it shows (0: the scene has one look).
    * ``_paint_background(model, key)``: when a renderer is about to draw background ``key`` and shows
      another: edits ``model``'s textures so that it shows ``key`` (no-op). The renderer decides when and on
      which copy of the model (:mod:`flowrl.render.base`, "Scene variants").

    Args:
        num_envs: physics instances in the batch.
        seed: base seed; ``None`` draws one from the OS (``self.seed`` records it).
        device: where the output tensors live.
        frame_gap: how many steps back the "previous" frame is (the authors' ``pre_state_dt - 1``);
            motion transforms and ``prev_pixels`` read it. ``None``: the task's ``DEFAULT_FRAME_GAP``.
        prev_pixels: also emit ``pixels_prev``, the frame ``frame_gap`` steps back, clamped to the
            first frame of the episode (the authors' ``last_image``).
        render_size: side of the agent's square images (84 in the paper).
        render_quality: ``"fast"`` (no shadows/reflections/MSAA) or ``"paper"`` (MuJoCo defaults).
        high_res: also emit ``pixels_high_res``, the same cameras at 512x512.
        gt_flow: also emit ``flow_gt``, the exact backward flow from the current frame to the frame
            ``frame_gap`` steps back, computed from the simulator. Two paths compute the same field
            (``env.gt_flow_source`` records which): ``"raster"`` for the tasks with ``RASTER = True`` unless
            ``renderer="mujoco"`` (:class:`~flowrl.render.raster_flow.RasterFlow`: from the raster renderer's own
            ray tests, which know the geom and surface point of every moving pixel; whatever the render quality),
            else ``"mujoco"`` (:class:`~flowrl.render.segmentation_flow.GroundTruthFlow`: from MuJoCo segmentation and
            depth, one more OpenGL pass per instance and camera). Over random states the two agree within
            0.005-0.014 px EPE on the moving pixels, 0.06-0.07% of which (silhouette pixels the two rasterisers
            cover differently) disagree (tests/render/test_raster_flow.py). Each renderer provides its own
            (``exact_backward_flow``); the 2D tasks' ``render_quality="paper"`` keeps a raster renderer for it.
        renderer: who draws ``pixels``. ``"mujoco"``: MuJoCo's OpenGL renderer. ``"raster"``:
            :class:`~flowrl.render.raster.Raster2dRenderer`, which draws MuJoCo's ``"fast"`` image of the 2D
            tasks without OpenGL per frame: MuJoCo renders the static scene once, then numpy draws the moving
            spheres and capsules per frame as MuJoCo's meshes and per-vertex lighting would, all instances in
            one call (about a tenth of MuJoCo's time per frame on Mesa llvmpipe in a batch of 8, bench/README.md
            measures both). Only for tasks with ``RASTER = True`` and ``render_quality="fast"`` (``ValueError``
            otherwise). ``"auto"`` (default): ``"raster"`` where allowed, else ``"mujoco"``; chosen because
            over random states (tests/render/test_raster.py) 99.9% of the moving objects' pixels equal MuJoCo's
            in Chaser2d and Catcher2d (the rest are edge pixels that the two rasterisers' sub-pixel rules
            decide differently) and 98% in the multi-texture task (MuJoCo's mipmapped cube-map lookup blends
            the ball's texture faces near a seam; up to ~30 grey levels on a pixel or two), while the static
            scene is MuJoCo's own pixels. High-resolution renders always use MuJoCo, through a renderer made on
            first use; ``renderer`` also picks the ``gt_flow`` path (above). ``env.renderer`` records the choice.
    """

    XML: ClassVar[str]
    """The task's MJCF file: a path relative to the directory of the task's module (or an absolute one)."""
    CAMERAS: ClassVar[tuple[str, ...]] = ("fixed",)
    """Cameras concatenated on the channel axis, in this order."""
    MAX_STEPS: ClassVar[int] = 250
    """Steps after which an episode is truncated (the authors' TimeLimit)."""
    FRAME_SKIP: ClassVar[int] = 1
    """mj_steps per env step."""
    DEFAULT_FRAME_GAP: ClassVar[int] = 1
    """``frame_gap`` when none is given: the lag the authors' code used for this task."""
    STATE_DIM: ClassVar[int]
    ACTION_DIM: ClassVar[int]
    RASTER: ClassVar[bool] = False
    """Whether ``renderer="raster"`` can draw this task (a world-fixed camera, moving spheres and capsules)."""

    def __init__(
        self,
        num_envs: int = 1,
        seed: int | None = None,
        device: str | torch.device = "cpu",
        frame_gap: int | None = None,
        prev_pixels: bool = False,
        render_size: int = 84,
        render_quality: str = "fast",
        high_res: bool = False,
        gt_flow: bool = False,
        renderer: str = "auto",
    ):
        _check_task(self)
        frame_gap = self.DEFAULT_FRAME_GAP if frame_gap is None else frame_gap
        _check_positive_int("num_envs", num_envs)
        _check_positive_int("frame_gap", frame_gap)
        _check_positive_int("render_size", render_size)
        quality = quality_preset(render_quality)
        drawer = self._renderer_name(renderer, render_quality)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.num_envs, self.frame_gap, self.render_size = num_envs, frame_gap, render_size
        self.model = self._load_model()
        self.physics = [mujoco.MjData(self.model) for _ in range(num_envs)]
        # Live views of each instance's warning counters (numpy views of MjData: reading one is ~10x cheaper than
        # going through data.warning every step)
        self._warning_counts = [data.warning.number for data in self.physics]
        self._renderer: Renderer = RENDERER_CLASSES[drawer](self.model, render_size, quality, self._paint_background)
        self.renderer = drawer
        self._high_res_renderer = self._make_high_res_renderer(quality) if high_res else None
        self._steps = np.zeros(num_envs, dtype=np.int64)
        # The current frames as `pixels` lays them out (cameras' RGB channels first, in CAMERAS order): the
        # renderer draws into them directly, so an output is one copy of them and not a transposition.
        self._frames = np.zeros((num_envs, 3 * len(self.CAMERAS), render_size, render_size), dtype=np.uint8)
        self._emit_high_res = bool(high_res)
        # history[:, 0] is the frame frame_gap steps back, history[:, -1] the current one.
        self._history = np.zeros((num_envs, frame_gap + 1, *self._frames.shape[1:]), np.uint8) if prev_pixels else None
        self._make_specs(high_res, prev_pixels)
        self._flow, self._flow_renderer = None, None
        self.gt_flow_source = None
        """Whose exact flow ``flow_gt`` is: ``"raster"`` (analytic), ``"mujoco"`` or None (no gt_flow)."""
        if gt_flow:
            flow_renderer = self._renderer
            self.gt_flow_source = "raster" if self.RASTER and renderer != "mujoco" else "mujoco"
            if flow_renderer.name != self.gt_flow_source:
                # render_quality="paper" on a 2D task: MuJoCo draws the RGB, a raster renderer the geometry
                # (its fragments do not depend on the quality of the RGB image)
                flow_renderer = self._flow_renderer = RENDERER_CLASSES[self.gt_flow_source](
                    self.model, render_size, quality_preset("fast"))
            self._flow = flow_renderer.exact_backward_flow(self.CAMERAS, frame_gap, num_envs)
            self.observation_spec[keys.FLOW_GT] = Unbounded(shape=self._flow.flow.shape, device=self.device)
        self._set_seed(seed)

    @classmethod
    def _renderer_name(cls, renderer: str, render_quality: str) -> str:
        """Who draws ``pixels`` (a key of ``flowrl.render.RENDERER_CLASSES``); a one-line error where it cannot."""
        if renderer not in RENDERERS:
            raise ValueError(f"unknown renderer {renderer!r}; expected one of {list(RENDERERS)}")
        if renderer == "raster" and not cls.RASTER:
            from flowrl.envs import TASKS  # the registry imports every task module, hence this one

            supported = sorted(name for name, task in TASKS.items() if task.RASTER)
            raise ValueError(f"renderer='raster' supports only the tasks {supported}; use renderer='mujoco'")
        if renderer == "raster" and render_quality != "fast":
            raise ValueError(f"renderer='raster' draws render_quality='fast' only, got {render_quality!r}; "
                             "use renderer='mujoco'")
        if renderer == "auto":
            return "raster" if cls.RASTER and render_quality == "fast" else "mujoco"
        return renderer

    @property
    def dt(self) -> float:
        """Seconds of simulated time per env step."""
        return float(self.model.opt.timestep) * self.FRAME_SKIP

    def _load_model(self) -> mujoco.MjModel:
        """Optional hook (see the class docstring): by default compiles the MJCF file ``XML``."""
        return mujoco.MjModel.from_xml_path(str(self._xml_path()))

    @classmethod
    def _xml_path(cls) -> Path:
        """Where ``XML`` is: relative to the directory of the task's module."""
        return Path(inspect.getfile(cls)).parent / cls.XML

    # ------------------------------------------------------------------ specs
    def _make_specs(self, high_res: bool, prev_pixels: bool) -> None:
        n, c, s = self.num_envs, 3 * len(self.CAMERAS), self.render_size
        image = Bounded(0, 255, shape=(n, c, s, s), dtype=torch.uint8, device=self.device)
        obs = {keys.PIXELS: image, keys.STATE: Unbounded(shape=(n, self.STATE_DIM), device=self.device),
               keys.SCORE: Unbounded(shape=(n, 1), device=self.device)}
        if prev_pixels:
            obs[keys.PIXELS_PREV] = image.clone()
        obs.update(self._extra_specs())
        if high_res:
            obs[keys.PIXELS_HIGH_RES] = Bounded(0, 255, shape=(n, c, HIGH_RES_SIZE, HIGH_RES_SIZE),
                                                dtype=torch.uint8, device=self.device)
        self.observation_spec = Composite(obs, shape=(n,), device=self.device)
        self.action_spec = Bounded(-1.0, 1.0, shape=(n, self.ACTION_DIM), device=self.device)
        self.reward_spec = Unbounded(shape=(n, 1), device=self.device)
        flag = Categorical(2, shape=(n, 1), dtype=torch.bool, device=self.device)
        self.full_done_spec = Composite(
            {keys.DONE: flag, keys.TERMINATED: flag.clone(), keys.TRUNCATED: flag.clone()},
            shape=(n,), device=self.device)

    # ------------------------------------------------------------------ TorchRL hooks
    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            seed = int(np.random.SeedSequence().entropy % 2**31)
        self.seed = int(seed)
        self.rngs = [np.random.default_rng(self.seed + i) for i in range(self.num_envs)]

    def _reset(self, tensordict: TensorDict | None = None, **kwargs) -> TensorDict:
        mask = np.ones(self.num_envs, dtype=bool)
        if tensordict is not None and keys.RESET in tensordict.keys():
            mask = self._reset_mask(tensordict.get(keys.RESET))
        reset = np.flatnonzero(mask)
        for i in reset:
            mujoco.mj_resetData(self.model, self.physics[i])
            self._initialize_episode(i)
            self._steps[i] = 0
        self._render_instances(reset)
        for i in reset:
            if self._history is not None:
                self._history[i] = self._frames[i]
            if self._flow is not None:
                self._flow.reset(i, self.physics[i])
        zeros = np.zeros(self.num_envs)
        return self._output(zeros, zeros, np.zeros(self.num_envs, bool), with_reward=False)

    def _step(self, tensordict: TensorDict) -> TensorDict:
        actions = self._checked_actions(tensordict.get(keys.ACTION))
        reward, score = np.zeros(self.num_envs), np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        for i in range(self.num_envs):
            outcome = self._advance(i, actions[i])
            if self._warning_counts[i][UNSTABLE_WARNINGS].any():
                self._raise_instability(i)
            reward[i], score[i], terminated[i] = outcome.reward, outcome.score, outcome.terminated
        self._check_rewards(reward, actions)
        self._render_instances(np.arange(self.num_envs))
        self._steps[:] += 1  # in place: assigning an attribute of an EnvBase costs ~40 us (nn.Module.__setattr__)
        if self._history is not None:
            self._history[:, :-1] = self._history[:, 1:]
            self._history[:, -1] = self._frames
        if self._flow is not None:
            self._flow.step(self.physics)
        return self._output(reward, score, terminated, with_reward=True)

    # ------------------------------------------------------------------ input checks
    def _checked_actions(self, action: torch.Tensor) -> np.ndarray:
        """The actions as float64 ``[num_envs, ACTION_DIM]``, or an error before any physics is touched.

        Non-finite actions are refused rather than simulated: MuJoCo would reset the instance's physics
        mid-episode (NaN control) or the rewards would be infinite, and the episode would go on reporting
        ``done=False`` with finite observations. Finite actions outside the bounds pass, as in the authors'
        code: the tasks clip them (MuJoCo's ctrlrange, the mocap step size) or penalise them on their raw value.
        """
        expected = (self.num_envs, self.ACTION_DIM)
        if tuple(action.shape) != expected:
            raise ValueError(f"{type(self).__name__} takes actions of shape {list(expected)} (num_envs, action "
                             f"components), got {list(action.shape)}; pass {self.ACTION_DIM} components per instance")
        actions = action.detach().cpu().numpy().astype(np.float64)
        if not np.isfinite(actions).all():
            bad = np.flatnonzero(~np.isfinite(actions).all(-1))
            raise NonFiniteActionError(
                f"non-finite action (NaN or inf) for env instance(s) {bad.tolist()} at episode step(s) "
                f"{self._steps[bad].tolist()}, e.g. {actions[bad[0]].tolist()}; nothing was simulated: the policy "
                f"that produced it has diverged (lower the learning rate) or its inputs are broken")
        return actions

    def _check_rewards(self, reward: np.ndarray, actions: np.ndarray) -> None:
        """Refuses rewards that are not finite in float32 (what the env emits): a finite but huge action (1e30)
        penalised on its raw value gives a reward of -inf, which would silently poison the returns."""
        bad = np.flatnonzero(~(np.abs(reward) <= np.finfo(np.float32).max))
        if bad.size:
            raise NonFiniteRewardError(
                f"the reward of env instance(s) {bad.tolist()} at episode step(s) {self._steps[bad].tolist()} is "
                f"not a finite float32 ({reward[bad[0]]!r}) for the finite action {actions[bad[0]].tolist()}; "
                f"that instance has stepped: reset the env, and keep the actions near the action bounds")

    def _reset_mask(self, reset: torch.Tensor) -> np.ndarray:
        """TorchRL's ``"_reset"`` entry as a bool ``[num_envs]`` array, refused in one line if malformed."""
        if reset.dtype != torch.bool or reset.numel() != self.num_envs or reset.shape[0] != self.num_envs:
            raise ValueError(f"the {keys.RESET!r} mask must be a bool tensor of shape [{self.num_envs}] or "
                             f"[{self.num_envs}, 1] (one entry per instance), got {reset.dtype} of shape "
                             f"{list(reset.shape)}")
        return reset.reshape(self.num_envs).cpu().numpy()

    def _raise_instability(self, i: int) -> None:
        counts = self._warning_counts[i]
        raised = [mujoco.mjtWarning(w).name for w in range(UNSTABLE_WARNINGS.start, UNSTABLE_WARNINGS.stop)
                  if counts[w]]
        raise PhysicsInstabilityError(
            f"MuJoCo's simulation of env instance {i} became unstable at episode step {int(self._steps[i])} "
            f"({', '.join(raised)}) and reset its physics; the episode is corrupted: reset the env, and check "
            f"the actions and the task's model")

    # ------------------------------------------------------------------ rendering
    def _render_instances(self, indices: np.ndarray) -> None:
        """Draws instances ``indices`` (ascending) into ``self._frames``, in one call to the renderer."""
        if not len(indices):
            return
        datas = [self.physics[i] for i in indices]
        backgrounds = [self._background_key(i) for i in indices]
        if len(indices) == self.num_envs:
            self._renderer.render_frames(datas, self.CAMERAS, self._frames, backgrounds)
        else:
            out = np.empty((len(indices), *self._frames.shape[1:]), np.uint8)
            self._renderer.render_frames(datas, self.CAMERAS, out, backgrounds)
            self._frames[indices] = out

    def _make_high_res_renderer(self, quality) -> MujocoRenderer:
        return MujocoRenderer(self.model, HIGH_RES_SIZE, quality, self._paint_background)

    def render_high_res(self, i: int) -> np.ndarray:
        """Returns instance ``i`` at 512x512 as uint8 ``[cameras, 512, 512, 3]`` (for datasets and figures)."""
        renderer = self._high_res_renderer or self._make_high_res_renderer(self._renderer.quality)
        self._high_res_renderer = renderer
        background = self._background_key(i)
        out = np.empty((len(self.CAMERAS), HIGH_RES_SIZE, HIGH_RES_SIZE, 3), dtype=np.uint8)
        for k, camera in enumerate(self.CAMERAS):
            renderer.render(self.physics[i], camera, out[k], background)
        return out

    def _output(self, reward, score, terminated, with_reward: bool) -> TensorDict:
        truncated = self._steps >= self.MAX_STEPS
        observations = self._observations()
        out = {
            keys.PIXELS: torch.from_numpy(self._frames.copy()),  # the buffer is redrawn next step
            keys.STATE: observations.pop(keys.STATE),
            keys.SCORE: torch.as_tensor(score, dtype=torch.float32).unsqueeze(-1),
            keys.TERMINATED: torch.as_tensor(terminated).unsqueeze(-1),
            keys.TRUNCATED: torch.as_tensor(truncated).unsqueeze(-1),
            keys.DONE: torch.as_tensor(terminated | truncated).unsqueeze(-1),
        }
        out.update(observations)
        if with_reward:
            out[keys.REWARD] = torch.as_tensor(reward, dtype=torch.float32).unsqueeze(-1)
        if self._history is not None:
            out[keys.PIXELS_PREV] = torch.from_numpy(self._history[:, 0].copy())
        if self._flow is not None:
            out[keys.FLOW_GT] = torch.from_numpy(self._flow.flow.copy())  # the buffer is rewritten next step
        if self._emit_high_res:
            high = np.stack([self.render_high_res(i) for i in range(self.num_envs)])
            out[keys.PIXELS_HIGH_RES] = _channels_first(high)
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def close(self, *, raise_if_closed: bool = True) -> None:
        self._renderer.close()
        if self._flow_renderer is not None:
            self._flow_renderer.close()
        if self._high_res_renderer is not None:
            self._high_res_renderer.close()
        super().close(raise_if_closed=raise_if_closed)

    # ------------------------------------------------------------------ task hooks (see the class docstring)
    def _initialize_episode(self, i: int) -> None:
        """Required hook."""
        raise NotImplementedError(f"{type(self).__name__} does not implement the task hook _initialize_episode")

    def _advance(self, i: int, action: np.ndarray) -> StepOutcome:
        """Required hook."""
        raise NotImplementedError(f"{type(self).__name__} does not implement the task hook _advance")

    def _robot_state(self, i: int) -> np.ndarray:
        """Required hook, unless ``_observations`` is overridden."""
        raise NotImplementedError(f"{type(self).__name__} does not implement the task hook _robot_state")

    def _extra_specs(self) -> dict:
        """Optional hook: none."""
        return {}

    def _extra_observations(self) -> dict[str, torch.Tensor]:
        """Optional hook: none."""
        return {}

    def _observations(self) -> dict[str, torch.Tensor]:
        """Optional hook: ``_robot_state`` of every instance and ``_extra_observations``."""
        state = np.stack([self._robot_state(i) for i in range(self.num_envs)])
        return {keys.STATE: torch.as_tensor(state, dtype=torch.float32), **self._extra_observations()}

    def _background_key(self, i: int) -> Hashable:
        """Optional hook: one look for every instance."""
        return 0

    def _paint_background(self, model: mujoco.MjModel, key: Hashable) -> None:
        """Optional hook: no-op."""


def _check_task(env: FlowMujocoEnv) -> None:
    """Raises ``TypeError`` naming the required class constants and hooks (class docstring) ``env``'s task lacks."""
    task = type(env)
    missing = [name for name in REQUIRED_CONSTANTS if not hasattr(env, name)]
    if not hasattr(env, "XML") and task._load_model is FlowMujocoEnv._load_model:
        missing.append("XML")
    missing += [f"{name}()" for name in ("_initialize_episode", "_advance")
                if getattr(task, name) is getattr(FlowMujocoEnv, name)]
    if task._robot_state is FlowMujocoEnv._robot_state and task._observations is FlowMujocoEnv._observations:
        missing.append("_robot_state()")
    if missing:
        raise TypeError(f"the task {task.__name__} lacks {', '.join(missing)}: a task sets STATE_DIM, ACTION_DIM and "
                        "XML and implements _initialize_episode(i), _advance(i, action) and _robot_state(i) "
                        "(see FlowMujocoEnv's docstring)")


def _channels_first(frames: np.ndarray) -> torch.Tensor:
    """``[N, cameras, H, W, 3]`` -> ``[N, 3 * cameras, H, W]``: cameras' RGB concatenated in CAMERAS order."""
    n, k, h, w, _ = frames.shape
    return torch.from_numpy(np.ascontiguousarray(frames.transpose(0, 1, 4, 2, 3)).reshape(n, 3 * k, h, w))


def _check_positive_int(name: str, value) -> None:
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
