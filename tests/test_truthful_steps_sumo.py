"""A taken-over vehicle differs from plain SUMO only by what the attack corrupts: the steps where the
attack passes the truth are SUMO's own (run/controller.py, follow model "own"; docs/porting.md).

On two generated networks where the command path alone does not match plain SUMO (an on-ramp
motorway with a lane drop, actionStepLength 1 s and Krauss dawdling; the spider with its priority
junctions and an unregulated centre), `truth` writes plain SUMO's FCD byte for byte, while
`--command-truth` (every step commanded) does not. DPDA hands its truthful steps back and commands
the rest.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from generated_nets import spider, write_onramp_highway, write_sumocfg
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
    # every step of the window is one or the other (the runs part after the first handed-back step)
    assert handed["commands"] + handed["truthful_steps"] == pytest.approx(commanded["commands"], rel=0.2)
