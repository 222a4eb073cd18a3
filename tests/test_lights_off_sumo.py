"""Traffic lights a WAUT switches off mid-run (and back on): the commanded truth drives plain SUMO's traffic.

With the lights off (program "off": links 'O', and 'o' for the movements that must yield), a U-turn and the
opposite left turn run together, and each waits at the internal junction of its turn for the other. SUMO's
model does not look past such an internal junction (sumo/path_leaders.py); the commanded truth followed a
car just beyond it (one that had departed on the U-turn's target lane, or whose back was still in the
junction on another turn) and braked harder than plain SUMO, which braked to wait at it. And a light's next
phase was read one step early (sumo/tls_rules.py): SUMO switches a phase whose getNextSwitch is t in the step
from t, not in the step before it, so a commanded car braked for a yellow one step before plain SUMO's did.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from generated_nets import binary, write_sumocfg
from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo

JUNCTIONS = [f"{x}{y}" for x in "ABC" for y in "012"]


def _grid_with_waut(d: Path, trips_seed: int, off_s: float, back_s: float | None) -> Path:
    """A 3x3 one-lane 200 m light grid with left turns, sigma-0 cars (randomTrips every 1 s to 250 s, 350 s at
    0.5 s steps), whose lights a WAUT switches to "off" at off_s (and back to their program at back_s)."""
    subprocess.run([binary("netgenerate"), "--grid", "--grid.number", "3", "--grid.length", "200", "--default.lanenumber", "1",
                    "--no-left-connections", "false", "--default-junction-type", "traffic_light", "-o", "g.net.xml"],
                   cwd=d, check=True, capture_output=True)
    import sumo

    random_trips = Path(sumo.__file__).parent / "tools" / "randomTrips.py"
    subprocess.run([sys.executable, str(random_trips), "-n", "g.net.xml", "-b", "0", "-e", "250", "-p", "1", "--seed", str(trips_seed),
                    "-o", "trips.xml", "--validate"], cwd=d, check=True, capture_output=True)
    back = f'<wautSwitch time="{back_s:g}" to="0"/>' if back_s is not None else ""
    junctions = "".join(f'<wautJunction wautID="w" junctionID="{j}"/>' for j in JUNCTIONS)
    (d / "add.xml").write_text('<additional><vType id="DEFAULT_VEHTYPE" sigma="0" speedDev="0"/>'
                               f'<WAUT id="w" refTime="0" startProg="0"><wautSwitch time="{off_s:g}" to="off"/>{back}</WAUT>'
                               f"{junctions}</additional>")
    return write_sumocfg(d, "g.net.xml", "trips.xml", 350, additional="add.xml")


def _run(cfg: Path, out: Path, *attack: str) -> tuple[dict, set[str]]:
    """({(time, vehicle): (speed, acceleration)} of the FCD, the targeted vehicles) of one run."""
    code = main(["run", "--sumocfg", str(cfg), *attack, "--targets", "fraction:0.3", "--window", "0:350", "--seed", "7",
                 "--out", str(out)])
    assert code == 0
    with open(out / "collisions.csv", newline="") as f:
        assert not list(csv.DictReader(f))
    with open(out / "fcd.csv", newline="") as f:
        fcd = {(r["timestep_time"], r["vehicle_id"]): (float(r["vehicle_speed"]), float(r["vehicle_acceleration"]))
               for r in csv.DictReader(f, delimiter=";")}
    return fcd, set(json.loads((out / "run.json").read_text())["targeted"])


@pytest.mark.parametrize(("trips_seed", "off_s", "back_s"), [(3, 100, 180), (42, 117, None), (42, 100, 180)])
def test_commanded_truth_drives_lights_switched_off_as_plain_sumo(trips_seed, off_s, back_s, tmp_path):
    # before: (3, 100, 180) a target braked at 5.2 m/s2 at 113.5 s (plain SUMO at 4.5); (42, 117) a target waiting
    # at a U-turn stayed put at 258 s (plain SUMO started); (42, 100, 180) a target braked for a yellow at 221.5 s one
    # step before plain SUMO, and at 237.5 s for a car beyond a permissive green U-turn
    cfg = _grid_with_waut(tmp_path, trips_seed, off_s, back_s)
    plain, targeted = _run(cfg, tmp_path / "plain", "--attack", "none")
    commanded, _ = _run(cfg, tmp_path / "commanded", "--attack", "truth", "--command-truth")
    assert len(targeted) > 50
    assert plain.keys() == commanded.keys()
    parted = sorted((float(t), vid) for (t, vid), (speed, _) in plain.items()
                    if vid in targeted and abs(commanded[(t, vid)][0] - speed) > 0.015)  # beyond the FCD's rounding
    assert parted == []
    hard = [sum(1 for (_, vid), (_, accel) in fcd.items() if vid in targeted and accel < -4.5 - 0.01) for fcd in (plain, commanded)]
    assert hard[0] == hard[1]


def test_a_lights_next_phase_is_read_for_the_step_it_switches_in(tmp_path):
    """LightPhases.state_next_step gives, before each step, the state SUMO shows after it."""
    from sumo_attacks.sumo.session import SumoSession

    cfg = _grid_with_waut(tmp_path, 42, 1000, None)
    session = SumoSession("libsumo")
    session.start(["-c", str(cfg), "--no-step-log", "true", "--end", "200"])
    lights = session.own_model._lights
    tl = session._api.trafficlight
    switches = 0
    try:
        while session.read_clock_s() < 200:
            session.begin_step(session.read_clock_s())
            dt = session.step_length_s
            before = tl.getRedYellowGreenState("B1")
            predicted = "".join(lights.state_next_step("B1", i, s, dt) for i, s in enumerate(before))
            session.step()
            after = tl.getRedYellowGreenState("B1")
            switches += after != before
            assert predicted == after, f"at {session.read_clock_s()} s"
    finally:
        session.close()
    assert switches >= 8
