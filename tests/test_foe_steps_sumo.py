"""A step with a junction foe or a yielding link ahead, where the attack's command is at or above the
truth's, is SUMO's (run/controller.py): SUMO's own safe speed, on in such a step, caps the command at a speed
no faster than the truth's, so the command could change nothing but what SUMO adds to its safe speed
itself (Krauss's dawdling, the lane changer's requests, the emergency floor of finalizeSpeed).

On a 3x3 one-lane priority grid of Krauss cars (sigma 0.5), BA hiding two leaders on 40 % of them, seed 3:
before the rule, such steps were commanded under safe speed (raised to the planning speed of
sumo/link_planning.py), and in 1,370 of 2,864 of them the car's next speed was not SUMO's own speed for it
(`getSpeedWithoutTraCI`): faster in every one, by 0.153 m/s on average, the dawdling lost. Now all 2,937 of
them are handed to SUMO, and the car drives SUMO's own speed in the next step.
"""

from __future__ import annotations

import pytest

from generated_nets import one_lane_grid
from sumo_attacks.run import controller as controller_module
from sumo_attacks.run.runner import run_settings
from sumo_attacks.sumo.own_model import OwnModel

pytestmark = pytest.mark.sumo


def test_a_foe_step_at_or_above_the_truths_speed_is_driven_by_sumos_own_model(tmp_path, monkeypatch):
    cfg = one_lane_grid(tmp_path, "priority", 'sigma="0.5"', period_s=1.0, trips_end_s=150.0, end_s=200.0)
    cls = controller_module.AttackController
    foe_now: set[str] = set()  # vehicles whose junction rules listed a foe in this step
    handed: dict[str, float] = {}  # vehicle -> the step it was handed to SUMO in, with a foe
    checked: list[tuple[str, float, float, float]] = []  # (vehicle, time, speed, SUMO's own speed)

    limit_of = OwnModel.junction_limit

    def junction_limit(self, vehicle_id, *args, **kwargs):
        got = limit_of(self, vehicle_id, *args, **kwargs)
        if got[1]:
            foe_now.add(vehicle_id)
        return got

    truthful = cls._truthful_step

    def truthful_step(self, vid, now, received, session, unaffected=False):
        if unaffected and vid in foe_now:
            handed[vid] = now.time_s
        return truthful(self, vid, now, received, session, unaffected)

    after = cls.after_step

    def after_step(self, session):
        vehicle = session._api.vehicle
        present = set(vehicle.getIDList())
        for vid, t in handed.items():
            if vid in present:
                checked.append((vid, t, vehicle.getSpeed(vid), vehicle.getSpeedWithoutTraCI(vid)))
        handed.clear()
        foe_now.clear()
        return after(self, session)

    monkeypatch.setattr(OwnModel, "junction_limit", junction_limit)
    monkeypatch.setattr(cls, "_truthful_step", truthful_step)
    monkeypatch.setattr(cls, "after_step", after_step)
    result = run_settings({"sumocfg": str(cfg), "attack": "ba", "hidden": 2, "targets": "fraction:0.4",
                           "window": "0:200", "seed": 3, "no_fcd": True}, tmp_path / "out")
    assert result.summary["commands"] > 500  # the attack commands the cars elsewhere
    assert len(checked) > 300, len(checked)  # foe steps at or above the truth's speed, handed to SUMO
    apart = [c for c in checked if abs(c[2] - c[3]) > 1e-9]
    assert not apart, f"{len(apart)} of {len(checked)} steps not SUMO's own speed, the first {apart[0]}"
