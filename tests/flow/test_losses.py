"""TinyFlowNet loss and flow metrics, against hand-computed values and the authors' formula."""

import math

import pytest
import torch

from flowrl.flow import epe, flow_loss, flow_metrics


def _pixels(*vectors):
    """[1, 2V, 1, N] flow from N per-pixel tuples of 2V components."""
    return torch.tensor(vectors, dtype=torch.float32).T.reshape(1, len(vectors[0]), 1, len(vectors))


def test_epe_per_pixel():
    a = _pixels((3.0, 4.0), (1.0, 1.0), (-2.0, 0.0))
    b = _pixels((0.0, 0.0), (1.0, 1.0), (1.0, 4.0))
    torch.testing.assert_close(epe(a, b), torch.tensor([[[5.0, 0.0, 5.0]]]))


def test_epe_has_finite_gradient_where_prediction_is_exact():
    a = _pixels((1.0, 2.0), (0.0, 0.0)).requires_grad_()
    epe(a, _pixels((1.0, 2.0), (3.0, 4.0))).sum().backward()
    torch.testing.assert_close(a.grad, _pixels((0.0, 0.0), (-0.6, -0.8)))


def test_loss_2d_hand_computed():
    # full-res EPE = [5, 0], upsampled EPE = [0, 10]: mean(5 + 0, 0 + 0.5 * 10) = 5, times 100.
    flow = _pixels((3.0, 4.0), (0.0, 0.0))
    upflow = _pixels((0.0, 0.0), (6.0, 8.0))
    assert flow_loss(flow, upflow, torch.zeros_like(flow)).item() == pytest.approx(500.0)


def test_loss_3d_compares_each_view_with_its_own_target():
    # [top dx, top dy, side dx, side dy]; the top view is exact, the upsampled flow is zero everywhere.
    flow = _pixels((3.0, 4.0, 0.0, 0.0))
    target = _pixels((3.0, 4.0, 0.0, 0.0))
    # 50 * (EPE_top 0 + 0.5 * |up_top - T_top| 5 + EPE_side 0 + 0.5 * 0) = 125; crossing the views would give 625.
    assert flow_loss(flow, torch.zeros_like(flow), target).item() == pytest.approx(125.0)


def _spec_epe(a, b):
    return torch.sqrt(((a - b) ** 2).sum(dim=1))


def test_loss_matches_spec_formulas_on_random_batches():
    g = torch.Generator().manual_seed(0)
    flow, upflow, target = (torch.randn(8, 2, 84, 84, generator=g) for _ in range(3))
    expected_2d = 100 * (_spec_epe(flow, target) + 0.5 * _spec_epe(upflow, target)).mean()
    torch.testing.assert_close(flow_loss(flow, upflow, target), expected_2d)
    flow, upflow, target = (torch.randn(8, 4, 84, 84, generator=g) for _ in range(3))
    t1, t2 = target[:, 2:4], target[:, 0:2]  # the graph's first list pairs with output 2:4 (side), second with 0:2
    expected_3d = 50 * (_spec_epe(flow[:, 2:4], t1) + 0.5 * _spec_epe(upflow[:, 2:4], t1)
                        + _spec_epe(flow[:, 0:2], t2) + 0.5 * _spec_epe(upflow[:, 0:2], t2)).mean()
    torch.testing.assert_close(flow_loss(flow, upflow, target), expected_3d)


def test_bad_shapes_raise():
    flow = torch.zeros(1, 2, 4, 4)
    with pytest.raises(ValueError, match="differ in shape"):
        flow_loss(flow, flow, torch.zeros(1, 4, 4, 4))
    with pytest.raises(ValueError, match="2 or 4"):
        flow_loss(torch.zeros(1, 3, 4, 4), torch.zeros(1, 3, 4, 4), torch.zeros(1, 3, 4, 4))
    with pytest.raises(ValueError, match="one \\(dx, dy\\) view"):
        epe(torch.zeros(1, 4, 4, 4), torch.zeros(1, 4, 4, 4))


def test_metrics_hand_computed():
    target = _pixels((0.0, 0.0), (0.05, 0.0), (3.0, 4.0), (0.0, 2.0))
    flow = _pixels((0.0, 1.0), (0.0, 0.0), (3.0, 3.0), (0.0, 2.0))
    # errors [1, 0.05, 1, 0]; |target| [0, 0.05, 5, 2]; moving (> 0.1 px): the last two pixels.
    m = flow_metrics(flow, target)
    assert m["epe"] == pytest.approx(2.05 / 4)
    assert m["epe_moving"] == pytest.approx(0.5)
    assert m["epe_zero"] == pytest.approx(7.05 / 4)
    assert m["epe_zero_moving"] == pytest.approx(3.5)
    assert m["moving_fraction"] == pytest.approx(0.5)
    m = flow_metrics(flow, target, moving_threshold=3.0)
    assert (m["epe_moving"], m["epe_zero_moving"], m["moving_fraction"]) == pytest.approx((1.0, 5.0, 0.25))


def test_metrics_3d_average_over_views_and_nan_without_motion():
    target = _pixels((0.0, 0.0, 6.0, 8.0))
    flow = _pixels((0.0, 1.0, 6.0, 8.0))
    m = flow_metrics(flow, target)
    assert m["epe"] == pytest.approx(0.5) and m["epe_moving"] == pytest.approx(0.0)
    assert m["epe_zero"] == pytest.approx(5.0) and m["moving_fraction"] == pytest.approx(0.5)
    m = flow_metrics(flow, torch.zeros_like(flow))
    assert math.isnan(m["epe_moving"]) and math.isnan(m["epe_zero_moving"]) and m["moving_fraction"] == 0.0
    with pytest.raises(ValueError, match="moving_threshold"):
        flow_metrics(flow, target, moving_threshold=-1.0)


def test_balanced_loss_weights_static_and_moving_pixels_equally():
    target = torch.zeros(1, 2, 2, 2)
    target[0, :, 0, 0] = torch.tensor([3.0, 4.0])  # the one moving pixel, |T| = 5
    flow = torch.zeros_like(target)
    flow[0, 1, 0, 1] = 1.0  # a static pixel predicted 1 px off
    upflow = torch.zeros_like(target)
    # Per pixel EPE(flow) + 0.5 EPE(upflow): moving 5 + 2.5 = 7.5; static [1, 0, 0].
    assert flow_loss(flow, upflow, target).item() == pytest.approx(100 * (7.5 + 1) / 4)
    assert flow_loss(flow, upflow, target, "balanced").item() == pytest.approx(100 * (1 / 3 + 7.5))
    # No moving pixel: the plain mean.
    assert flow_loss(flow, upflow, torch.zeros_like(target), "balanced").item() == pytest.approx(100 * 1 / 4)
    with pytest.raises(ValueError, match="balanced"):
        flow_loss(flow, upflow, target, "median")
