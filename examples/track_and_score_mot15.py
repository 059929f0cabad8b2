"""Track every MOT15 sequence that has ground truth with SORT and LMOT and print MOTA / IDF1.

    python examples/track_and_score_mot15.py [DATA_ROOT]
"""
import sys

from trackkit import make_tracker, track_mot_file
from trackkit.eval.mot import evaluate_sequence
from trackkit.io.mot import find_sequences
from trackkit.paths import data_root


def main() -> None:
    root = data_root(sys.argv[1] if len(sys.argv) > 1 else None) / "mot15"
    for name, seq in find_sequences(root).items():
        if seq.gt is None:
            continue
        for tracker in ("sort", "lmot"):
            res = track_mot_file(make_tracker(tracker), seq.det)
            m = evaluate_sequence(seq.gt, res)
            print(f"{name:16s} {tracker:5s} MOTA {m['MOTA']:5.1f} IDF1 {m['IDF1']:5.1f} IDs {m['IDs']}")


if __name__ == "__main__":
    main()
