#!/usr/bin/env python
"""How fast can SORT's frame be in NumPy at all? A lower-bound study, not a tracker.

``FusedSORT`` below is SORT's whole frame (input check, predict, IoU, SORT's shortcut or
``lap.lapjv``, Kalman update, birth, report, deletion) written as one function with the fewest
NumPy calls we could manage: field-major tables, the compact covariance, no configuration, no
composition, no ``Detections``/``Tracks`` objects. It gives the same output as ``trackkit.sort``
(checked here, frame by frame), so its time is an estimate of the floor that any pure-NumPy
SORT pays per frame on this machine: at a few detections per frame that floor is the fixed
cost of ~110 NumPy calls, not arithmetic. The library keeps its structure (``trackkit/trackers``)
and is measured against this floor and against the peers in ``speed_2d.py``.

    python benchmarks/numpy_floor.py [--data ROOT] [--seqs A,B] [--repeat 3] [--json OUT]

``--json`` records: ``{tracker, dataset, us_per_frame, frames}`` for ``numpy-floor.sort`` and
``trackkit.sort`` (same process, interleaved passes, process CPU clock, best pass).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import lap
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from speed_2d import load_mot_sequences

from trackkit.geometry.boxes2d import xyxy_to_xysr_t
from trackkit.paths import data_root
from trackkit.trackers import SORT

# float rows: 0-6 state (u v s r u' v' s'), 7-10 measured variances, 11-13 pos/vel covariances,
# 14-16 velocity variances, 17 score; int rows: id, hits, streak, time since update, age, det row
_Q_MEAS = np.array([[1.0], [1.0], [1.0], [1.0]])
_Q_VEL = np.array([[0.01], [0.01], [0.0001]])
_R = np.array([[1.0], [1.0], [10.0], [10.0]])
_F0 = np.zeros((18, 1))
_F0[7:11] = 10.0
_F0[14:17] = 10000.0


class FusedSORT:
    """SORT (max_age 1, min_hits 3, IoU 0.3) in one function; see the module docstring."""

    def __init__(self) -> None:
        self.F = np.zeros((18, 0))
        self.I = np.zeros((6, 0), dtype=np.int64)
        self.next_id, self.frame = 1, 0

    def update_array(self, d: np.ndarray) -> np.ndarray:
        self.frame += 1
        F, I = self.F, self.I
        n, m = d.shape[0], F.shape[1]
        D = np.ascontiguousarray(d.T)
        if n:
            w = D[2:4] - D[0:2]
            if not (math.isfinite(D.sum()) and w.min() >= 0):
                raise ValueError("bad detections")
        with np.errstate(invalid="ignore", divide="ignore"):
            if m:
                shrink = (F[6] + F[2]) <= 0
                if np.count_nonzero(shrink):
                    F[6, shrink] = 0.0
                F[0:3] += F[4:7]
                t = F[7:10] + F[11:14]
                F[11:14] += F[14:17]
                np.add(t, F[11:14], out=F[7:10])
                F[7:11] += _Q_MEAS
                F[14:17] += _Q_VEL
                np.multiply(I[2], I[3] == 0, out=I[2])
                I[3:5] += 1
                B = _boxes(F)
                if not math.isfinite(B.sum()):
                    keep = np.isfinite(B).all(0)
                    F, I, B = F[:, keep], I[:, keep], B[:, keep]
                    m = F.shape[1]
            unmatched = np.arange(n)
            if n and m:
                lo = np.maximum(D[0:2, :, None], B[0:2, None, :])
                hi = np.minimum(D[2:4, :, None], B[2:4, None, :])
                hi -= lo
                np.maximum(hi, 0.0, out=hi)
                inter = hi[0] * hi[1]
                ad = w[0] * w[1]
                wt = B[2:4] - B[0:2]
                union = ad[:, None] + wt[0] * wt[1]
                union -= inter
                iou = np.divide(inter, union, out=inter)
                ri, ci = (iou > 0.3).nonzero()
                k = ri.shape[0]
                assigned = np.zeros(n, dtype=bool)
                if k and len(set(ri.tolist())) == k == len(set(ci.tolist())):
                    assigned[ri] = True
                    unmatched = (~assigned).nonzero()[0]
                else:
                    _, x, _ = lap.lapjv(-iou, extend_cost=True)
                    r = (x >= 0).nonzero()[0]
                    c = x[r]
                    ok = iou[r, c] >= 0.3
                    assigned[r] = True
                    unmatched = np.concatenate(((~assigned).nonzero()[0], r[~ok]))
                    ri, ci = r[ok], c[ok]
                if ri.shape[0]:
                    DK, FK = D[:, ri], F[:, ci]
                    z = xyxy_to_xysr_t(DK[:4])
                    pmm, pv = FK[7:11], FK[11:14]
                    inv = pmm + _R
                    np.divide(1.0, inv, out=inv)
                    gain = pmm * inv
                    y = z - FK[0:4]
                    kv = pv * inv[0:3]
                    FK[4:7] += kv * y[0:3]
                    FK[0:4] += gain * y
                    cross = (pv - gain[0:3] * pv) + (pv - kv * pmm[0:3])
                    FK[14:17] -= kv * pv
                    pmm -= gain * pmm
                    np.multiply(cross, 0.5, out=FK[11:14])
                    FK[17] = DK[4]
                    F[:, ci] = FK
                    IK = I[:, ci]
                    IK[1:3] += 1
                    IK[3] = 0
                    IK[5] = ri
                    I[:, ci] = IK
            u = unmatched.shape[0]
            if u:
                DU = D[:, unmatched]
                Fn = np.empty((18, u))
                Fn[:] = _F0
                Fn[0:4] = xyxy_to_xysr_t(DU[:4])
                Fn[4:7] = 0.0
                Fn[17] = DU[4]
                In = np.zeros((6, u), dtype=np.int64)
                In[0] = np.arange(self.next_id, self.next_id + u)
                In[5] = unmatched
                self.next_id += u
                F, I = np.concatenate((F, Fn), axis=1), np.concatenate((I, In), axis=1)
            report = I[3] < 1
            if self.frame > 3:
                report &= I[2] >= 3
            rows = report.nonzero()[0]
            FR, IR = F[:, rows], I[:, rows]
            out = np.empty((8, rows.shape[0]))
            out[0:4] = _boxes(FR)
            out[4], out[5], out[6], out[7] = IR[0], FR[17], 0.0, IR[5]
            dead = I[3] > 1
            if np.count_nonzero(dead):
                keep = ~dead
                F, I = F[:, keep], I[:, keep]
        self.F, self.I = F, I
        return out.T


def _boxes(F: np.ndarray) -> np.ndarray:
    half = np.empty((2, F.shape[1]))
    np.sqrt(F[2] * F[3], out=half[0])
    np.divide(F[2], half[0], out=half[1])
    half /= 2.0
    out = np.empty((4, F.shape[1]))
    np.subtract(F[0:2], half, out=out[0:2])
    np.add(F[0:2], half, out=out[2:4])
    return out


def run_pass(cls, sequences) -> tuple[float, list[np.ndarray]]:
    total, outs = 0, []
    for frames in sequences.values():
        tracker = cls()
        for d in frames:
            t0 = time.process_time_ns()
            o = tracker.update_array(d)
            total += time.process_time_ns() - t0
            outs.append(o)
    return total, outs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="MOT root (default $TRACKKIT_DATA/mot15)")
    ap.add_argument("--seqs", default=None, help="comma-separated sequences (default: all)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    root = Path(args.data) if args.data else data_root() / "mot15"
    seqs = load_mot_sequences(root, args.seqs.split(",") if args.seqs else None)
    frames = sum(len(f) for f in seqs.values())
    contenders = {"numpy-floor.sort": FusedSORT, "trackkit.sort": SORT}
    best = {name: math.inf for name in contenders}
    outputs = {}
    for name, cls in contenders.items():  # warm-up
        run_pass(cls, seqs)
    for _ in range(args.repeat):
        for name, cls in contenders.items():
            ns, outputs[name] = run_pass(cls, seqs)
            best[name] = min(best[name], ns)
    same = all(a.shape == b.shape and np.array_equal(a[:, :5], b[:, :5]) and np.array_equal(a[:, 7], b[:, 7])
               for a, b in zip(outputs["numpy-floor.sort"], outputs["trackkit.sort"]))
    records = [{"tracker": name, "dataset": "mot15", "us_per_frame": best[name] / frames / 1e3, "frames": frames}
               for name in contenders]
    print(f"{'tracker':<20}{'us/frame':>10}   ({frames} frames, {len(seqs)} sequences, best of {args.repeat})")
    for r in records:
        print(f"{r['tracker']:<20}{r['us_per_frame']:10.1f}")
    print(f"same boxes, ids, det_index as trackkit.sort in every frame: {same}")
    if args.json:
        from trackkit._atomic import write_json

        write_json(args.json, records)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
