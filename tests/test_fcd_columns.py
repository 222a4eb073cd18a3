"""The columnar FCD reader of the figures gives what the per-sample reader gives: the same series
and the same space-time points, on a hand-made CSV FCD (empty timesteps, no leader, internal lanes,
missing positions, a contact) and on its XML twin."""

from __future__ import annotations

import gzip
import math

import pytest

from sumo_attacks.reports.fcd_columns import path_points, read_fcd_columns, series_lists
from sumo_attacks.reports.spacetime import SpaceTime, edge_of, edge_offsets, path_positions
from sumo_attacks.run.fcd_metrics import iter_samples

HEADER = "timestep_time;vehicle_id;vehicle_type;vehicle_speed;vehicle_pos;vehicle_lane;vehicle_leaderID;vehicle_leaderGap"


def rows():
    out = []
    for k in range(40):
        t = round(0.5 * k, 2)
        if k == 3:
            out.append(f"{t};;;;;;;")  # a timestep without any vehicle
            continue
        for vid, (edge, pos0, v) in {"10": ("e1", 10.0, 4.0), "2": ("e0", 40.0, 6.0), "3": ("e0", 20.0, 8.0)}.items():
            if vid == "10" and k < 2:
                continue  # appears later
            pos = (pos0 + v * t) % 75.0
            lane = ":j1_0" if vid == "2" and k % 7 == 0 else f"{edge}_0"
            leader, gap = ("", "-1.00") if vid == "3" and k % 5 == 0 else ("x", f"{30.0 - 0.1 * k:.2f}")
            p = "" if vid == "2" and k == 9 else f"{pos:.2f}"
            out.append(f"{t};{vid};{'ACC' if vid == '3' else 'HDV'};{v + 0.01 * k:.2f};{p};{lane};{leader};{gap}")
    return out


@pytest.fixture
def fcd(tmp_path):
    path = tmp_path / "fcd.csv.gz"
    with gzip.open(path, "wt", encoding="utf-8") as f:
        f.write(HEADER + "\n" + "\n".join(rows()) + "\n")
    return path


def reference_series(path):
    times, gaps, speeds, types, positions, lanes = {}, {}, {}, {}, {}, {}
    for s in iter_samples(path):
        types.setdefault(s.vehicle_id, s.vehicle_type)
        times.setdefault(s.vehicle_id, []).append(s.time_s)
        speeds.setdefault(s.vehicle_id, []).append(s.speed_mps)
        gaps.setdefault(s.vehicle_id, []).append(math.nan if s.gap_m is None else s.gap_m)
        positions.setdefault(s.vehicle_id, []).append(math.nan if s.pos_m is None else s.pos_m)
        lanes.setdefault(s.vehicle_id, []).append(s.lane)
    return times, gaps, speeds, types, positions, lanes


def same(a, b):
    """Equal, NaN equal to NaN, dict order included."""
    if isinstance(a, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


def test_series_lists_equal_the_sample_reader(fcd):
    got, want = series_lists(read_fcd_columns(fcd)), reference_series(fcd)
    assert same(got, want)
    times, gaps, _, types, positions, lanes = got
    assert list(times) == ["2", "3", "10"] and types["3"] == "ACC"
    assert math.isnan(gaps["3"][0]) and math.isnan(positions["2"][8]) and lanes["2"][0] == ":j1_0"


@pytest.mark.parametrize("every", [1, 3, 5])
def test_path_points_equal_path_positions(fcd, every):
    edges = ["e0", "e1", "e2", "e3"]
    lengths = {e: 75.0 for e in edges}
    contacts = {"3": 12.5, "2": 12.5}
    want = path_positions(iter_samples(fcd), edges, lengths, contacts, every)
    points, got_contacts = path_points(read_fcd_columns(fcd), edge_offsets(edges, lengths), contacts, every, edge_of)
    got = SpaceTime(contacts=got_contacts)
    for vid, t, x, v in points:
        got.times[vid], got.positions_m[vid], got.speeds_mps[vid] = t, x, v
    assert list(got.times) == list(want.times)
    assert got.times == want.times and got.positions_m == want.positions_m and got.speeds_mps == want.speeds_mps
    assert got.contacts == want.contacts and set(got.contacts) == {"2", "3"}
    assert max(got.times["3"]) == 12.5


def test_xml_fcd_reads_the_same(fcd, tmp_path):
    steps = {}
    for s in iter_samples(fcd):
        gap = f' leaderGap="{s.gap_m}" leaderID="x"' if s.gap_m is not None else ""
        pos = f' pos="{s.pos_m}"' if s.pos_m is not None else ""
        steps.setdefault(s.time_s, []).append(f'<vehicle id="{s.vehicle_id}" type="{s.vehicle_type}" speed="{s.speed_mps}"{pos} lane="{s.lane}"{gap}/>')
    xml = tmp_path / "fcd.xml"
    xml.write_text("<fcd-export>" + "".join(f'<timestep time="{t}">' + "".join(v) + "</timestep>" for t, v in steps.items())
                   + "</fcd-export>", encoding="utf-8")
    assert same(series_lists(read_fcd_columns(xml)), reference_series(xml))


# ------------------------------------------------------------------ SUMO's Parquet FCD (reproduce's figure runs)

def parquet_twin(csv_path, out):
    """The CSV's table written as Parquet with SUMO's column names and types (numbers as doubles, an empty
    number as null, strings as strings)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    strings = ("vehicle_id", "vehicle_type", "vehicle_lane", "vehicle_leaderID")
    table = pacsv.read_csv(csv_path, parse_options=pacsv.ParseOptions(delimiter=";"),
                           convert_options=pacsv.ConvertOptions(
                               column_types={c: pa.string() if c in strings else pa.float64() for c in HEADER.split(";")},
                               strings_can_be_null=False))
    pq.write_table(table, out, row_group_size=25)  # several row groups: several batches, dictionaries each
    return out


def test_a_parquet_fcd_reads_as_its_csv_twin(fcd, tmp_path):
    from sumo_attacks.sumo import fcd_parquet

    from sumo_attacks.core.schedule import Phase
    from sumo_attacks.run.fcd_metrics import phase_metrics

    parquet = parquet_twin(fcd, tmp_path / "fcd.parquet")
    assert same(series_lists(read_fcd_columns(parquet)), series_lists(read_fcd_columns(fcd)))
    assert list(iter_samples(parquet)) == list(iter_samples(fcd))
    phases = (Phase("pre", 0.0, 8.0), Phase("post", 8.0, 20.0))
    metrics = phase_metrics(parquet, phases)
    assert metrics == phase_metrics(fcd, phases) and all(m.v_avg_mps > 0 for m in metrics)
    old = fcd_parquet.BATCH_ROWS
    fcd_parquet.BATCH_ROWS = 7  # batches cut inside a timestep: the same samples
    try:
        assert list(iter_samples(parquet)) == list(iter_samples(fcd))
    finally:
        fcd_parquet.BATCH_ROWS = old


def test_a_bad_parquet_fcd_is_a_one_line_error(fcd, tmp_path):
    import pyarrow.parquet as pq

    from sumo_attacks.core.errors import ConfigError

    garbage = tmp_path / "garbage" / "fcd.parquet"
    garbage.parent.mkdir()
    garbage.write_bytes(b"not parquet at all")
    with pytest.raises(ConfigError, match="not a readable Parquet FCD") as err:
        list(iter_samples(garbage))
    assert "\n" not in str(err.value)
    table = pq.read_table(parquet_twin(fcd, tmp_path / "full.parquet")).drop_columns(["vehicle_speed"])
    pq.write_table(table, tmp_path / "fcd.parquet")
    with pytest.raises(ConfigError, match="vehicle_speed"):
        read_fcd_columns(tmp_path / "fcd.parquet")
    with pytest.raises(ConfigError, match="not found"):
        list(iter_samples(tmp_path / "missing" / "fcd.parquet"))
