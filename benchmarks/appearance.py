"""Appearance in ``lmot`` / ``sort`` (issue 16, point 3): with and without the embedding cost.

The MOT15 files here have no images, so appearance is measured on the synthetic moving-camera
scenes (:mod:`trackkit.datasets.synthetic`), which render their frames. Every scenario x seed is
generated and written in MOTChallenge layout; each frame is rendered once and the detections get
embeddings from

* ``hist``: colour histograms of the boxes (:class:`trackkit.detectors.reid.HistogramReID`);
* ``reid``: a small ReID network this script builds as ONNX (mean colour of a 4 x 2 grid of the
  32 x 16 crop, 24-dim), run on the crops by :class:`trackkit.detectors.reid.ReIDModel`
  (onnxruntime): the ``--reid MODEL`` path end to end.

Trackers (``lmot``/``sort`` defaults, with ``appearance_fusion`` = ``min`` (BoT-SORT's rule) or
``weighted``, every other setting at its default; the ``botsort`` preset with the frames, i.e.
with ECC camera-motion compensation, without and with embeddings) read the same detections;
results are scored with ``trackkit.eval`` (MOTA, IDF1, IDs, HOTA).

    python benchmarks/appearance.py --seeds 1,2,3 --json appearance.json
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from trackkit.datasets.synthetic import SCENARIOS, moving_camera_scene, scenario
from trackkit.detectors.reid import HistogramReID, ReIDConfig, ReIDModel, attach_embeddings
from trackkit.eval.mot import evaluate_mot
from trackkit.io.mot import iter_mot_detections, write_mot_results
from trackkit.trackers import make_tracker

# name -> (tracker, overrides, embeddings source or None, frames passed to update)
VARIANTS = {
    "lmot": ("lmot", {}, None, False),
    "lmot+hist(min)": ("lmot", {"appearance_fusion": "min"}, "hist", False),
    "lmot+hist(weighted)": ("lmot", {"appearance_fusion": "weighted"}, "hist", False),
    "lmot+reid(min)": ("lmot", {"appearance_fusion": "min"}, "reid", False),
    "lmot+reid(weighted)": ("lmot", {"appearance_fusion": "weighted"}, "reid", False),
    # appearance consulted for every pair, overlapping or not (IoU gate off)
    "lmot+reid(min-nogate)": ("lmot", {"appearance_fusion": "min", "appearance_iou_gate": 1.0}, "reid", False),
    "sort": ("sort", {}, None, False),
    "sort+hist(min)": ("sort", {"appearance_fusion": "min"}, "hist", False),
    # BoT-SORT preset with the frames (ECC camera-motion compensation), without / with embeddings
    "botsort(cmc)": ("botsort", {}, None, True),
    "botsort(cmc)+hist": ("botsort", {}, "hist", True),
    "botsort(cmc)+reid": ("botsort", {}, "reid", True),
    "bytetrack": ("bytetrack", {}, None, False),
}
DEFAULT = ("lmot,lmot+hist(min),lmot+hist(weighted),lmot+reid(min),lmot+reid(weighted),sort,sort+hist(min),"
           "bytetrack,botsort(cmc),botsort(cmc)+hist,botsort(cmc)+reid")
CROP = (32, 16)


def build_tiny_reid(path: Path) -> Path:
    """The benchmark's ReID network as ONNX: AveragePool to a 4 x 2 grid, flattened (24-dim)."""
    import onnx
    from onnx import TensorProto, helper

    h, w = CROP
    nodes = [helper.make_node("AveragePool", ["image"], ["pooled"], kernel_shape=[h // 4, w // 2],
                              strides=[h // 4, w // 2]),
             helper.make_node("Flatten", ["pooled"], ["embedding"], axis=1)]
    graph = helper.make_graph(nodes, "tiny_reid",
                              [helper.make_tensor_value_info("image", TensorProto.FLOAT, [None, 3, h, w])],
                              [helper.make_tensor_value_info("embedding", TensorProto.FLOAT, [None, 24])])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.save(model, str(path))
    return path


def run_scene(name: str, seed: int, variants: list[str], workdir: Path, embedders: dict,
              frames: int | None) -> list[dict]:
    cfg = scenario(name, **({} if frames is None else {"n_frames": frames}))
    scene = moving_camera_scene(cfg, seed)
    seq = scene.write(workdir, f"{name}-{seed}")
    built = {v: make_tracker(VARIANTS[v][0], **VARIANTS[v][1]) for v in variants}
    sources = {VARIANTS[v][2] for v in variants} - {None}
    results: dict[str, list] = {v: [] for v in variants}
    elapsed = dict.fromkeys(variants, 0.0)
    emb_time = dict.fromkeys(sources, 0.0)
    for frame, dets in iter_mot_detections(seq / "det" / "det.txt", last=scene.n_frames):
        image = scene.render(frame) if sources or any(VARIANTS[v][3] for v in variants) else None
        with_emb = {}
        for s in sources:
            t0 = time.perf_counter()
            with_emb[s] = attach_embeddings(dets, embedders[s](image, dets.boxes) if len(dets) else None)
            emb_time[s] += time.perf_counter() - t0
        for v, tracker in built.items():
            d = dets if VARIANTS[v][2] is None else with_emb[VARIANTS[v][2]]
            t0 = time.perf_counter()
            out = tracker.update(d, image if VARIANTS[v][3] else None)
            elapsed[v] += time.perf_counter() - t0
            results[v].append((frame, out))
    records = []
    for v in variants:
        pred = seq / f"{v}.txt"
        write_mot_results(pred, results[v])
        m = evaluate_mot(seq / "gt" / "gt.txt", pred, num_frames=scene.n_frames)
        src = VARIANTS[v][2]
        records.append({"tracker": v, "scenario": name, "seed": seed, "MOTA": round(m["MOTA"], 2),
                        "IDF1": round(m["IDF1"], 2), "IDs": int(m["IDs"]), "HOTA": round(m["HOTA"], 2),
                        "frames": scene.n_frames,
                        "fps_tracker": round(scene.n_frames / max(elapsed[v], 1e-9), 1),
                        "ms_embed_per_frame": None if src is None else
                        round(emb_time[src] / scene.n_frames * 1e3, 2)})
    return records


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="1,2,3", help="comma-separated scene seeds")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS), help=f"from {', '.join(SCENARIOS)}")
    ap.add_argument("--trackers", default=DEFAULT, help=f"from {', '.join(VARIANTS)}")
    ap.add_argument("--frames", type=int, default=None, help="override the scenes' frame count")
    ap.add_argument("--json", type=Path, default=None, help="write the records here")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",") if s]
    names = [s for s in args.scenarios.split(",") if s]
    variants = [t for t in args.trackers.split(",") if t]
    for v in variants:
        if v not in VARIANTS:
            ap.error(f"unknown tracker {v!r}; choose from {', '.join(VARIANTS)}")
    for n in names:
        if n not in SCENARIOS:
            ap.error(f"unknown scenario {n!r}")
    records: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        embedders = {"hist": HistogramReID()}
        if any(VARIANTS[v][2] == "reid" for v in variants):
            embedders["reid"] = ReIDModel(build_tiny_reid(Path(tmp) / "tiny_reid.onnx"),
                                          ReIDConfig(input_size=CROP, batch_size=0), device="cpu")
        for name in names:
            for seed in seeds:
                records += run_scene(name, seed, variants, Path(tmp), embedders, args.frames)
                print(f"  done {name} seed {seed}", file=sys.stderr)
    print(f"seeds {seeds}; mean over seeds (IDs summed)")
    print(f"{'scenario':14s} {'tracker':20s} {'MOTA':>6s} {'IDF1':>6s} {'IDs':>5s} {'HOTA':>6s} {'emb ms/fr':>9s}")
    for name in [*names, "ALL"]:
        for v in variants:
            rows = [r for r in records if r["tracker"] == v and (name == "ALL" or r["scenario"] == name)]
            ms = "-" if rows[0]["ms_embed_per_frame"] is None else \
                f"{np.mean([r['ms_embed_per_frame'] for r in rows]):.2f}"
            print(f"{name:14s} {v:20s} {np.mean([r['MOTA'] for r in rows]):6.1f} "
                  f"{np.mean([r['IDF1'] for r in rows]):6.1f} {sum(r['IDs'] for r in rows):5d} "
                  f"{np.mean([r['HOTA'] for r in rows]):6.1f} {ms:>9s}")
    if args.json is not None:
        from trackkit._atomic import write_json

        write_json(args.json, records)
    return 0


if __name__ == "__main__":
    sys.exit(main())
