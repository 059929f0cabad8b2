"""Peak Python memory of a call (tracemalloc), shared by the streaming-memory tests."""
from __future__ import annotations

import tracemalloc
from collections.abc import Callable


def peak_mb(fn: Callable[[], object]) -> float:
    """Peak traced allocation in MiB while ``fn()`` runs."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()
