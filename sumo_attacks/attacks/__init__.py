"""The attacks: one small module each, registered by name. Importing this package registers them all."""

from sumo_attacks.attacks.base import Attack, build_attack, parameters, register, registered
from sumo_attacks.attacks import none, dpda, pa, fa, ba, ava, ma  # noqa: F401  (registration)

__all__ = ["Attack", "build_attack", "parameters", "register", "registered"]
