"""Reading a user's .sumocfg (no SUMO run): files resolved relative to it, vTypes, ids, bad input."""

from __future__ import annotations

from pathlib import Path

import pytest

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.sumo.sumocfg import SUMO_DEFAULT_IDM_DELTA, parse_time_s, read_sumocfg

ROUTES = """<routes>
  <vType id="idm" carFollowModel="IDM" accel="1.2" delta="3.5"/>
  <vType id="nested"><carFollowing-IDM delta="2"/></vType>
  <vType id="krauss" accel="2.0"/>
  <vTypeDistribution id="mix"><vType id="inmix" probability="1"/></vTypeDistribution>
  <vehicle id="solo" type="idm" depart="0" route="r"/>
  <flow id="fl" type="krauss" begin="0" end="100" period="10" route="r"/>
  <flow id="vph" begin="0" end="3600" vehsPerHour="60" route="r"/>
  <flow id="n5" number="5" begin="0" end="50" route="r"/>
</routes>
"""


def _write(folder: Path, cfg_body: str, routes: str = ROUTES) -> Path:
    sub = folder / "inputs"
    sub.mkdir(exist_ok=True)
    (sub / "net.net.xml").write_text("<net/>")
    (sub / "demand.rou.xml").write_text(routes)
    cfg = sub / "my.sumocfg"
    cfg.write_text(cfg_body)
    return cfg


CFG = """<configuration>
  <input><net-file value="net.net.xml"/><route-files value="demand.rou.xml"/></input>
  <time><begin value="10"/><end value="0:05:00"/><step-length value="0.05"/></time>
</configuration>"""


def test_files_resolve_relative_to_the_sumocfg_and_time_is_read(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = read_sumocfg(_write(tmp_path, CFG))
    assert cfg.net_file == tmp_path / "inputs" / "net.net.xml"
    assert cfg.route_files == (tmp_path / "inputs" / "demand.rou.xml",)
    assert (cfg.begin_s, cfg.end_s, cfg.step_length_s) == (10.0, 300.0, 0.05)


def test_extra_sumo_options_override_the_end(tmp_path):
    assert read_sumocfg(_write(tmp_path, CFG), ["--end", "120"]).end_s == 120.0
    assert read_sumocfg(_write(tmp_path, CFG), ["--end=90"]).end_s == 90.0


def test_vtypes_and_their_delta(tmp_path):
    cfg = read_sumocfg(_write(tmp_path, CFG))
    assert cfg.vtypes["idm"].delta == 3.5 and cfg.vtypes["idm"].is_idm
    assert cfg.vtypes["nested"].delta == 2.0 and cfg.vtypes["nested"].is_idm
    assert cfg.vtypes["krauss"].car_follow_model == "Krauss" and cfg.delta_of("krauss") == SUMO_DEFAULT_IDM_DELTA
    assert "inmix" in cfg.type_ids and "mix" in cfg.distributions and "DEFAULT_VEHTYPE" in cfg.type_ids


def test_vehicle_ids_and_flow_sizes(tmp_path):
    cfg = read_sumocfg(_write(tmp_path, CFG))
    assert cfg.known_ids.contains("solo") and cfg.known_ids.contains("fl.3") and not cfg.known_ids.contains("fl")
    ids = cfg.candidate_ids(lambda vid, t: True)
    assert "solo" in ids and "fl.9" in ids and "n5.4" in ids and "n5.5" not in ids and "vph.59" in ids
    assert cfg.candidate_ids(lambda vid, t: t == "krauss") == [f"fl.{k}" for k in range(len([i for i in ids if i.startswith("fl.")]))]


def test_missing_route_file_names_it(tmp_path):
    path = _write(tmp_path, CFG.replace("demand.rou.xml", "gone.rou.xml"))
    with pytest.raises(ConfigError, match="gone.rou.xml"):
        read_sumocfg(path)


def test_a_configuration_without_a_network_is_refused_unless_one_comes_after_the_double_dash(tmp_path):
    """Before, a traci run of it exited 1 with "Connection closed by SUMO" (its sumo quits silently)."""
    path = _write(tmp_path, CFG.replace('<net-file value="net.net.xml"/>', ""))
    with pytest.raises(ConfigError, match="none given") as caught:
        read_sumocfg(path)
    assert (caught.value.source, caught.value.field) == (str(path), "net-file")
    assert read_sumocfg(path, ["-n", str(path.parent / "net.net.xml")]).net_file == path.parent / "net.net.xml"


def test_doctype_and_broken_xml_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="DOCTYPE|document type"):
        read_sumocfg(_write(tmp_path, '<?xml version="1.0"?><!DOCTYPE c [<!ENTITY x "y">]><configuration><end value="&x;"/></configuration>'))
    with pytest.raises(ConfigError, match="not well-formed"):
        read_sumocfg(_write(tmp_path, "<configuration><input>"))
    with pytest.raises(ConfigError, match="not found"):
        read_sumocfg(tmp_path / "none.sumocfg")


def test_time_formats():
    assert parse_time_s("90", "f", "x") == 90.0
    assert parse_time_s("1:00:00", "f", "x") == 3600.0
    assert parse_time_s("1:00:00:00", "f", "x") == 86400.0
    with pytest.raises(ConfigError):
        parse_time_s("soon", "f", "x")


def test_a_time_given_after_the_double_dash_is_named_as_given(tmp_path):
    """Before: `-- --end abc` was reported as the .sumocfg's `end`."""
    with pytest.raises(ConfigError) as info:
        read_sumocfg(_write(tmp_path, CFG), ["--end", "abc"])
    assert str(info.value) == "-- --end: expected a time in seconds, got 'abc'"
    with pytest.raises(ConfigError) as info:
        read_sumocfg(_write(tmp_path, CFG), ["--step-length", "0"])
    assert str(info.value) == "-- --step-length: expected a positive step length, got 0"
    bad_file = CFG.replace('<end value="0:05:00"/>', '<end value="soon"/>')
    with pytest.raises(ConfigError) as info:
        read_sumocfg(_write(tmp_path, bad_file))
    assert (info.value.source, info.value.field) == (str(tmp_path / "inputs" / "my.sumocfg"), "end")


def test_a_flow_too_large_to_list_is_not_listed(tmp_path):
    """A flow of 10^14 vehicles ran the id list out of memory (MemoryError); now it is not listed in
    advance (None: --fcd-scope attacked then writes the FCD of all, with a warning)."""
    huge = ROUTES.replace('number="5"', 'number="100000000000000"')
    cfg = read_sumocfg(_write(tmp_path, CFG, routes=huge))
    assert cfg.candidate_ids(lambda vid, t: True) is None


def test_environment_variables_in_the_files_are_read_as_sumo_reads_them(tmp_path, monkeypatch):
    from sumo_attacks.sumo.input_files import check_sumo_inputs

    cfg_path = _write(tmp_path, CFG.replace('value="net.net.xml"', 'value="${NET_DIR}/net.net.xml"')
                      .replace('value="demand.rou.xml"', 'value="${NONE_SUCH_X}demand.rou.xml"'))
    monkeypatch.setenv("NET_DIR", str(tmp_path / "inputs"))
    monkeypatch.delenv("NONE_SUCH_X", raising=False)
    check_sumo_inputs(cfg_path)
    cfg = read_sumocfg(cfg_path)
    assert cfg.net_file == tmp_path / "inputs" / "net.net.xml"  # ${NET_DIR} replaced
    assert cfg.route_files == (tmp_path / "inputs" / "demand.rou.xml",)  # an unset variable: empty, as in SUMO
    assert "idm" in cfg.vtypes
    monkeypatch.delenv("NET_DIR")
    with pytest.raises(ConfigError) as err:
        check_sumo_inputs(cfg_path)
    assert err.value.source == "/net.net.xml" and "NET_DIR not set in the environment" in err.value.problem
