"""FCD as CSV (the default) gives the metrics and energy of FCD as XML; --fcd keep|gzip|drop.

The pure tests feed hand-written CSV (several record batches, SUMO's -1 for no leader, a phase of
two windows, a .gz file) and compare with hand-computed numbers and with the streaming XML
accumulator; the SUMO tests run the same ring and the same user network once per format.
"""

from __future__ import annotations

import csv
import gzip
import math
from pathlib import Path

import pytest

from sumo_attacks import api
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import Schedule
from sumo_attacks.reports.run_folder import RunFolder
from sumo_attacks.run.config import from_settings
from sumo_attacks.run.metrics import PhaseAccumulator
from sumo_attacks.run.phases import phases_for
from sumo_attacks.run.scenario import Phase
from sumo_attacks.run import fcd_scan
from sumo_attacks.sumo import fcd_csv

HEADER = "timestep_time;vehicle_id;vehicle_type;vehicle_speed;vehicle_leaderID;vehicle_leaderGap\n"


def _rows(n_steps: int = 40) -> list[tuple]:
    """Two vehicles over n_steps of 0.5 s; 'b' has no leader (SUMO: empty id, gap -1) every third step."""
    rows = []
    for k in range(n_steps):
        t = 0.5 * k
        rows.append((t, "a", "T", 10.0 + math.sin(k), "b", 20.0 + (k % 7)))
        lead, gap = ("", -1.0) if k % 3 == 0 else ("a", 15.0 - (k % 5))
        rows.append((t, "b", "T", 0.05 if k % 4 == 0 else 8.0 + 0.1 * k, lead, gap))
    return rows


def _write(path: Path, rows) -> Path:
    text = HEADER + "".join(f"{t:.3f};{v};{ty};{s!r};{lead};{g!r}\n" for t, v, ty, s, lead, g in rows)
    if path.name.endswith(".gz"):
        path.write_bytes(gzip.compress(text.encode()))
    else:
        path.write_text(text)
    return path


def _reference(rows, phases, vehicles=None):
    acc = PhaseAccumulator(phases, vehicles)
    for t, v, _, s, lead, g in rows:
        acc.add(t, v, s, None if (g < 0 and not lead) else g)
    return acc.result()


def _close(a, b, tol=1e-9):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert (x.phase, x.vehicles, x.valid) == (y.phase, y.vehicles, y.valid)
        for f in ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s"):
            u, w = getattr(x, f), getattr(y, f)
            assert (math.isnan(u) and math.isnan(w)) or abs(u - w) <= tol * max(1.0, abs(u)), (x.phase, f, u, w)


def test_one_vehicle_by_hand(tmp_path):
    # speeds 1, 2, 3, 4 and gaps 10, 10, 10, 30: mean 2.5, population std sqrt(1.25), gap std sqrt(75)
    rows = [(float(k), "a", "T", float(k + 1), "b", 30.0 if k == 3 else 10.0) for k in range(4)]
    path = _write(tmp_path / "f.csv", rows)
    (m,) = fcd_scan.scan(path, [Phase("all", 0.0, 10.0)], block_size=128, chunk_rows=3).metrics()
    assert m.v_avg_mps == pytest.approx(2.5)
    assert m.vsd_mean_mps == pytest.approx(math.sqrt(1.25))
    assert m.ssd_mean_m == pytest.approx(math.sqrt(75.0))
    assert m.thw_mean_s == pytest.approx((10 / 1 + 10 / 2 + 10 / 3 + 30 / 4) / 4)
    assert m.vehicles == 1


@pytest.mark.parametrize("name", ["f.csv", "f.csv.gz"])
def test_small_batches_and_windows_match_the_xml_accumulator(tmp_path, name):
    rows = _rows()
    path = _write(tmp_path / name, rows)
    phases = phases_for(Schedule(((3.0, 6.0), (9.0, 12.5))), 0.0, 20.0) + [Phase("off-grid", 1.25, 17.75), Phase("none", 50, 60)]
    got = fcd_scan.scan(path, phases, block_size=256, chunk_rows=7)  # many batches and chunks: the pairwise merge is exercised
    _close(got.metrics(), _reference(rows, phases))
    _close(got.metrics(["b", "nobody"]), _reference(rows, phases, ["b", "nobody"]))
    during = got.metrics()[1]
    assert during.phase == "during" and during.vehicles == 2


def test_unordered_time_and_missing_column_are_one_line_errors(tmp_path):
    rows = _rows(6)
    rows[5], rows[8] = rows[8], rows[5]
    with pytest.raises(ConfigError, match="timestep_time"):
        fcd_scan.scan(_write(tmp_path / "bad.csv", rows), [Phase("all", 0, 10)], block_size=128)
    (tmp_path / "short.csv").write_text("timestep_time;vehicle_id\n0.0;a\n")
    with pytest.raises(ConfigError, match="vehicle_speed"):
        fcd_scan.scan(tmp_path / "short.csv", [Phase("all", 0, 10)])


def test_fcd_settings_are_validated_with_the_option_name():
    with pytest.raises(ConfigError, match="--fcd: zip"):
        from_settings({"scenario": "paper-IV", "fcd": "zip"})
    with pytest.raises(ConfigError, match="--fcd-format: parquet"):
        from_settings({"scenario": "paper-IV", "fcd_format": "parquet"})


# --------------------------------------------------------------------------- with SUMO

def _metric_rows(path: Path) -> list[dict]:
    return list(csv.DictReader(path.open()))


def _same_numbers(a: Path, b: Path, tol: float = 1e-9) -> None:
    ra, rb = _metric_rows(a), _metric_rows(b)
    assert len(ra) == len(rb) > 0
    for x, y in zip(ra, rb):
        assert x.keys() == y.keys()
        for k in x:
            try:
                u, w = float(x[k]), float(y[k])
            except ValueError:
                assert x[k] == y[k], (k, x[k], y[k])
                continue
            assert abs(u - w) <= tol * max(1.0, abs(u)), (a.name, k, u, w)


@pytest.mark.sumo
def test_ring_with_devices_csv_equals_xml(tmp_path):
    base = {"scenario": "paper-IV", "attack": "ba", "powertrain": "ice", "devices": True}
    api.run({**base, "fcd_format": "xml"}, tmp_path / "xml")
    api.run(base, tmp_path / "csv")
    assert (tmp_path / "csv" / "fcd.csv").is_file() and not (tmp_path / "csv" / "fcd.xml").exists()
    assert (tmp_path / "xml" / "fcd.xml").is_file()
    assert (tmp_path / "csv" / "metrics.csv").read_bytes() == (tmp_path / "xml" / "metrics.csv").read_bytes()
    _same_numbers(tmp_path / "csv" / "energy.csv", tmp_path / "xml" / "energy.csv")


@pytest.mark.sumo
def test_sumocfg_csv_equals_xml_and_fcd_modes(grid, tmp_path):
    base = {"sumocfg": str(grid), "attack": "ba", "targets": "fraction:0.3", "window": "20:40,60:80", "seed": 3}
    api.run({**base, "fcd_format": "xml"}, tmp_path / "xml")
    api.run({**base, "fcd": "gzip"}, tmp_path / "gz")
    api.run({**base, "fcd": "drop"}, tmp_path / "drop")
    _same_numbers(tmp_path / "gz" / "metrics.csv", tmp_path / "xml" / "metrics.csv")
    _same_numbers(tmp_path / "drop" / "metrics.csv", tmp_path / "xml" / "metrics.csv")
    assert (tmp_path / "gz" / "fcd.csv.gz").is_file() and not (tmp_path / "gz" / "fcd.csv").exists()
    assert not any((tmp_path / "drop" / n).exists() for n in ("fcd.csv", "fcd.csv.gz", "fcd.xml"))
    # the figures' reader takes any format: the same series from the gzipped CSV as from the XML
    s_gz, s_xml = RunFolder(tmp_path / "gz").series(), RunFolder(tmp_path / "xml").series()
    assert s_gz.times.keys() == s_xml.times.keys() and len(s_gz.times) > 5
    vid = sorted(s_xml.times)[0]
    assert s_gz.times[vid] == s_xml.times[vid] and s_gz.speeds[vid] == s_xml.speeds[vid]
    with pytest.raises(ConfigError, match="keeps no FCD"):
        RunFolder(tmp_path / "drop").series()


def test_chunking_does_not_depend_on_the_record_batches(tmp_path):
    rows = _rows(200)
    path = _write(tmp_path / "f.csv", rows)
    phases = [Phase("all", 0.0, 100.0)]
    a = fcd_scan.scan(path, phases, block_size=256, chunk_rows=50).metrics()
    b = fcd_scan.scan(path, phases, block_size=4096, chunk_rows=50).metrics()
    assert a == b  # bit for bit, whatever the batch sizes


def test_a_timestep_without_vehicles_is_no_vehicle(tmp_path):
    # SUMO's CSV writes a timestep without any vehicle as one row with an empty id (fcd device on few vehicles)
    path = tmp_path / "f.csv"
    path.write_text(HEADER + "0.000;a;T;10.0;b;20.0\n0.500;;;;;\n1.000;a;T;12.0;b;20.0\n")
    (m,) = fcd_scan.scan(path, [Phase("all", 0.0, 10.0)]).metrics()
    assert m.vehicles == 1 and m.v_avg_mps == pytest.approx(11.0)
    assert [s.vehicle_id for s in fcd_csv.iter_samples(path)] == ["a", "a"]
