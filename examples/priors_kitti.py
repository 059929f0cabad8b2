"""PC-Track as a library: KITTI 3D tracking with and without external object lists as priors.

Object lists are generated from the ground truth with POLG (seed 000 §IV-B1: noise 0.06, drop 0.2,
false positives 0.1, label change 0.3); ``pctrack`` fuses them with the PointRCNN detections and
conditions the association on them; ``lmot3d`` is the same tracker without priors. Prints sAMOTA /
MOTA per sequence set under AB3DMOT's evaluator and with exact track means.

    python examples/priors_kitti.py [DATA_ROOT] [--seqs 0000,0003] [--class Car]
"""
import argparse
import tempfile
from pathlib import Path

from trackkit.eval.kitti import KittiConfig, evaluate_kitti
from trackkit.io.kitti import kitti_sequences, label_path, read_kitti_labels, write_kitti_results
from trackkit.paths import data_root
from trackkit.priors.polg import POLGConfig, generate_object_lists
from trackkit.trackers.run3d import kitti_sequence_frames, make_tracker_3d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="?", default=None)
    ap.add_argument("--seqs", default=None)
    ap.add_argument("--class", dest="cls", default="Car")
    args = ap.parse_args()
    root = data_root(args.data) / "kitti" / "train"
    seqs = args.seqs.split(",") if args.seqs else kitti_sequences(root)
    with tempfile.TemporaryDirectory() as tmp:
        for tracker in ("lmot3d", "pctrack"):
            out = Path(tmp) / tracker
            out.mkdir()
            for seq in seqs:
                frames = kitti_sequence_frames(root, seq, args.cls)  # one Detections per frame
                tr = make_tracker_3d(tracker, args.cls)  # the class's KITTI preset
                if tracker == "pctrack":
                    lists = generate_object_lists(read_kitti_labels(label_path(root, seq)), POLGConfig(), key=seq)
                    tr.set_priors(lists, frames=frames)  # frames known: fused with the lists in one pass
                results = [(f, tr.update(d)) for f, d in enumerate(frames)]
                write_kitti_results(out / f"{seq}.txt", results)
            for means in ("ab3dmot", "exact"):
                m = evaluate_kitti(root / "label", out, classes=args.cls, seqs=seqs, per_sequence=False,
                                   config=KittiConfig(similarity="iou3d", threshold=0.25, track_means=means))
                c = m["combined"][args.cls]
                print(f"{tracker:8s} {args.cls:10s} means={means:7s} sAMOTA {c['sAMOTA']:6.2f}  MOTA {c['MOTA']:6.2f}")


if __name__ == "__main__":
    main()
