"""Post-processing FCD files written elsewhere (tools/fcd_metrics.py, phase_metrics): gzipped XML,
persons and containers, files without the leader attributes, empty and truncated files; no SUMO.

The layouts are SUMO 1.28's own: its CSV writes persons and containers as rows of the same
`vehicle_*` columns with empty leader cells, a run without any vehicle as the time column alone,
and the XML writes <person>/<container> elements beside the <vehicle> ones.
"""

from __future__ import annotations

import gzip
import importlib.util
from pathlib import Path

import pytest

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import Phase
from sumo_attacks.run.fcd_metrics import iter_samples, phase_metrics

TOOLS = Path(__file__).resolve().parents[1] / "tools"
PHASES = (Phase("early", 0.0, 2.0), Phase("late", 2.0, 4.0))
HEADER = "timestep_time;vehicle_id;vehicle_type;vehicle_speed;vehicle_lane;vehicle_edge;vehicle_leaderID;vehicle_leaderGap"


def _tool():
    spec = importlib.util.spec_from_file_location("fcd_metrics", TOOLS / "fcd_metrics.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


fcd_metrics = _tool()


def _steps():
    """(t, vehicles, persons): two cars, a walking person and a container, at 0.5 s steps over 0..4 s."""
    out = []
    for k in range(9):
        t = 0.5 * k
        cars = [("a", 1.0 + k, "b", 30.0 - k), ("b", 4.0, "", -1.0)]
        others = [("person", "p0", 1.2), ("container", "c0", 0.0)]
        out.append((t, cars, others))
    return out


def _xml(with_leader: bool = True) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<fcd-export>"]
    for t, cars, others in _steps():
        lines.append(f'    <timestep time="{t:.2f}">')
        for vid, v, lead, gap in cars:
            leader = f' leaderID="{lead}" leaderSpeed="-1" leaderGap="{gap:.2f}"' if with_leader else ""
            lines.append(f'        <vehicle id="{vid}" type="car" speed="{v:.2f}" lane="e_0"{leader}/>')
        for tag, pid, v in others:
            lines.append(f'        <{tag} id="{pid}" type="DEFAULT_PEDTYPE" speed="{v:.2f}" edge="e"/>')
        lines.append("    </timestep>")
    lines.append("</fcd-export>")
    return "\n".join(lines) + "\n"


def _csv() -> str:
    rows = [HEADER]
    for t, cars, others in _steps():
        rows += [f"{t:.2f};{vid};car;{v:.2f};e_0;;{lead};{gap:.2f}" for vid, v, lead, gap in cars]
        rows += [f"{t:.2f};{pid};DEFAULT_PEDTYPE;{v:.2f};;e;;" for _, pid, v in others]  # as SUMO writes them
    return "\n".join(rows) + "\n"


def _write(path: Path, text: str) -> Path:
    path.write_bytes(gzip.compress(text.encode()) if path.name.endswith(".gz") else text.encode())
    return path


def _run_tool(path: Path, capsys) -> tuple[int, str, str]:
    code = fcd_metrics.main(fcd_metrics.get_options([str(path), "--phases", "early=0:2,late=2:4"]))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_gzipped_xml_is_streamed_like_the_plain_file(tmp_path, capsys):
    """lxml 6 no longer inflates a file iterparse opens by name: fcd.xml.gz (`--fcd gzip --fcd-format xml`,
    or a user's `fcd-output` ending in .xml.gz) was refused as 'not well-formed XML'."""
    plain = _write(tmp_path / "f.xml", _xml())
    packed = _write(tmp_path / "f.xml.gz", _xml())
    assert phase_metrics(packed, PHASES) == phase_metrics(plain, PHASES)
    assert [s.vehicle_id for s in iter_samples(packed)] == [s.vehicle_id for s in iter_samples(plain)]
    code, out, err = _run_tool(packed, capsys)
    assert (code, err) == (0, "") and len(out.splitlines()) == 3


def test_gzipped_route_file_of_a_sumocfg_is_read(tmp_path):
    from sumo_attacks.sumo.sumocfg import read_sumocfg

    (tmp_path / "n.net.xml").write_text("<net/>\n")
    _write(tmp_path / "r.rou.xml.gz", '<routes><vType id="car"/><vehicle id="v0" type="car" depart="0"/></routes>\n')
    (tmp_path / "s.sumocfg").write_text('<configuration><input><net-file value="n.net.xml"/>'
                                        '<route-files value="r.rou.xml.gz"/></input></configuration>\n')
    cfg = read_sumocfg(tmp_path / "s.sumocfg")
    assert "car" in cfg.vtypes


@pytest.mark.parametrize("name", ["f.xml.gz", "f.csv.gz"])
def test_truncated_gzip_is_one_line_exit_2(tmp_path, capsys, name):
    text = _xml() if ".xml" in name else _csv()
    whole = gzip.compress(text.encode())
    path = tmp_path / name
    path.write_bytes(whole[: len(whole) // 2])
    code, out, err = _run_tool(path, capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and str(path) in err and "Traceback" not in err


@pytest.mark.parametrize("content", [b"not gzip at all\n", b"\x1f\x8b\x08\x00broken"])
def test_csv_gz_that_is_not_gzip_is_one_line_exit_2(tmp_path, capsys, content):
    path = tmp_path / "f.csv.gz"
    path.write_bytes(content)
    code, _, err = _run_tool(path, capsys)
    assert code == 2 and err.count("\n") == 1 and str(path) in err


def test_truncated_plain_csv_is_refused(tmp_path, capsys):
    """SUMO ends every row with a line break; a file cut inside its last number gave that cut number."""
    text = HEADER + "\n0.00;a;car;10.00;e_0;;b;21.00\n0.50;a;car;10.00;e_0;;b;21.75\n"
    path = _write(tmp_path / "f.csv", text[:-2])  # the last gap cut to 21.7: a whole row of numbers still
    code, _, err = _run_tool(path, capsys)
    assert code == 2 and "truncated" in err and str(path) in err


@pytest.mark.parametrize("name", ["f.csv", "f.csv.gz"])
def test_persons_and_containers_of_a_csv_are_not_vehicles(tmp_path, name):
    """The XML reads <vehicle> elements only; the CSV's person and container rows counted as vehicles
    (their speeds in V_avg and VSD: 2.5 m/s lower V_avg here)."""
    xml = phase_metrics(_write(tmp_path / "f.xml", _xml()), PHASES)
    csv = phase_metrics(_write(tmp_path / name, _csv()), PHASES)
    for c, x in zip(csv, xml):  # the same samples; the two readers' sums round differently
        assert c.vehicles == x.vehicles
        for field in ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s"):
            assert getattr(c, field) == pytest.approx(getattr(x, field), rel=1e-12)
    early = xml[0]
    assert early.vehicles == 2 and early.v_avg_mps == pytest.approx((2.5 + 4.0) / 2)
    assert {s.vehicle_id for s in iter_samples(tmp_path / name)} == {"a", "b"}


def test_persons_written_with_fewer_columns_by_an_older_sumo_are_skipped(tmp_path):
    """SUMO 1.26 writes a person's CSV row with its own, fewer attributes (measured: 11 cells under a
    14-column header); pyarrow refused the whole file ('Expected 14 columns, got 11')."""
    rows = [HEADER]
    for t, cars, others in _steps():
        rows += [f"{t:.2f};{vid};car;{v:.2f};e_0;;{lead};{gap:.2f}" for vid, v, lead, gap in cars]
        rows += [f"{t:.2f};{pid};DEFAULT_PEDTYPE;{v:.2f};e" for _, pid, v in others]  # 5 of the 8 columns
    short = phase_metrics(_write(tmp_path / "short.csv", "\n".join(rows) + "\n"), PHASES)
    assert short == phase_metrics(_write(tmp_path / "f.csv", _csv()), PHASES)
    with pytest.raises(ConfigError, match="not a readable FCD CSV"):  # a row with more cells is still an error
        phase_metrics(_write(tmp_path / "long.csv", _csv().replace(";e_0;;b;", ";e_0;;b;x;", 1)), PHASES)


def test_xml_without_leader_attributes_is_refused_like_the_csv(tmp_path, capsys):
    """It gave V_avg and VSD with SSD and THW silently empty (exit 0); the CSV without the columns exits 2."""
    path = _write(tmp_path / "f.xml", _xml(with_leader=False))
    with pytest.raises(ConfigError, match="leaderID") as info:
        phase_metrics(path, PHASES)
    assert info.value.source == str(path)
    code, out, err = _run_tool(path, capsys)
    assert code == 2 and out == "" and err.count("\n") == 1 and "leaderID" in err and str(path) in err


@pytest.mark.parametrize("name", ["f.csv", "f.csv.gz"])
def test_csv_of_a_run_without_vehicles_is_an_fcd_without_samples(tmp_path, name):
    """SUMO writes the time column alone when no vehicle ever drove; the XML of the same run has empty
    timesteps and gives phases without samples (valid false): the CSV was refused for a missing vehicle_id."""
    xml = _write(tmp_path / "f.xml", '<fcd-export>\n<timestep time="0.00"/>\n<timestep time="1.00"/>\n</fcd-export>\n')
    csv = _write(tmp_path / name, "timestep_time\n0.00\n1.00\n")
    assert phase_metrics(csv, PHASES) == phase_metrics(xml, PHASES)
    assert [m.valid for m in phase_metrics(csv, PHASES)] == [False, False]


def test_vehicles_none_of_which_is_in_the_fcd_are_one_line_exit_2(tmp_path, capsys):
    """Before: exit 0 with every phase empty and invalid."""
    path = _write(tmp_path / "f.csv", _csv())
    vid = next(iter(iter_samples(path))).vehicle_id
    phases = ["--phases", "early=0:2,late=2:4"]
    assert fcd_metrics.main(fcd_metrics.get_options([str(path), *phases, "--vehicles", f"{vid},nosuch"])) == 0
    capsys.readouterr()
    assert fcd_metrics.main(fcd_metrics.get_options([str(path), *phases, "--vehicles", "nosuch,nor_this"])) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--vehicles: nosuch,nor_this: no vehicle of these is in" in err, err
