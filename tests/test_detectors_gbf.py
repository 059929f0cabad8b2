"""GBF loss (UAVMOT §3.4): reduces to CenterNet's focal loss, W_s and W_b as in Eqs. 2-3, trains."""
from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from trackkit.detectors.losses import GBFLoss, small_object_weight


def _gaussian_target(C=2, H=24, W=32, centres=((0, 5, 6), (1, 20, 12), (0, 25, 18))):
    yy, xx = np.mgrid[0:H, 0:W]
    gt = np.zeros((1, C, H, W))
    for c, x, y in centres:
        gt[0, c] = np.maximum(gt[0, c], np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * 2.0 ** 2)))
    return torch.from_numpy(gt)


def _reference_focal(logits, gt, alpha=2, beta=4):
    """LMOT Eq. 1 written element by element."""
    p = 1 / (1 + np.exp(-logits))
    total, n = 0.0, 0
    for idx in np.ndindex(*gt.shape):
        c, q = gt[idx], p[idx]
        if c == 1:
            total += (1 - q) ** alpha * math.log(q)
            n += 1
        else:
            total += (1 - c) ** beta * q ** alpha * math.log(1 - q)
    return -total / max(n, 1)


def test_non_adaptive_without_area_is_centernet_focal_loss():
    gt = _gaussian_target()
    logits = torch.from_numpy(np.random.default_rng(0).normal(size=gt.shape))
    loss = GBFLoss(num_classes=2, adaptive=False)(logits, gt)
    assert loss.item() == pytest.approx(_reference_focal(logits.numpy(), gt.numpy()), rel=1e-9)


def test_small_object_weight_eq2():
    area = torch.tensor([0.0, 1.0, 5.0, 9.0, 400.0], dtype=torch.float64)
    ws = small_object_weight(area, mu=5.0)
    expected = [1.0, math.exp(4) + 1, 2.0, math.exp(-4) + 1, 1.0]
    np.testing.assert_allclose(ws.numpy(), expected, rtol=1e-12)
    # a small object's pixels weigh more than the same pixels of a large one
    gt = _gaussian_target(C=1, centres=((0, 10, 10),))
    logits = torch.zeros_like(gt)
    f = GBFLoss(1, adaptive=False)
    small = f(logits, gt, area=(gt > 0.01).double() * 2.0)
    large = f(logits, gt, area=(gt > 0.01).double() * 100.0)
    assert small.item() > large.item() == pytest.approx(f(logits, gt).item(), rel=1e-12)


def test_adaptive_weights_favour_the_rare_class():
    """A class with few positives accumulates small positive gradients: its negatives are down-weighted."""
    gt = _gaussian_target(C=2, centres=((0, 5, 6), (0, 20, 12), (0, 25, 18), (0, 12, 20), (1, 28, 4)))
    logits = torch.zeros(gt.shape, dtype=torch.float64, requires_grad=True)
    f = GBFLoss(num_classes=2)
    pos_w, neg_w = f.balance_weights()
    np.testing.assert_allclose(neg_w.numpy(), 1 / (1 + math.exp(-12 * 0.2)))  # ratio 1 before any update
    opt = torch.optim.SGD([logits], lr=0.5)
    losses = []
    for _ in range(30):
        opt.zero_grad()
        loss = f(logits, gt)
        loss.backward()
        opt.step()
        losses.append(loss.item())
    pos_w, neg_w = f.balance_weights()
    ratio = (f.pos_grad / f.neg_grad).numpy()
    np.testing.assert_allclose(neg_w.numpy(), 1 / (1 + np.exp(-12 * (ratio - 0.8))), rtol=1e-9)
    np.testing.assert_allclose(pos_w.numpy(), 1 + 4 * (1 - neg_w.numpy()), rtol=1e-9)
    assert ratio[1] < ratio[0] and neg_w[1] < neg_w[0] and pos_w[1] > pos_w[0]
    assert losses[-1] < 0.5 * losses[0]
    # in eval mode the statistics are frozen
    f.eval()
    before = f.pos_grad.clone()
    f(logits.detach(), gt)
    assert torch.equal(before, f.pos_grad)


def test_shape_error():
    with pytest.raises(ValueError, match="must be"):
        GBFLoss(2)(torch.zeros(1, 1, 4, 4), torch.zeros(1, 1, 4, 4))
