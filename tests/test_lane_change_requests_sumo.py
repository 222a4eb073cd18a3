"""A commanded step keeps the lane changer's slowdowns, read back one step late (sumo/lane_change.py).

SUMO applies the lane-change model's speed requests inside its own speed update and the TraCI command
replaces the result. On a two-lane road that drops to one lane, `truth --command-truth` (every step
commanded with the truth) drove the targets at 25.41 m/s where plain SUMO drives 27.72 (-8.3 %): the
commanded cars did not brake to let the cars that must merge in, which then stopped at the lane's end.
Now 27.723 against 27.724 m/s.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from generated_nets import binary, netconvert_net, sumo_release, write_sumocfg
from sumo_attacks.run.runner import run_settings
from sumo_attacks.sumo.lane_change import REQUEST_PROBE_MPS, LaneChangeRequests

pytestmark = pytest.mark.sumo


def _v_avg(out: Path) -> float:
    rows = {(r["group"], r["phase"]): r for r in csv.DictReader(open(out / "metrics.csv", encoding="utf-8"))}
    return float(rows[("targeted", "during")]["v_avg_mps"])


@pytest.mark.parametrize("vtype", ['sigma="0"', 'carFollowModel="IDM"'])
def test_commanded_cars_let_merging_cars_in_as_plain_sumo(vtype, tmp_path):
    netconvert_net(tmp_path, "d", '<node id="A" x="0" y="0"/><node id="B" x="1000" y="0"/><node id="C" x="2000" y="0"/>',
                   '<edge id="AB" from="A" to="B" numLanes="2" speed="27.78"/><edge id="BC" from="B" to="C" numLanes="1" speed="27.78"/>')
    (tmp_path / "d.rou.xml").write_text(f'<routes><vType id="DEFAULT_VEHTYPE" {vtype} speedDev="0"/><route id="r" edges="AB BC"/>'
                                        '<flow id="f" route="r" begin="0" end="250" vehsPerHour="2300" departLane="random" '
                                        'departSpeed="max"/></routes>')
    cfg = write_sumocfg(tmp_path, "d.net.xml", "d.rou.xml", 300, step_length_s=1.0)
    common = {"sumocfg": str(cfg), "targets": "fraction:0.3", "window": "0:300", "seed": 7}
    plain = run_settings({**common, "attack": "none"}, tmp_path / "plain")
    truth = run_settings({**common, "attack": "truth", "command_truth": True}, tmp_path / "truth")
    assert len(truth.attacked) > 40
    a, b = _v_avg(plain.out_dir), _v_avg(truth.out_dir)
    assert b == pytest.approx(a, rel=0.01), (a, b)


def test_commanded_idm_cars_keep_the_lane_changers_requests_on_a_motorway_with_ramps(tmp_path):
    """A 4 km three-lane motorway with two on-ramps and an off-ramp (netconvert --ramps.guess), IDM cars and
    trucks, 600 s: SUMO's lane changer asks the cars for speeds step after step (cooperative slowdowns for the
    cars merging in, no overtaking on the right). Read back as the same speed and capped right at it, a
    request that lasted went unseen every other step (SUMO plans from the command, so its own speed equals a
    command at or below the request) and the next one came a step late from a speed it did not start from:
    the targets' V_avg against plain SUMO, seeds 1, 2: -5.26, -5.82 % (SUMO 1.26: -3.35, -6.61 %); read as
    between a speed and an acceleration and commanded a hair above it: +2.01, -0.73 % (+0.22, +0.86 %).
    Seed to seed, single runs part by about 2 % on this network (tools/truth_control.py, seeds 1 to 6)."""
    netconvert_net(tmp_path, "n",
                   '<node id="m0" x="0" y="0"/><node id="m1" x="1000" y="0"/><node id="m2" x="2000" y="0"/>'
                   '<node id="m3" x="3000" y="0"/><node id="m4" x="4000" y="0"/><node id="on1" x="600" y="-150"/>'
                   '<node id="on3" x="2600" y="-150"/><node id="off2" x="2400" y="-150"/>',
                   ''.join(f'<edge id="main{k}" from="m{k}" to="m{k + 1}" numLanes="3" speed="33.33" priority="10"/>' for k in range(4))
                   + '<edge id="ramp_on1" from="on1" to="m1" numLanes="1" speed="22" priority="5"/>'
                     '<edge id="ramp_on3" from="on3" to="m3" numLanes="1" speed="22" priority="5"/>'
                     '<edge id="ramp_off2" from="m2" to="off2" numLanes="1" speed="22" priority="5"/>',
                   "--ramps.guess")
    flows = (("main", "main0", "main3", 3600), ("moff", "main0", "ramp_off2", 400), ("on1", "ramp_on1", "main3", 1000),
             ("on3", "ramp_on3", "main3", 1000))
    (tmp_path / "n.rou.xml").write_text(
        '<routes><vTypeDistribution id="mix"><vType id="car" vClass="passenger" carFollowModel="IDM" probability="0.85"/>'
        '<vType id="truck" vClass="truck" carFollowModel="IDM" maxSpeed="25" probability="0.15"/></vTypeDistribution>'
        + "".join(f'<flow id="{i}" type="mix" begin="0" end="600" vehsPerHour="{n}" from="{a}" to="{b}"'
                  f'{" departLane=" + chr(34) + "free" + chr(34) if a == "main0" else ""} departSpeed="desired"/>'
                  for i, a, b, n in flows) + "</routes>")
    cfg = write_sumocfg(tmp_path, "n.net.xml", "n.rou.xml", 600)
    parted = []
    for seed in (1, 2):
        common = {"sumocfg": str(cfg), "targets": "fraction:0.3", "window": "0:600", "seed": seed}
        plain = run_settings({**common, "attack": "none"}, tmp_path / f"plain{seed}")
        truth = run_settings({**common, "attack": "truth", "command_truth": True}, tmp_path / f"truth{seed}")
        assert len(truth.attacked) > 200 and not truth.collisions and not plain.collisions
        parted.append(abs(_v_avg(truth.out_dir) / _v_avg(plain.out_dir) - 1.0))
    assert sum(parted) / len(parted) <= 0.03, parted


def test_between_action_points_the_action_points_request_is_kept(tmp_path):
    """Cars whose actionStepLength (1 s) is longer than the step (0.25 s): SUMO keeps the acceleration of an
    action point, its lane changer's request included, until the next one, and the original speed shows the
    request only in the step after the action point. Read there, it sets the held acceleration. The targets'
    V_avg against plain SUMO on this grid, seeds 7, 1, 2: -0.26, -2.34, +0.67 % before (mean |.| 1.09 %), now
    +0.34, -0.18, +0.70 % (0.41 %); on SUMO 1.26 -3.93, -1.77, -6.13 % before (3.94 %), now +0.77, -2.21,
    +0.88 % (1.29 %), which the test allows there."""
    subprocess.run([binary("netgenerate"), "--grid", "--grid.number", "3", "--grid.length", "200", "--default.lanenumber", "2",
                    "--tls.guess", "true", "-o", "g.net.xml"], cwd=tmp_path, check=True, capture_output=True)
    import sumo

    random_trips = Path(sumo.__file__).parent / "tools" / "randomTrips.py"
    subprocess.run([sys.executable, str(random_trips), "-n", "g.net.xml", "-b", "0", "-e", "500", "-p", "1", "--seed", "42",
                    "-o", "trips.xml", "--validate"], cwd=tmp_path, check=True, capture_output=True)
    (tmp_path / "types.add.xml").write_text('<additional><vType id="DEFAULT_VEHTYPE" sigma="0" actionStepLength="1"/></additional>')
    cfg = write_sumocfg(tmp_path, "g.net.xml", "trips.xml", 600, additional="types.add.xml", step_length_s=0.25)
    parted = []
    for seed in (7, 1, 2):
        common = {"sumocfg": str(cfg), "targets": "fraction:0.3", "window": "0:600", "seed": seed}
        plain = run_settings({**common, "attack": "none"}, tmp_path / f"plain{seed}")
        truth = run_settings({**common, "attack": "truth", "command_truth": True}, tmp_path / f"truth{seed}")
        assert len(truth.attacked) > 100
        parted.append(abs(_v_avg(truth.out_dir) / _v_avg(plain.out_dir) - 1.0))
    limit = 0.0075 if sumo_release() >= (1, 28) else 0.015
    assert sum(parted) / len(parted) <= limit, parted


def test_the_step_after_an_action_point_reads_its_request():
    session = _Session(original_mps=10.0)
    requests = _requests(session)
    assert requests.held_cap("c", 14.0, 0.25) is None  # nothing commanded yet
    requests.cap("c", 14.0, 15.0, 15.0, 0.25)  # the action point: from 14 m/s, commanded 15
    session.time_s += 0.25
    # SUMO's own speed of that step was 10: its acceleration from 14 kept from 15, no harder than decel
    assert requests.held_cap("c", 15.0, 0.25) == pytest.approx(15.0 - 4.5 * 0.25)
    session.vehicle.original_mps = 14.5
    assert requests.held_cap("c", 15.0, 0.25) == pytest.approx(15.5)  # 14 -> 14.5 kept from 15
    session.vehicle.original_mps = 15.0
    assert requests.held_cap("c", 15.0, 0.25) is None  # no request: SUMO drove what it was told
    session.time_s += 0.25
    session.vehicle.original_mps = 1.0
    assert requests.held_cap("c", 15.0, 0.25) is None  # two steps after: the held step's own speed, no plan


class _Vehicle:
    def __init__(self, original_mps: float):
        self.original_mps, self.asked = original_mps, 0

    def getSpeedWithoutTraCI(self, vid):
        self.asked += 1
        return self.original_mps


class _Session:
    def __init__(self, original_mps: float):
        self.time_s = 10.0
        self.vehicle = _Vehicle(original_mps)
        self._api = self


def _requests(session, model="Krauss", floor_mps=0.0):
    # a dawdling whose lowest speed is floor_mps below the planned one
    return LaneChangeRequests(session, lambda vid: 4.5, lambda vid, v, planned, dt, u=None: planned - floor_mps * (u or 0),
                              lambda vid: model)


def test_the_request_of_the_step_before_caps_the_command():
    session = _Session(original_mps=12.0)
    requests = _requests(session)
    assert requests.cap("c", 14.0, 15.0, 15.0, 1.0) is None and session.vehicle.asked == 0  # nothing driven yet
    session.time_s += 1.0
    assert requests.cap("c", 15.0, 16.0, 16.0, 1.0) == 12.0  # SUMO's own model drove 12 where the vehicle drove 15
    session.vehicle.original_mps = 5.0
    session.time_s += 1.0
    assert requests.cap("c", 12.0, 16.0, 16.0, 1.0) == pytest.approx(7.5)  # braking no harder than decel


def test_no_request_within_the_dawdling_after_a_gap_or_for_another_model():
    session = _Session(original_mps=14.5)
    requests = _requests(session, floor_mps=1.3)
    requests.cap("c", 14.0, 15.0, 15.0, 1.0)
    session.time_s += 1.0
    assert requests.cap("c", 15.0, 16.0, 16.0, 1.0) is None  # 14.5: SUMO's own dawdling of 15 reaches 13.7
    session.time_s += 2.0
    asked = session.vehicle.asked
    assert requests.cap("c", 15.0, 16.0, 16.0, 1.0) is None and session.vehicle.asked == asked  # not the step after
    w99 = _requests(_Session(original_mps=1.0), model="W99")  # a model that keeps state: not read back
    for _ in range(3):
        w99._session.time_s += 1.0
        assert w99.cap("c", 15.0, 16.0, 16.0, 1.0) is None
    assert w99._session.vehicle.asked == 0


def test_an_idm_vehicle_reads_the_request_between_a_speed_and_an_acceleration():
    """SUMO's request of the step from 14 m/s was 12 m/s; from 15 m/s now: halfway between 12 (the same speed)
    and 13 (the same acceleration), a hair above it so that a request that lasts shows again."""
    session = _Session(original_mps=12.0)
    idm = _requests(session, model="IDM")
    assert idm.cap("c", 14.0, 15.0, 15.0, 1.0) is None
    session.time_s += 1.0
    assert idm.cap("c", 15.0, 16.0, 16.0, 1.0) == pytest.approx(12.5 + REQUEST_PROBE_MPS)
    session.vehicle.original_mps = 5.0
    session.time_s += 1.0
    assert idm.cap("c", 12.0, 16.0, 16.0, 1.0) == pytest.approx(7.5 + REQUEST_PROBE_MPS)  # braking no harder than decel


def test_a_lasting_idm_request_stays_visible_and_a_met_one_ends():
    """The command a hair above the request: SUMO's own speed at the request again (below the command) caps the
    next step too; SUMO's own speed equal to the command (it drove what it was told) ends the cap. A Krauss
    vehicle commanded its request sees no lasting one (no margin: SUMO's own speed equals the command)."""
    session = _Session(original_mps=12.0)
    idm = _requests(session, model="IDM")
    idm.cap("c", 14.0, 15.0, 15.0, 1.0)
    session.time_s += 1.0
    first = idm.cap("c", 14.0, 15.0, 15.0, 1.0)
    assert first == pytest.approx(12.0 + REQUEST_PROBE_MPS)
    session.time_s += 1.0
    assert idm.cap("c", first, 15.0, 15.0, 1.0) == pytest.approx(12.0 + 0.5 * (first - 14.0) + REQUEST_PROBE_MPS)
    session.time_s += 1.0
    session.vehicle.original_mps = idm._last["c"][2]  # SUMO drove the capped command: no request below it
    assert idm.cap("c", session.vehicle.original_mps, 15.0, 15.0, 1.0) is None
    krauss_session = _Session(original_mps=12.0)
    krauss = _requests(krauss_session)
    krauss.cap("c", 14.0, 15.0, 15.0, 1.0)
    krauss_session.time_s += 1.0
    assert krauss.cap("c", 14.0, 15.0, 15.0, 1.0) == 12.0
    krauss_session.time_s += 1.0
    assert krauss.cap("c", 12.0, 15.0, 15.0, 1.0) is None  # the same request of 12, met by the command: not seen
