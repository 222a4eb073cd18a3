"""A --sumocfg run's own SUMO outputs, with real SUMO: a sweep's runs each write the outputs their
configuration asks for into their own folders, and a user's --output-prefix/--output-suffix leaves
the run's results as they are (sumo_attacks/run/sumo_outputs.py)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from sumo_attacks.campaigns.results import read_results
from sumo_attacks.campaigns.sweep import load_sweep, run_sweep
from sumo_attacks.run.runner import run_settings
from sumo_attacks.sumo.output_options import OutputNaming

pytestmark = pytest.mark.sumo

SETTINGS = {"targets": "fraction:0.5", "window": "20:50", "attack": "pa", "seed": 3, "sumo_args": ["--end", "60"]}


@pytest.fixture
def network(grid, tmp_path) -> Path:
    """The 4x4 grid in a folder of its own, with a configuration that names three outputs of its own
    and an additional file whose detector and edgeData name theirs."""
    src = grid.parent
    d = tmp_path / "net"
    d.mkdir()
    for name in ("grid.net.xml", "grid.rou.xml"):
        shutil.copy(src / name, d / name)
    (d / "out").mkdir()
    (d / "det.add.xml").write_text(
        '<additional><inductionLoop id="d1" lane="A0A1_0" pos="20" period="30" file="out/loops.xml"/>'
        '<inductionLoop id="d2" lane="A1A2_0" pos="20" period="30" file="out/loops.xml"/>'
        '<edgeData id="ed" period="60" file="edges.xml"/></additional>', encoding="utf-8")
    (d / "own.sumocfg").write_text(
        '<configuration><input><net-file value="grid.net.xml"/><route-files value="grid.rou.xml"/>'
        '<additional-files value="det.add.xml"/></input>'
        '<output><collision-output value="out/coll.xml"/><tripinfo-output value="trips.xml"/>'
        '<summary-output value="summary.xml"/></output>'
        '<time><begin value="0"/><end value="120"/><step-length value="0.1"/></time></configuration>', encoding="utf-8")
    return d


def _collisions(folder: Path) -> list:
    return pd.read_csv(folder / "collisions.csv").to_dict("records")


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}


def test_each_run_of_a_sweep_writes_the_configurations_outputs_into_its_own_folder(network, tmp_path, capfd):
    before = _files(network)
    text = "".join(f'{k} = {v!r}\n'.replace("'", '"') for k, v in SETTINGS.items() if k not in ("attack", "seed"))
    (tmp_path / "s.toml").write_text(f'[base]\nsumocfg = "net/own.sumocfg"\n{text}[grid]\nattack = ["pa", "truth"]\n'
                                     'seed = [3]\n', encoding="utf-8")
    outcome = run_sweep(load_sweep(tmp_path / "s.toml"), tmp_path / "sw", workers=2, progress=False)
    assert (outcome.ok, outcome.failed) == (2, 0)
    assert _files(network) == before  # nothing written beside the user's files
    assert "Warning:" not in capfd.readouterr().err  # SUMO's messages are in each run's sumo.log
    frame, _ = read_results(tmp_path / "sw")
    trips = {}
    for row in frame.itertuples():
        folder = tmp_path / "sw" / "runs" / row.run_id
        outputs = folder / "sumo-outputs"
        assert {p.name for p in outputs.iterdir()} == {"coll.xml", "trips.xml", "summary.xml", "loops.xml", "edges.xml"}
        # the run's collisions are the ones its own collision output holds
        assert row.collisions == len(_collisions(folder)) == (outputs / "coll.xml").read_text().count("<collision ")
        assert (outputs / "loops.xml").read_text().count('<interval ') == 2 * 2  # both detectors, 2 periods of 30 s
        trips[row.attack] = (outputs / "trips.xml").read_text().count("<tripinfo ")
        assert "Warning:" in (folder / "sumo.log").read_text() or row.collisions == 0
        import json

        record = json.loads((folder / "run.json").read_text())["sumo_outputs"]
        assert record["tripinfo-output"] == "sumo-outputs/trips.xml"
        assert record["det.add.xml inductionLoop d1"] == "sumo-outputs/loops.xml"
    assert frame.set_index("attack").loc["pa", "collisions"] > 0 == frame.set_index("attack").loc["truth", "collisions"]
    assert trips["pa"] > 0 and trips["truth"] > 0
    # the same run alone writes the same collisions where the configuration says
    single = run_settings({"sumocfg": str(network / "own.sumocfg"), **SETTINGS}, tmp_path / "single")
    assert _collisions(tmp_path / "single") == _collisions(tmp_path / "sw" / "runs" / frame.set_index("attack").loc["pa", "run_id"])
    assert len(single.collisions) == (network / "out" / "coll.xml").read_text().count("<collision ")
    assert not (tmp_path / "single" / "sumo-outputs").exists()


@pytest.mark.parametrize("naming", [["--output-prefix", "P.1_", "--output-suffix", "_s"], ["--output-prefix", "TIME_"]])
def test_a_users_output_prefix_and_suffix_leave_the_results_as_they_are(network, tmp_path, naming):
    plain = run_settings({"sumocfg": str(network / "own.sumocfg"), **SETTINGS}, tmp_path / "plain")
    (network / "out" / "coll.xml").unlink()  # read it again, and a run must find its own
    # the plug-in's own collision output (the configuration names none) and the user's
    (network / "bare.sumocfg").write_text((network / "own.sumocfg").read_text().replace(
        '<collision-output value="out/coll.xml"/>', ""), encoding="utf-8")
    for cfg in ("own.sumocfg", "bare.sumocfg"):
        named = run_settings({"sumocfg": str(network / cfg), **SETTINGS, "sumo_args": ["--end", "60", *naming]}, tmp_path / cfg)
        assert len(plain.collisions) > 0
        assert _collisions(tmp_path / cfg) == _collisions(tmp_path / "plain")
        assert named.summary["first_collision_s"] == plain.summary["first_collision_s"]
        assert {p.name for p in (tmp_path / cfg).iterdir()} == {p.name for p in (tmp_path / "plain").iterdir()}
    # the user's collision output is where SUMO wrote it, under their prefix and suffix, and it was read
    written = [p for p in (network / "out").iterdir() if p.name.endswith(("1_coll_s.xml", "_coll.xml"))]
    assert len(written) == 1 and written[0].read_text().count("<collision ") == len(plain.collisions)


@pytest.mark.parametrize("prefix", ["", "a.b_", "zz_"])
def test_sumo_names_its_outputs_as_output_naming_says(tmp_path, prefix, grid):
    from sumolib import checkBinary

    names = ["coll.xml", "c.y.xml", "x.csv.gz", ".hid", "noext", "a.bcdef.xml", "a.b_c_d.x"]
    for name in names:
        folder = tmp_path / f"n{names.index(name)}"
        folder.mkdir()
        args = [checkBinary("sumo"), "-n", str(grid.parent / "grid.net.xml"), "--end", "1", "--output-suffix", "_S",
                "--summary-output", str(folder / name)] + (["--output-prefix", prefix] if prefix else [])
        subprocess.run(args, check=True, capture_output=True)
        assert [p.name for p in folder.iterdir()] == [OutputNaming(prefix, "_S").applied(folder / name).name]


def test_a_sweep_run_that_fails_after_sumo_started_keeps_sumos_log(network, tmp_path):
    # g0.24 departs at 96 s, after the run's end: no vehicle to attack, found once SUMO has run
    (tmp_path / "s.toml").write_text('[base]\nsumocfg = "net/own.sumocfg"\ntargets = "ids:g0.24"\nwindow = "20:50"\n'
                                     'sumo_args = ["--end", "60"]\n[grid]\nattack = ["pa", "ba"]\n', encoding="utf-8")
    outcome = run_sweep(load_sweep(tmp_path / "s.toml"), tmp_path / "sw", workers=1, progress=False)
    assert (outcome.ok, outcome.failed) == (0, 2)
    for folder in (tmp_path / "sw" / "runs").iterdir():
        assert "matched no vehicle" in (folder / "error.txt").read_text()
        assert "Loading net-file from" in (folder / "sumo.log").read_text()


def test_environment_variables_in_the_configuration_and_a_detectors_file(network, tmp_path, monkeypatch):
    # SUMO replaces ${NAME} in its option values and in an additional file's output path (there after
    # joining it to the file's folder: a path that starts with ${NAME} works only for a file named from
    # the working folder, in plain SUMO too)
    from sumo_attacks.campaigns.executors import mp_context

    server = mp_context().Process(target=print)  # a forkserver started before the variables are set
    server.start()
    server.join()
    monkeypatch.setenv("SA_NET_DIR", str(network))
    monkeypatch.setenv("SA_NAME", "env-loops")
    (network / "env.sumocfg").write_text((network / "own.sumocfg").read_text().replace(
        'value="grid.net.xml"', 'value="${SA_NET_DIR}/grid.net.xml"'), encoding="utf-8")
    (network / "det.add.xml").write_text((network / "det.add.xml").read_text().replace(
        'file="out/loops.xml"', 'file="out/${SA_NAME}.xml"'), encoding="utf-8")
    (tmp_path / "s.toml").write_text('[base]\nsumocfg = "net/env.sumocfg"\ntargets = "fraction:0.5"\nwindow = "20:50"\n'
                                     'sumo_args = ["--end", "60"]\n[grid]\nattack = ["pa", "truth"]\n', encoding="utf-8")
    outcome = run_sweep(load_sweep(tmp_path / "s.toml"), tmp_path / "sw", workers=1, progress=False)
    assert (outcome.ok, outcome.failed) == (2, 0)
    for folder in (tmp_path / "sw" / "runs").iterdir():
        assert (folder / "sumo-outputs" / "env-loops.xml").read_text().count("<interval ") == 2 * 2
    assert not (network / "out" / "env-loops.xml").exists() and not list(network.glob("out/*env-loops.xml"))
    # a run in a process of its own (the CLI's `run`) sees them too; with libsumo loaded here it is
    # started by the forkserver (sumo_attacks/run/isolation.py)
    import libsumo  # noqa: F401

    from sumo_attacks.run.config import from_settings
    from sumo_attacks.run.isolation import run_isolated

    config = from_settings({"sumocfg": str(network / "env.sumocfg"), **SETTINGS})
    assert run_isolated(config, tmp_path / "alone").summary["sumocfg"] == str(network / "env.sumocfg")
    assert (network / "out" / "env-loops.xml").read_text().count("<interval ") == 2 * 2


def test_run_sends_them_into_its_folder_when_asked(network, tmp_path, capfd):
    from sumo_attacks.cli import main

    before = _files(network)
    assert main(["run", "--sumocfg", str(network / "own.sumocfg"), "--attack", "pa", "--targets", "fraction:0.5",
                 "--window", "20:50", "--seed", "3", "--sumo-outputs", "run", "--out", str(tmp_path / "o"),
                 "--", "--end", "60", "--log", "mine.log"]) == 0
    assert _files(network) == before and "Warning:" not in capfd.readouterr().err  # SUMO writes to descriptor 2
    outputs = tmp_path / "o" / "sumo-outputs"
    assert {p.name for p in outputs.iterdir()} == {"coll.xml", "trips.xml", "summary.xml", "loops.xml", "edges.xml", "mine.log"}
    # a log of the user's own holds SUMO's warnings, as it would in plain SUMO, and the terminal none
    assert "Warning: Vehicle" in (outputs / "mine.log").read_text() and not (tmp_path / "o" / "sumo.log").exists()
    assert main(["run", "paper-IV", "--sumo-outputs", "run", "--out", str(tmp_path / "ring")]) == 2
    assert "only with a sumocfg" in capfd.readouterr().err


def test_a_run_goes_on_to_the_configurations_end_after_the_last_vehicle_as_sumo_does(network, tmp_path):
    """Plain sumo runs to `end` with or without vehicles: its detectors' last intervals and its summary
    reach it. Before, the run stopped at the step no vehicle was left, so the user's detector and summary
    outputs of a run without any attack differed from plain SUMO's (1 interval of 5, flow +9 %)."""
    from sumo_attacks.cli import main
    from conftest import _binary

    plain = tmp_path / "plain"
    shutil.copytree(network, plain)
    subprocess.run([_binary("sumo"), "-c", str(plain / "own.sumocfg"), "--end", "600", "--seed", "3", "--no-step-log",
                    "--collision.action", "warn", "--collision.mingap-factor", "0"], check=True, capture_output=True)
    assert main(["run", "--sumocfg", str(network / "own.sumocfg"), "--attack", "none", "--targets", "fraction:0.5",
                 "--window", "20:50", "--seed", "3", "--sumo-outputs", "run", "--out", str(tmp_path / "o"),
                 "--", "--end", "600"]) == 0
    outputs = tmp_path / "o" / "sumo-outputs"
    summary = (plain / "summary.xml").read_text()
    assert summary.count("<step ") == 6000 and 'running="0"' in summary  # to the end, past the last vehicle
    assert (outputs / "summary.xml").read_text().count("<step ") == 6000
    assert (outputs / "loops.xml").read_text().count("<interval ") == (plain / "out" / "loops.xml").read_text().count("<interval ") == 2 * 20


def test_run_json_names_the_users_fcd_where_it_is_once_published(network, tmp_path):
    """Before: the path inside the run's work folder, gone once the run was published."""
    import json

    from sumo_attacks.cli import main

    out = tmp_path / "o"
    assert main(["run", "--sumocfg", str(network / "own.sumocfg"), "--attack", "pa", "--targets", "fraction:0.5",
                 "--window", "20:50", "--seed", "3", "--sumo-outputs", "run", "--out", str(out),
                 "--", "--end", "60", "--fcd-output", "mine.fcd.xml"]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["users_fcd"] == "sumo-outputs/mine.fcd.xml" == record["sumo_outputs"]["fcd-output"]
    assert (out / record["users_fcd"]).is_file()
