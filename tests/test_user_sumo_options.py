"""Options of a user's SUMO configuration the plug-in honours or refuses, never passes over.

A mesoscopic simulation (SUMO's --mesosim) is refused with a one-line error: its vehicles have no
car-following model for an attack to corrupt (before: `run --sumocfg` failed inside SUMO's first
step with exit code 1, after writing its output folder). The sumocfg's checks against the plan
(this one, unknown target ids) run before the output folder is made. A sumocfg's own fcd-output is
written where it asks, with the attributes the metrics read added (SUMO writes one FCD output).
Options that thin SUMO's FCD (a recording period, begin, probability, named vehicles, filters) are
said in a warning: the metrics are computed from that FCD; so are the vType and vehicle parameters
that keep vehicles out of it."""

from __future__ import annotations

import json

import pytest

from generated_nets import write_straight_road, write_sumocfg
from sumo_attacks.cli import main
from sumo_attacks.sumo.options import is_true, switched_on
from sumo_attacks.sumo.sumocfg import fcd_thinning


@pytest.mark.parametrize("text, on", [("true", True), ("TRUE", True), ("1", True), ("on", True), ("yes", True), ("x", True),
                                      ("false", False), ("0", False), ("off", False), ("", False)])
def test_sumo_booleans(text, on):
    assert is_true(text) is on


def test_where_an_option_is_switched_on():
    assert switched_on({"mesosim": "true"}, [], "mesosim") == "file"
    assert switched_on({}, ["--end", "60", "--mesosim"], "mesosim") == "args"  # a bare flag is true
    assert switched_on({}, ["--mesosim", "--end", "60"], "mesosim") == "args"
    assert switched_on({}, ["--mesosim=on"], "mesosim") == "args"
    assert switched_on({"mesosim": "true"}, ["--mesosim", "false"], "mesosim") is None  # after `--` wins, as in SUMO
    assert switched_on({"mesosim": "false"}, ["--mesosim-only"], "mesosim") is None
    assert switched_on({}, [], "mesosim") is None


def test_the_users_fcd_options_are_taken_out_once_merged():
    from sumo_attacks.sumo.options import without_options

    args = ["--end", "60", "--fcd-output", "a.xml", "--fcd-output.attributes=x,y", "--fcd-output.geo", "true", "--seed", "1"]
    assert without_options(args, ("fcd-output", "fcd-output.attributes")) == ["--end", "60", "--fcd-output.geo", "true",
                                                                              "--seed", "1"]
    # a one-letter synonym also in its one-dash form (SUMO's `-l FILE` for --log)
    assert without_options(["-l", "x.log", "--end", "9", "--log-file=y"], ("log", "log-file", "l")) == ["--end", "9"]


def test_the_options_that_thin_the_fcd():
    from types import SimpleNamespace

    def thinning(options, args=(), begin_s=0.0, step_length_s=0.5, **kw):
        cfg = SimpleNamespace(options=options, path="my.sumocfg", begin_s=begin_s, step_length_s=step_length_s)
        return fcd_thinning(cfg, list(args), **kw)

    assert thinning({"device.fcd.period": "5"}) == [("device.fcd.period", "5")]
    assert thinning({"device.fcd.period": "0.5"}) == []  # every step
    assert thinning({"device.fcd.period": "0"}) == []  # SUMO's default: every step
    assert thinning({"device.fcd.period": "5"}, ["--device.fcd.period", "0"]) == []  # `--` wins
    assert thinning({}, ["--device.fcd.period", "1"]) == [("device.fcd.period", "1")]
    assert thinning({}, ["--device.fcd.period", "1"], step_length_s=1.0) == []
    assert thinning({"device.fcd.period": "nonsense"}) == []  # SUMO's to refuse
    assert thinning({"device.fcd.begin": "1:00"}, step_length_s=1.0) == [("device.fcd.begin", "1:00")]  # 60 s
    assert thinning({"device.fcd.begin": "60"}, begin_s=60.0) == []  # from the simulation's begin
    assert thinning({}, ["--device.fcd.probability=0.3"]) == [("device.fcd.probability", "0.3")]
    assert thinning({"device.fcd.probability": "1"}) == []
    assert thinning({"device.fcd.explicit": "a,b"}) == [("device.fcd.explicit", "a,b")]
    assert thinning({"device.fcd.explicit": "a,b"}, own_explicit=True) == []  # --fcd-scope attacked's own
    assert thinning({"fcd-output.filter-edges.input-file": "e.txt"}) == [("fcd-output.filter-edges.input-file", "e.txt")]
    assert thinning({"end": "100"}, ["--seed", "3"]) == []


def _warnings(config, out, about: str, *extra: str) -> list[str]:
    """The stderr lines holding `about` of a BA run of this config, in a process of its own (what a person
    sees on stderr)."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "sumo_attacks", "run", "--sumocfg", str(config), "--attack", "ba",
                           "--targets", "fraction:0.5", "--window", "10:60", "--seed", "3", "--out", str(out), *extra],
                          capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    return [line for line in proc.stderr.splitlines() if about in line]


@pytest.fixture
def road(tmp_path):
    write_straight_road(tmp_path, length_m=1000.0)
    (tmp_path / "r.rou.xml").write_text('<routes><vType id="car" sigma="0"/><route id="r" edges="AB"/>'
                                        '<flow id="f" type="car" route="r" begin="0" end="60" period="5"/></routes>')
    cfg = write_sumocfg(tmp_path, "r.net.xml", "r.rou.xml", 80)
    meso = tmp_path / "meso.sumocfg"
    meso.write_text(cfg.read_text().replace("</configuration>", '  <processing><mesosim value="true"/></processing>\n</configuration>'))
    return cfg, meso


@pytest.mark.sumo
def test_run_refuses_a_mesoscopic_simulation(road, tmp_path, capsys):
    cfg, meso = road
    for config, extra, named in ((meso, [], f"{meso}: mesosim: true: a mesoscopic simulation"),
                                 (cfg, ["--", "--mesosim"], "-- --mesosim: true: a mesoscopic simulation")):
        out = tmp_path / f"out-{config.stem}"
        code = main(["run", "--sumocfg", str(config), "--attack", "ba", "--targets", "fraction:0.5", "--window", "10:60",
                     "--out", str(out), *extra])
        err = capsys.readouterr().err
        assert code == 2 and named in err and len(err.strip().splitlines()) == 1
        assert not out.exists()
    out = tmp_path / "out-ids"
    assert main(["run", "--sumocfg", str(cfg), "--attack", "ba", "--targets", "ids:f.0,nosuch", "--window", "10:60",
                 "--out", str(out)]) == 2
    assert "nosuch not in the route files" in capsys.readouterr().err and not out.exists()
    # switched off after `--`, the same file runs microscopically
    assert main(["run", "--sumocfg", str(meso), "--attack", "ba", "--targets", "fraction:0.5", "--window", "10:60",
                 "--out", str(tmp_path / "micro"), "--", "--mesosim", "false"]) == 0


@pytest.mark.sumo
def test_attach_refuses_a_mesoscopic_simulation(road):
    import libsumo

    import sumo_attacks
    from sumo_attacks.core.errors import ConfigError

    libsumo.start(["sumo", "-c", str(road[1]), "--no-warnings"])
    try:
        with pytest.raises(ConfigError, match="attach: mesosim: true: a mesoscopic simulation"):
            sumo_attacks.attach(libsumo, "ba", targets="fraction:0.5", windows=[(10, 60)])
    finally:
        libsumo.close()


@pytest.mark.sumo
def test_a_users_own_fcd_output_is_written_with_the_attributes_the_metrics_read(road, tmp_path):
    import xml.etree.ElementTree as ET

    cfg, _ = road
    mine = cfg.parent / "with-fcd.sumocfg"
    mine.write_text(cfg.read_text().replace("</configuration>", '  <output><fcd-output value="my-fcd.xml"/></output>\n</configuration>'))
    mine_fcd = cfg.parent / "my-fcd.xml"

    def run(config, out, *extra: str) -> list[str]:
        return _warnings(config, out, "FCD output", *extra)

    assert run(cfg, tmp_path / "plain") == []
    assert run(mine, tmp_path / "theirs") == []
    # their file, where they asked for it, with SUMO's default attributes and the ones the metrics read
    vehicle = next(ET.parse(mine_fcd).getroot().iter("vehicle"))
    assert {"x", "y", "angle", "slope", "leaderGap", "leaderSpeed"} <= set(vehicle.attrib)
    assert not (tmp_path / "theirs" / "fcd.csv").exists()
    assert (tmp_path / "theirs" / "metrics.csv").read_text() == (tmp_path / "plain" / "metrics.csv").read_text()
    assert json.loads((tmp_path / "theirs" / "run.json").read_text())["users_fcd"] == str(mine_fcd)
    # their own attribute list after `--`, and a CSV
    run(cfg, tmp_path / "csv", "--", "--fcd-output", str(tmp_path / "mine.csv"), "--fcd-output.attributes", "x,speed")
    header = (tmp_path / "mine.csv").read_text().splitlines()[0].split(";")
    assert "vehicle_x" in header and "vehicle_leaderGap" in header and "vehicle_y" not in header
    assert (tmp_path / "csv" / "metrics.csv").read_text() == (tmp_path / "plain" / "metrics.csv").read_text()
    # thinned to the attacked vehicles, theirs would lose the rest: the plug-in's replaces it, and says so
    mine_fcd.unlink()
    said = run(mine, tmp_path / "attacked", "--fcd-scope", "attacked")
    assert len(said) == 1 and "my-fcd.xml" in said[0] and "--no-fcd keeps yours" in said[0] and not mine_fcd.exists()


@pytest.mark.sumo
def test_a_thinned_fcd_is_said(road, tmp_path):
    cfg, _ = road
    thin = cfg.parent / "thin.sumocfg"
    thin.write_text(cfg.read_text().replace("</configuration>", '  <output><device.fcd.period value="5"/></output>\n</configuration>'))

    def said(config, out, *extra: str) -> list[str]:
        return _warnings(config, out, "thins the FCD", *extra)

    assert said(cfg, tmp_path / "plain") == []
    (line,) = said(thin, tmp_path / "thin")
    assert "thin.sumocfg: device.fcd.period 5" in line and "metrics" in line
    rows = (tmp_path / "thin" / "fcd.csv").read_text().splitlines()[1:]
    assert rows and {float(r.split(";")[0]) % 5 for r in rows} == {0.0}  # SUMO wrote every 5 s only, as said
    assert said(thin, tmp_path / "every", "--", "--device.fcd.period", "0") == []


def test_the_fcd_device_params_of_vtypes_and_vehicles(tmp_path):
    """has.fcd.device false (as SUMO reads a boolean) and device.fcd.probability below 1, on a vType, a
    vehicle, a trip or a flow, are found with their file and element; true, 1 and unreadable values are not."""
    from sumo_attacks.sumo.sumocfg import fcd_device_params, read_sumocfg

    write_straight_road(tmp_path, length_m=500.0)
    (tmp_path / "r.rou.xml").write_text(
        '<routes><vType id="car"><param key="has.fcd.device" value="false"/></vType>'
        '<vType id="bus"><param key="has.fcd.device" value="true"/><param key="color" value="1,0,0"/></vType>'
        '<vType id="van"><param key="device.fcd.probability" value="0.5"/></vType>'
        '<vType id="lorry"><param key="device.fcd.probability" value="1"/></vType>'
        '<vType id="odd"><param key="device.fcd.probability" value="half"/></vType><route id="r" edges="AB"/>'
        '<vehicle id="v1" route="r" depart="0"><param key="has.fcd.device" value="0"/></vehicle>'
        '<trip id="t1" from="AB" to="AB" depart="1"><param key="has.fcd.device" value="false"/></trip>'
        '<flow id="f" route="r" begin="0" end="9" period="3"><param key="has.fcd.device" value="x"/></flow></routes>')
    cfg = read_sumocfg(write_sumocfg(tmp_path, "r.net.xml", "r.rou.xml", 20))
    routes = str(tmp_path / "r.rou.xml")
    assert fcd_device_params(cfg) == [(routes, "has.fcd.device", "false", ["vType car", "trip t1"]),
                                      (routes, "device.fcd.probability", "0.5", ["vType van"]),
                                      (routes, "has.fcd.device", "0", ["vehicle v1"])]


def test_a_vtype_param_before_a_nested_car_following_model_is_kept(tmp_path):
    """A vType's <param>s before a nested <carFollowing-IDM> are still its own when its end is read (the
    streamed reader used to drop the child's earlier siblings, and with them the params), and the nested
    model's delta is still read."""
    from sumo_attacks.sumo.sumocfg import fcd_device_params, read_sumocfg

    write_straight_road(tmp_path, length_m=500.0)
    (tmp_path / "r.rou.xml").write_text(
        '<routes><vType id="car"><param key="has.fcd.device" value="false"/><carFollowing-IDM delta="3"/>'
        '<param key="device.fcd.probability" value="0.5"/></vType><route id="r" edges="AB"/>'
        '<vehicle id="v1" type="car" route="r" depart="0"/></routes>')
    cfg = read_sumocfg(write_sumocfg(tmp_path, "r.net.xml", "r.rou.xml", 20))
    routes = str(tmp_path / "r.rou.xml")
    assert fcd_device_params(cfg) == [(routes, "has.fcd.device", "false", ["vType car"]),
                                      (routes, "device.fcd.probability", "0.5", ["vType car"])]
    assert cfg.vtypes["car"].car_follow_model == "IDM" and cfg.vtypes["car"].delta == 3.0


@pytest.mark.sumo
def test_a_vtype_kept_out_of_the_fcd_is_said(road, tmp_path):
    """A vType whose vehicles carry no FCD device: SUMO writes none of them, and the warning names the
    routes file, the param and the vType."""
    cfg, _ = road
    (cfg.parent / "p.rou.xml").write_text(
        '<routes><vType id="car" sigma="0"/><vType id="ghost" sigma="0"><param key="has.fcd.device" value="false"/></vType>'
        '<route id="r" edges="AB"/><flow id="f" type="car" route="r" begin="0" end="60" period="10"/>'
        '<flow id="g" type="ghost" route="r" begin="5" end="60" period="10"/></routes>')
    ghost = cfg.parent / "ghost.sumocfg"
    ghost.write_text(cfg.read_text().replace('"r.rou.xml"', '"p.rou.xml"'))
    (line,) = _warnings(ghost, tmp_path / "ghost", "keeps vehicles out of the FCD")
    assert "p.rou.xml: param has.fcd.device=false on vType ghost" in line and "metrics" in line
    ids = {r.split(";")[1] for r in (tmp_path / "ghost" / "fcd.csv").read_text().splitlines()[1:]}
    assert ids and all(i.startswith("f.") for i in ids)  # SUMO wrote none of the ghosts, as said
    assert _warnings(cfg, tmp_path / "plain", "keeps vehicles out of the FCD") == []
