"""The attack controller with the `none` attack reproduces SUMO's own IDM: same latency, same law."""

from __future__ import annotations

from collections import defaultdict

import pytest

from sumo_attacks.run.scenario import load_scenario
from sumo_attacks.sumo.fcd import iter_fcd
from sumo_attacks.run.runner import run_scenario

pytestmark = pytest.mark.sumo


class SpeedRecorder:
    """An extra controller that reads (never commands) the full-precision speed of some vehicles."""

    def __init__(self, vehicle_ids):
        self.vehicle_ids = tuple(vehicle_ids)
        self.speeds: dict[str, list[tuple[float, float]]] = defaultdict(list)

    def after_step(self, session) -> None:
        t = session.time_s
        for vid in self.vehicle_ids:
            self.speeds[vid].append((t, session.speed_mps(vid)))


def _fcd_speeds(path, vehicles):
    out = defaultdict(dict)
    for s in iter_fcd(path):
        if s.vehicle_id in vehicles:
            out[s.vehicle_id][round(s.time_s, 3)] = s.speed_mps
    return out


@pytest.mark.parametrize("powertrain", ["ev", "ice"])
def test_controlled_baseline_equals_uncontrolled(tmp_path, powertrain):
    scenario = load_scenario("paper-IV", {"fleet.powertrain": powertrain})
    targets = scenario.attack.targets
    assert targets == ("1", "5", "6")
    runs = {}
    for controlled in (False, True):
        recorder = SpeedRecorder(targets)
        out = tmp_path / f"controlled-{controlled}"
        result = run_scenario(scenario, out, control_baseline=controlled, extra_controllers=[recorder])
        assert result.first_collision_s is None
        runs[controlled] = (recorder.speeds, _fcd_speeds(out / "fcd.csv", targets))

    (free_live, free_fcd), (ctl_live, ctl_fcd) = runs[False], runs[True]
    start, end = scenario.attack.window_s
    for vid in targets:
        assert len(free_live[vid]) == len(ctl_live[vid]) > 3000
        in_window = [(a, b) for a, b in zip(free_live[vid], ctl_live[vid]) if start <= a[0] < end]
        assert len(in_window) > 800  # the controller did drive the vehicle for the whole window
        worst = max(abs(a[1] - b[1]) for a, b in zip(free_live[vid], ctl_live[vid]))
        assert worst <= 1e-6, f"vehicle {vid}: controlled speed differs by {worst:g} m/s"
        assert free_fcd[vid].keys() == ctl_fcd[vid].keys()
        worst_fcd = max(abs(free_fcd[vid][t] - ctl_fcd[vid][t]) for t in free_fcd[vid])
        assert worst_fcd <= 1e-6
        # the vehicle moves during the window: the comparison is not between two standstills
        assert min(v for t, v in ctl_live[vid] if start <= t < end) > 5.0


def test_controller_really_takes_over(tmp_path):
    """With control_baseline the targets, and only they, are commanded, and only inside the window."""
    scenario = load_scenario("paper-IV")
    commanded = []

    class Recorder:
        def attach(self, controller):
            assert controller is not None  # control_baseline: the `none` attack is still driven by the plug-in
            controller.on_command = lambda vid, truth, perceived, accel: commanded.append((vid, truth.time_s))

        def after_step(self, session):
            pass

    class NoController(Recorder):
        def attach(self, controller):
            commanded.append(("controller", controller))

    run_scenario(scenario, tmp_path / "plain", extra_controllers=[NoController()])
    assert commanded == [("controller", None)]  # the baseline: SUMO's own IDM drives everyone
    commanded.clear()
    run_scenario(scenario, tmp_path / "o", control_baseline=True, extra_controllers=[Recorder()])
    times = sorted({t for _, t in commanded})
    assert {vid for vid, _ in commanded} == {"1", "5", "6"}
    assert 60.0 <= times[0] < 60.0 + 0.034 and 90.0 - 0.034 <= times[-1] < 90.0
