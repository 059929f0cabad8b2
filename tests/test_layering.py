"""Layering (issue 15): motion models and camera-motion estimation never import association."""
from __future__ import annotations

import ast
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import trackkit

PKG = Path(trackkit.__file__).parent
ALLOWED = ("trackkit.geometry", "trackkit.core", "trackkit.errors", "trackkit.motion")


def _imports(path: Path) -> set[str]:
    """Absolute names of every trackkit module a file imports (any depth, relative resolved)."""
    mod = "trackkit." + ".".join(path.relative_to(PKG).with_suffix("").parts)
    pkg = mod.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.add(name)
    return {n for n in out if n.startswith("trackkit")}


@pytest.mark.parametrize("path", sorted((PKG / "motion").glob("*.py")), ids=lambda p: p.name)
def test_motion_imports_only_geometry_and_core(path):
    bad = {n for n in _imports(path) if not n.startswith(ALLOWED)}
    assert not bad, f"{path.name} imports {bad}"


def test_geometry_imports_nothing_above_it():
    for path in (PKG / "geometry").glob("*.py"):
        bad = {n for n in _imports(path) if not n.startswith(("trackkit.geometry", "trackkit.errors"))}
        assert not bad, f"{path.name} imports {bad}"


def test_importing_motion_does_not_load_association():
    """``import trackkit`` loads LMOT's cascade; the motion modules must add no association module."""
    code = ("import sys, trackkit; a = {m for m in sys.modules if m.startswith('trackkit.association')}; "
            "import trackkit.motion.cmc, trackkit.motion.adaptive, trackkit.motion.kalman; "
            "print(sorted({m for m in sys.modules if m.startswith('trackkit.association')} - a))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"


def test_deprecated_motion_adaptive_names_still_resolve():
    import trackkit.association.adaptive as new
    import trackkit.motion.adaptive as old

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert old.relation_stage is new.relation_stage and old.MotionMode is new.MotionMode
    assert any(issubclass(x.category, DeprecationWarning) for x in w)
    with pytest.raises(AttributeError):
        old.nope  # noqa: B018
