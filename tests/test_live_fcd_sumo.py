"""The live FCD against SUMO's own FCD file: on a network where vehicles enter, change lanes, merge and
leave, the metrics, energy and peak deceleration read live equal those of the CSV SUMO writes in the
same run, to the last bit, and the row counts match; a ring run gives the same outputs whether it
keeps its FCD or not, and SUMO writes no FCD when the run drops it. The detection's plain-number
read (session.leader_state) is perceive(vid, 1) without the objects."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sumo_attacks.core.schedule import Phase
from sumo_attacks.run.config import from_settings
from sumo_attacks.run.fcd_scan import scan
from sumo_attacks.run.live_fcd import LiveFcd
from sumo_attacks.run.runner import run_settings
from sumo_attacks.run.sources import source_for
from sumo_attacks.sumo.fcd_csv import ID, TIME, _batches
from sumo_attacks.sumo.session import SumoSession
from generated_nets import write_onramp_highway

pytestmark = pytest.mark.sumo

PHASES = [Phase("pre", 0.0, 40.0), Phase("during", 40.0, 80.0), Phase("post", 80.0, 130.0)]
LOOKAHEAD_M = 300.0


def _highway(d: Path, step_s: float) -> list[str]:
    write_onramp_highway(d, flow_end_s=100.0)
    routes = (d / "hw.rou.xml").read_text()
    # an electric car type as well, so that the electricity column carries numbers
    routes = routes.replace('<route id="m"', '<vType id="ev" emissionClass="Energy/unknown" sigma="0.5"/><route id="m"')
    routes = routes.replace("</routes>", '<flow id="me" type="ev" route="m" begin="0" end="100" vehsPerHour="500" departLane="best"/></routes>')
    (d / "hw.rou.xml").write_text(routes)
    return ["--net-file", str(d / "hw.net.xml"), "--route-files", str(d / "hw.rou.xml"), "--step-length", f"{step_s:g}",
            "--end", "130", "--seed", "5", "--no-step-log", "true", "--no-warnings", "true",
            "--fcd-output", str(d / "fcd.csv"), "--fcd-output.attributes",
            "type,speed,acceleration,leaderID,leaderGap,fuel,electricity",
            "--fcd-output.max-leader-distance", f"{LOOKAHEAD_M:g}"]


def _rows_in(path: Path) -> int:
    return sum(sum(1 for v in batch.column(ID).to_pylist() if v) for batch in _batches(path, [TIME, ID], 1 << 20))


@pytest.mark.parametrize("step_s", [0.1, 0.033])
def test_live_fcd_equals_sumos_file_on_a_merging_highway(tmp_path, step_s):
    args = _highway(tmp_path, step_s)
    live = LiveFcd(PHASES, LOOKAHEAD_M, energy=True)
    session = SumoSession("libsumo")
    session.start(args)
    arrived = 0
    try:
        while session.time_s < 130.0 - 1e-9:
            session.step()
            session.begin_step()
            live.after_step(session)
            arrived += len(session.arrived_ids())
    finally:
        session.close()
    got = live.result()
    want = scan(tmp_path / "fcd.csv", PHASES, step_length_s=step_s, acceleration=True)
    assert arrived > 50  # vehicles left the network while it was recorded
    assert live.samples == _rows_in(tmp_path / "fcd.csv") > 10_000
    assert got.metrics() == want.metrics()
    assert got.energy_records({"ev"}) == want.energy_records({"ev"})
    assert any(r.electric and r.electricity_wh != 0.0 for r in got.energy_records({"ev"}))
    assert any(r.fuel_mg > 0.0 for r in got.energy_records({"ev"}))
    assert got.peak_decel_mps2(0.0) == want.peak_decel_mps2(0.0) > 0.0


def test_leader_state_is_perceive_of_one_vehicle_ahead(tmp_path):
    args = _highway(tmp_path, 0.5)[:-6]  # no FCD
    session = SumoSession("libsumo")
    session.start(args)
    compared = with_leader = 0
    try:
        while session.time_s < 100.0:
            session.step()
            session.begin_step()
            for vid in session.vehicle_ids():
                fast = session.leader_state(vid, LOOKAHEAD_M)
                chain = session.perceive(vid, 1, LOOKAHEAD_M).chain
                leader_speed = chain[1].speed_mps if len(chain) > 1 else chain[0].speed_mps
                assert fast == (session.time_s, chain[0].speed_mps, chain[0].gap_m, leader_speed)
                compared += 1
                with_leader += math.isfinite(fast[2])
    finally:
        session.close()
    assert compared > 1000 and 0 < with_leader < compared


def test_a_ring_run_measures_the_same_with_and_without_its_fcd(tmp_path):
    settings = {"scenario": "paper-IV", "attack": "pa", "devices": True}
    kept = run_settings({**settings, "fcd": "keep"}, tmp_path / "keep")
    dropped = run_settings({**settings, "fcd": "drop"}, tmp_path / "drop")
    assert kept.first_collision_s == dropped.first_collision_s
    assert (tmp_path / "keep" / "fcd.csv").is_file() and not list((tmp_path / "drop").glob("fcd*"))
    for name in ("metrics.csv", "energy.csv", "severity.csv", "collisions.csv"):
        assert (tmp_path / "keep" / name).read_bytes() == (tmp_path / "drop" / name).read_bytes(), name
    # and a user who recomputes the metrics from the kept fcd.csv gets metrics.csv's numbers
    config = from_settings({**settings, "fcd": "keep"})
    again = scan(tmp_path / "keep" / "fcd.csv", config.scenario.phases).metrics(None, kept.first_collision_s)
    assert [round(m.v_avg_mps, 6) for m in again] == [round(m.v_avg_mps, 6) for m in kept.metrics]


def test_sumo_writes_no_fcd_for_a_ring_run_that_drops_it(tmp_path):
    for mode, writes in (("drop", False), ("keep", True), ("gzip", True)):
        source = source_for(from_settings({"scenario": "paper-I", "fcd": mode}))
        (tmp_path / mode).mkdir()
        args = source.prepare(tmp_path / mode).sumo_args
        assert ("--fcd-output" in args) == writes, mode


def test_a_figures_fcd_carries_what_the_figures_read_and_changes_no_result(tmp_path):
    """reproduce's default keeps, for its figure runs, SUMO's Parquet FCD of the figures' attributes only:
    the columns the figures read from it are those of the full CSV FCD at full precision (equal to the
    CSV's printed rounding), and every result file is the same."""
    import gzip

    import pyarrow.parquet as pq

    from sumo_attacks.reports.fcd_columns import read_fcd_columns
    from sumo_attacks.sumo.fcd import FIGURE_FCD_ATTRIBUTES

    settings = {"scenario": "paper-IV", "attack": "ba", "devices": True, "detection": True, "fcd": "gzip"}
    full = run_settings(settings, tmp_path / "full")
    figures = run_settings({**settings, "fcd_attributes": "figures"}, tmp_path / "figures")
    assert full.first_collision_s == figures.first_collision_s
    for name in ("metrics.csv", "energy.csv", "severity.csv", "collisions.csv", "detection_summary.csv"):
        assert (tmp_path / "full" / name).read_bytes() == (tmp_path / "figures" / name).read_bytes(), name
    assert sorted(p.name for p in (tmp_path / "figures").glob("fcd*")) == ["fcd.parquet"]
    columns = pq.read_schema(tmp_path / "figures" / "fcd.parquet").names
    assert columns == ["timestep_time", "vehicle_id"] + [f"vehicle_{a}" for a in FIGURE_FCD_ATTRIBUTES]
    with gzip.open(tmp_path / "full" / "fcd.csv.gz", "rt") as f:
        assert {"vehicle_acceleration", "vehicle_fuel", "vehicle_electricity"} <= set(f.readline().strip().split(";"))
    a, b = read_fcd_columns(tmp_path / "full" / "fcd.csv.gz"), read_fcd_columns(tmp_path / "figures" / "fcd.parquet")
    assert a.vehicles == b.vehicles and a.types == b.types and len(a.vehicles) == 10
    finer = 0
    for vid in a.vehicles:
        assert a.time_s[vid].tobytes() == b.time_s[vid].tobytes(), vid
        for column in ("speed_mps", "gap_m", "pos_m"):
            x, y = getattr(a, column)[vid], getattr(b, column)[vid]
            assert x.shape == y.shape and np.array_equal(np.isnan(x), np.isnan(y)), (vid, column)
            # the CSV prints 3 decimals at 0.033 s steps: the Parquet's doubles round to them
            assert np.nanmax(np.abs(x - y)) <= 0.0005 + 1e-9, (vid, column)
            finer += int(np.any(x != y))
        assert a.lanes[vid] == b.lanes[vid]
    assert finer > 0  # the Parquet's values are the unrounded ones, not a copy of the CSV's
    assert sum(int(math.isnan(g)) for g in a.gap_m["1"]) < len(a.gap_m["1"])  # the gaps are read, not all missing
    assert '"fcd_attributes": "figures"' in (tmp_path / "figures" / "run.json").read_text()
