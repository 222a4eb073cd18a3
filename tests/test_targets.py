"""--targets SPEC: parsing, matching, the seeded per-vehicle draw, validation against the files."""

from __future__ import annotations

import pytest

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.targets import KnownIds, TargetSelector, parse_targets


def test_ids_list():
    spec = parse_targets("ids:veh1,veh2")
    assert spec.ids == {"veh1", "veh2"}
    assert spec.matches("veh1") and not spec.matches("veh3")


def test_type_clause_matches_the_vehicle_type():
    spec = parse_targets("type:ICE-ACC")
    assert spec.matches("x", "ICE-ACC") and not spec.matches("x", "EV-ACC")


def test_fraction_and_type_combine():
    spec = parse_targets("fraction:0.1,type:ICE-ACC", seed=3)
    assert spec.fraction == 0.1 and spec.type_id == "ICE-ACC"
    ids = [f"f.{k}" for k in range(5000)]
    chosen = [v for v in ids if spec.matches(v, "ICE-ACC")]
    assert 0.08 * 5000 < len(chosen) < 0.12 * 5000
    assert not any(spec.matches(v, "other") for v in ids)


def test_draw_is_per_vehicle_and_seeded():
    ids = [f"v{k}" for k in range(2000)]
    a = {v for v in ids if parse_targets("fraction:0.05", seed=1).matches(v)}
    again = {v for v in reversed(ids) if parse_targets("fraction:0.05", seed=1).matches(v)}
    other = {v for v in ids if parse_targets("fraction:0.05", seed=2).matches(v)}
    assert a == again  # independent of the order the vehicles appear in
    assert a != other
    assert 50 < len(a) < 150


def test_fraction_one_takes_everyone():
    spec = parse_targets("fraction:1")
    assert all(spec.matches(f"v{k}") for k in range(100))


@pytest.mark.parametrize("text", ["", "foo:1", "fraction:0", "fraction:1.5", "fraction:x", "ids:", "type:a,type:b", "veh1", "type:"])
def test_bad_specs(text):
    with pytest.raises(ConfigError) as err:
        parse_targets(text)
    assert err.value.source == "--targets"


def test_validation_against_types_and_ids():
    known = KnownIds(frozenset({"car1"}), frozenset({"flowA"}))
    parse_targets("ids:car1,flowA.12").validate({"T"}, known, "x.sumocfg")
    with pytest.raises(ConfigError, match="flowA.x"):
        parse_targets("ids:flowA.x").validate({"T"}, known, "x.sumocfg")
    with pytest.raises(ConfigError, match="not in the route files"):
        parse_targets("ids:car2").validate({"T"}, known, "x.sumocfg")
    with pytest.raises(ConfigError, match="vType 'U' is not defined"):
        parse_targets("type:U").validate({"T"}, known, "x.sumocfg")
    parse_targets("ids:anything").validate({"T"}, None, "x.sumocfg")  # not determinable: accepted


class _Types:
    def __init__(self, types):
        self.types = types
        self.asked = []

    def vehicle_type(self, vid):
        self.asked.append(vid)
        return self.types[vid]


def test_selector_records_matches_and_asks_types_only_of_drawn_vehicles():
    session = _Types({f"v{k}": ("A" if k % 2 else "B") for k in range(400)})
    selector = TargetSelector(parse_targets("fraction:0.25,type:A", seed=5))
    chosen = [v for v in session.types if selector(v, session)]
    assert chosen == selector.matched and chosen
    assert all(session.types[v] == "A" for v in chosen)
    assert len(session.asked) < 200  # the draw comes first: most vehicles never cost a type lookup
