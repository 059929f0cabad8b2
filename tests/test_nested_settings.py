"""Dotted settings reach nested groups (``--set fusion.gate=0.5``: PC-Track's fusion settings), and a
KITTI key whose first part is neither a class nor a setting is refused instead of silently ignored."""
from __future__ import annotations

import dataclasses

import pytest

from trackkit.errors import InputError
from trackkit.io.kitti import label_path, read_kitti_labels
from trackkit.priors.io import write_object_lists
from trackkit.priors.polg import POLGConfig, generate_object_lists
from trackkit.trackers.base import apply_overrides, get_setting
from trackkit.trackers.kitti_run import _split, typed_kitti_settings
from trackkit.trackers.lmot3d import LMOT3DConfig
from trackkit.trackers.pctrack import PCTrackConfig


def test_dotted_keys_set_fields_of_a_group():
    base = PCTrackConfig.kitti("Car")
    cfg = apply_overrides(base, {"fusion.gate": "0.5", "fusion.candidates": "false", "max_age": "4"})
    assert cfg.fusion.gate == 0.5 and cfg.fusion.candidates is False and cfg.max_age == 4
    assert cfg.fusion == dataclasses.replace(base.fusion, gate=0.5, candidates=False)
    assert base.fusion.gate != 0.5  # the preset itself is not changed
    assert get_setting(cfg, "fusion.gate") == 0.5 and get_setting(cfg, "max_age") == 4


@pytest.mark.parametrize(("config", "key", "value", "field", "words"), [
    (PCTrackConfig.kitti("Car"), "fusion.gatex", "0.5", "fusion.gatex", "unknown setting 'gatex'"),
    (PCTrackConfig.kitti("Car"), "fusion.gate", "abc", "fusion.gate", "cannot parse"),
    (PCTrackConfig.kitti("Car"), "fusion", "0.5", "fusion", "group of settings"),
    (PCTrackConfig.kitti("Car"), "max_age.x", "1", "max_age.x", "'max_age' is a single setting"),
    (PCTrackConfig.kitti("Car"), "fusion.gate.x", "1", "fusion.gate.x", "'gate' is a single setting"),
    (PCTrackConfig.kitti("Car"), "bogus.x", "1", "bogus.x", "groups of settings: fusion"),
    (LMOT3DConfig.kitti("Car"), "fusion.gate", "0.5", "fusion.gate", "no setting has fields"),
])
def test_bad_dotted_keys_are_refused(config, key, value, field, words):
    with pytest.raises(InputError) as err:
        apply_overrides(config, {key: value})
    assert err.value.field == field and words in err.value.message


def test_kitti_keys_split_by_class_then_group():
    assert _split({"Car.fusion.gate": "0.4", "fusion.gate": "0.2", "Pedestrian.max_age": "3"}) == {
        "Car": {"fusion.gate": "0.4"}, "*": {"fusion.gate": "0.2"}, "Pedestrian": {"max_age": "3"}}
    with pytest.raises(InputError, match="unknown KITTI class 'Bogus'"):
        _split({"Bogus.max_age": "3"})
    assert typed_kitti_settings("pctrack", {"Car.fusion.gate": "0.4", "fusion.candidates": "false"}) == {
        "Car.fusion.gate": 0.4, "fusion.candidates": False}


def test_cli_applies_fusion_settings(kitti_root, tmp_path):
    """``--set fusion.KEY`` really changes a PC-Track run (it used to be read as a class ``fusion`` and
    dropped), and a misspelt class stops the run with exit 2 and no output."""
    from trackkit.cli import main as cli_main

    root = kitti_root / "train"
    pri = tmp_path / "priors"
    pri.mkdir()
    write_object_lists(pri / "0000.csv", generate_object_lists(read_kitti_labels(label_path(root, "0000")),
                                                               POLGConfig(), key="0000"))

    def run(name, *extra):
        out = tmp_path / name
        rc = cli_main(["track", "--format", "kitti", str(root), "-o", str(out), "--seqs", "0000", "--classes", "Car",
                       "--tracker", "pctrack", "--priors", str(pri), *extra])
        return rc, out

    rc0, base = run("base")
    rc1, gated = run("gated", "--set", "fusion.gate=0.95", "--set", "fusion.candidates=false")
    rc2, same = run("same", "--set", f"Car.fusion.gate={PCTrackConfig.kitti('Car').fusion.gate}")
    assert rc0 == rc1 == rc2 == 0
    assert (base / "0000.txt").read_bytes() != (gated / "0000.txt").read_bytes()
    assert (base / "0000.txt").read_bytes() == (same / "0000.txt").read_bytes()
    with pytest.raises(SystemExit) as exc:
        rc, _ = run("bad", "--set", "Carr.max_age=3")
        raise SystemExit(rc)
    assert exc.value.code == 2 and not (tmp_path / "bad").exists()


def test_sweep_over_a_group_setting_writes_it_to_the_preset(kitti_root, tmp_path):
    """``sweep --grid fusion.gate=...`` (a key without a class) lands in the preset as ``Car.fusion.gate``
    (it used to be dropped as a key of class ``fusion``), and ``track --preset`` reproduces the chosen
    point's files."""
    import json

    from trackkit.cli import main as cli_main

    root = kitti_root / "train"
    pri = tmp_path / "priors"
    pri.mkdir()
    for seq in ("0000", "0003"):
        write_object_lists(pri / f"{seq}.csv", generate_object_lists(read_kitti_labels(label_path(root, seq)),
                                                                     POLGConfig(), key=seq))
    sw = tmp_path / "sweep"
    assert cli_main(["sweep", "--format", "kitti", str(root), "--tracker", "pctrack", "--priors", str(pri),
                     "--seqs", "0000,0003", "--classes", "Car", "--grid", "fusion.gate=0.3,0.9", "-o", str(sw),
                     "--cv", "loso", "--workers", "1"]) == 0
    preset = json.loads((sw / "preset.json").read_text())
    chosen = preset["selected_by"]["point"]["fusion.gate"]
    assert preset["settings"] == {"Car.fusion.gate": float(chosen)}
    point = "p000" if chosen == "0.3" else "p001"
    out = tmp_path / "out"
    assert cli_main(["track", "--format", "kitti", str(root), "-o", str(out), "--seqs", "0000,0003", "--classes", "Car",
                     "--tracker", "pctrack", "--priors", str(pri), "--preset", str(sw / "preset.json")]) == 0
    for seq in ("0000", "0003"):
        assert (out / f"{seq}.txt").read_bytes() == (sw / point / f"{seq}.txt").read_bytes()


def test_preset_files_hold_group_settings(tmp_path):
    """A KITTI preset's ``Class.group.key`` follows the group field's own null rule and range checks (it used
    to reach the config unchecked: a null ``fusion.candidates`` was accepted, a null ``fusion.gate`` raised a
    bare TypeError)."""
    import json

    from trackkit.trackers.kitti_run import kitti_preset_settings

    def preset(settings):
        path = tmp_path / "p.json"
        path.write_text(json.dumps({"format": "trackkit-preset/1", "tracker": "pctrack", "base": "kitti",
                                    "settings": settings}))
        return path

    assert kitti_preset_settings(preset({"Car.fusion.gate": 0.4, "fusion.candidates": False}), "pctrack") == {
        "Car.fusion.gate": 0.4, "fusion.candidates": False}
    for bad, words in (({"Car.fusion.gate": None}, "null is not a value"),
                       ({"Car.fusion.candidates": None}, "null is not a value"),
                       ({"Car.fusion.gate": 2.0}, "must be in [0, 1]"),
                       ({"Car.fusion.nope": 1}, "unknown setting")):
        with pytest.raises(InputError) as err:
            kitti_preset_settings(preset(bad), "pctrack")
        assert words in str(err.value) and "p.json" in str(err.value), str(err.value)
