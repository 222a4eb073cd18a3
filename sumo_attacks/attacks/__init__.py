"""The attacks: one small module each, registered by name. Importing this package registers them all,
and the attacks of installed packages that declare the entry-point group `sumo_attacks.attacks`
(docs/porting.md: third-party attacks)."""

from sumo_attacks.attacks.base import Attack, build_attack, parameters, register, registered
from sumo_attacks.attacks import none, truth, dpda, pa, fa, ba, ava, ma  # noqa: F401  (registration)
from sumo_attacks.attacks import constant, offset, random_falsification, eventual_stop, replay, dos, intermittent  # noqa: F401,E501  (V2X attacks, docs/beyond.md)
from sumo_attacks.attacks import accel_falsification, msg_delay, packet_loss, jamming  # noqa: F401,E402  (CACC V2V attacks, docs/cacc.md)

from sumo_attacks.core.registry import load_entry_points  # noqa: E402

ENTRY_POINT_GROUP = "sumo_attacks.attacks"
PLUGINS = load_entry_points(ENTRY_POINT_GROUP)

__all__ = ["Attack", "build_attack", "parameters", "register", "registered"]
