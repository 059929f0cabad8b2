"""Gradient-balanced focal (GBF) loss for training heatmap heads (UAVMOT ``004_1cca9724dae8e470.txt`` §3.4).

``GBF = W_b * W_s * L_Hm`` (Eq. 1) per heatmap pixel, where

* ``L_Hm`` is the CenterNet penalty-reduced pixel focal loss (the heatmap loss of LMOT
  ``002_4e0012e449358679.txt`` Eq. 1, alpha = 2, beta = 4), normalised by the number of objects;
* ``W_s = exp(-(w*h - mu)) + 1`` with ``mu = 5`` (Eq. 2) up-weights small objects; ``w*h`` is the
  area (in heatmap cells) of the object a pixel belongs to, and ``W_s = 1`` on background;
* ``W_b = pos_w * Hm + neg_w * (1 - Hm)`` (Eq. 3) with per-class ``pos_w``/``neg_w`` updated from
  the accumulated positive and negative gradient magnitudes, as in the equalization loss v2 the
  paper refers to ([29], Tan et al. 2021): ``r = G_pos / G_neg``,
  ``neg_w = 1 / (1 + exp(-gamma (r - mu_r)))``, ``pos_w = 1 + alpha_r (1 - neg_w)``
  (gamma = 12, mu_r = 0.8, alpha_r = 4).

Requires torch (``pip install 'trackkit[torch]'``); torch is imported when this module is.
"""
from __future__ import annotations

import torch
from torch import nn

__all__ = ["GBFLoss", "centernet_focal_terms", "small_object_weight"]


def centernet_focal_terms(pred: torch.Tensor, gt: torch.Tensor, alpha: float = 2.0, beta: float = 4.0,
                          eps: float = 1e-12) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-pixel CenterNet focal loss parts ``(positive, negative)`` for sigmoid scores ``pred``.

    Positive pixels are those with ``gt == 1`` (object centres); every other pixel is a negative
    down-weighted by ``(1 - gt)^beta`` near a centre.
    """
    pos = gt.eq(1).to(pred.dtype)
    p = pred.clamp(eps, 1 - eps)
    pos_term = -torch.log(p) * (1 - p).pow(alpha) * pos
    neg_term = -torch.log(1 - p) * p.pow(alpha) * (1 - gt).pow(beta) * (1 - pos)
    return pos_term, neg_term


def small_object_weight(area: torch.Tensor, mu: float = 5.0) -> torch.Tensor:
    """``W_s = exp(-(area - mu)) + 1`` where ``area > 0``, 1 elsewhere (UAVMOT Eq. 2)."""
    ws = torch.exp(-(area - mu)) + 1
    return torch.where(area > 0, ws, torch.ones_like(area))


class GBFLoss(nn.Module):
    """Gradient-balanced focal loss on heatmap logits ``(B, C, H, W)``.

    Args:
        num_classes: heatmap channels (one pair of balancing weights each).
        mu: the small-object area offset of ``W_s`` (5 in the paper).
        alpha, beta: focal-loss exponents (2 and 4, CenterNet/LMOT).
        adaptive: update ``pos_w``/``neg_w`` from gradient statistics while training; with False
            both stay 1 (then GBF with ``area=None`` is the plain CenterNet focal loss).
        gamma, mu_ratio, alpha_ratio: the EQL v2 mapping from gradient ratio to weights.

    ``forward(logits, gt, area=None)``: ``gt`` is the Gaussian target heatmap (1 at centres),
    ``area`` an optional ``(B, 1|C, H, W)`` map of the owning object's ``w*h`` (heatmap cells,
    0 on background).
    """

    def __init__(self, num_classes: int = 1, mu: float = 5.0, alpha: float = 2.0, beta: float = 4.0,
                 adaptive: bool = True, gamma: float = 12.0, mu_ratio: float = 0.8,
                 alpha_ratio: float = 4.0) -> None:
        super().__init__()
        self.num_classes = num_classes
        self.mu, self.alpha, self.beta = mu, alpha, beta
        self.adaptive = adaptive
        self.gamma, self.mu_ratio, self.alpha_ratio = gamma, mu_ratio, alpha_ratio
        self.register_buffer("pos_grad", torch.zeros(num_classes))
        self.register_buffer("neg_grad", torch.zeros(num_classes))

    def balance_weights(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Current per-class ``(pos_w, neg_w)``."""
        if not self.adaptive:
            one = torch.ones(self.num_classes, device=self.pos_grad.device)
            return one, one
        # before any negative gradient is seen the ratio is taken as 1 (no reweighting yet)
        ratio = torch.where(self.neg_grad > 0, self.pos_grad / self.neg_grad.clamp_min(1e-12),
                            torch.ones_like(self.pos_grad))
        neg_w = torch.sigmoid(self.gamma * (ratio - self.mu_ratio))
        pos_w = 1 + self.alpha_ratio * (1 - neg_w)
        return pos_w, neg_w

    def forward(self, logits: torch.Tensor, gt: torch.Tensor, area: torch.Tensor | None = None) -> torch.Tensor:
        if logits.shape != gt.shape or logits.dim() != 4 or logits.shape[1] != self.num_classes:
            raise ValueError(f"logits {tuple(logits.shape)} and gt {tuple(gt.shape)} must be "
                             f"(B, {self.num_classes}, H, W)")
        pred = torch.sigmoid(logits)
        pos_term, neg_term = centernet_focal_terms(pred, gt, self.alpha, self.beta)
        pos_w, neg_w = self.balance_weights()
        wb = pos_w.view(1, -1, 1, 1) * gt + neg_w.view(1, -1, 1, 1) * (1 - gt)
        ws = 1.0 if area is None else small_object_weight(area.to(pred.dtype), self.mu)
        num_pos = gt.eq(1).sum().clamp_min(1).to(pred.dtype)
        loss = ((pos_term + neg_term) * wb * ws).sum() / num_pos
        if self.adaptive and self.training:
            with torch.no_grad():
                # |d BCE / d logit| = |p - gt|, split into its positive and negative parts (EQL v2)
                g = (pred - gt).abs()
                self.pos_grad += (g * gt * wb).sum(dim=(0, 2, 3))
                self.neg_grad += (g * (1 - gt) * wb).sum(dim=(0, 2, 3))
        return loss
