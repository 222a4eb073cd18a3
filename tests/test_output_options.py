"""SUMO's output options without SUMO: the names --output-prefix/--output-suffix give, and a sweep
run's outputs sent into its folder (sumo_attacks/sumo/output_options.py)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from sumo_attacks.sumo.output_options import OutputNaming, additional_outputs, into_folder, output_naming

#: (prefix, name, what SUMO 1.28 wrote with --output-suffix _S), measured with `sumo --summary-output`
MEASURED = [
    ("", "coll.xml", "coll_S.xml"), ("", "c.y.xml", "c_S.y.xml"), ("", "x.csv.gz", "x_S.csv.gz"),
    ("", ".hid", "_S.hid"), ("", "noext", "noext_S"), ("", "ab.cd.ef", "ab_S.cd.ef"),
    ("", "a.bcde.xml", "a_S.bcde.xml"), ("", "a.bcdef.xml", "a.bcdef_S.xml"), ("", "a.b_c_d.x", "a.b_c_d_S.x"),
    ("a.b_", "coll.xml", "a.b_coll_S.xml"), ("a.b_", "c.y.xml", "a_S.b_c.y.xml"), ("a.b_", ".hid", "a_S.b_.hid"),
    ("a.b_", "noext", "a.b_noext_S"), ("zz_", "c.y.xml", "zz_c_S.y.xml"), ("zz_", ".hid", "zz__S.hid"),
]


@pytest.mark.parametrize("prefix,name,written", MEASURED)
def test_the_names_sumo_writes_under_a_prefix_and_a_suffix(prefix, name, written):
    assert OutputNaming(prefix, "_S").applied(Path("/o") / name) == Path("/o") / written


def test_no_prefix_or_suffix_leaves_a_path_and_discarded_outputs_stay_discarded():
    assert OutputNaming().applied(Path("out/a.xml")) == Path("out/a.xml")
    assert OutputNaming("P_", "_S").applied(Path("out/a.xml")) == Path("out/P_a_S.xml")  # the folder stays
    assert OutputNaming("P_", "_S").applied(Path("/dev/null")) == Path("/dev/null")


def test_time_in_the_prefix_or_suffix_is_given_as_the_time_now():
    before = time.strftime("%Y-%m-%d-%H-%M")
    naming, args = output_naming({"output-prefix": "TIME_"}, {"output-suffix": "-TIME"})
    assert naming.prefix.startswith(before) and naming.prefix.endswith("_") and "TIME" not in naming.prefix
    assert naming.suffix == "-" + naming.prefix[:-1]
    assert args == ["--output-prefix", naming.prefix, "--output-suffix", naming.suffix]
    # without TIME, SUMO gets the user's own options as they are; after `--` wins over the file
    assert output_naming({"output-prefix": "a_"}, {"output-prefix": "b_"}) == (OutputNaming("b_", ""), [])


def test_every_output_the_configuration_names_goes_into_the_folder(tmp_path):
    folder = tmp_path / "outs"
    moved = into_folder(
        {"tripinfo": "out/trips.xml", "collision-output": "c.xml", "summary-output": "NUL", "log": "run.log",
         "save-state.files": "s1.xml, sub/s2.xml", "queue-output": "stdout", "end": "100"},
        {"summary-output": "out/trips.xml", "bt-output": "localhost:5000"}, folder)
    assert moved == {
        # after `--` wins; two outputs of one name: both kept, the second under its option's name
        "summary-output": str(folder / "trips.xml"),
        "tripinfo-output": str(folder / "tripinfo-output.trips.xml"),  # a synonym, given as the option's name
        "collision-output": str(folder / "c.xml"),
        "log": str(folder / "run.log"),
        "save-state.files": f"{folder / 's1.xml'},{folder / 's2.xml'}",
        "queue-output": "stdout", "bt-output": "localhost:5000",  # no file of the folder: as given
    }


def test_the_outputs_additional_files_name_themselves(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "more.add.xml").write_text('<additional><edgeData id="ed" period="60" file="ed.xml"/></additional>')
    add = tmp_path / "det.add.xml"
    add.write_text('<additional><inductionLoop id="d1" lane="e_0" pos="5" period="60" file="out/d.xml"/>'
                   '<inductionLoop id="d2" lane="e_0" pos="9" period="60" file="NUL"/>'
                   '<calibrator id="c" edge="e" pos="0" output="cal.xml"/><include href="sub/more.add.xml"/>'
                   '<rerouter id="r" edges="e" file="not-an-output.xml"/></additional>')
    found = additional_outputs([add])
    assert [(tag, ident, path) for _, tag, ident, path in found] == [
        ("inductionLoop", "d1", (tmp_path / "out" / "d.xml").resolve()),
        ("calibrator", "c", (tmp_path / "cal.xml").resolve()),
        ("edgeData", "ed", (tmp_path / "sub" / "ed.xml").resolve()),  # relative to the file that names it
    ]


def test_the_plug_ins_own_files_are_renamed_back_wherever_sumo_put_the_suffix(tmp_path):
    from types import SimpleNamespace

    from sumo_attacks.run.sumo_outputs import RunOutputs

    cfg = SimpleNamespace(options={"output-prefix": "p.q_"}, additional_files=())  # the .sumocfg's own options
    outputs = RunOutputs(cfg, ["--output-suffix", "_S"], tmp_path, into_run=False)
    fcd, log = outputs.own(tmp_path / "fcd.csv"), outputs.own(tmp_path / "sumo.log")
    (tmp_path / "p.q_fcd_S.csv").write_text("as the rule says")
    (tmp_path / "p_S.q_sumo.log").write_text("elsewhere")  # a suffix inside the prefix: found all the same
    (tmp_path / "other.txt").write_text("not SUMO's")
    outputs.after_close()
    assert fcd.read_text() == "as the rule says" and log.read_text() == "elsewhere"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fcd.csv", "other.txt", "sumo.log"]
