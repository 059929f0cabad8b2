"""Human size priors: plausible 3D box sizes per class, used to discard candidates before scoring.

MATNet's human-ware correlation head "filters the coarse candidates by immediately discarding the
oversized ones" (``001_f8dfbac51ce42990.txt`` §III-C). The paper gives no numbers; the ranges
below are ours, from first principles checked against the KITTI labels of the 10 training
sequences here (0000 0002 0003 0004 0005 0007 0009 0011 0017 0020) and the PointRCNN boxes of
those sequences. Sizes are the toolkit's ``l`` (along the heading), ``w`` (across), ``h``
(vertical), metres.

Observed (min / 1st pct / median / 99th pct / max):

============  ==========================  ==============================
class          KITTI labels (1346 / 529)   PointRCNN boxes (6648 / 2467)
============  ==========================  ==============================
Pedestrian l   0.20 / 0.20 / 0.67 / 1.09   0.42 / 0.55 / 0.78 / 0.98 / 1.07
Pedestrian w   0.38 / 0.39 / 0.60 / 0.89   0.54 / 0.58 / 0.64 / 0.77 / 0.83
Pedestrian h   1.49 / 1.49 / 1.71 / 1.96   1.20 / 1.44 / 1.70 / 1.86 / 2.05
Cyclist l      1.44 / 1.44 / 1.65 / 1.93   1.57 / 1.62 / 1.72 / 1.91 / 2.01
Cyclist w      0.34 / 0.34 / 0.57 / 0.88   0.40 / 0.48 / 0.59 / 0.76 / 0.90
Cyclist h      1.60 / 1.60 / 1.74 / 1.86   1.56 / 1.62 / 1.70 / 1.81 / 1.89
============  ==========================  ==============================

Ranges (first principles, wider than both columns so no labelled person is ever discarded):

* Pedestrian: ``h`` 1.0-2.2 m (a child of ~5 years to the tallest adults plus a raised arm /
  hat margin; KITTI's shortest standing labels are 1.49 m), ``w`` 0.3-1.2 m (shoulder width
  0.35-0.5 m, arms, bags, a pushed pram), ``l`` 0.2-1.5 m (a standing body is ~0.25 m deep, a
  long stride or a trolley ~1.2 m).
* Cyclist (rider + bicycle): ``l`` 1.0-2.5 m (child bikes ~1.1 m, adult bikes 1.6-1.9 m, a
  tandem / trailer margin), ``w`` 0.3-1.2 m (handlebar 0.4-0.8 m plus the rider's elbows),
  ``h`` 1.2-2.3 m (a child on a small bike to an upright adult on a large frame).

The priors are a hard gate, not a score: outside any range the candidate is dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["HUMAN_PRIORS", "SizePrior", "prior_mask", "size_prior"]


@dataclass(frozen=True)
class SizePrior:
    """Inclusive ``(low, high)`` ranges of a class's box length, width and height (metres)."""

    l: tuple[float, float]
    w: tuple[float, float]
    h: tuple[float, float]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` arrays over ``(l, w, h)``."""
        return (np.array([self.l[0], self.w[0], self.h[0]], dtype=np.float64),
                np.array([self.l[1], self.w[1], self.h[1]], dtype=np.float64))

    def contains(self, boxes3d: np.ndarray) -> np.ndarray:
        """Mask of ``(N, 7)`` boxes whose ``l, w, h`` are all within the ranges."""
        return prior_mask(boxes3d, self)


HUMAN_PRIORS: dict[str, SizePrior] = {
    "Pedestrian": SizePrior(l=(0.2, 1.5), w=(0.3, 1.2), h=(1.0, 2.2)),
    "Cyclist": SizePrior(l=(1.0, 2.5), w=(0.3, 1.2), h=(1.2, 2.3)),
}


def size_prior(class_name: str) -> SizePrior:
    """The documented prior of ``class_name`` (``Pedestrian``, ``Cyclist``; ``Person_sitting``
    and ``Person`` use the pedestrian ranges)."""
    key = {"Person_sitting": "Pedestrian", "Person": "Pedestrian"}.get(class_name, class_name)
    try:
        return HUMAN_PRIORS[key]
    except KeyError:
        raise InputError(f"no human size prior for class {class_name!r}; known: {sorted(HUMAN_PRIORS)}",
                         field="class_name") from None


def prior_mask(boxes3d: np.ndarray, prior: SizePrior) -> np.ndarray:
    """``(N,)`` bool: rows of ``boxes3d (N, 7)`` whose ``l, w, h`` lie within ``prior``."""
    sizes = np.asarray(boxes3d, dtype=np.float64).reshape(-1, 7)[:, 3:6]
    lo, hi = prior.bounds()
    return ((sizes >= lo) & (sizes <= hi)).all(axis=1)
