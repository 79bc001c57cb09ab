"""The raster renderer's analytic flow (flowrl/render/raster_flow.py) against MuJoCo-based exact flow.

Each comparison runs two envs of one task and seed side by side, the default (``gt_flow_source == "raster"``)
and ``renderer="mujoco"`` (segmentation and depth by OpenGL, flowrl/flow/ground_truth.py, the reference), writes
the same random states and velocities into both, steps both with the same random actions and resets the same
instances (physics does not depend on the renderer), so their ``flow_gt`` must agree. "Moving pixels" are those
where either flow is non-zero; one "disagrees" where the two flows are more than ``AGREE_PX`` apart: a silhouette
pixel that the two rasterisers cover differently (MuJoCo's rasteriser against the raster's ray tests), so that
one calls it static or the two see different geoms there (the ball's rim over a link).
"""

import math

import mujoco
import numpy as np
import pytest
import torch

from flowrl import keys
from flowrl.envs import make_env
from flowrl.flow.ground_truth import ground_truth_flow
from flowrl.render import Raster2dRenderer, render_quality

BATCH, ROUNDS = 16, 6
"""16 random states per round; each round is followed by frame_gap + 1 steps (the first frame_gap of them
compare against the placed state's predecessor: a teleport, which both paths must also agree on)."""
EPE_BOUND = 0.05
"""Mean end-point error (pixels) over the moving pixels, disagreeing ones included."""
AGREE_PX = 0.01
"""A moving pixel "agrees" where the two flows are within this end-point distance."""
DISAGREE_BOUND = 0.003
"""Share of the moving pixels that disagree."""
MEASURED = """Measured over these states (23,000-37,000 moving pixels a case; the first step after each placement
is a teleport of up to ~90 px): EPE 0.005-0.014 px over the moving pixels, 0.06-0.07% of them disagreeing, the
agreeing ones within ~1e-6 px (the reference reads a float32 depth buffer). Wrong flows against the same bounds:
previous and current frame swapped, EPE 2.0 px and 99.97% disagreeing; the field one column off, 4.5 px and 97%;
one row off, 4.3 px and 97%."""
CASES = [("chaser2d", 1), ("chaser2d", 2), ("catcher2d", 1), ("chaser2d_multitexture", 1)]


def agreement(flow: np.ndarray, reference: np.ndarray) -> tuple[float, float, int]:
    """(EPE over the moving pixels, share of them that disagree, their count): see the module docstring."""
    views = lambda f: f.reshape(-1, 2, *f.shape[-2:])  # noqa: E731 - (dx, dy) pairs of every view
    ours, ref = views(flow), views(reference)
    moving = (ours != 0).any(1) | (ref != 0).any(1)
    epe = np.linalg.norm(ours - ref, axis=1)[moving]
    return float(epe.mean()), float((epe > AGREE_PX).mean()), int(moving.sum())


def within_bounds(flow, reference) -> bool:
    epe, disagree, _ = agreement(flow, reference)
    return epe <= EPE_BOUND and disagree <= DISAGREE_BOUND


def _random_state(task: str, rng: np.random.Generator, k: int):
    """(arm angles, ball xy, arm velocity, ball velocity): the ball anywhere, or (every third) over the arm."""
    arm = (rng.uniform(-math.pi, math.pi), rng.uniform(-3.0, 3.0))
    if k % 3 == 2:
        along = rng.uniform(0.0, 0.21)
        elbow = np.array([math.cos(arm[0]), math.sin(arm[0])]) * 0.1
        hand = np.array([math.cos(sum(arm)), math.sin(sum(arm))])
        ball = (elbow * along / 0.1 if along <= 0.1 else elbow + hand * (along - 0.1)) + rng.uniform(-0.015, 0.015, 2)
    elif task == "catcher2d":
        ball = np.array([rng.uniform(0.03, 0.2), rng.uniform(-0.24, 0.24)])
    else:
        ball = rng.uniform(-0.2, 0.2, 2)
    heading, speed = rng.uniform(0, 2 * math.pi), rng.uniform(0.2, 1.5)
    return arm, tuple(ball), tuple(rng.uniform(-6.0, 6.0, 2)), (speed * math.cos(heading), speed * math.sin(heading))


def _full_states(env) -> np.ndarray:
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.empty((env.num_envs, mujoco.mj_stateSize(env.model, spec)))
    for i, data in enumerate(env.physics):
        mujoco.mj_getState(env.model, data, out[i], spec)
    return out


def side_by_side(arm2d, task: str, frame_gap: int, seed: int = 0, swapped: bool = False):
    """Every step's ``flow_gt`` of both paths, ``[steps, N, 2, H, W]`` each, and with ``swapped`` the reference
    recomputed from the stored states with the previous and current frame swapped (steps within a round only)."""
    envs = [make_env(task, num_envs=BATCH, seed=seed, gt_flow=True, frame_gap=frame_gap, renderer=r)
            for r in ("auto", "mujoco")]
    assert [env.gt_flow_source for env in envs] == ["raster", "mujoco"]
    rng, actions = np.random.default_rng(seed), torch.Generator().manual_seed(seed)
    tds = [env.reset() for env in envs]
    probes = [arm2d.Probe(env) for env in envs]
    flows, references, swaps = [], [], []
    try:
        for r in range(ROUNDS):
            placed = [_random_state(task, rng, k) for k in range(BATCH)]
            if task == "catcher2d" and r == 1:     # instance 0 leaves below and respawns (a stale frame, then a jump)
                placed[0] = (placed[0][0], (0.1, -0.245), (0.0, 0.0), (0.0, -1.5))
            for probe in probes:
                for i, (arm, ball, arm_velocity, ball_velocity) in enumerate(placed):
                    probe.place(i, arm=arm, ball=ball, arm_velocity=arm_velocity, ball_velocity=ball_velocity)
            states = [_full_states(envs[1])]
            for s in range(frame_gap + 1):
                action = torch.rand(BATCH, 2, generator=actions) * 2 - 1
                for k, env in enumerate(envs):
                    tds[k][keys.ACTION] = action
                    tds[k] = env.step(tds[k])["next"]
                flows.append(tds[0][keys.FLOW_GT].numpy())
                references.append(tds[1][keys.FLOW_GT].numpy())
                states.append(_full_states(envs[1]))
                if swapped and s >= frame_gap:     # the flow from frame s - gap (this round's) to frame s
                    swaps.append((len(flows) - 1, ground_truth_flow(envs[1], states[-1 - frame_gap], states[-1])))
            if r == 2:                             # a partial reset: those instances restart with zero flow
                mask = torch.zeros(BATCH, 1, dtype=torch.bool)
                mask[1::3] = True
                for k, env in enumerate(envs):
                    tds[k][keys.RESET] = mask
                    tds[k] = env.reset(tds[k])
                    assert torch.all(tds[k][keys.FLOW_GT][mask.squeeze(-1)] == 0)
    finally:
        for env in envs:
            env.close()
    return np.stack(flows), np.stack(references), swaps


@pytest.fixture(scope="module")
def chaser_runs(arm2d):
    return side_by_side(arm2d, "chaser2d", 1, swapped=True)


@pytest.mark.parametrize("task, frame_gap", CASES)
def test_raster_flow_matches_mujoco_flow(arm2d, chaser_runs, task, frame_gap):
    flows, references, _ = chaser_runs if (task, frame_gap) == ("chaser2d", 1) else side_by_side(arm2d, task, frame_gap)
    epe, disagree, moving = agreement(flows, references)
    assert moving > 5000, f"only {moving} moving pixels: the states do not exercise the flow"
    assert epe <= EPE_BOUND, f"EPE {epe:.4f} px over {moving} moving pixels"
    assert disagree <= DISAGREE_BOUND, f"{disagree:.2%} of {moving} moving pixels disagree"
    # where they agree, they are the same numbers up to the reference's float32 depth
    error = np.linalg.norm(flows - references, axis=2)
    moving = (flows != 0).any(2) | (references != 0).any(2)
    assert error[moving & (error <= AGREE_PX)].mean() < 1e-4


@pytest.mark.parametrize("mutation", ["swapped", "shifted_column", "shifted_row"])
def test_bounds_reject_wrong_flows(chaser_runs, mutation):
    """The bounds above are tight enough to fail a flow of the wrong frame pair or one pixel off."""
    flows, references, swaps = chaser_runs
    if mutation == "swapped":   # defined on the previous frame and pointing to the current one
        steps = [s for s, _ in swaps]
        wrong, references = np.stack([f for _, f in swaps]), references[steps]
        assert within_bounds(flows[steps], references)
    else:
        wrong = np.roll(flows, 1, axis=-1 if mutation == "shifted_column" else -2)
    assert not within_bounds(wrong, references), agreement(wrong, references)


def test_renderer_choice_selects_the_flow_path():
    """``renderer="mujoco"`` keeps the MuJoCo-based path in 2D; the 3D tasks always use it."""
    expected = {("chaser2d", "auto"): "raster", ("chaser2d", "raster"): "raster",
                ("chaser2d", "mujoco"): "mujoco", ("catcher3d", "auto"): "mujoco"}
    for (task, renderer), source in expected.items():
        env = make_env(task, gt_flow=True, renderer=renderer)
        assert env.gt_flow_source == source, (task, renderer)
        env.close()
    env = make_env("chaser2d")
    assert env.gt_flow_source is None
    env.close()


def test_surface_found_again_equals_the_drawn_one(arm2d):
    """What gt_flow reads when the raster did not draw the frame (render_quality="paper") is what it draws."""
    env = make_env("chaser2d", num_envs=4, seed=5)
    td = env.reset()
    for _ in range(3):
        td = arm2d.step(env, td, np.full((4, 2), 0.7))
    drawn = env._renderer.visible_surface(env.physics, "fixed")
    fresh = Raster2dRenderer(env.model, env.render_size, render_quality("fast"))
    found = fresh.visible_surface(env.physics, "fixed")
    fresh.close()
    env.close()
    assert len(drawn.flat) > 100
    for name in ("flat", "geom", "local"):
        np.testing.assert_array_equal(getattr(found, name), getattr(drawn, name))


def test_step_needs_every_instance():
    env = make_env("chaser2d", num_envs=2, seed=0, gt_flow=True)
    env.reset()
    with pytest.raises(ValueError, match="step needs all 2 instances, got 1"):
        env._flow.step(env.physics[:1])
    env.close()
