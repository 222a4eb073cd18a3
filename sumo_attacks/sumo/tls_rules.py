"""A traffic light's state in the step a command is driven in (part of the junction rules of
sumo/own_model.py: the stop speed for a red light)."""

from __future__ import annotations

PREDICTABLE_TLS_TYPES = frozenset({0})  # SUMO's TrafficLightType of programs whose switches getNextSwitch tells: static


class LightPhases:
    """The light questions of one session's own model (its programs' phases read once)."""

    def __init__(self, session):
        self._session = session
        self._phases: dict[tuple[str, str], tuple] = {}  # (tls id, program) -> its phases

    def state_next_step(self, tls_id: str, link: int, state: str, dt_s: float) -> str:
        """The light's state in the step the command is driven in: SUMO switches lights before it moves
        the vehicles, so a vehicle held at red would start one step late at green (measured). A phase whose
        getNextSwitch is t switches in the step from t (read at t: the state after that step is the next
        phase's), not in the step before it; read so one step early, a commanded car braked for a yellow one
        step before plain SUMO's (tests/test_lights_off_sumo.py). A program switched by a WAUT is not
        known ahead through TraCI: in the step of the switch the current state is used."""
        tl = self._session._api.trafficlight
        if tl.getNextSwitch(tls_id) > self._session.time_s + 1e-6:
            return state
        program = tl.getProgram(tls_id)
        key = (tls_id, program)
        phases = self._phases.get(key)
        if phases is None:
            logic = next((p for p in tl.getAllProgramLogics(tls_id) if p.programID == program), None)
            # only a fixed-time program's next phase is known: a rail crossing's changes when a train comes
            # (its open phase ends "now" in every step), an actuated one's green may be extended
            known = logic is not None and logic.type in PREDICTABLE_TLS_TYPES
            phases = self._phases[key] = tuple(logic.phases) if known else ()
        if not phases:
            return state
        phase = phases[tl.getPhase(tls_id) % len(phases)]
        following = phases[(phase.next[0] if phase.next else tl.getPhase(tls_id) + 1) % len(phases)]
        return following.state[link] if link < len(following.state) else state
