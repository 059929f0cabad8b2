"""Every benchmark script answers ``--help`` (issue 16 point 9), peers installed or not."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(p for p in BENCH.glob("*.py") if not p.name.startswith("_"))


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.name for p in SCRIPTS])
def test_help_works(script):
    out = subprocess.run([sys.executable, str(script), "--help"], check=False, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "usage:" in out.stdout


def test_fusion_takes_comma_separated_seqs():
    sys.path.insert(0, str(BENCH))
    try:
        import fusion
    finally:
        sys.path.remove(str(BENCH))
    assert fusion.parse_seqs(["0000,0002"]) == ["0000", "0002"]
    assert fusion.parse_seqs(["0000", "0002"]) == ["0000", "0002"]
    assert fusion.parse_seqs(["0000,", "0002,0003"]) == ["0000", "0002", "0003"]
    assert fusion.parse_seqs(None) is None and fusion.parse_seqs([]) is None
