"""External object lists as tracking priors (seed 000, PC-Track): types, files, POLG generation.

* :mod:`.objects` — :class:`ObjectList` (eq. 1) and :class:`ObjectListStream` (delayed / low-rate lists).
"""
from .objects import FRAMES, ObjectList, ObjectListStream, ground_axes

__all__ = ["FRAMES", "ObjectList", "ObjectListStream", "ground_axes"]
