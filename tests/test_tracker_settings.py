"""``trackkit trackers`` and :mod:`trackkit.trackers.settings` (issue 16 point 6)."""
from __future__ import annotations

import dataclasses
import json

import pytest

from trackkit.cli import main
from trackkit.errors import InputError
from trackkit.trackers import config_presets, make_tracker
from trackkit.trackers.base import get_setting
from trackkit.trackers.settings import all_trackers, field_docs, tracker_settings


def test_every_shipped_setting_is_documented():
    undocumented = {n: [s.name for s in tracker_settings(n) if not s.meaning] for n in all_trackers()}
    assert {n: v for n, v in undocumented.items() if v} == {}


def _setting_names(config) -> list[str]:
    """The config's fields in order, a settings group (a dataclass field) as its ``group.name`` fields."""
    out = []
    for f in dataclasses.fields(config):
        if f.init and not f.name.startswith("_"):
            value = getattr(config, f.name)
            out += [f"{f.name}.{n}" for n in _setting_names(value)] if dataclasses.is_dataclass(value) else [f.name]
    return out


def test_settings_are_the_config_fields_with_their_defaults():
    for name, (_, config_cls, _) in all_trackers().items():
        rows = tracker_settings(name)
        cfg = config_cls()
        assert [r.name for r in rows] == _setting_names(cfg)
        for r in rows:
            assert r.default == get_setting(cfg, r.name) or r.default != r.default  # NaN-safe
    assert "fusion.gate" in [r.name for r in tracker_settings("pctrack")]  # PC-Track's fusion group, field by field


def test_field_docs_reads_shared_and_inherited_entries():
    from trackkit.trackers.amf import AMFConfig

    docs = field_docs(AMFConfig)
    assert docs["match_thresh_high"] == docs["match_thresh_low"]   # "a / b: ..." entry
    assert "lost buffer" in docs["max_age"]                        # inherited from LMOTConfig
    assert docs["relation_radius_scale"].startswith("see")         # AMF's own
    from trackkit.priors.fusion import PriorFusionConfig

    fusion = field_docs(PriorFusionConfig)
    assert fusion["det_sigma"] == fusion["det_sigma_rel"] and "metres" in fusion["det_sigma"]  # "a, b: ..." entry


def test_preset_values_are_shown():
    for name, (_, config_cls, _) in all_trackers().items():
        for preset in config_presets(config_cls):
            cfg = getattr(config_cls, preset)()
            for r in tracker_settings(name, preset):
                assert r.default is get_setting(cfg, r.name) or r.default == get_setting(cfg, r.name), (name, r.name)
    with pytest.raises(InputError, match="unknown preset"):
        tracker_settings("sort", "nonexistent")


def test_cli_lists_all_and_json_round_trips(capsys):
    assert main(["trackers"]) == 0
    text = capsys.readouterr().out
    for name in all_trackers():
        assert f"\n{name} (" in "\n" + text
    assert main(["trackers", "lmot", "--json"]) == 0
    records = json.loads(capsys.readouterr().out)
    by_name = {r["setting"]: r for r in records}
    assert by_name["max_age"]["default"] == make_tracker("lmot").config.max_age == 10  # issue 14 default
    assert by_name["max_age"]["tracker"] == "lmot"
    # the listed defaults build the tracker they describe
    tracker = make_tracker("lmot", **{r["setting"]: r["default"] for r in records})
    assert tracker.config == make_tracker("lmot").config


def test_cli_unknown_tracker_is_an_error(capsys):
    assert main(["trackers", "nope"]) == 2
    assert "unknown tracker 'nope'" in capsys.readouterr().err


def test_track_help_settings_and_preset(capsys, tmp_path):
    with pytest.raises(SystemExit) as ex:
        main(["track", "--tracker", "sort", "--help-settings"])
    assert ex.value.code == 0 and "iou_threshold" in capsys.readouterr().out
    with pytest.raises(SystemExit) as ex:
        main(["track", "--preset", "paper", "--help-settings", "lmot"])
    out = capsys.readouterr().out
    assert ex.value.code == 0 and "preset paper" in out and "-inf" in out
    det = tmp_path / "det.txt"
    det.write_text("1,-1,10,10,20,20,0.9\n2,-1,11,10,20,20,0.05\n")
    assert main(["track", str(det), "-o", str(tmp_path / "a.txt"), "--preset", "paper"]) == 0
    assert main(["track", str(det), "-o", str(tmp_path / "b.txt"), "--set", "preset=paper"]) == 0
    assert (tmp_path / "a.txt").read_text() == (tmp_path / "b.txt").read_text() != ""


def test_one_name_for_reporting_lost_tracks_and_the_old_one_still_works():
    """2D and 3D call it ``report_lost``; ``output_lost`` is a deprecated alias for one release."""
    from trackkit.trackers.amf import AMFConfig
    from trackkit.trackers.lmot import LMOTConfig

    for name in ("lmot", "amf", "bytetrack", "ab3d", "lmot3d"):
        assert "report_lost" in {s.name for s in tracker_settings(name)}
        assert "output_lost" not in {s.name for s in tracker_settings(name)}
    with pytest.warns(DeprecationWarning, match="now called 'report_lost'"):
        t = make_tracker("lmot", output_lost="true")
    assert t.config.report_lost is True
    with pytest.warns(DeprecationWarning):
        cfg = AMFConfig(output_lost=True)
    assert cfg.report_lost and cfg.output_lost
    with pytest.warns(DeprecationWarning):
        assert LMOTConfig.paper(output_lost=False).report_lost is False
    with pytest.raises(InputError, match="not both"):
        LMOTConfig(report_lost=True, output_lost=False)


def test_set_none_resets_an_optional_setting():
    """``--set report_streak=none`` sets an optional (``int | None``) field back to None; a plain int field
    refuses ``none`` naming the field."""
    from dataclasses import replace

    from trackkit.errors import InputError
    from trackkit.trackers.base import apply_overrides
    from trackkit.trackers.lmot import LMOTConfig

    cfg = apply_overrides(replace(LMOTConfig(), report_streak=3), {"report_streak": "None"})
    assert cfg.report_streak is None
    assert apply_overrides(cfg, {"report_streak": "4"}).report_streak == 4
    with pytest.raises(InputError, match="max_age"):
        apply_overrides(LMOTConfig(), {"max_age": "none"})
