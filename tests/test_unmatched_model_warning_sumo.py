"""A run whose input files define a vType of a model whose commanded steps are not SUMO's warns of it,
once per model (run/sources.py UNMATCHED_MODELS): EIDM (getFollowSpeed does not follow EIDM's own
state: on a 3x3 two-lane light grid of EIDM cars the commanded truth drove 1.9 % faster than plain
SUMO), W99 (the lane changer's speed requests, not read back for it: -26 % on a lane drop),
PWagner2009 (-38 % on one lane); not Krauss or IDM, which were matched; ACC warns for the lane-change requests it loses (docs/porting.md)."""

from __future__ import annotations

import pytest

from generated_nets import write_straight_road, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize("model, attack, extra, warns", [("EIDM", "ba", (), True), ("EIDM", "truth", ("--command-truth",), True),
                                                         ("EIDM", "truth", (), False), ("EIDM", "none", (), False),
                                                         ("W99", "ba", (), True), ("PWagner2009", "fa", (), True),
                                                         ("Krauss", "ba", (), False), ("IDM", "ba", (), False),
                                                         ("ACC", "ba", (), True)])
def test_an_unmatched_model_warns_once(tmp_path, capsys, model, attack, extra, warns):
    write_straight_road(tmp_path, length_m=600)
    (tmp_path / "r.rou.xml").write_text(f'<routes><vType id="e" carFollowModel="{model}" sigma="0" speedDev="0"/>'
                                        '<route id="r" edges="AB"/><flow id="f" type="e" route="r" begin="0" end="10" period="2"/></routes>')
    cfg = write_sumocfg(tmp_path, "r.net.xml", "r.rou.xml", 20)
    assert main(["run", "--sumocfg", str(cfg), "--attack", attack, *extra, "--targets", "fraction:0.5", "--window", "2:18",
                 "--seed", "1", "--no-fcd", "--out", str(tmp_path / "out")]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if " use " in line]
    assert len(warned) == (1 if warns else 0), warned
    if warns:
        assert f"vType(s) e use {model}, " in warned[0] and f"as SUMO's {model} would" in warned[0]


def test_an_input_sumo_refuses_is_one_line_without_the_warning(tmp_path, capsys):
    # the warning is about a run that SUMO then refused to start (a truncated net): before, it came
    # first and the error second; now the warnings of the inputs are logged once SUMO has started
    write_straight_road(tmp_path, length_m=600)
    net = (tmp_path / "r.net.xml").read_text()
    (tmp_path / "cut.net.xml").write_text(net[: len(net) // 2])
    (tmp_path / "r.rou.xml").write_text('<routes><vType id="e" carFollowModel="EIDM"/>'
                                        '<route id="r" edges="AB"/><flow id="f" type="e" route="r" begin="0" end="10" period="2"/></routes>')
    cfg = write_sumocfg(tmp_path, "cut.net.xml", "r.rou.xml", 20)
    assert main(["run", "--sumocfg", str(cfg), "--attack", "ba", "--targets", "fraction:0.5", "--window", "2:18",
                 "--no-fcd", "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sumo-attacks: error: ") and "cut.net.xml" in lines[0], lines
    assert not (tmp_path / "out").exists()


def test_an_input_sumo_refuses_stays_bad_input_where_exceptions_pickle_their_chain(tmp_path):
    # Dask distributed installs tblib's pickling, which pickles an exception with its cause; libsumo's
    # cause does not pickle, and the refusal came back from the run's process as a crash (exit 1)
    import subprocess
    import sys

    write_straight_road(tmp_path, length_m=600)
    net = (tmp_path / "r.net.xml").read_text()
    (tmp_path / "cut.net.xml").write_text(net[: len(net) // 2])
    (tmp_path / "r.rou.xml").write_text('<routes><route id="r" edges="AB"/><flow id="f" route="r" begin="0" end="10" period="2"/></routes>')
    cfg = write_sumocfg(tmp_path, "cut.net.xml", "r.rou.xml", 20)
    script = ("import sys, libsumo, tblib.pickling_support\ntblib.pickling_support.install()\n"
              "from sumo_attacks.cli import main\nif __name__ == '__main__':\n    sys.exit(main(sys.argv[1:]))\n")
    (tmp_path / "script.py").write_text(script)
    done = subprocess.run([sys.executable, str(tmp_path / "script.py"), "run", "--sumocfg", str(cfg), "--attack", "ba",
                           "--targets", "fraction:0.5", "--window", "2:18", "--no-fcd", "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "cut.net.xml" in done.stderr.strip().splitlines()[-1]
