"""The metrics of FCD files that plain SUMO writes on a non-ring network, in each of its formats,
against an independent computation (pandas over the raw file), and of a `--sumocfg` run's gzipped
XML FCD read back by tools/fcd_metrics.py.

The network is a motorway with an on-ramp and a lane drop (vehicles enter and leave); the demand
has a truck carrying a container, a person riding and a container transhipped on foot, which SUMO
writes into the FCD beside the vehicles (in CSV as rows of the same `vehicle_*` columns).
"""

from __future__ import annotations

import contextlib
import csv
import importlib.util
import io
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from lxml import etree

from generated_nets import binary, write_onramp_highway, write_sumocfg
from sumo_attacks import api
from sumo_attacks.core.schedule import Phase
from sumo_attacks.run.fcd_metrics import phase_metrics

PHASES = (Phase("pre", 0.0, 40.0), Phase("during", 40.0, 80.0), Phase("post", 80.0, 120.0))
FIELDS = ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s")
TOOLS = Path(__file__).resolve().parents[1] / "tools"

RIDERS = """<routes>
  <vType id="lorry" vClass="truck" containerCapacity="2" loadingDuration="1" sigma="0"/>
  <vehicle id="lorry0" type="lorry" depart="0"><route edges="AB BC CD"/><stop lane="BC_0" endPos="150" duration="5"/></vehicle>
  <container id="box0" depart="0"><transport from="BC" to="CD" lines="lorry0"/></container>
  <container id="box1" depart="0"><tranship edges="BC"/></container>
  <person id="rider" depart="0"><ride from="BC" to="CD" lines="ANY"/></person>
</routes>
"""


@pytest.fixture(scope="module")
def motorway(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("motorway")
    write_onramp_highway(d, 100.0)
    (d / "riders.rou.xml").write_text(RIDERS)
    for name in ("fcd.xml", "fcd.xml.gz", "fcd.csv", "fcd.csv.gz"):
        subprocess.run([binary("sumo"), "-n", "hw.net.xml", "-r", "hw.rou.xml,riders.rou.xml", "--end", "120",
                        "--step-length", "0.5", "--fcd-output", name, "--fcd-output.max-leader-distance", "300",
                        "--no-step-log", "--no-warnings"], cwd=d, check=True, capture_output=True)
    return d


def _frame_from_csv(path: Path) -> tuple[pd.DataFrame, int]:
    raw = pd.read_csv(path, sep=";", dtype={"vehicle_id": str, "vehicle_leaderID": str}, keep_default_na=False,
                      na_values={"vehicle_leaderGap": [""], "vehicle_speed": [""]})
    raw = raw[raw["vehicle_id"] != ""]
    others = raw["vehicle_leaderGap"].isna()  # persons and containers: no leader cells
    cars = raw[~others]
    return pd.DataFrame({"t": cars["timestep_time"], "id": cars["vehicle_id"], "v": cars["vehicle_speed"],
                         "leader": cars["vehicle_leaderID"], "gap": cars["vehicle_leaderGap"]}), int(others.sum())


def _frame_from_xml(path: Path) -> pd.DataFrame:
    root = etree.parse(str(path)).getroot()
    rows = [(float(ts.get("time")), v.get("id"), float(v.get("speed")), v.get("leaderID"), float(v.get("leaderGap")))
            for ts in root.iter("timestep") for v in ts.iter("vehicle")]
    return pd.DataFrame(rows, columns=["t", "id", "v", "leader", "gap"])


def _independent(frame: pd.DataFrame, phase: Phase) -> tuple[float, ...]:
    """The paper's definitions, written again: per-vehicle means and population deviations, averaged."""
    d = frame[(frame.t >= phase.start_s) & (frame.t < phase.end_s)]
    with_gap = d[~((d.gap < 0) & (d.leader == ""))]
    moving = with_gap[with_gap.v > 0.1]
    return (d.groupby("id").v.mean().mean(), d.groupby("id").v.std(ddof=0).mean(),
            with_gap.groupby("id").gap.std(ddof=0).mean(), (moving.gap / moving.v).groupby(moving.id).mean().mean())


@pytest.mark.sumo
def test_each_format_gives_the_independent_numbers(motorway):
    frame, others = _frame_from_csv(motorway / "fcd.csv")
    assert others > 100  # the file does hold person and container rows
    assert frame.id.nunique() > 50 and frame.groupby("id").t.min().nunique() > 20  # vehicles enter over time
    xml = _frame_from_xml(motorway / "fcd.xml")  # the XML's <vehicle> elements are the CSV's vehicle rows
    assert list(xml.id) == list(frame.id) and np.allclose(xml.v.to_numpy(), frame.v.to_numpy())
    expected = [_independent(frame, p) for p in PHASES]
    for name in ("fcd.csv", "fcd.csv.gz", "fcd.xml", "fcd.xml.gz"):
        got = phase_metrics(motorway / name, PHASES)
        for m, want in zip(got, expected):
            assert m.valid
            assert [getattr(m, f) for f in FIELDS] == pytest.approx(list(want), rel=1e-9), (name, m.phase)


@pytest.mark.sumo
def test_sumocfg_run_with_gzipped_xml_fcd_is_read_back(motorway, tmp_path):
    """`--fcd gzip --fcd-format xml` on a user's network failed after the simulation ('not well-formed
    XML': lxml 6 does not inflate what it iterparses by name); its FCD read back gives metrics.csv's."""
    cfg = write_sumocfg(motorway, "hw.net.xml", "hw.rou.xml,riders.rou.xml", 120.0)
    out = tmp_path / "run"
    api.run({"sumocfg": str(cfg), "attack": "truth", "targets": "fraction:0.2", "window": "40:80", "seed": 1,
             "fcd": "gzip", "fcd_format": "xml"}, out)
    assert (out / "fcd.xml.gz").is_file()
    rows = [r for r in csv.DictReader((out / "metrics.csv").open()) if r["group"] == "all"]
    spec = importlib.util.spec_from_file_location("fcd_metrics", TOOLS / "fcd_metrics.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    phases = ",".join(f"{r['phase']}={r['start_s']}:{r['end_s']}" for r in rows)
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert tool.main(tool.get_options([str(out / "fcd.xml.gz"), "--phases", phases])) == 0
    again = list(csv.DictReader(io.StringIO(buffer.getvalue())))
    assert [[r[f] for f in FIELDS] for r in again] == [[r[f] for f in FIELDS] for r in rows]
