"""A commanded vehicle halts as SUMO's own does (run/controller.py).

SUMO sets a vehicle's next speed below NUMERICAL_EPS_SPEED (1e-4 x the step length) to 0, before a
TraCI speed replaces it: commanded with its own follow speed, a car behind a standing leader crept
on (its speed halving each step, 3e-5 m/s on a 0.5 s step) where plain SUMO's stopped. And SUMO
plans a step's link requests from the commanded speed, before the leaders beyond the link: a car
commanded to stop behind a car inside the junction requested no link, so the cars that yield to it
drove on. At a junction that keeps clear plain SUMO withdraws that request too (the exit is jammed);
at one that does not keep clear (`--default.junctions.keep-clear false`) it keeps it.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from generated_nets import binary, one_lane_grid, sumo_release, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo


def _run(cfg: Path, out: Path, *attack: str, seed: str, window: str) -> tuple[float, dict]:
    """(the targets' during-window V_avg, {(time, vehicle): (speed, position)} of every FCD sample)."""
    code = main(["run", "--sumocfg", str(cfg), *attack, "--targets", "fraction:0.3", "--window", window, "--seed", seed,
                 "--out", str(out)])
    assert code == 0
    with open(out / "metrics.csv", newline="") as f:
        v_avg = next(float(r["v_avg_mps"]) for r in csv.DictReader(f) if r["group"] == "targeted" and r["phase"] == "during")
    assert len(json.loads((out / "run.json").read_text())["targeted"]) > 40
    with open(out / "fcd.csv", newline="") as f:
        samples = {(r["timestep_time"], r["vehicle_id"]): (float(r["vehicle_speed"]), float(r["vehicle_pos"]))
                   for r in csv.DictReader(f, delimiter=";")}
    return v_avg, samples


def _differing(a: dict, b: dict, tolerance: float) -> int:
    return sum(1 for k in a.keys() | b.keys()
               if k not in a or k not in b or max(abs(x - y) for x, y in zip(a[k], b[k])) > tolerance)


def _precise(cfg: Path) -> Path:
    """The FCD at 6 decimals (SUMO's default 2 hides the creeping)."""
    cfg.write_text(cfg.read_text().replace("</time>", '</time><output><precision value="6"/></output>'))
    return cfg


def test_commanded_truth_stops_where_plain_sumo_stops(tmp_path):
    cfg = _precise(one_lane_grid(tmp_path, "priority", 'sigma="0" speedDev="0"', "--default.junctions.keep-clear", "false"))
    plain = _run(cfg, tmp_path / "plain", "--attack", "none", seed="2", window="0:200")
    commanded = _run(cfg, tmp_path / "commanded", "--attack", "truth", "--command-truth", seed="2", window="0:200")
    assert _differing(plain[1], commanded[1], 1e-6) == 0  # was 9,048 samples (creeping cars and the ones behind them)


def _grid_200(d: Path, *options: str) -> Path:
    """A netgenerate 3x3 one-lane grid of 200 m (priority junctions, these extra options), randomTrips
    demand every 1 s for 300 s (seed 42), sigma 0, run to 400 s at 0.5 s steps; its .sumocfg."""
    subprocess.run([binary("netgenerate"), "--grid", "--grid.number", "3", "--grid.length", "200", "--default.lanenumber", "1",
                    *options, "-o", "g.net.xml"], cwd=d, check=True, capture_output=True)
    import sumo

    random_trips = Path(sumo.__file__).parent / "tools" / "randomTrips.py"
    subprocess.run([sys.executable, str(random_trips), "-n", "g.net.xml", "-b", "0", "-e", "300", "-p", "1", "--seed", "42",
                    "-o", "trips.xml", "--validate"], cwd=d, check=True, capture_output=True)
    (d / "types.add.xml").write_text('<additional><vType id="DEFAULT_VEHTYPE" sigma="0" speedDev="0"/></additional>')
    return _precise(write_sumocfg(d, "g.net.xml", "trips.xml", 400, additional="types.add.xml"))


def test_a_car_commanded_to_stop_keeps_its_request_at_a_junction_that_does_not_keep_clear(tmp_path):
    cfg = _grid_200(tmp_path, "--default.junctions.keep-clear", "false")
    plain = _run(cfg, tmp_path / "plain", "--attack", "none", seed="3", window="0:400")
    commanded = _run(cfg, tmp_path / "commanded", "--attack", "truth", "--command-truth", seed="3", window="0:400")
    # was +7.0 %: a car standing behind one inside the junction requested no link, and a car waiting
    # inside the junction for it drove on; the gridlock plain SUMO keeps there dissolved
    assert commanded[0] == pytest.approx(plain[0], rel=1e-5)
    # SUMO 1.26 (the lowest release allowed): 6 samples still part (18 before the fix; measured)
    assert _differing(plain[1], commanded[1], 1e-3) <= (0 if sumo_release() >= (1, 28) else 6)


def test_a_leader_beyond_a_minor_link_not_yet_requested_is_not_followed(tmp_path):
    """SUMO's model requests a minor link only once it is within the link's foe visibility (4.5 m) or
    can no longer brake before it; until then it drives to stop at the link, and a car beyond the link
    is not its leader (sumo/path_leaders.py), even where TraCI reports the link open. Commanded with the
    truth, a car 23 m before a left turn braked for the car past the turn's internal junction (-2.13
    m/s2; plain SUMO -1.07), and one about to make a U-turn braked at 5.08 m/s2, beyond its decel, for
    a car put back (a teleport) onto the lane after it; plain SUMO braked at 4.5 for the link."""
    cfg = _grid_200(tmp_path)
    plain = _run(cfg, tmp_path / "plain", "--attack", "none", seed="7", window="0:400")
    commanded = _run(cfg, tmp_path / "commanded", "--attack", "truth", "--command-truth", seed="7", window="0:400")
    assert commanded[0] == pytest.approx(plain[0], rel=1e-5)
    # was 10 samples (and the 5.08 m/s2 braking); on SUMO 1.26, 3 (13 before the fix; measured)
    assert _differing(plain[1], commanded[1], 1e-3) <= (0 if sumo_release() >= (1, 28) else 3)
