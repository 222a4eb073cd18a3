"""A run on SUMO's sublane model warns that commanded steps lose the lane changer's speed requests
(docs/porting.md: a commanded truthful run drove 26 % slower than plain SUMO on a motorway)."""

from __future__ import annotations

import pytest

from generated_nets import write_straight_road, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize("sublane", [True, False])
def test_a_sublane_run_warns_once(tmp_path, capsys, sublane):
    write_straight_road(tmp_path, 500.0)
    (tmp_path / "f.rou.xml").write_text('<routes><flow id="f" from="AB" to="AB" begin="0" end="20" period="2"/></routes>')
    cfg = write_sumocfg(tmp_path, "r.net.xml", "f.rou.xml", 30)
    extra = ["--", "--lateral-resolution", "0.8"] if sublane else []
    assert main(["run", "--sumocfg", str(cfg), "--attack", "ba", "--targets", "fraction:0.5", "--window", "5:25",
                 "--seed", "1", "--no-fcd", "--out", str(tmp_path / "out"), *extra]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if "sublane model" in line]
    assert len(warned) == (1 if sublane else 0), warned
