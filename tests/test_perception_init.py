"""The value types of a read (core/perception.py) are built by __init__s that set their slots through the
member descriptors (faster than a frozen dataclass's generated __init__): the objects are the same
frozen dataclasses, field by field, with the same defaults, keywords, equality, hash and replace."""

from __future__ import annotations

import dataclasses
import math

import pytest

from sumo_attacks.core.perception import Perceived, Perception, VehicleState


def _generated(cls):
    """The same fields as a plain frozen, slotted dataclass (its generated __init__)."""
    return dataclasses.make_dataclass(cls.__name__, [(f.name, f.type, f) if f.default is not dataclasses.MISSING else (f.name, f.type)
                                                     for f in dataclasses.fields(cls)], frozen=True, slots=True)


@pytest.mark.parametrize("cls, args, kwargs", [
    (VehicleState, ("v1", 12.5, 30.25, 4.5), {}),
    (Perception, (3.5, ()), {}),
    (Perception, (3.5, ()), {"position_m": 17.0}),
    (Perceived, (10.0, 25.0, -1.5), {}),
    (Perceived, (10.0,), {"gap_m": 25.0, "relative_speed_mps": -1.5, "forced_speed_mps": 0.0, "leader_accel_mps2": 2.0}),
])
def test_the_fast_init_sets_what_the_generated_one_sets(cls, args, kwargs):
    built, reference = cls(*args, **kwargs), _generated(cls)(*args, **kwargs)
    for f in dataclasses.fields(cls):
        a, b = getattr(built, f.name), getattr(reference, f.name)
        assert a is b or a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), f.name
    assert built == cls(*args, **kwargs) and hash(built) == hash(cls(*args, **kwargs))
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(built, dataclasses.fields(cls)[0].name, None)
    with pytest.raises(TypeError):
        cls(*args, *range(6), **kwargs)  # too many arguments, as the generated __init__


def test_defaults_and_replace_are_the_dataclasses():
    p = Perception(1.0, (VehicleState("a", 1.0, math.inf, 5.0),))
    assert p.position_m is dataclasses.fields(Perception)[2].default  # math.nan itself: equal Perceptions stay equal
    assert dataclasses.replace(p, position_m=2.0) == Perception(1.0, p.chain, 2.0)
    assert Perceived(1.0, 2.0, 3.0).forced_speed_mps is None and Perceived(1.0, 2.0, 3.0).leader_accel_mps2 is None
