"""Hand-computed checks of flowrl.transforms.functional (every expected value is a literal or a numpy reference)."""

import numpy as np
import pytest
import torch

from flowrl.transforms import functional as F


def frame(*values, dtype=torch.uint8):
    """A [C, 1, 1] image with the given per-channel values."""
    return torch.tensor(values, dtype=dtype).reshape(len(values), 1, 1)


def test_to_unit_float_divides_uint8_and_keeps_floats():
    torch.testing.assert_close(F.to_unit_float(frame(0, 51, 255)), frame(0.0, 0.2, 1.0, dtype=torch.float32))
    torch.testing.assert_close(F.to_unit_float(frame(0.25, 0.5, dtype=torch.float64)),
                               frame(0.25, 0.5, dtype=torch.float32))
    with pytest.raises(ValueError, match="uint8 .* or floating"):
        F.to_unit_float(frame(1, 2, dtype=torch.int64))


def test_frame_difference_is_current_then_previous_minus_current():
    prev, cur = frame(10, 200, 0), frame(40, 100, 255)
    expected = frame(40 / 255, 100 / 255, 1.0, -30 / 255, 100 / 255, -1.0, dtype=torch.float32)
    torch.testing.assert_close(F.frame_difference(prev, cur), expected)


def test_frame_stack_and_flow_pair_orders():
    prev, cur = frame(51, 102), frame(153, 255)
    torch.testing.assert_close(F.frame_stack(prev, cur), frame(0.6, 1.0, 0.2, 0.4, dtype=torch.float32))
    torch.testing.assert_close(F.flow_net_pair(prev, cur), frame(0.2, 0.4, 0.6, 1.0, dtype=torch.float32))


def test_pair_shape_mismatch_raises():
    with pytest.raises(ValueError, match="two channels-first frames"):
        F.frame_difference(torch.zeros(3, 4, 4, dtype=torch.uint8), torch.zeros(3, 4, 5, dtype=torch.uint8))


def test_with_image_puts_motion_first_and_scales_the_image():
    motion = torch.tensor([[[[-2.0]], [[3.0]]]])                  # [1, 2, 1, 1]
    image = torch.tensor([[[[255]], [[0]], [[51]]]], dtype=torch.uint8)
    expected = torch.tensor([[[[-2.0]], [[3.0]], [[1.0]], [[0.0]], [[0.2]]]])
    torch.testing.assert_close(F.with_image(motion, image), expected)
    with pytest.raises(ValueError, match="share batch and H, W"):
        F.with_image(motion, image[..., :0])


def test_motion_mask_thresholds_each_component_strictly():
    flow = torch.tensor([[[0.1, 0.11], [-0.2, 0.0]], [[-0.05, -0.1], [0.3, 1e-3]]])   # [2, 2, 2]
    expected = torch.tensor([[[0.0, 1.0], [1.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]]])
    torch.testing.assert_close(F.motion_mask(flow), expected)
    with pytest.raises(ValueError, match="floating flow"):
        F.motion_mask(flow.to(torch.int32))


def test_flow_vector_is_the_signed_mean_of_the_six_largest_magnitudes():
    x = torch.tensor([[5.0, -4.0, 0.5], [-6.0, 1.0, 2.0], [0.1, 3.0, -0.2]])   # top 6 |.|: -6 5 -4 3 2 1
    y = torch.tensor([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [-1.0, -1.0, -1.0]])   # ties: lower index first
    flow = torch.stack([x, y]).unsqueeze(0)                                     # [1, 2, 3, 3]
    torch.testing.assert_close(F.flow_vector(flow), torch.tensor([[(-6 + 5 - 4 + 3 + 2 + 1) / 6, 1.0]]))
    torch.testing.assert_close(F.flow_vector(flow, k=2), torch.tensor([[(-6 + 5) / 2, 1.0]]))
    with pytest.raises(ValueError, match="k must be in"):
        F.flow_vector(flow, k=10)


def test_append_to_state_keeps_the_state_dtype():
    out = F.append_to_state(torch.tensor([[1.0, 2.0]]), torch.tensor([[3.0]], dtype=torch.float64))
    assert out.dtype == torch.float32
    torch.testing.assert_close(out, torch.tensor([[1.0, 2.0, 3.0]]))
    with pytest.raises(ValueError, match="share the batch dims"):
        F.append_to_state(torch.zeros(2, 3), torch.zeros(3, 1))


def test_previous_frame_indices_restart_after_every_episode_start():
    # Root observations 0..6; episodes start at 0 and at 4 (a done after root 3).
    is_first = torch.tensor([False, False, False, False, True, False, False])
    root, nxt = F.previous_frame_indices(is_first, frame_gap=1)
    assert root.tolist() == [0, 0, 1, 2, 4, 4, 5]
    assert nxt.tolist() == [0, 1, 2, 3, 4, 5, 6]
    root, nxt = F.previous_frame_indices(is_first, frame_gap=2)
    assert root.tolist() == [0, 0, 0, 1, 4, 4, 4]
    assert nxt.tolist() == [0, 0, 1, 2, 4, 4, 5]
    batched = F.previous_frame_indices(torch.stack([is_first, torch.zeros(7, dtype=torch.bool)]), frame_gap=3)[0]
    assert batched.tolist() == [[0, 0, 0, 0, 4, 4, 4], [0, 0, 0, 0, 1, 2, 3]]


def _baselines_running_mean_std(batches, shape):
    """baselines.common.running_mean_std.RunningMeanStd, rewritten from its published formulas in numpy."""
    mean, var, count = np.zeros(shape), np.ones(shape), 1e-4
    for x in batches:
        b_mean, b_var, b_count = x.mean(axis=0), x.var(axis=0), x.shape[0]
        delta = b_mean - mean
        tot = count + b_count
        mean = mean + delta * b_count / tot
        var = (var * count + b_var * b_count + delta ** 2 * count * b_count / tot) / tot
        count = tot
    return mean, var, count


def test_running_moments_update_matches_baselines_and_merges_exactly():
    rng = np.random.default_rng(0)
    batches = [rng.normal(3.0, 2.0, size=(n, 4)) for n in (8, 8, 3, 5)]
    f64 = dict(dtype=torch.float64)
    mean, var, count = torch.zeros(4, **f64), torch.ones(4, **f64), torch.tensor(1e-4, **f64)
    for b in batches:
        mean, var, count = F.running_moments_update(mean, var, count, torch.from_numpy(b).float())
    # The reference sees the same float32 values, upcast: the authors' vectors were float64.
    seen = [b.astype(np.float32).astype(np.float64) for b in batches]
    ref_mean, ref_var, ref_count = _baselines_running_mean_std(seen, (4,))
    np.testing.assert_allclose(mean.numpy(), ref_mean, rtol=1e-12)
    np.testing.assert_allclose(var.numpy(), ref_var, rtol=1e-12)
    assert count.item() == pytest.approx(ref_count, rel=1e-15)
    # Merging the last two batches separately equals merging their union (what the step/reset split relies on).
    m2, v2, _ = _baselines_running_mean_std(seen[:2] + [np.concatenate(seen[2:])], (4,))
    np.testing.assert_allclose(mean.numpy(), m2, rtol=1e-12)
    np.testing.assert_allclose(var.numpy(), v2, rtol=1e-12)
    # An empty batch changes nothing.
    assert F.running_moments_update(mean, var, count, torch.zeros(0, 4))[2] is count


def test_first_update_from_the_prior_by_hand():
    f64 = dict(dtype=torch.float64)
    mean, var, count = F.running_moments_update(torch.tensor(0.0, **f64), torch.tensor(1.0, **f64),
                                                torch.tensor(1e-4, **f64), torch.tensor([1.0, 3.0]))
    total = 2.0001
    assert mean.item() == pytest.approx(2 * 2 / total, rel=1e-12)
    assert var.item() == pytest.approx((1e-4 * 1 + 1.0 * 2 + 2.0 ** 2 * 1e-4 * 2 / total) / total, rel=1e-12)


def test_normalize_and_scale_reward_by_hand():
    x = torch.tensor([3.0, -100.0])
    out = F.normalize(x, torch.tensor([1.0, 0.0], dtype=torch.float64), torch.tensor([4.0, 1.0], dtype=torch.float64))
    torch.testing.assert_close(out, torch.tensor([2.0 / (4.0 + 1e-8) ** 0.5, -10.0]))
    r = torch.tensor([[0.5], [-3.0]])
    torch.testing.assert_close(F.scale_reward(r, torch.tensor(0.25, dtype=torch.float64), clip=5.0),
                               torch.tensor([[0.5 / (0.25 + 1e-8) ** 0.5], [-5.0]]))
    ret = F.discounted_return(torch.tensor([1.0], dtype=torch.float64), torch.tensor([2.0]), gamma=0.5)
    assert ret.dtype == torch.float64 and ret.item() == 2.5
