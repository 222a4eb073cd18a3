"""The attacks: one small module each, registered by name. Importing this package registers them all."""

from sumo_attacks.attacks.base import Attack, build_attack, parameters, register, registered
from sumo_attacks.attacks import none, dpda, pa, fa, ba, ava, ma  # noqa: F401  (registration)
from sumo_attacks.attacks import constant, offset, random_falsification, eventual_stop, replay, dos, intermittent  # noqa: F401,E501  (V2X attacks, docs/beyond.md)

__all__ = ["Attack", "build_attack", "parameters", "register", "registered"]
