"""Decode time per frame: CenterNet heads at 152x272 (FairMOT's 608x1088 input) and 900 PETR queries.

Times only the decoders (``trackkit.detectors.decode_centernet`` / ``decode_petr``: peak extraction,
top-K, gathers, box assembly), not the network, on synthetic head outputs: a heatmap of background
logits with ``--objects`` Gaussian peaks, random size/offset/ID heads; PETR logits for 10 classes.
With torch installed, CenterNet's own torch decode (max_pool2d + topk + gather, CPU) is timed on the
same arrays for comparison (one intra-op thread, like the NumPy code).

    python benchmarks/decode_speed.py [--repeat 200] [--json OUT]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from trackkit.detectors import CenterNetConfig, PetrConfig, decode_centernet, decode_petr


def _heads(H: int, W: int, objects: int, id_dim: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W]
    prob = np.full((H, W), 1e-3)
    for x, y in zip(rng.integers(0, W, objects), rng.integers(0, H, objects)):
        prob = np.maximum(prob, rng.uniform(0.2, 0.95) * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / 4.0))
    prob = np.clip(prob + rng.uniform(0, 1e-3, prob.shape), 1e-6, 1 - 1e-6)
    hm = np.log(prob / (1 - prob)).astype(np.float32)[None, None]
    wh = rng.uniform(2, 40, (1, 2, H, W)).astype(np.float32)
    reg = rng.uniform(0, 1, (1, 2, H, W)).astype(np.float32)
    ids = rng.normal(size=(1, id_dim, H, W)).astype(np.float32) if id_dim else None
    return hm, wh, reg, ids


def _time(fn, repeat: int) -> tuple[float, float]:
    fn()  # warm-up
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    ts = np.asarray(ts) * 1e3
    return float(np.median(ts)), float(np.percentile(ts, 90))


def _torch_centernet(hm, wh, reg, K):
    import torch
    import torch.nn.functional as F

    h, w_, r = torch.from_numpy(hm), torch.from_numpy(wh), torch.from_numpy(reg)

    def run():
        heat = torch.sigmoid(h)
        keep = (F.max_pool2d(heat, 3, 1, 1) == heat).float()
        heat = heat * keep
        B, _C, H, W = heat.shape
        _scores, inds = torch.topk(heat.view(B, -1), K)
        pos = inds % (H * W)
        ys, xs = (pos // W).float(), (pos % W).float()
        g = lambda f: torch.gather(f.view(B, f.shape[1], -1), 2, pos.unsqueeze(1).expand(-1, f.shape[1], -1))
        s, o = g(w_), g(r)
        cx, cy = xs + o[:, 0], ys + o[:, 1]
        return torch.stack([cx - s[:, 0] / 2, cy - s[:, 1] / 2, cx + s[:, 0] / 2, cy + s[:, 1] / 2], 2) * 4

    return run


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--objects", type=int, default=60, help="Gaussian peaks in the synthetic heatmap")
    ap.add_argument("--json", default=None, help="write the records as a JSON list")
    args = ap.parse_args(argv)
    records = []
    H, W = 152, 272
    for id_dim, top_k in ((0, 128), (128, 128), (128, 500)):
        hm, wh, reg, ids = _heads(H, W, args.objects, id_dim)
        cfg = CenterNetConfig(top_k=top_k, score_threshold=0.1)
        n = len(decode_centernet(hm, wh, reg, None, ids, cfg)[0].scores)
        med, p90 = _time(lambda hm=hm, wh=wh, reg=reg, ids=ids, cfg=cfg: decode_centernet(hm, wh, reg, None, ids, cfg),
                         args.repeat)
        records.append({"decoder": "centernet", "impl": "trackkit numpy", "output": f"1x1x{H}x{W}",
                            "heads": "hm,wh,reg" + (f",id{id_dim}" if id_dim else ""), "top_k": top_k,
                            "detections": n, "ms_median": round(med, 3), "ms_p90": round(p90, 3)})
    try:
        import torch

        torch.set_num_threads(1)  # a fair single-thread comparison (the NumPy decode is single-threaded)
        hm, wh, reg, _ = _heads(H, W, args.objects, 0)
        med, p90 = _time(_torch_centernet(hm, wh, reg, 128), args.repeat)
        records.append({"decoder": "centernet", "impl": "CenterNet torch decode (CPU)", "output": f"1x1x{H}x{W}",
                            "heads": "hm,wh,reg", "top_k": 128, "detections": 128, "ms_median": round(med, 3),
                            "ms_p90": round(p90, 3)})
    except ImportError:
        pass
    rng = np.random.default_rng(1)
    Q, C = 900, 10
    logits = rng.normal(-4, 2, (1, Q, C)).astype(np.float32)
    preds = np.concatenate([rng.uniform(0, 1, (1, Q, 2)), rng.normal(0.5, 0.5, (1, Q, 2)), rng.uniform(0, 1, (1, Q, 1)),
                            rng.normal(0.3, 0.3, (1, Q, 1)), rng.uniform(-1, 1, (1, Q, 2)), rng.normal(0, 2, (1, Q, 2))],
                           axis=2).astype(np.float32)
    feats = rng.normal(size=(1, Q, 256)).astype(np.float32)
    for f, name in ((None, "cls,bbox"), (feats, "cls,bbox,query_feats256")):
        cfg = PetrConfig(max_num=300)
        n = len(decode_petr(logits, preds, f, cfg)[0].scores)
        med, p90 = _time(lambda f=f, cfg=cfg: decode_petr(logits, preds, f, cfg), args.repeat)
        records.append({"decoder": "petr", "impl": "trackkit numpy", "output": f"1x{Q}x{C} + 1x{Q}x10",
                            "heads": name, "top_k": 300, "detections": n, "ms_median": round(med, 3), "ms_p90": round(p90, 3)})
    cols = ["decoder", "impl", "output", "heads", "top_k", "detections", "ms_median", "ms_p90"]
    widths = [max(len(c), *(len(str(r[c])) for r in records)) for c in cols]
    print("| " + " | ".join(c.ljust(w) for c, w in zip(cols, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in records:
        print("| " + " | ".join(str(r[c]).ljust(w) for c, w in zip(cols, widths)) + " |")
    if args.json:
        from trackkit._atomic import write_json

        write_json(args.json, records)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
