"""Issue 7 in the product: the device, detection and mitigation switches of api.run and the
sweeps, and their columns in results.parquet (short ring runs with real SUMO)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from sumo_attacks import api
from sumo_attacks.run.devices import DEVICE_COLUMNS
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.campaigns.results import DEVICE_METRICS, RESULTS_FILE, read_results
from sumo_attacks.campaigns.sweep import load_sweep, run_sweep

SHORT = {"simulation.duration_s": 30.0, "phases.pre": [0.0, 10.0], "phases.during": [10.0, 25.0], "phases.post": [25.0, 30.0],
         "window": "10:25"}


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_results_know_every_device_column():
    assert DEVICE_METRICS == DEVICE_COLUMNS


def test_beyond_keys_must_be_booleans():
    for key in ("devices", "detection", "mitigation"):
        with pytest.raises(ConfigError) as exc:
            api.load({"scenario": "paper-I", key: "yes"})
        assert exc.value.field == key


@pytest.mark.sumo
def test_api_run_switches(tmp_path):
    base = {"scenario": "paper-I", "attack": "eventual_stop", **SHORT}
    api.run({**base, "devices": False}, tmp_path / "off")
    api.run({**base, "devices": True, "detection": True}, tmp_path / "on")
    off, on = rows(tmp_path / "off" / "metrics.csv"), rows(tmp_path / "on" / "metrics.csv")
    assert "min_ttc_s" not in off[0] and not (tmp_path / "off" / "detection_summary.csv").exists()
    assert all(c in on[0] for c in DEVICE_COLUMNS) and (tmp_path / "on" / "detection_summary.csv").is_file()
    assert [{k: r[k] for k in off[0]} for r in on] == off  # the switches only add columns
    assert float(on[1]["min_ttc_s"]) < float(on[0]["min_ttc_s"])  # the stop report makes vehicle 1 brake


@pytest.mark.sumo
def test_sweep_carries_the_device_and_detection_columns(tmp_path):
    text = ('[base]\nscenario = "paper-I"\nattack = "eventual_stop"\ndevices = true\ndetection = true\n'
            'simulation.duration_s = 30.0\nwindow = "10:25"\nphases.pre = [0.0, 10.0]\nphases.during = [10.0, 25.0]\n'
            'phases.post = [25.0, 30.0]\n[grid]\npowertrain = ["ev", "ice"]\n')
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    outcome = run_sweep(load_sweep(path), tmp_path / "out", workers=1, progress=False)
    assert outcome.ok == 2
    frame, _ = read_results(tmp_path / "out" / RESULTS_FILE)
    for _, row in frame.iterrows():
        folder = tmp_path / "out" / "runs" / row["run_id"]
        metrics = {r["phase"]: r for r in rows(folder / "metrics.csv")}
        for phase in ("pre", "during", "post"):
            for column in DEVICE_COLUMNS:
                text_value = metrics[phase][column]
                value = row[f"{phase}_{column}"]
                assert (math.isnan(value) if text_value == "" else value == pytest.approx(float(text_value))), (phase, column)
        summary = {r["detector"]: r for r in rows(folder / "detection_summary.csv")}
        assert set(summary) == {"consistency", "plausibility", "residual"}
        for det, r in summary.items():
            assert row[f"{det}_latency_s"] == pytest.approx(float(r["latency_s"])) if r["latency_s"] else math.isnan(row[f"{det}_latency_s"])
    ev = frame[frame["powertrain"] == "ev"].iloc[0]
    ice = frame[frame["powertrain"] == "ice"].iloc[0]
    assert ev["pre_acc_kwh_per_100km"] > 0 and math.isnan(ev["pre_acc_l_per_100km"])
    assert ice["pre_acc_l_per_100km"] > 0 and math.isnan(ice["pre_acc_kwh_per_100km"])


def test_sumocfg_sweep_refuses_the_ring_only_switches(tmp_path):
    from sumo_attacks.run.runner import check_settings

    cfg = tmp_path / "x.sumocfg"
    cfg.write_text("<configuration/>")
    with pytest.raises(ConfigError) as exc:
        check_settings({"sumocfg": str(cfg), "targets": "fraction:0.1", "window": "1:2", "devices": True}, "sweep.toml")
    assert "only for the ring scenarios" in exc.value.problem
