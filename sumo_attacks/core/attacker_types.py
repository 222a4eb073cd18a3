"""The `attackerType` codes of the VeReMi Extension ground truth, and which one each attack gets.

Pure data. Codes 0-19 are F2MD's (Kamel et al., "VeReMi Extension", 2020: 0 genuine, 1-19 its
faults and attacks); the paper's six attacks and our other ones have codes from 20 up. The
mapping of each registered attack, with its parameters, is documented in docs/messages.md.
"""

from __future__ import annotations

from typing import Any, Mapping

GENUINE = 0
#: F2MD's codes (VeReMi Extension)
F2MD_CODES = {
    0: "Genuine", 1: "ConstPos", 2: "ConstPosOffset", 3: "RandomPos", 4: "RandomPosOffset", 5: "ConstSpeed",
    6: "ConstSpeedOffset", 7: "RandomSpeed", 8: "RandomSpeedOffset", 9: "EventualStop", 10: "Disruptive",
    11: "DataReplay", 12: "DelayedMessages", 13: "DoS", 14: "DoSRandom", 15: "DoSDisruptive", 16: "GridSybil",
    17: "DataReplaySybil", 18: "DoSRandomSybil", 19: "DoSDisruptiveSybil",
}
#: our own codes, from 20 up: the paper's six, then the rest
OWN_CODES = {20: "DPDA", 21: "PA", 22: "FA", 23: "BA", 24: "AVA", 25: "MA", 26: "Intermittent", 27: "Truth",
             28: "AccelFalsification", 29: "PacketLoss", 30: "Jamming"}
CODES = {**F2MD_CODES, **OWN_CODES}
_FIXED = {"dpda": 20, "pa": 21, "fa": 22, "ba": 23, "ava": 24, "ma": 25, "intermittent": 26, "truth": 27,
          "eventual_stop": 9, "replay": 11, "dos": 13,
          "msg_delay": 12, "accel_falsification": 28, "packet_loss": 29, "jamming": 30}


def attacker_type(attack: str, params: Mapping[str, Any] | None = None) -> int:
    """The code of the messages attack `attack` (with `params`) manipulated; 0 for `none`.

    The V2X falsifications map on F2MD's by the field they falsify: position (the gap) wins when
    both are falsified, as in F2MD a position attack is the one a position check sees first.
    """
    params = dict(params or {})
    if attack == "none":
        return GENUINE
    if attack in _FIXED:
        return _FIXED[attack]
    if attack == "constant":
        return 5 if params.get("falsify", "position") == "speed" else 1
    if attack == "offset":
        return 2 if float(params.get("gap_offset_m", 20.0)) != 0.0 else 6
    if attack == "random":
        speed_only = params.get("falsify", "both") == "speed"
        if params.get("mode", "absolute") == "offset":
            return 8 if speed_only else 4
        return 7 if speed_only else 3
    raise KeyError(f"no attackerType for attack {attack!r} (add it to sumo_attacks/core/attacker_types.py)")


def code_name(code: int) -> str:
    return CODES.get(code, f"code {code}")
