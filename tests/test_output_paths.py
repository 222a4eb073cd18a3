"""An output path that cannot be made is one line and exit 2 before anything runs, on every command
(before: a traceback from mkdir, exit 1; `beyond` first ran all its runs into the error)."""

from __future__ import annotations

import os

import pytest

from sumo_attacks.cli import main
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run.outputs import prepare_out_dir
from sumo_attacks.sumo.input_files import check_sumo_inputs


@pytest.fixture()
def a_file(tmp_path):
    path = tmp_path / "F"
    path.write_text("a file, not a folder")
    return path


@pytest.mark.parametrize("argv", [
    ["reproduce", "--only", "baseline", "--out", "{F}/sub"],
    ["beyond", "--only", "baseline", "--out", "{F}/sub"],
])
def test_an_out_under_a_file_is_refused_before_any_run(a_file, capsys, argv):
    assert main([a.replace("{F}", str(a_file)) for a in argv]) == 2
    err = capsys.readouterr()
    assert err.err == f"sumo-attacks: error: --out: {a_file}/sub: cannot create the folder (Not a directory)\n"
    assert "failed:" not in err.out  # no run was started


def test_prepare_out_dir_names_the_option_and_the_reason(a_file):
    with pytest.raises(ConfigError) as info:
        prepare_out_dir(a_file / "sub", "out")
    assert (info.value.source, info.value.field) == ("out", str(a_file / "sub"))
    loop = a_file.parent / "loop"
    os.symlink(loop, loop)
    with pytest.raises(ConfigError, match="a symbolic link loop"):
        prepare_out_dir(loop)


def test_an_os_error_of_any_command_is_one_line_and_exit_2(monkeypatch, capsys, tmp_path):
    import sumo_attacks.commands.net_cmd as net_cmd

    def refuse(args):
        raise PermissionError(13, "Permission denied", str(tmp_path / "x.net.xml"))

    monkeypatch.setattr(net_cmd, "handle_ring", refuse)
    assert main(["net", "ring", "--output", str(tmp_path / "x.net.xml")]) == 2
    assert capsys.readouterr().err == f"sumo-attacks: error: {tmp_path / 'x.net.xml'}: Permission denied\n"


@pytest.mark.parametrize("argv", [
    ["net", "ring", "--output", "{D}"],
    ["plot", "{D}", "--kind", "curve", "--out", "{D}"],
    ["reproduce", "--only", "", "--out", "{D}/r"],
    ["beyond", "--only", " , ", "--out", "{D}/b"],
    ["beyond", "--report-only", "--out", "{D}/nowhere"],
])
def test_outputs_that_are_folders_empty_lists_and_nothing_to_report_on_are_refused(tmp_path, capsys, argv):
    """Before: a folder as --output/--out was a traceback (or matplotlib's "Format 'part' is not
    supported"); --only "" ran every family; beyond --report-only made the folder and an empty report."""
    assert main([a.replace("{D}", str(tmp_path)) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sumo-attacks: error: ") and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_symlink_loop_as_a_net_file_is_named(tmp_path):
    (tmp_path / "loop.net.xml").symlink_to(tmp_path / "loop.net.xml")
    (tmp_path / "c.sumocfg").write_text('<configuration><input><net-file value="loop.net.xml"/></input></configuration>')
    with pytest.raises(ConfigError, match="a symbolic link loop, no file") as info:
        check_sumo_inputs(tmp_path / "c.sumocfg")
    assert info.value.source == str(tmp_path / "loop.net.xml")
    os.mkfifo(tmp_path / "fifo.net.xml")
    (tmp_path / "d.sumocfg").write_text('<configuration><input><net-file value="fifo.net.xml"/></input></configuration>')
    with pytest.raises(ConfigError, match="not a regular file"):
        check_sumo_inputs(tmp_path / "d.sumocfg")
