"""The plug-in's readers of the files SUMO loaded (sumo/xmlsafe.iter_elements, sumo/loaded_inputs.py,
sumo/input_files.py, sumo/sumocfg.py) read what SUMO reads: the files an `<include href>` names, in
place and relative to the including file, every spelling SUMO accepts, and memory stays flat on a
large route file that holds nothing they look for.
"""

from __future__ import annotations

import gzip
from pathlib import Path
from types import SimpleNamespace

import pytest

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.sumo.input_files import check_sumo_inputs
from sumo_attacks.sumo.loaded_inputs import Arrival, Area, LoadedInputs, arrival_of, mentions
from sumo_attacks.sumo.sumocfg import read_sumocfg
from sumo_attacks.sumo.xmlsafe import iter_elements


def test_memory_is_pruned_while_nothing_matches(tmp_path):
    """Before, the root kept every element read until the next match: a 100k-trip route file read for its
    parking areas (none) built the whole tree (250 MB RSS for a 6 MB file)."""
    path = tmp_path / "many.rou.xml"
    path.write_text("<routes>" + '<trip id="t" depart="0" from="a" to="b"/>' * 50_000 + '<parkingArea id="pa"/></routes>')
    seen = [len(element.getparent()) for element in iter_elements(path, ("parkingArea",))]
    assert len(seen) == 1 and seen[0] < 5_000  # the trips read before it were dropped chunk by chunk


def test_includes_are_read_in_place_relative_to_the_including_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "more.xml").write_text('<routes><vehicle id="b"/><include href="../last.xml"/></routes>')
    (tmp_path / "last.xml").write_text('<routes><vehicle id="c"/></routes>')
    (tmp_path / "broken.xml").write_text('<routes><vehicle id="x"')
    (tmp_path / "main.rou.xml").write_text(
        '<routes><vehicle id="a"/><include href="sub/more.xml"/><include href="missing.xml"/>'
        '<include href="broken.xml"/><include href="main.rou.xml"/><vehicle id="d"/></routes>')
    ids = [e.get("id") for e in iter_elements(tmp_path / "main.rou.xml", ("vehicle",), includes=True)]
    # a missing or broken included file is skipped (SUMO reports it and goes on), a loop is not followed
    assert ids == ["a", "b", "c", "d"]
    assert [e.get("id") for e in iter_elements(tmp_path / "main.rou.xml", ("vehicle",))] == ["a", "d"]


@pytest.mark.parametrize("attrs, expected", [
    ('arrivalSpeed="3" arrivalPos="center"', Arrival(3.0, None, True, None)),
    ('arrivalSpeed="0" arrivalPos="300" arrivalEdge="0"', Arrival(0.0, 300.0, False, 0)),
    ('arrivalSpeed="0" arrivalPos="-50"', Arrival(0.0, -50.0)),
    ('arrivalSpeed="2" arrivalPos="max"', Arrival(2.0, None)),
    ('arrivalSpeed="2"', Arrival(2.0, None)),
    ('arrivalSpeed="current" arrivalPos="10"', None),  # SUMO does not brake for it
    ('arrivalSpeed="0" arrivalPos="random"', None),  # SUMO draws it
    ('arrivalSpeed="nan"', None),
    ('arrivalPos="10"', None),
])
def test_arrival_spellings(attrs, expected):
    from lxml import etree

    assert arrival_of(etree.fromstring(f"<vehicle id='v' {attrs}/>")) == expected


def _session(additional: str, routes: str, net: str | None = None):
    options = {"additional-files": additional, "route-files": routes, **({"net-file": net} if net else {})}
    return SimpleNamespace(_api=SimpleNamespace(simulation=SimpleNamespace(getOption=options.__getitem__)))


def test_loaded_inputs_one_pass_with_includes_gzip_and_sumo_booleans(tmp_path):
    (tmp_path / "lots.xml").write_text(
        '<additional><parkingArea id="t" lane="e_0" roadsideCapacity="2" onRoad="t"><param key="k" value="v"/></parkingArea>'
        '<parkingArea id="x" lane="e_0" onRoad="X"><space x="1" y="2"/><space x="3" y="4"/></parkingArea>'
        '<parkingArea id="bad" lane="e_0" roadsideCapacity="2.5"/></additional>')
    (tmp_path / "p.add.xml").write_text('<additional><include href="lots.xml"/>'
                                        '<vehicle id="inadd" arrivalSpeed="1" arrivalPos="center"/></additional>')
    with gzip.open(tmp_path / "r.rou.xml.gz", "wt") as f:
        f.write('<routes><flow id="a.b" arrivalSpeed="0" arrivalPos="300"/>'
                '<parkingArea id="ignored" lane="e_0" roadsideCapacity="1"/></routes>')
    (tmp_path / "plain.rou.xml").write_text('<routes><trip id="t1" depart="0"/></routes>')
    inputs = LoadedInputs(_session(str(tmp_path / "p.add.xml"), f"{tmp_path / 'r.rou.xml.gz'},{tmp_path / 'plain.rou.xml'}"))
    vehicles, flows = inputs.arrivals()
    assert vehicles == {"inadd": Arrival(1.0, None, True, None)} and flows == {"a.b": Arrival(0.0, 300.0)}
    # SUMO reads parking areas from additional files only, and "t"/"x" are its booleans too
    assert inputs.parking_areas() == {"t": Area(2, 0, True), "x": Area(0, 2, True)}
    assert not mentions(tmp_path / "plain.rou.xml") and mentions(tmp_path / "r.rou.xml.gz")


def _scenario(tmp_path: Path, included: str) -> Path:
    (tmp_path / "net.net.xml").write_text("<net/>")
    (tmp_path / "inc").mkdir()
    (tmp_path / "inc" / "part.xml").write_text(included)
    (tmp_path / "demand.rou.xml").write_text('<routes><include href="inc/part.xml"/></routes>')
    cfg = tmp_path / "my.sumocfg"
    cfg.write_text('<configuration><input><net-file value="net.net.xml"/><route-files value="demand.rou.xml"/></input></configuration>')
    return cfg


def test_an_include_loop_is_refused_before_sumo_starts(tmp_path):
    """SUMO follows it without end: under libsumo a segmentation fault of the whole process (before: exit 1, no message of the cause)."""
    cfg = _scenario(tmp_path, '<routes><include href="../demand.rou.xml"/></routes>')
    with pytest.raises(ConfigError, match="include") as info:
        check_sumo_inputs(cfg)
    assert "\n" not in str(info.value)


def test_a_doctype_in_an_included_file_is_refused(tmp_path):
    cfg = _scenario(tmp_path, '<!DOCTYPE routes [<!ENTITY a "b">]><routes/>')
    with pytest.raises(ConfigError, match="DOCTYPE") as info:
        check_sumo_inputs(cfg)
    assert str(info.value).startswith(str(tmp_path / "inc" / "part.xml"))


def test_a_missing_include_is_left_to_sumo_and_included_types_are_known(tmp_path):
    cfg = _scenario(tmp_path, '<routes><include href="gone.xml"/><vType id="acc"/><flow id="f" type="acc" number="3"/></routes>')
    check_sumo_inputs(cfg)  # SUMO reports the missing file and goes on
    read = read_sumocfg(cfg)
    assert "acc" in read.vtypes and read.known_ids.contains("f.2")  # before: `--targets type:acc` was refused


def test_the_byte_scan_sees_through_gzip_and_not_through_utf16(tmp_path):
    """A gzipped file is scanned decompressed (before, its header's zero bytes made every .gz count as
    "cannot tell", so it was always parsed); a UTF-16 file is always parsed."""
    # gzip.compress writes no file name: a zero flags byte in the header, as many writers do
    (tmp_path / "plain.rou.xml.gz").write_bytes(gzip.compress(b'<routes>' + b'<trip id="t" depart="0"/>' * 1000 + b'</routes>'))
    (tmp_path / "lots.add.xml.gz").write_bytes(
        gzip.compress(b'<additional>' + b"<!-- -->" * 200_000 + b'<parkingArea id="p" lane="e_0"/></additional>'))
    (tmp_path / "u16.rou.xml").write_text('<routes><trip id="t" depart="0"/></routes>', encoding="utf-16")
    assert not mentions(tmp_path / "plain.rou.xml.gz")
    assert mentions(tmp_path / "lots.add.xml.gz")  # past the first chunk
    assert mentions(tmp_path / "u16.rou.xml")


def test_a_gzipped_route_file_cut_past_its_prolog_is_left_to_the_readers_that_name_it(tmp_path):
    """The include scan reads the whole file: a .gz cut short must not escape as an EOFError (a traceback)."""
    packed = gzip.compress(b'<routes><trip id="t" depart="0"/>' + b"<!-- -->" * 50_000 + b"</routes>")
    (tmp_path / "demand.rou.xml").write_bytes(packed[:-40])
    (tmp_path / "net.net.xml").write_text("<net/>")
    cfg = tmp_path / "my.sumocfg"
    cfg.write_text('<configuration><input><net-file value="net.net.xml"/><route-files value="demand.rou.xml"/></input></configuration>')
    check_sumo_inputs(cfg)  # the prolog is fine; sumo/sumocfg.py names the broken file (exit 2)
    with pytest.raises(ConfigError, match="not a readable gzip file"):
        read_sumocfg(cfg)


def test_speed_sign_steps_as_sumo_reads_them(tmp_path):
    (tmp_path / "signs.xml").write_text(
        '<additional><variableSpeedSign id="a" lanes="e_0 e_1"><step time="100" speed="8"/><step time="0:01:40.5" speed="12.5"/>'
        '<step time="300"/><step time="400" speed="-1"/><step time="soon" speed="3"/><param key="k" value="v"/></variableSpeedSign>'
        '</additional>')
    (tmp_path / "p.add.xml").write_text('<additional><include href="signs.xml"/>'
                                        '<variableSpeedSign id="b" lanes="f_0"><step time="0" speed="20"/></variableSpeedSign></additional>')
    (tmp_path / "r.rou.xml").write_text('<routes><variableSpeedSign id="ignored" lanes="g_0"><step time="5" speed="1"/>'
                                        '</variableSpeedSign></routes>')
    (tmp_path / "n.net.xml").write_text('<net><edge id="e"><lane id="e_0" speed="13.89"/><lane id="e_1" speed="11.11"/>'
                                        '</edge><edge id="f"><lane id="f_0" speed="30"/></edge></net>')
    inputs = LoadedInputs(_session(str(tmp_path / "p.add.xml"), str(tmp_path / "r.rou.xml"), str(tmp_path / "n.net.xml")))
    # "0:01:40.5" is SUMO's H:M:S; a step without a speed (or -1) gives the lanes their own speed back (the net's);
    # a time SUMO cannot read is left out; signs come from additional files only
    assert inputs.speed_signs() == {"e_0": {100_000: 8.0, 100_500: 12.5, 300_000: 13.89, 400_000: 13.89},
                                    "e_1": {100_000: 8.0, 100_500: 12.5, 300_000: 11.11, 400_000: 11.11}, "f_0": {0: 20.0}}
    # without the net's speeds, those steps are not foreseen
    unknown = LoadedInputs(_session(str(tmp_path / "p.add.xml"), str(tmp_path / "r.rou.xml")))
    assert unknown.speed_signs() == {"e_0": {100_000: 8.0, 100_500: 12.5}, "e_1": {100_000: 8.0, 100_500: 12.5}, "f_0": {0: 20.0}}
