"""Use trackkit as a drop-in tracker for any detector: (N, 6) arrays in, (M, 8) arrays out.

    python examples/track_array_loop.py
"""
import numpy as np

import trackkit


def fake_detector(frame: int, rng: np.random.Generator) -> np.ndarray:
    """Two people walking right, with detector noise; x1, y1, x2, y2, score, class."""
    base = np.array([[50.0, 100, 90, 200], [300, 120, 340, 220]])
    boxes = base + [4.0 * frame, 0, 4.0 * frame, 0] + rng.normal(0, 1.0, base.shape)
    return np.column_stack([boxes, [0.9, 0.8], [0, 0]])


def main() -> None:
    rng = np.random.default_rng(0)
    tracker = trackkit.make_tracker("lmot", min_hits=1)
    for frame in range(1, 11):
        out = tracker.update_array(fake_detector(frame, rng))
        for x1, y1, x2, y2, tid, score, cls, det_row in out:
            print(f"frame {frame:2d} id {int(tid)} box ({x1:6.1f},{y1:6.1f},{x2:6.1f},{y2:6.1f}) "
                  f"from detection row {int(det_row)}")


if __name__ == "__main__":
    main()
