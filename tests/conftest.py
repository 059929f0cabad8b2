"""Shared fixtures: the data root (skips with a reason when absent)."""
from __future__ import annotations

import pytest

from trackkit.paths import data_root as _data_root


@pytest.fixture(scope="session")
def data_root():
    root = _data_root()
    if not root.exists():
        pytest.skip(f"data root {root} not found (set TRACKKIT_DATA to the shared data folder)")
    return root


@pytest.fixture(scope="session")
def mot15_root(data_root):
    root = data_root / "mot15"
    if not root.exists():
        pytest.skip(f"{root} not found")
    return root


@pytest.fixture(scope="session")
def kitti_root(data_root):
    root = data_root / "kitti"
    if not root.exists():
        pytest.skip(f"{root} not found")
    return root


# benchmarks/peers/sort_reference.py is the reference behaviour of trackkit.sort in parity tests
import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent.parent))

MOT15_GT_SEQS = ["ADL-Rundle-6", "ETH-Bahnhof", "KITTI-13", "PETS09-S2L1", "TUD-Stadtmitte"]
