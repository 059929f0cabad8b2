#!/usr/bin/env bash
# Create benchmarks/.venv-bench: trackkit (editable) plus the peer trackers that
# benchmarks/speed_2d.py runs side by side. The peers stay OUT of trackkit's own install:
# boxmot downgrades pandas/filterpy and needs torch, norfair pins numpy<2.
#
# Usage: bash benchmarks/make_bench_venv.sh [PYTHON]     (default python3; re-running is safe)
# Then:  benchmarks/.venv-bench/bin/python benchmarks/speed_2d.py
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(dirname "$HERE")"
PY="${1:-python3}"
VENV="$HERE/.venv-bench"

# Pinned peer versions (the ones measured in benchmarks/RESULTS.md).
TORCH="torch==2.13.0"           # boxmot imports torch: the CPU wheel; any other version pulls CUDA (GBs)
TORCHVISION="torchvision==0.28.0"   # the torchvision built for torch 2.13.0 (0.29 pulls torch 2.14 + CUDA)
TRACKERS="trackers==2.6.1"      # Roboflow trackers: SORT, ByteTrack
BOXMOT="boxmot==25.0.0"         # ByteTrack, OC-SORT
NORFAIR="norfair==2.3.0"        # pins numpy<2 although it runs on numpy 2: installed with --no-deps
NORFAIR_DEPS=("rich>=9.10" "filterpy>=1.4.5" "scipy>=1.5")   # norfair's real runtime deps

if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
fi
# Every install below runs under these pins, so no later step can swap torch for a CUDA build.
PINS="$VENV/bench-constraints.txt"
printf '%s\n' "$TORCH" "$TORCHVISION" > "$PINS"
PIP=("$VENV/bin/python" -m pip)
"${PIP[@]}" install -q --upgrade pip setuptools wheel
"${PIP[@]}" install -q -c "$PINS" "$TORCH" "$TORCHVISION"
"${PIP[@]}" install -q -c "$PINS" -e "$ROOT"
"${PIP[@]}" install -q -c "$PINS" "$TRACKERS" "$BOXMOT"
"${PIP[@]}" install -q -c "$PINS" "${NORFAIR_DEPS[@]}"
"${PIP[@]}" install -q -c "$PINS" --no-deps "$NORFAIR"
"${PIP[@]}" install -q -c "$PINS" pytest hypothesis pyinstrument

# Report what each peer resolved to; a peer that fails to import is reported by speed_2d.py, not here.
"$VENV/bin/python" - <<'EOF'
import importlib.metadata as md
for name in ("trackkit", "numpy", "lap", "filterpy", "torch", "trackers", "boxmot", "norfair", "pandas"):
    try:
        print(f"{name:10s} {md.version(name)}")
    except md.PackageNotFoundError:
        print(f"{name:10s} (not installed)")
EOF
