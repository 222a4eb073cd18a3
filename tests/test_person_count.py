"""The person rule's count of persons in the simulation (sumo/person_rules.py), on a fake TraCI.

person.getIDCount creates SUMO's person control when the simulation has none, and every later step
then costs more (3 % of MSNet::simulationStep on a grid without persons, callgrind); the rule counts
SUMO's departed and arrived persons instead, and asks getIDCount only once, when attach comes into
a simulation already running (persons may be in it)."""

from __future__ import annotations

from types import SimpleNamespace

from sumo_attacks.sumo.person_rules import PersonRules


class FakeSimulation:
    def __init__(self, departed, arrived, time_s=0.0):
        self.departed, self.arrived, self.time_s = list(departed), list(arrived), time_s

    def getDepartedPersonNumber(self):
        return self.departed.pop(0)

    def getArrivedPersonNumber(self):
        return self.arrived.pop(0)

    def getTime(self):
        return self.time_s

    def getDeltaT(self):
        return 1.0


class FakePerson:
    def __init__(self, count):
        self.count, self.asked = count, 0

    def getIDCount(self):
        self.asked += 1
        return self.count


def _rules(departed, arrived, *, adopted=False, time_s=0.0, count=0):
    api = SimpleNamespace(simulation=FakeSimulation(departed, arrived, time_s), person=FakePerson(count))
    session = SimpleNamespace(_api=api, adopted=adopted, time_s=time_s, option=lambda name: "0")
    return PersonRules(session, lambda lane: 100.0, lambda lane: ""), session, api


def test_persons_are_counted_from_departures_and_arrivals_without_asking_getidcount():
    rules, session, api = _rules([0, 2, 0, 0, 1], [0, 0, 1, 1, 1])
    seen = []
    for t in range(5):
        session.time_s = float(t)
        rules.count_step()
        seen.append(rules._persons_now())
    assert seen == [False, True, True, False, False]
    assert api.person.asked == 0


def test_attach_into_a_running_simulation_asks_once_for_the_persons_already_in_it():
    rules, session, api = _rules([0], [1], adopted=True, time_s=50.0, count=1)
    rules.count_step()
    assert rules._persons_now() and api.person.asked == 1
    session.time_s = 51.0
    rules.count_step()  # the one person arrives
    assert not rules._persons_now() and api.person.asked == 1
