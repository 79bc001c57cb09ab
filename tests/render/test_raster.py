"""The raster renderer of the 2D tasks against MuJoCo's own "fast" image (flowrl/render/raster.py).

Every comparison runs two envs of one task and seed side by side, ``renderer="raster"`` and ``"mujoco"``, and
writes the same scripted states into both (physics does not depend on the renderer), so the frames must agree.
The "object pixels" of a frame are where MuJoCo's image differs from MuJoCo's image of the static scene alone
(a model copy whose moving geoms are in a geom group MuJoCo does not draw), or where the raster image does.
"""

import copy
import math

import mujoco
import numpy as np
import pytest
import torch

from flowrl import keys
from flowrl.envs import make_env
from flowrl.render import MujocoRenderer, Raster2dRenderer, render_quality

TASKS_2D = ["chaser2d", "catcher2d", "chaser2d_multitexture"]
BATCH, ROUNDS = 16, 3
"""48 random states per task, drawn in one batch of 16 per round."""
CLOSE = 2
"""Grey levels within which a pixel counts as agreeing (MuJoCo's own rounding moves some by one)."""
BOUNDS = {
    # task: (share of object pixels identical, share within CLOSE, mean |difference| over whole frames)
    "chaser2d": (0.995, 0.998, 0.005),
    "catcher2d": (0.995, 0.998, 0.005),
    "chaser2d_multitexture": (0.97, 0.975, 0.01),
}
"""Measured over these states (~5,900 object pixels per task): chaser2d 0.9990 / 0.9995 / 0.0001, catcher2d
0.9991 / 0.9996 / 0.0004; the few others are edge pixels whose centre lies within ~0.01 px of a mesh edge,
which the two rasterisers' sub-pixel rules decide differently. chaser2d_multitexture 0.982 / 0.987 / 0.003:
at 84 px MuJoCo samples the ball's cube map mipmapped and blends neighbouring faces near a seam, while the
raster takes the colour of the one face a pixel's direction selects. Bugs measured against chaser2d's bounds:
a half-pixel offset gives 0.004 identical, quads split along the other diagonal 0.907 (and 0.994 within 2),
per-pixel instead of per-vertex lighting 0.455, no depth test against the walls 0.905, half the specular
exponent 0.415, 10% more ambient light 0.000."""
HIGH_RES_IDENTICAL = 0.995
"""At 256 px, where the facets span pixels, over 4 states (measured 0.999)."""


def random_states(task: str, rng: np.random.Generator, count: int):
    """``count`` (arm angles, ball xy): a third anywhere, a third at the walls, a third on the arm."""
    states = []
    for k in range(count):
        q0 = rng.uniform(-math.pi, math.pi) if task != "catcher2d" else rng.uniform(-3.14, 3.14)
        arm = (q0, rng.uniform(-3.0, 3.0))
        kind = k % 3
        if kind == 0:
            ball = rng.uniform(-0.26, 0.26, 2) if task != "catcher2d" else [rng.uniform(-0.02, 0.26),
                                                                             rng.uniform(-0.26, 0.26)]
        elif kind == 1 and task != "catcher2d":  # inside the four walls' band |coordinate| in [0.2, 0.26]
            ball = rng.uniform(-0.26, 0.26, 2)
            axis = rng.integers(2)
            ball[axis] = rng.choice([-1, 1]) * rng.uniform(0.2, 0.26)
        elif kind == 1:                          # Catcher2d's walls at x = 0.01 and 0.23 (radius 0.01)
            ball = [rng.choice([rng.uniform(-0.01, 0.03), rng.uniform(0.21, 0.25)]), rng.uniform(-0.26, 0.26)]
        else:                                    # over a link or the fingertip, overlapping the arm
            along = rng.uniform(0.0, 0.21)
            elbow = np.array([math.cos(arm[0]), math.sin(arm[0])]) * 0.1
            if along <= 0.1:
                point = elbow * along / 0.1
            else:
                point = elbow + np.array([math.cos(sum(arm)), math.sin(sum(arm))]) * (along - 0.1)
            ball = point + rng.uniform(-0.015, 0.015, 2)
        states.append((arm, tuple(float(b) for b in ball)))
    return states


def static_frames(env) -> dict:
    """MuJoCo's frame of the static scene alone, per background key (independent of the raster's copy)."""
    model = mujoco.MjModel.from_xml_path(str(env._xml_path()))
    moving = model.body_weldid[model.geom_bodyid] != 0
    model.geom_group[moving] = 5  # mjvOption draws groups 0-2 only
    renderer = MujocoRenderer(model, env.render_size, render_quality("fast"), env._paint_background)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    frames = {}
    try:
        for key in range(4 if hasattr(env, "background") else 1):
            frame = np.empty((env.render_size, env.render_size, 3), np.uint8)
            renderer.render(data, "fixed", frame, background=key)
            frames[key] = frame
    finally:
        renderer.close()
    return frames


def side_by_side(make, arm2d, task, states_per_round, seed=0, **kwargs):
    """Frames of both renderers, ``[frames, H, W, 3]`` each, and the background key of each frame."""
    envs = [make(task, num_envs=BATCH, seed=seed, renderer=r, **kwargs) for r in ("raster", "mujoco")]
    tds = [env.reset() for env in envs]
    probes = [arm2d.Probe(env) for env in envs]
    frames, backgrounds = ([], []), []
    for states in states_per_round:
        for probe in probes:
            for i, (arm, ball) in enumerate(states):
                probe.place(i, arm=arm, ball=ball)
        for k, env in enumerate(envs):
            tds[k] = arm2d.step(env, tds[k], np.zeros((BATCH, 2)))
            frames[k].extend(arm2d.frame_of(tds[k], i) for i in range(BATCH))
        backgrounds.extend(int(b) for b in getattr(envs[0], "background", np.zeros(BATCH)))
    return np.stack(frames[0]), np.stack(frames[1]), backgrounds


def agreement(raster, mujoco_frames, statics, backgrounds):
    """(share of object pixels identical, share within CLOSE, mean |difference| over all pixels)."""
    static = np.stack([statics[b] for b in backgrounds])
    diff = np.abs(raster.astype(int) - mujoco_frames.astype(int)).max(-1)
    objects = (mujoco_frames != static).any(-1) | (raster != static).any(-1)
    return (diff[objects] == 0).mean(), (diff[objects] <= CLOSE).mean(), diff.mean(), objects.sum()


@pytest.mark.parametrize("task", TASKS_2D)
def test_raster_matches_mujoco_fast_over_random_states(make, arm2d, task):
    rng = np.random.default_rng(7)
    rounds = [random_states(task, rng, BATCH) for _ in range(ROUNDS)]
    raster, reference, backgrounds = side_by_side(make, arm2d, task, rounds)
    statics = static_frames(make(task, num_envs=1, seed=0, renderer="mujoco"))
    identical, close, mean_diff, n_objects = agreement(raster, reference, statics, backgrounds)
    assert n_objects > 80 * len(raster)  # the arm alone covers ~100 pixels: the scenes were drawn
    want_identical, want_close, want_mean = BOUNDS[task]
    assert identical >= want_identical and close >= want_close and mean_diff <= want_mean, (
        f"{task}: identical {identical:.4f}, within {CLOSE}: {close:.4f}, mean |diff| {mean_diff:.4f}")
    # away from the objects both show MuJoCo's own static image, pixel for pixel
    static = np.stack([statics[b] for b in backgrounds])
    background_only = ~((reference != static).any(-1) | (raster != static).any(-1))
    assert background_only.mean() > 0.9 and (raster[background_only] == static[background_only]).all()


def test_high_resolution_shows_mujocos_mesh_and_vertex_lighting(make, arm2d):
    """At 256 px the facets span pixels: the quad split and per-vertex (Gouraud) lighting become visible."""
    rng = np.random.default_rng(3)
    envs = [make("chaser2d", num_envs=4, seed=0, render_size=256, renderer=r) for r in ("raster", "mujoco")]
    states = random_states("chaser2d", rng, 4)
    frames = []
    for env in envs:
        td = env.reset()
        probe = arm2d.Probe(env)
        for i, (arm, ball) in enumerate(states):
            probe.place(i, arm=arm, ball=ball)
        td = arm2d.step(env, td, np.zeros((4, 2)))
        frames.append(np.stack([arm2d.frame_of(td, i) for i in range(4)]))
    identical, close, _, n_objects = agreement(frames[0], frames[1], static_frames(envs[1]), [0] * 4)
    assert n_objects > 4 * 1000
    assert identical >= HIGH_RES_IDENTICAL, f"{identical:.4f} of {n_objects} object pixels identical"


def test_same_seed_same_pixels_and_batch_equals_single(make):
    """Seeded runs repeat pixel for pixel; instance i of a batch draws exactly what a lone env seeded seed+i does."""
    batch_a, batch_b = make("catcher2d", num_envs=3, seed=5), make("catcher2d", num_envs=3, seed=5)
    single = make("catcher2d", num_envs=1, seed=7)
    tds = [env.reset() for env in (batch_a, batch_b, single)]
    torch.manual_seed(0)
    for _ in range(12):
        action = torch.rand(3, 2) * 2 - 1
        tds = [env.step(td.set(keys.ACTION, a))["next"]
               for env, td, a in zip((batch_a, batch_b, single), tds, (action, action, action[2:]))]
        assert torch.equal(tds[0][keys.PIXELS], tds[1][keys.PIXELS])
        assert torch.equal(tds[0][keys.PIXELS][2], tds[2][keys.PIXELS][0])


def test_partial_reset_redraws_only_the_reset_instances(make):
    """After resetting a subset the reset instances show their new episode, the others their last frame,
    exactly as MuJoCo draws them."""
    envs = [make("chaser2d", num_envs=4, seed=2, renderer=r) for r in ("raster", "mujoco")]
    tds = [env.reset() for env in envs]
    torch.manual_seed(1)
    for _ in range(5):
        action = torch.rand(4, 2) * 2 - 1
        tds = [env.step(td.set(keys.ACTION, action))["next"] for env, td in zip(envs, tds)]
    before = tds[0][keys.PIXELS].clone()
    mask = torch.tensor([[True], [False], [True], [False]])
    tds = [env.reset(td.clone().set(keys.RESET, mask)) for env, td in zip(envs, tds)]
    after, reference = tds[0][keys.PIXELS], tds[1][keys.PIXELS]
    assert torch.equal(after[[1, 3]], before[[1, 3]])
    assert not torch.equal(after[0], before[0]) and not torch.equal(after[2], before[2])
    diff = (after.int() - reference.int()).abs().amax(1)
    assert (diff <= CLOSE).float().mean() > 0.999 and diff.float().mean() < 0.05


def test_multitexture_backgrounds_match_over_resets(make):
    """Each instance's re-painted background is MuJoCo's, across resets that draw all four."""
    envs = [make("chaser2d_multitexture", num_envs=8, seed=4, renderer=r) for r in ("raster", "mujoco")]
    seen = set()
    for _ in range(4):
        tds = [env.reset() for env in envs]
        seen |= set(envs[0].background.tolist())
        np.testing.assert_array_equal(envs[0].background, envs[1].background)
        diff = (tds[0][keys.PIXELS].int() - tds[1][keys.PIXELS].int()).abs().amax(1)
        assert (diff == 0).float().mean() > 0.995 and diff.float().mean() < 0.1
    assert seen == {0, 1, 2, 3}


def test_renderer_choice_and_errors(make):
    assert make("chaser2d").renderer == "raster"                       # "auto" on a 2D task
    assert make("chaser2d", render_quality="paper").renderer == "mujoco"
    assert make("chaser2d", renderer="mujoco").renderer == "mujoco"
    with pytest.raises(ValueError, match=r"supports only the tasks \['catcher2d', 'chaser2d', 'chaser2d_multi"):
        make_env("swimmer", renderer="raster")
    with pytest.raises(ValueError, match="render_quality='fast' only"):
        make_env("chaser2d", renderer="raster", render_quality="paper")
    with pytest.raises(ValueError, match="unknown renderer"):
        make_env("chaser2d", renderer="opengl")


TILTED_SCENE = """<mujoco><visual><headlight active="{headlight}"/></visual>
  <asset><material name="shiny" emission="0.2" specular="0.9" shininess="0.3" rgba="0.9 0.8 0.7 1"/>
         <material name="glow" emission="0.35" rgba="1 1 1 1"/></asset>
  <worldbody><camera name="fixed" pos="0 0 0.6"/>
    <geom type="box" pos="0 0 -0.01" size="0.3 0.3 0.01" rgba="0.2 0.3 0.4 1"/>
    <body><freejoint/><geom type="capsule" size="0.03 0.06" material="shiny"/></body>
    <body><freejoint/><geom type="sphere" size="0.04" material="glow"/></body>
  </worldbody></mujoco>"""
"""Free-floating primitives over a floor: any 3-D orientation, colours bright enough for OpenGL's per-vertex
clamp to bite (emission + lighting > 1), and the headlight on or off (MuJoCo's 0.3 global ambient)."""


@pytest.mark.parametrize("headlight", [1, 0])
def test_tilted_and_saturated_primitives_match_mujoco(headlight):
    model = mujoco.MjModel.from_xml_string(TILTED_SCENE.format(headlight=headlight))
    rng = np.random.default_rng(headlight)
    datas = []
    for _ in range(12):
        data = mujoco.MjData(model)
        for j in range(2):
            data.qpos[7 * j:7 * j + 3] = rng.uniform(-0.15, 0.15, 3) * [1, 1, 0.3] + [0, 0, 0.08]
            quat = rng.normal(size=4)
            data.qpos[7 * j + 3:7 * j + 7] = quat / np.linalg.norm(quat)
        mujoco.mj_forward(model, data)
        datas.append(data)
    fast = render_quality("fast")
    raster, reference = np.empty((2, len(datas), 64, 64, 3), np.uint8)
    Raster2dRenderer(model, 64, fast).render_batch(datas, "fixed", raster)
    static_model = copy.copy(model)
    static_model.geom_group[model.body_weldid[model.geom_bodyid] != 0] = 5
    gl, gl_static = MujocoRenderer(model, 64, fast), MujocoRenderer(static_model, 64, fast)
    try:
        for k, data in enumerate(datas):
            gl.render(data, "fixed", reference[k])
        static = np.empty((64, 64, 3), np.uint8)
        gl_static.render(datas[0], "fixed", static)
    finally:
        gl.close(), gl_static.close()
    identical, close, _, n_objects = agreement(raster, reference, {0: static}, [0] * len(datas))
    assert n_objects > 12 * 150
    assert identical >= 0.995, f"{identical:.4f} of {n_objects} object pixels identical (measured 0.999)"


@pytest.mark.parametrize("geom, message", [
    ('<geom type="box" size="0.01 0.01 0.01"/>', "spheres and capsules only"),
    ('<geom type="sphere" size="0.01" rgba="1 0 0 0.5"/>', "opaque geoms only"),
])
def test_unsupported_moving_geoms_are_refused(geom, message):
    xml = f"""<mujoco><worldbody><camera name="fixed" pos="0 0 0.6"/>
              <body><joint type="slide" axis="1 0 0"/>{geom}</body></worldbody></mujoco>"""
    with pytest.raises(ValueError, match=message):
        Raster2dRenderer(mujoco.MjModel.from_xml_string(xml), 32, render_quality("fast"))
