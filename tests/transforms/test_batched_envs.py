"""Every transform family in SerialEnv and ParallelEnv, per worker and on the outer env.

One chain holds every stateful transform and the ones built on them (history inputs, flow and its derivatives,
state appenders, both normalisers), so each placement is checked once for all: ParallelEnv start-up is the slow
part. GroundTruthFlowTransform is stateless and its env (gt_flow=True) costly, so it is checked in its own file.
"""

import pytest
import torch
from torchrl.envs import Compose, ParallelEnv, RewardSum, SerialEnv, TransformedEnv, check_env_specs
from torchrl.testing import rand_reset

from flowrl import keys
from flowrl.envs import make_env
from flowrl.modules import TinyFlowNet
from flowrl.transforms import (FlowTransform, FlowVectorTransform, FrameDiffTransform, FrameStackTransform,
                               MotionMaskTransform, ReturnScalingTransform, StateNormTransform, TargetVelocityTransform)
from flowrl.transforms import functional as F

HISTORY_KEYS = (keys.PIXELS_DIFF, keys.PIXELS_STACK, keys.FLOW, keys.MOTION_MASK_IMAGE)
"""Outputs that depend only on each env's own frames, so they agree between placements."""


def every_input() -> Compose:
    net = TinyFlowNet(6, generator=torch.Generator().manual_seed(0))
    return Compose(FrameDiffTransform(), FrameStackTransform(), FlowTransform(net, precision="float32"),
                   MotionMaskTransform(with_image=True), StateNormTransform(), FlowVectorTransform(),
                   TargetVelocityTransform(), RewardSum(), ReturnScalingTransform())


def base_env(seed: int = 0):
    return make_env("chaser2d", seed=seed, prev_pixels=True)


def worker_env(seed: int = 0):
    return TransformedEnv(base_env(seed), every_input())


def drive(env, steps: int) -> list:
    """Reset, then ``steps`` fixed actions; returns the observations after each."""
    td = env.reset()
    out = [td.clone()]
    g = torch.Generator().manual_seed(1)
    for _ in range(steps):
        td = env.step(td.set(keys.ACTION, torch.rand(env.action_spec.shape, generator=g) * 2 - 1))["next"].clone()
        out.append(td)
    return out


def test_serial_per_worker_and_outer_agree():
    kwargs = [{"seed": 0}, {"seed": 1}]
    per_worker = SerialEnv(2, worker_env, create_env_kwargs=kwargs)
    outer = TransformedEnv(SerialEnv(2, base_env, create_env_kwargs=kwargs), every_input())
    try:
        check_env_specs(per_worker, seed=None)
        check_env_specs(outer, seed=None)
        for a, b in zip(drive(per_worker, 3), drive(outer, 3)):
            for key in HISTORY_KEYS:
                torch.testing.assert_close(a[key], b[key], rtol=1e-5, atol=1e-5)
            torch.testing.assert_close(a[keys.PIXELS_DIFF], F.frame_difference(a[keys.PIXELS_PREV], a[keys.PIXELS]))
        assert a[keys.STATE].shape == (2, 1, 12)
    finally:
        per_worker.close(), outer.close()


def test_partial_reset_of_a_batched_env_keeps_the_others_history():
    env = TransformedEnv(SerialEnv(3, base_env, create_env_kwargs=[{"seed": s} for s in range(3)]), every_input())
    try:
        td = drive(env, 2)[-1]
        torch.manual_seed(0)
        reset = rand_reset(env)
        mask = reset[keys.RESET].clone().reshape(-1)
        assert mask.any() and not mask.all()
        td = env.reset(td.update(reset))
        torch.testing.assert_close(td[keys.PIXELS_DIFF], F.frame_difference(td[keys.PIXELS_PREV], td[keys.PIXELS]))
        moving = td[keys.PIXELS_DIFF][..., 3:, :, :].flatten(1).abs().amax(1)
        assert (moving[mask] == 0).all() and (moving[~mask] > 0).all()
    finally:
        env.close()


def test_parallel_per_worker():
    """Each spawned worker holds its own copy of the chain (the flow net and statistics are pickled across)."""
    env = ParallelEnv(2, worker_env, create_env_kwargs=[{"seed": 0}, {"seed": 1}], mp_start_method="spawn")
    try:
        check_env_specs(env, seed=None)
        for td in drive(env, 2):
            torch.testing.assert_close(td[keys.PIXELS_DIFF], F.frame_difference(td[keys.PIXELS_PREV], td[keys.PIXELS]))
    finally:
        env.close()


@pytest.mark.slow
def test_parallel_outer_agrees_with_per_worker():
    kwargs = [{"seed": 0}, {"seed": 1}]
    per_worker = ParallelEnv(2, worker_env, create_env_kwargs=kwargs, mp_start_method="spawn")
    try:
        a = drive(per_worker, 2)
    finally:
        per_worker.close()
    outer = TransformedEnv(ParallelEnv(2, base_env, create_env_kwargs=kwargs, mp_start_method="spawn"), every_input())
    try:
        b = drive(outer, 2)                      # before check_env_specs, whose rollout moves the envs' generators
        check_env_specs(outer, seed=None)
    finally:
        outer.close()
    for x, y in zip(a, b):
        for key in HISTORY_KEYS:
            torch.testing.assert_close(x[key], y[key], rtol=1e-5, atol=1e-5)
