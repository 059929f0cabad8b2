"""trackkit: classical tracking-by-detection with a batched NumPy core.

Library quickstart::

    import numpy as np
    import trackkit

    tracker = trackkit.make_tracker("lmot")          # or "sort", "amf", ... ; **config overrides
    out = tracker.update_array(np.array([[10, 20, 60, 140, 0.9, 0]]))
    # out: (M, 8) x1, y1, x2, y2, id, score, class, det_index
"""
from .core import Detections, Tracks, TrackState
from .errors import InputError, TrackkitError
from .trackers import LMOT, SORT, LMOTConfig, SORTConfig, available_trackers, make_tracker, track_mot_file

__version__ = "0.1.0"

__all__ = [
           "LMOT",
           "SORT",
           "Detections",
           "InputError",
           "LMOTConfig",
           "SORTConfig",
           "TrackState",
           "TrackkitError",
           "Tracks",
           "__version__",
           "available_trackers",
           "make_tracker",
           "track_mot_file",
]
