"""A taken-over vehicle differs from plain SUMO only by what the attack corrupts: the steps where the
attack passes the truth are SUMO's own (run/controller.py, follow model "own"; docs/porting.md).

On two generated networks where the command path alone does not match plain SUMO (an on-ramp
motorway with a lane drop, actionStepLength 1 s and Krauss dawdling; the spider with its priority
junctions and an unregulated centre), `truth` writes plain SUMO's FCD byte for byte, while
`--command-truth` (every step commanded) does not. DPDA hands its truthful steps back and commands
the rest. A corrupted step whose input SUMO's model drives as the truth (BA's phantom too far ahead to
bind) is SUMO's own too: such an attack leaves plain SUMO's FCD.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from generated_nets import netconvert_net, spider, write_onramp_highway, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def ramp(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("ramp")
    write_onramp_highway(d, flow_end_s=150)
    routes = d / "hw.rou.xml"
    text = routes.read_text().replace('<vType id="car" sigma="0"', '<vType id="car" actionStepLength="1" sigma="0.5"')
    routes.write_text(text.replace('<vType id="truck"', '<vType id="truck" actionStepLength="1"'))
    return write_sumocfg(d, "hw.net.xml", "hw.rou.xml", 200)


def _run(cfg: Path, out: Path, attack: str, *extra: str, window: str = "20:180") -> dict:
    code = main(["run", "--sumocfg", str(cfg), "--attack", attack, "--targets", "fraction:0.3", "--window", window,
                 "--seed", "7", *extra, "--out", str(out)])
    assert code == 0, f"{attack}: exit code {code}"
    return json.loads((out / "run.json").read_text())


@pytest.mark.parametrize("network", ["ramp", "spider"])
def test_the_truth_is_plain_sumo_byte_for_byte(network, ramp, tmp_path):
    cfg, window = (ramp, "20:180") if network == "ramp" else (spider(tmp_path), "5:140")
    _run(cfg, tmp_path / "plain", "none", window=window)
    truth = _run(cfg, tmp_path / "truth", "truth", window=window)
    commanded = _run(cfg, tmp_path / "commanded", "truth", "--command-truth", window=window)
    assert len(truth["attacked"]) > 10 and truth["commands"] == 0 and truth["truthful_steps"] > 1000
    plain_fcd = (tmp_path / "plain" / "fcd.csv").read_bytes()
    assert (tmp_path / "truth" / "fcd.csv").read_bytes() == plain_fcd
    assert (tmp_path / "truth" / "collisions.csv").read_text() == (tmp_path / "plain" / "collisions.csv").read_text()
    # the command path itself does not match here (docs/porting.md): the hand-back is what makes the truth exact
    assert commanded["commands"] > 1000 and commanded["truthful_steps"] == 0
    assert (tmp_path / "commanded" / "fcd.csv").read_bytes() != plain_fcd


def test_dpda_commands_only_its_stale_steps(ramp, tmp_path):
    handed = _run(ramp, tmp_path / "dpda", "dpda")
    commanded = _run(ramp, tmp_path / "dpda-all", "dpda", "--command-truth")
    assert handed["commands"] > 1000 and handed["truthful_steps"] > 100 and commanded["truthful_steps"] == 0
    # every step of the window is one of the three (the runs part after the first handed-back step)
    assert handed["commands"] + handed["truthful_steps"] + handed["unaffected_steps"] == pytest.approx(
        commanded["commands"], rel=0.2)
    assert commanded["unaffected_steps"] == 0


def test_a_corruption_that_never_binds_leaves_plain_sumo(tmp_path):
    # one lane, cars 20 s apart at one desired speed, dawdling: BA's phantom 50 m ahead never binds Krauss's follow
    # speed, so SUMO drives every step; the command path would dawdle them with a stream of its own instead
    netconvert_net(tmp_path, "r", '<node id="A" x="0" y="0"/><node id="B" x="3000" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="1" speed="13.89"/>')
    (tmp_path / "r.rou.xml").write_text('<routes><vType id="car" sigma="0.5" speedDev="0"/><flow id="f" type="car" begin="0" '
                                        'end="200" period="20" departSpeed="max" from="AB" to="AB"/></routes>')
    cfg = write_sumocfg(tmp_path, "r.net.xml", "r.rou.xml", 300)
    plain = _run(cfg, tmp_path / "plain", "none", window="20:280")
    ba = _run(cfg, tmp_path / "ba", "ba", window="20:280")
    assert plain["commands"] == 0 and ba["commands"] == 0 and ba["truthful_steps"] == 0 and ba["unaffected_steps"] > 1000
    assert (tmp_path / "ba" / "fcd.csv").read_bytes() == (tmp_path / "plain" / "fcd.csv").read_bytes()
