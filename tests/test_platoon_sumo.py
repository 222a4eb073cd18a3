"""The platoon-cacc scenario end to end: outputs, run.json read back (rerun), fallback to ACC."""

from __future__ import annotations

import csv
import json

import pytest

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run.config import RunConfig, from_settings
from sumo_attacks.run.runner import run_settings

pytestmark = pytest.mark.sumo

SMALL = {"scenario": "platoon-cacc", "platoon.followers": 3, "platoon.road_length_m": 1500.0,
         "simulation.duration_s": 45.0, "attack.targets": [2], "attack.window_s": [10.0, 40.0],
         "phases.pre": [0.0, 10.0], "phases.during": [10.0, 40.0], "phases.post": [40.0, 45.0]}


def _rows(out):
    return list(csv.DictReader(open(out / "platoon.csv", encoding="utf-8")))


def test_baseline_platoon_outputs_and_record(tmp_path):
    result = run_settings(SMALL, tmp_path / "base")
    rows = _rows(tmp_path / "base")
    assert [r["vehicle"] for r in rows] == ["1", "2", "3"]
    assert result.first_collision_s is None
    summary = json.loads((tmp_path / "base" / "run.json").read_text())
    assert summary["follow_model"] == "cacc"
    again = RunConfig.from_record(summary["run_config"])
    assert again.plan == result.config.plan and again.plan.follow_model == "cacc"
    assert (again.scenario.platoon, again.scenario.attack, again.scenario.phases) == (
        result.config.scenario.platoon, result.config.scenario.attack, result.config.scenario.phases)


def test_dpda_collides_without_fallback_and_not_with_it(tmp_path):
    attack = dict(SMALL, attack="dpda", delay_s=3.0)
    plain = run_settings(attack, tmp_path / "plain")
    assert plain.first_collision_s is not None and 10.0 < plain.first_collision_s < 45.0
    guarded = run_settings(dict(attack, **{"platoon.fallback": True}), tmp_path / "guarded")
    assert guarded.first_collision_s is None
    switches = json.loads((tmp_path / "guarded" / "run.json").read_text())["fallback_switches"]
    assert switches["2"][0][1] == "acc" and 10.0 <= switches["2"][0][0] < 11.0


def test_bad_platoon_field_is_named():
    with pytest.raises(ConfigError, match="platoon.headway_s"):
        from_settings(dict(SMALL, **{"platoon.headway_s": -1.0}))
    with pytest.raises(ConfigError, match="attack.targets"):
        from_settings(dict(SMALL, **{"attack.targets": [9]}))


def test_fcd_gzip_keeps_the_platoon_fcd_gzipped_with_the_same_outputs(tmp_path):
    # `--fcd gzip` promises a gzipped FCD written by SUMO; the platoon used to keep plain fcd.xml
    attack = dict(SMALL, attack="dpda", delay_s=3.0, **{"platoon.fallback": True})
    run_settings(attack, tmp_path / "plain")
    run_settings(dict(attack, fcd="gzip"), tmp_path / "gz")
    names = sorted(p.name for p in (tmp_path / "gz").iterdir())
    assert "fcd.xml.gz" in names and "fcd.xml" not in names
    with open(tmp_path / "gz" / "fcd.xml.gz", "rb") as f:
        assert f.read(2) == b"\x1f\x8b"
    for name in ("metrics.csv", "platoon.csv", "severity.csv", "fallback.csv", "collisions.csv"):
        assert (tmp_path / "gz" / name).read_bytes() == (tmp_path / "plain" / name).read_bytes(), name
