"""External object lists as tracking priors (seed 000, PC-Track): types, files, POLG generation.

* :mod:`.objects` — :class:`ObjectList` (eq. 1) and :class:`ObjectListStream` (delayed / low-rate lists).
* :mod:`.io` — CSV / JSON object-list files; :mod:`.polg` — POLG pseudo lists from ground truth (§IV-B1).
* :mod:`.fusion` — prior / detection similarity and fusion with provenance (eq. 4);
  :mod:`.sequence` — the same fusion for every frame of a detection file in one vectorised pass.

The prior-conditioned association (eqs. 6-8) is :mod:`trackkit.association.prior`; the tracker that
uses both is ``make_tracker_3d("pctrack", class_name)`` (:mod:`trackkit.trackers.pctrack`).
"""
from .fusion import FusedDetections, PriorFusionConfig, fuse_priors, prior_similarity
from .io import read_object_lists, read_priors_root, write_object_lists
from .objects import FRAMES, ObjectList, ObjectListStream, ground_axes
from .polg import POLGConfig, generate_object_lists, uninformative_object_lists
from .sequence import SequenceFusion, fuse_sequence

__all__ = [
           "FRAMES",
           "FusedDetections",
           "ObjectList",
           "ObjectListStream",
           "POLGConfig",
           "PriorFusionConfig",
           "SequenceFusion",
           "fuse_priors",
           "fuse_sequence",
           "generate_object_lists",
           "ground_axes",
           "prior_similarity",
           "read_object_lists",
           "read_priors_root",
           "uninformative_object_lists",
           "write_object_lists",
]
