"""Regenerate the example pictures under ``docs/pictures/`` from the shared data folder.

    python examples/make_pictures.py [--data DATA_ROOT] [--out docs/pictures]

``DATA_ROOT`` defaults to ``$TRACKKIT_DATA``, else ``../shared/data``. Pictures:

* ``overlay_crowd.png``: a crowded frame of the synthetic moving-camera scene ``mixed_small``
  with 220 objects (its ground-truth boxes as tracks): labels never overlap, stay inside the image,
  move around their box (leader line) or are left out when there is no room. The frame's top right
  part is drawn (boxes shifted with it), to keep the file small.
* ``bev_nuscenes.png``: CenterPoint detections of nuScenes scene-0003 tracked with ``ab3d`` (Car,
  Pedestrian, Cyclist), bird's-eye view of the tracks at frame 20 in the window fitted to the
  whole scene: grid in metres, scale bar, class legend, non-overlapping id labels.
* ``bev_kitti.png``: AB3DMOT's reference results on KITTI 0000, frame 40, coloured by id.
* ``hota_alpha.png``: ``lmot`` on the MOT15 sequences with ground truth; combined HOTA / DetA /
  AssA / LocA and HOTA per sequence, the tracker named.
* ``sMOTA_recall_Pedestrian.png``: AB3DMOT's reference results on the KITTI sequences here; two
  recall points tie at the best MOTA (one threshold serves both), and the dot sits where the
  evaluator's best-threshold pass is (its measured recall), not at the first of the tie.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from trackkit.paths import data_root

HERE = Path(__file__).resolve().parent.parent


def overlay_crowd(out: Path) -> None:
    from trackkit.datasets.synthetic import moving_camera_scene, scenario
    from trackkit.viz import draw_tracks

    scene = moving_camera_scene(scenario("mixed_small", n_objects=220, n_frames=21), seed=0)
    f = 20
    img = scene.render(f)
    g = scene.gt[scene.gt[:, 0] == f]
    # the top-right part of the frame, boxes moved with it: a crowd and two image edges, small file
    H, W = img.shape[:2]
    x0, y1 = W // 2 - 60, H // 2 + 30
    crop = np.ascontiguousarray(img[:y1, x0:])
    boxes = g[:, 2:6] - [x0, 0, x0, 0]
    keep = (boxes[:, 2] > 0) & (boxes[:, 1] < y1)
    drawn = draw_tracks(crop, boxes[keep], g[keep, 1].astype(int))
    cv2.imwrite(str(out / "overlay_crowd.png"), drawn, [cv2.IMWRITE_PNG_COMPRESSION, 9])


def bev_nuscenes(data: Path, out: Path) -> None:
    from trackkit.core import Tracks
    from trackkit.io.nuscenes import CENTERPOINT_CLASS_NAMES, read_centerpoint
    from trackkit.trackers.run3d import make_tracker_3d, track_kitti_file
    from trackkit.viz import draw_bev
    from trackkit.viz.bev_tracks import fit_view

    table = read_centerpoint(data / "nuscenes_centerpoint" / "val" / "scene-0003.txt")
    table = table.subset(table.scores >= 0.4)
    per_class = []
    for cls in ("Car", "Pedestrian", "Cyclist"):
        per_class.append(track_kitti_file(make_tracker_3d("ab3d", cls), table.of_type(cls)))
    # one id space over the classes: renumber (class, id) in order of appearance
    lut: dict[tuple[int, int], int] = {}
    results = []
    for rows in zip(*per_class):
        f = rows[0][0]
        parts = [t for _, t in rows if len(t)]
        if not parts:
            results.append((f, Tracks.empty(with_3d=True)))
            continue
        ids = np.concatenate([[lut.setdefault((c, int(i)), len(lut) + 1) for i in t.ids]
                              for c, t in enumerate(parts)]).astype(np.int64)
        cat = {k: np.concatenate([getattr(t, k) for t in parts])
               for k in ("boxes", "scores", "classes", "states", "det_index", "boxes3d")}
        results.append((f, Tracks(ids=ids, **cat)))
    f, t = results[20]
    img = draw_bev(t.boxes3d, t.ids, frame="camera", classes=t.classes, class_names=CENTERPOINT_CLASS_NAMES,
                   view=fit_view(results, "camera"), title=f"nuScenes scene-0003, ab3d tracks, frame {f}")
    cv2.imwrite(str(out / "bev_nuscenes.png"), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])


def bev_kitti(data: Path, out: Path) -> None:
    from trackkit.io.kitti import read_kitti_results
    from trackkit.viz import draw_bev

    t = read_kitti_results(data / "kitti" / "reference" / "ab3dmot_train" / "0000.txt")
    part = t.by_frame()[40]
    img = draw_bev(part.boxes3d, part.ids, frame="camera", classes=part.types,
                   title="KITTI 0000 #40")
    cv2.imwrite(str(out / "bev_kitti.png"), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])


def hota_alpha(data: Path, out: Path) -> None:
    from trackkit import make_tracker, track_mot_file
    from trackkit.eval import engine
    from trackkit.eval.mot import evaluate_sequence
    from trackkit.eval.plots import plot_hota_alpha
    from trackkit.io.mot import find_sequences

    raws = {}
    for name, seq in find_sequences(data / "mot15").items():
        if seq.gt is None:
            continue
        res = track_mot_file(make_tracker("lmot"), seq.det)
        raws[name] = evaluate_sequence(seq.gt, res, raw=True, name=name, metrics="hota")
    combined = engine.combine(list(raws.values()))
    plot_hota_alpha(combined["hota"], out / "hota_alpha.png", "MOT15, 5 sequences", tracker="lmot",
                    sequences={k: v["hota"] for k, v in raws.items()})


def smota_recall(data: Path, out: Path) -> None:
    from trackkit.eval.kitti import evaluate_kitti
    from trackkit.eval.plots import plot_recall_curve

    res = evaluate_kitti(data / "kitti" / "train" / "label", data / "kitti" / "reference" / "ab3dmot_train",
                         "Pedestrian")
    best = res["combined"]["Pedestrian"]
    plot_recall_curve(best["curve"], out / "sMOTA_recall_Pedestrian.png", "KITTI train, Pedestrian",
                      tracker="AB3DMOT", best=best)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None, help="data root (default $TRACKKIT_DATA or ../shared/data)")
    ap.add_argument("--out", type=Path, default=HERE / "docs" / "pictures")
    args = ap.parse_args(argv)
    data = data_root(args.data)
    args.out.mkdir(parents=True, exist_ok=True)
    overlay_crowd(args.out)
    bev_nuscenes(data, args.out)
    bev_kitti(data, args.out)
    hota_alpha(data, args.out)
    smota_recall(data, args.out)
    for p in sorted(args.out.glob("*.png")):
        print(f"{p}  {p.stat().st_size // 1024} KB")


if __name__ == "__main__":
    main()
